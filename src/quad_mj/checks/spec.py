"""Checks: "this metric must stay below that number", parsed once, up front.

A check is one metric, an operator and a number with its unit::

    rmse_z < 2 cm                  # every run (a sweep: every row)
    z_recovery_time <= 2 s
    max rmse_z < 5 cm              # sweeps: an aggregate over the rows
    p95 rmse_pos < 3 cm            #   the 95th percentile
    95% z_recovery_time <= 2 s     #   at least 95 % of the rows satisfy it ("at least 95 % of ..." too)

In a config or a sweep spec they are a ``checks:`` list of such strings, or of mappings
``{check: STR, per: COLUMN, where: {COLUMN: VALUE}}`` (sweeps: ``per`` evaluates the check
for each value of a column, e.g. ``controller.name``; ``where`` keeps only the rows whose
columns have those values). On the command line: ``--check "rmse_z < 2 cm"`` (repeatable).

Units: a number without a unit is in the metric's own unit (:data:`quad_mj.analysis.metrics.METRIC_DOCS`:
m, rad, s, N/s, ...); with one it must be of the same kind (``cm``/``mm`` for m, ``deg`` for
rad, ``ms`` for s, ``%`` for a fraction). A metric that is undefined for a run (``None``: never
recovered, no mass drop) satisfies no check.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from quad_mj.errors import ConfigError

__all__ = ["Check", "parse_check", "parse_checks", "metric_units", "OPS", "format_value"]

OPS = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b, ">=": lambda a, b: a >= b}
_NEGATE = {"<": ">=", "<=": ">", ">": "<=", ">=": "<"}

#: unit -> (kind, factor to the kind's SI unit)
_UNITS: dict[str, tuple[str, float]] = {
    "m": ("m", 1.0), "cm": ("m", 0.01), "mm": ("m", 0.001),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0),
    "s": ("s", 1.0), "ms": ("s", 0.001),
    "-": ("-", 1.0), "%": ("-", 0.01),
    "N/s": ("N/s", 1.0), "N": ("N", 1.0), "N m/s": ("N m/s", 1.0),
}
_AGG = re.compile(r"^(max|min|mean|median|p(\d+(?:\.\d+)?))$")
_CHECK = re.compile(
    r"^\s*(?:(?:at\s+least\s+)?(?P<share>\d+(?:\.\d+)?)\s*%\s*(?:of\s+)?|(?P<agg>[a-z][a-z0-9.]*)\s+)?"
    r"(?P<metric>[A-Za-z_][A-Za-z0-9_]*)\s*(?P<op><=|>=|<|>)\s*"
    r"(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(?P<unit>[A-Za-z%/\- ]*?)\s*$")


#: the verdict's own fields: a flight's verdict is judged by itself (a lost flight fails; a baseline compares
#: the verdicts), not by a check on a number (lost_at is undefined for a flight that was never lost)
TEXT_METRICS = ("verdict", "verdict_text", "lost_at")


def metric_units() -> dict[str, str]:
    """Every numeric metric a check may name -> its unit (``-`` for a plain number)."""
    from quad_mj.analysis.metrics import METRIC_DOCS

    return {k: u for k, (u, _) in METRIC_DOCS.items() if k not in TEXT_METRICS}


def _kind(unit: str) -> tuple[str, float]:
    return _UNITS.get(unit, (unit, 1.0))


def format_value(value: float | None, unit: str) -> str:
    """``value`` (in its metric's SI unit) in ``unit``, e.g. ``0.061 m`` as ``6.1 cm``."""
    if value is None:
        return "undefined"
    kind, f = _kind(unit)
    shown = value / f
    text = f"{shown:.4g}"
    return text if unit in ("", "-") else (f"{text} %" if unit == "%" else f"{text} {unit}")


@dataclass(frozen=True)
class Check:
    """One parsed check.

    Attributes:
      text: the check as written. metric: the metric's name. op: ``<``, ``<=``, ``>``, ``>=``.
      limit: the number in the metric's own (SI) unit. unit: the unit it was written in
        (shown in messages). agg: None (every run / row), ``max``, ``min``, ``mean``,
        ``median``, ``pNN`` or ``share`` (with ``share`` the fraction of rows that must pass).
      per: sweeps: the column whose values each get the check. where: sweeps: row filter.
      source: where it was written (``config checks[2]``, ``--check``), for messages.
    """

    text: str
    metric: str
    op: str
    limit: float
    unit: str
    agg: str | None = None
    share: float | None = None
    per: str | None = None
    where: Mapping[str, Any] = field(default_factory=dict)
    source: str = "--check"

    @property
    def aggregate(self) -> bool:
        return self.agg is not None

    def holds(self, value: float | None) -> bool:
        """True when ``value`` (SI unit; None = undefined) satisfies ``metric op limit``."""
        return value is not None and math.isfinite(value) and OPS[self.op](value, self.limit)

    def describe(self, value: float | None) -> str:
        """The one-line reason of a failure, e.g. ``rmse_z 6.1 cm >= 5 cm``."""
        lim = format_value(self.limit, self.unit)
        name = self.metric if self.agg in (None, "share") else f"{self.agg} {self.metric}"
        if value is None:
            return f"{name} is undefined (needs {self.op} {lim})"
        return f"{name} {format_value(value, self.unit)} {_NEGATE[self.op]} {lim}"


def _err(source: str, msg: str) -> ConfigError:
    return ConfigError(f"{source}: {msg}")


def parse_check(text: Any, source: str = "--check", *, aggregates: bool = True,
                per: str | None = None, where: Mapping[str, Any] | None = None) -> Check:
    """Parse one check string (the grammar in the module docstring).

    Args:
      text: the check. source: where it was written, named by every error.
      aggregates: allow ``max``/``p95``/``95%`` forms (sweeps only).
      per, where: the sweep-only grouping and filter (see the module docstring).

    Raises:
      ConfigError: not a check, an unknown metric (with a did-you-mean), an unknown or
        mismatched unit, a non-finite number, an aggregate where only runs are checked.
    """
    from quad_mj.cfgbase import closest

    if not isinstance(text, str):
        raise _err(source, f"a check is a string like 'rmse_z < 2 cm', got {type(text).__name__} {text!r:.60}")
    if len(text) > 200:
        raise _err(source, f"a check is at most 200 characters, got {len(text)}")
    m = _CHECK.match(text)
    if m is None:
        raise _err(source, f"'{text}' is not a check: write METRIC OP NUMBER [UNIT], e.g. 'rmse_z < 2 cm' "
                           "(OP: < <= > >=; sweeps also 'max rmse_z < 5 cm', '95% z_recovery_time <= 2 s')")
    units = metric_units()
    metric = m["metric"]
    if metric not in units:
        hint = closest(metric, list(units))
        raise _err(source, f"unknown metric '{metric}' in '{text}'"
                           + (f" (did you mean '{hint}'?)" if hint else " (docs/formats.md lists them)"))
    agg, share = m["agg"], None
    if m["share"] is not None:
        share = float(m["share"]) / 100.0
        if not 0.0 < share <= 1.0:
            raise _err(source, f"the share in '{text}' must be in (0, 100] %, got {m['share']} %")
        agg = "share"
    elif agg is not None:
        am = _AGG.match(agg)
        if am is None:
            raise _err(source, f"unknown aggregate '{agg}' in '{text}' (valid: max, min, mean, median, pNN, NN%)")
        if am[2] is not None and not 0.0 <= float(am[2]) <= 100.0:
            raise _err(source, f"percentile '{agg}' in '{text}' must be p0..p100")
    if agg is not None and not aggregates:
        raise _err(source, f"'{text}' is an aggregate over sweep rows; a single run takes checks like 'rmse_z < 2 cm'")
    number = float(m["num"])
    if not math.isfinite(number):
        raise _err(source, f"the number in '{text}' is not finite")
    unit = " ".join(m["unit"].split())
    own = units[metric]
    if unit:
        if unit not in _UNITS:
            raise _err(source, f"unknown unit '{unit}' in '{text}' (valid: {', '.join(_UNITS)})")
        if _kind(unit)[0] != _kind(own)[0]:
            raise _err(source, f"'{text}': {metric} is in {own}, not {unit}")
    else:
        unit = own
    if (per is not None or where) and not aggregates:
        raise _err(source, "'per' and 'where' are for sweep checks only")
    return Check(text=text.strip(), metric=metric, op=m["op"], limit=number * _kind(unit)[1], unit=unit, agg=agg,
                 share=share, per=per, where=dict(where or {}), source=source)


def parse_checks(items: Any, source: str, *, aggregates: bool = True) -> list[Check]:
    """A ``checks:`` section (a list of strings or ``{check, per, where}`` mappings), or CLI strings.

    Raises:
      ConfigError: naming ``source[i]`` and what is wrong with it.
    """
    if items is None:
        return []
    if isinstance(items, (str, Mapping)) or not isinstance(items, Sequence):
        raise _err(source, "must be a list of checks like ['rmse_z < 2 cm']")
    if len(items) > 1000:
        raise _err(source, f"at most 1000 checks, got {len(items)}")
    out: list[Check] = []
    for i, item in enumerate(items):
        where_src = source if source == "--check" else f"{source}[{i}]"  # a CLI check is named by its text
        if isinstance(item, Mapping):
            extra = set(item) - {"check", "per", "where"}
            if extra:
                bad = sorted(map(str, extra))[0]
                raise _err(f"{where_src}.{bad}", "unknown key (valid: check, per, where)")
            if "check" not in item:
                raise _err(where_src, "a mapping check needs 'check: METRIC OP NUMBER [UNIT]'")
            per, where = item.get("per"), item.get("where") or {}
            if per is not None and not isinstance(per, str):
                raise _err(f"{where_src}.per", f"must be a column name, got {per!r:.60}")
            if not isinstance(where, Mapping) or not all(isinstance(k, str) for k in where):
                raise _err(f"{where_src}.where", "must map column names to values")
            out.append(parse_check(item["check"], where_src, aggregates=aggregates, per=per, where=where))
        else:
            out.append(parse_check(item, where_src, aggregates=aggregates))
    return out


def unique(checks: Iterable[Check]) -> list[Check]:
    """``checks`` without repeats of the same text, per and where (first kept)."""
    seen: set[tuple[str, str | None, tuple[tuple[str, str], ...]]] = set()
    out = []
    for c in checks:
        key = (c.text, c.per, tuple(sorted((k, repr(v)) for k, v in c.where.items())))
        if key not in seen:
            seen.add(key)
            out.append(c)
    return out
