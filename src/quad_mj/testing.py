"""Assertions and helpers for testing your own controller with pytest.

::

    from quad_mj.testing import assert_beats, assert_tracked, fly

    def test_my_controller_tracks_the_helix():
        res = fly("paper", controller="mine", overrides={"sim.duration": 10})
        assert_tracked(res, rmse=0.05, checks=["z_recovery_time <= 2 s"])

A failure reads like ``rmse_z 6.1 cm >= 5 cm (after 2 s); verdict: lost at t = 8.2 s: ...``.
The pytest plugin (registered through the ``pytest11`` entry point, so it is there whenever
quad-mj is installed) adds the fixtures ``quad_mj_fly`` and ``quad_mj_sweep``, which cache
identical flights within a test session (docs/ci.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["fly", "assert_tracked", "assert_checks", "assert_beats", "verdict_of", "TrackingError"]


class TrackingError(AssertionError):
    """A quad-mj assertion failed; the message is one line per reason."""


def fly(config: Any = None, **kwargs: Any) -> Any:
    """:func:`quad_mj.run` (same arguments); here so a test imports one module."""
    import quad_mj

    return quad_mj.run(config, **kwargs)


def verdict_of(result: Any) -> tuple[bool, str]:
    """(did the flight track, its verdict line) of a :class:`quad_mj.Result`."""
    verdict = getattr(result, "verdict", None)
    if verdict is not None:
        text = str(getattr(result, "verdict_text", None) or getattr(result, "status", verdict))
        return str(verdict) == "tracked", text
    status = str(getattr(result, "status", ""))
    return status == "completed", status


def _run_checks(result: Any, checks: Iterable[str]) -> list[str]:
    from quad_mj.checks import check_metrics, parse_checks

    return [o.message for o in check_metrics(parse_checks(list(checks), "checks", aggregates=False),
                                             result.metrics) if not o.ok]


def assert_tracked(result: Any, *, rmse: float | Sequence[float] | None = None,
                   checks: Iterable[str] = (), allow_lost: bool = False) -> None:
    """Assert that ``result`` (a :class:`quad_mj.Result`) tracked its reference.

    Args:
      rmse: a bound on the position RMSE after the warm-up (m): one for every axis, or (x, y, z).
      checks: more checks, each ``METRIC OP NUMBER [UNIT]`` (``docs/ci.md``).
      allow_lost: do not fail on the flight's verdict (lost or diverged) by itself.

    Raises:
      TrackingError: every failed bound and the verdict, one line each.
    """
    from quad_mj.checks.spec import format_value

    reasons: list[str] = []
    if rmse is not None:
        bounds = [float(rmse)] * 3 if isinstance(rmse, (int, float)) else [float(b) for b in rmse]
        if len(bounds) != 3:
            raise TypeError(f"rmse: one bound or three (x, y, z), got {len(bounds)}")
        import inspect

        from quad_mj.analysis.metrics import compute_metrics

        after = f" after {inspect.signature(compute_metrics).parameters['warmup'].default:g} s"
        for axis, bound in zip("xyz", bounds):
            v = result.metrics.get(f"rmse_{axis}")
            if v is None or not v < bound:
                reasons.append(f"rmse_{axis} {format_value(v, 'cm')} >= {format_value(bound, 'cm')}{after}")
    reasons += _run_checks(result, checks)
    ok, verdict = verdict_of(result)
    if not ok and not allow_lost:
        reasons.append(f"verdict: {verdict}")
    elif reasons:
        reasons.append(f"verdict: {verdict}")
    if reasons:
        raise TrackingError("; ".join(reasons))


def assert_checks(subject: Any, checks: Iterable[str]) -> None:
    """Assert sweep-style checks (``max rmse_z < 5 cm``, ``95% z_recovery_time <= 2 s``, per-row checks)
    on a :class:`quad_mj.SweepResult` or a list of result rows, or run checks on a :class:`quad_mj.Result`.

    Raises:
      TrackingError: one line per failed check.
    """
    from quad_mj.checks import check_rows, parse_checks

    if hasattr(subject, "metrics") and isinstance(subject.metrics, Mapping):
        bad = _run_checks(subject, checks)
    else:
        rows = list(subject)
        bad = [o.message for o in check_rows(parse_checks(list(checks), "checks"), rows) if not o.ok]
    if bad:
        raise TrackingError("; ".join(bad))


def assert_beats(rows: Any, better: str, than: str, metric: str, *, by: float = 1.0,
                 column: str = "controller.name", stat: str = "median") -> None:
    """Assert that the rows of controller ``better`` have a lower ``metric`` than those of ``than``:
    ``stat(better) <= by * stat(than)`` (``by=0.5``: at most half), over a :class:`quad_mj.SweepResult`
    or result rows. ``stat``: ``median``, ``mean`` or ``max``. Undefined values (never recovered) count
    as infinitely bad.

    Raises:
      TrackingError: saying by how much, e.g. ``gftsm_rbf does not beat gftsm on rmse_z: median
        0.87 cm vs 0.92 cm (0.95x, needs <= 0.5x)``.
      ValueError: no rows of either controller, or an unknown ``stat``.
    """
    import math

    from quad_mj.checks.evaluate import aggregate, number
    from quad_mj.checks.spec import format_value, metric_units

    units = metric_units()
    if metric not in units:
        raise ValueError(f"unknown metric '{metric}'")
    rs = list(rows)

    if stat not in ("median", "mean", "max"):
        raise ValueError(f"stat must be median, mean or max, got '{stat}'")

    def stat_of(name: str) -> float:
        vs = [number(r.get(metric)) for r in rs if str(r.get(column)) == name]
        if not vs:
            raise ValueError(f"no rows with {column} = {name}")
        v = aggregate(stat, vs)
        return math.inf if v is None else v

    a, b = stat_of(better), stat_of(than)
    if not a <= by * b:
        u = units[metric]
        ratio = a / b if b not in (0.0, math.inf) and math.isfinite(a) else math.inf
        shown = lambda v: format_value(v if math.isfinite(v) else None, u)  # noqa: E731
        raise TrackingError(f"{better} does not beat {than} on {metric}: {stat} {shown(a)} vs {shown(b)} "
                            f"({ratio:.3g}x, needs <= {by:g}x)")
