"""Evaluate parsed checks (:mod:`quad_mj.checks.spec`) on a run's metrics or a sweep's rows.

Every check gives one :class:`Outcome` (sweeps with ``per``: one per value of that column), so a
JUnit report has one test case per check and a failed check one line saying why, e.g.
``rmse_z < 2 cm: 3 of 200 rows fail: sigma=0.5 (6.1 cm), ...``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from quad_mj.checks.spec import Check, format_value
from quad_mj.errors import ConfigError

__all__ = ["Outcome", "aggregate", "check_metrics", "check_rows", "number", "validate_columns", "row_name"]

_SHOWN = 5  # failing rows named in one message


@dataclass(frozen=True)
class Outcome:
    """A check's result. name: the test case's name (the check, with its group); ok; message:
    empty when ok, else the one-line reason; value: the measured number (SI), None if undefined."""

    name: str
    ok: bool
    message: str
    value: float | None = None
    check: Check | None = None


def number(v: Any) -> float | None:
    """A metric's value as a float (a bool as 0/1), or None when it is undefined: None, NaN, text."""
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if not math.isnan(f) else None


def check_metrics(checks: Iterable[Check], metrics: Mapping[str, Any], label: str = "") -> list[Outcome]:
    """Each run check on one run's ``metrics`` (``label``, e.g. the controller, prefixes the names)."""
    out = []
    for c in checks:
        v = number(metrics.get(c.metric))
        ok = c.holds(v)
        name = f"{label}: {c.text}" if label else c.text
        out.append(Outcome(name, ok, "" if ok else f"{name}: {c.describe(v)}", v, c))
    return out


def row_name(row: Mapping[str, Any]) -> str:
    """A sweep row's name in messages: its run_id (or its index when it has none)."""
    return str(row.get("run_id") or row.get("_index", "?"))


def _matches(row: Mapping[str, Any], where: Mapping[str, Any]) -> bool:
    for k, want in where.items():
        have = row.get(k)
        if have != want and str(have) != str(want):
            nh, nw = number(have), number(want)
            if nh is None or nw is None or nh != nw:
                return False
    return True


def aggregate(agg: str, values: Iterable[float | None]) -> float | None:
    """``max``, ``min``, ``mean``, ``median`` or ``pNN`` of ``values``; undefined values count as +inf
    (never recovered: worse than any number), and an infinite or empty result is None (undefined).
    ``median`` is the middle value or the mean of the two (numpy's median), ``pNN`` interpolates
    linearly between order statistics (numpy's default percentile)."""
    xs = sorted(math.inf if v is None else v for v in values)
    if not xs:
        return None
    if agg == "max":
        r = xs[-1]
    elif agg == "min":
        r = xs[0]
    elif agg == "mean":
        r = math.fsum(xs) / len(xs) if math.isfinite(xs[-1]) else math.inf
    elif agg == "median":
        k = len(xs) // 2
        r = xs[k] if len(xs) % 2 else (xs[k - 1] + xs[k]) / 2.0
    else:
        pos = (len(xs) - 1) * float(agg[1:]) / 100.0
        lo, hi = math.floor(pos), math.ceil(pos)
        r = xs[lo] if lo == hi or xs[lo] == xs[hi] else xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)
    return r if math.isfinite(r) else None


def _one(c: Check, rows: Sequence[Mapping[str, Any]], group: str) -> Outcome:
    name = c.text + (f" [{group}]" if group else "")
    if not rows:
        return Outcome(name, False, f"{name}: no rows to check" + (f" where {dict(c.where)}" if c.where else ""))
    values = [number(r.get(c.metric)) for r in rows]
    if c.agg is None or c.agg == "share":
        bad = [(r, v) for r, v in zip(rows, values) if not c.holds(v)]
        if c.agg == "share":
            assert c.share is not None
            frac = 1.0 - len(bad) / len(rows)
            ok = frac >= c.share - 1e-12
            msg = "" if ok else (f"{name}: {100 * frac:.4g} % of {len(rows)} rows hold, needs {100 * c.share:.4g} %"
                                 + _named(c, bad))
            return Outcome(name, ok, msg, frac, c)
        msg = "" if not bad else f"{name}: {len(bad)} of {len(rows)} rows fail" + _named(c, bad)
        return Outcome(name, not bad, msg, None, c)
    v = aggregate(str(c.agg), values)
    ok = c.holds(v)
    undefined = sum(x is None for x in values)
    note = f" ({undefined} of {len(rows)} rows undefined)" if undefined and not ok else ""
    return Outcome(name, ok, "" if ok else f"{name}: {c.describe(v)}{note}", v, c)


def _named(c: Check, bad: list[tuple[Mapping[str, Any], float | None]]) -> str:
    shown = ", ".join(f"{row_name(r)} ({format_value(v, c.unit)})" for r, v in bad[:_SHOWN])
    more = f", and {len(bad) - _SHOWN} more" if len(bad) > _SHOWN else ""
    return f": {shown}{more}" if bad else ""


def check_rows(checks: Iterable[Check], rows: Sequence[Mapping[str, Any]]) -> list[Outcome]:
    """Each check on a sweep's rows (``results.csv`` as read by :func:`quad_mj.studies.sweeps.read_results`):
    run checks on every row, aggregates over the rows; ``where`` filters, ``per`` groups."""
    out = []
    for c in checks:
        kept = [r for r in rows if _matches(r, c.where)]
        where = ", ".join(f"{k}={v}" for k, v in c.where.items())
        if c.per is None:
            out.append(_one(c, kept, f"where {where}" if where else ""))
            continue
        groups: dict[str, list[Mapping[str, Any]]] = {}
        for r in kept:
            groups.setdefault(str(r.get(c.per)), []).append(r)
        if not groups:
            out.append(_one(c, [], ""))
        for g, rs in groups.items():
            out.append(_one(c, rs, f"{c.per}={g}" + (f", where {where}" if where else "")))
    return out


def validate_columns(checks: Iterable[Check], columns: Iterable[str], source: str) -> None:
    """Refuse, before anything flies, a ``per`` or ``where`` column the sweep will not have.

    Raises:
      ConfigError: naming the check and the column, with a did-you-mean.
    """
    from quad_mj.cfgbase import closest

    cols = list(columns)
    for c in checks:
        for col in ([c.per] if c.per else []) + list(c.where):
            if col not in cols:
                hint = closest(col, cols)
                raise ConfigError(f"{c.source}: column '{col}' is not in {source}"
                                  + (f" (did you mean '{hint}'?)" if hint else f" (columns: {', '.join(cols[:12])})"))
