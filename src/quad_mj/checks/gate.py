"""The CI gate of ``quad-mj run``, ``compare`` and ``sweep``: checks, baseline and reports together.

:func:`prepare` parses and validates everything up front (the checks of the config or sweep spec
and of ``--check``, the tolerances, the baseline file), before anything flies; :func:`judge` then
turns what was flown into a :class:`~quad_mj.checks.report.Gate` and writes the JUnit file and the
job summary. The commands exit 1 when ``gate.ok`` is False (docs/ci.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quad_mj.checks.evaluate import check_metrics, check_rows
from quad_mj.checks.report import Gate
from quad_mj.checks.spec import Check, parse_checks, unique
from quad_mj.errors import ConfigError, QuadMjError

if TYPE_CHECKING:  # (the baseline's module is imported when a command has a baseline or tolerances)
    from quad_mj.checks.baseline import Tolerance

__all__ = ["GateSpec", "Flight", "prepare", "judge"]


@dataclass
class GateSpec:
    """What a command will judge, validated. baseline_rows: the stored rows (None: no baseline)."""

    checks: list[Check] = field(default_factory=list)
    baseline: str | None = None
    baseline_rows: dict[str, dict[str, Any]] | None = None
    tolerances: dict[str, Tolerance] = field(default_factory=dict)
    test: str = "paired"
    junit: Path | None = None
    summary: Path | None = None


@dataclass(frozen=True)
class Flight:
    """One flown run as the gate sees it: its row name, metrics, whether it tracked, its verdict
    line, its wall time (s)."""

    name: str
    metrics: Mapping[str, Any]
    ok: bool
    verdict: str
    wall: float = 0.0


def _output(path: str | None, flag: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise QuadMjError(f"{flag} {p}: is a folder (give a file name)")
    if not p.parent.is_dir():
        raise QuadMjError(f"{flag} {p}: no such folder {p.parent}")
    return p


def prepare(*, cli_checks: Sequence[str] | None = None, spec_checks: Sequence[Check] = (), aggregates: bool = False,
            baseline: str | None = None, tolerances: Sequence[str] | None = None, test: str = "paired",
            junit: str | None = None, summary: str | None = None) -> GateSpec:
    """Parse and validate the gate of one command, before it flies.

    Args:
      cli_checks: the ``--check`` strings. spec_checks: those of the config / sweep spec, parsed.
      aggregates: a sweep (aggregate checks allowed). baseline: ``--baseline`` path.
      tolerances: the ``--tol`` strings. test: ``paired`` or ``mannwhitney``.
      junit, summary: the report files (``--summary``; default ``$GITHUB_STEP_SUMMARY``).

    Raises:
      ConfigError: a bad check or tolerance, a baseline that is missing or not one.
      QuadMjError: a report path that is a folder or in no folder.
    """
    checks = unique([*spec_checks, *parse_checks(list(cli_checks or []), "--check", aggregates=aggregates)])
    if test not in ("paired", "mannwhitney"):
        raise ConfigError(f"--baseline-test: '{test}' is not one of: paired, mannwhitney")
    if test != "paired" and baseline is None:
        raise ConfigError("--baseline-test: only with --baseline")
    tols: dict[str, Tolerance] = {}
    rows = None
    if tolerances or baseline is not None:
        from quad_mj.checks.baseline import load_baseline, parse_tolerances

        tols = parse_tolerances(list(tolerances or []))
        if tols and baseline is None:
            raise ConfigError("--tol: only with --baseline")
        rows = load_baseline(baseline) if baseline is not None else None
    return GateSpec(checks, baseline, rows, tols, test, _output(junit, "--junit"), _output(summary, "--summary"))


def judge(gs: GateSpec, command: str, flights: Sequence[Flight], *, rows: Sequence[Mapping[str, Any]] | None = None,
          figures: Sequence[Path] = (), single: bool = False) -> Gate:
    """Judge what was flown: every flight's verdict, every check, the baseline.

    Args:
      flights: the runs (a sweep's rows as flights too). rows: a sweep's rows (checks then run on
        rows, aggregates included); None for run/compare (checks per flight).
      single: one run (its baseline row is ``run``, whatever the controller).
    """
    g = Gate(command, figures=list(figures))
    for f in flights:
        g.flight(f.name, f.ok, f.verdict, f.wall)
    if rows is not None:
        g.checks(check_rows(gs.checks, rows))
    else:
        for f in flights:
            g.checks(check_metrics(gs.checks, f.metrics, "" if single else f.name))
    if gs.baseline_rows is not None:
        from quad_mj.checks.baseline import compare_rows

        now = {("run" if single else f.name): dict(f.metrics) for f in flights}
        if rows is not None:
            now = {str(r.get("run_id")): dict(r) for r in rows}
        g.set_baseline(compare_rows(now, gs.baseline_rows, tolerances=gs.tolerances, source=str(gs.baseline),
                                    test=gs.test))
    return g


def write_reports(gs: GateSpec, g: Gate, out_dir: Path | None = None) -> list[str]:
    """Write the JUnit file, the summary (``--summary`` or ``$GITHUB_STEP_SUMMARY``) and, with an
    output folder and a baseline, ``out_dir/baseline.md``; the lines the command prints."""
    from quad_mj.analysis.results import write_text

    lines = [f"check failed: {c.message}" for c in g.failures if c.kind == "check"]
    if g.baseline is not None:
        lines += g.baseline.lines()
        counts = ", ".join(f"{n} {v}" for v, n in sorted(g.baseline.counts().items()))
        lines.append(f"baseline {gs.baseline}: {counts or 'nothing compared'}")
        if out_dir is not None:
            write_text(out_dir / "baseline.md", g.baseline.table(all_rows=True))
    if gs.junit is not None:
        g.write_junit(gs.junit)
        lines.append(f"wrote {gs.junit} (JUnit: {len(g.cases)} cases, {len(g.failures)} failed)")
    p = g.write_summary(gs.summary)
    if p is not None:
        lines.append(f"appended the job summary to {p}")
    return lines
