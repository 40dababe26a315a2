"""Baselines: "this controller must not get worse than last release".

:func:`load_baseline` reads what a earlier ``quad-mj run`` (a folder with ``metrics.json``),
``compare`` (a folder of such folders, one per controller) or ``sweep`` (a folder with
``results.csv``, or the CSV itself) wrote; :func:`compare_rows` compares this run's rows with
it, metric by metric, and :class:`BaselineReport` says per metric: baseline, now, change,
verdict (``same``, ``better``, ``worse``, ``changed``, ``missing``, ``extra``).

Tolerances. The same commit and versions give last-bit differences between CPUs (numba
compiles for the host; libm picks its code by CPU), so a baseline is never compared by
hash. By default a metric is the ``same`` while ``|now - base| <= abs_tol + rel_tol * |base|``
with ``rel_tol = 1e-6`` and ``abs_tol = 1e-9`` (in the metric's unit): a millionth survives
round-off carried through a 20 s closed-loop flight, a real change of a controller does not.
Per metric: ``--tol rmse_z=5%`` (relative) or ``--tol rmse_z=1mm`` / ``=0.001`` (absolute).

Direction. Every metric of :data:`quad_mj.analysis.metrics.METRIC_DOCS` is an error, a time, a
chattering or a saturation: lower is better, so beyond tolerance it is ``better`` or ``worse``
(a regression, exit 1). ``duration``, ``samples`` and ``diverged`` have no better side: any
change is ``changed`` (a regression). Undefined (``None``: never recovered) counts as worse
than any number.

Sweeps whose rows cannot be paired (other seeds) take ``test="mannwhitney"``: per metric
(and per ``controller.name`` when the rows have one) a one-sided Mann-Whitney U test of
"now is worse", a regression when ``p < alpha`` (0.01 by default).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quad_mj.checks.evaluate import aggregate, number
from quad_mj.checks.spec import _UNITS, format_value, metric_units
from quad_mj.errors import ConfigError, QuadMjError

__all__ = ["Tolerance", "BaselineReport", "Delta", "load_baseline", "compare_rows", "parse_tolerances",
           "mann_whitney_worse", "DEFAULT_REL", "DEFAULT_ABS", "NO_DIRECTION"]

DEFAULT_REL = 1e-6
DEFAULT_ABS = 1e-9
NO_DIRECTION = ("duration", "samples", "diverged")
_TOL = re.compile(r"^\s*(?P<metric>[A-Za-z_*][A-Za-z0-9_]*)\s*=\s*(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
                  r"\s*(?P<unit>[A-Za-z%/ ]*?)\s*$")


@dataclass(frozen=True)
class Tolerance:
    """rel: relative tolerance (a fraction); abs: absolute, in the metric's own unit."""

    rel: float = DEFAULT_REL
    abs: float = DEFAULT_ABS

    def same(self, base: float, now: float) -> bool:
        return abs(now - base) <= self.abs + self.rel * abs(base)


def parse_tolerances(items: Sequence[str] | None, source: str = "--tol") -> dict[str, Tolerance]:
    """``["rmse_z=5%", "z_recovery_time=50ms", "*=1e-4%"]`` -> per-metric tolerances (``*``: every metric).

    A ``%`` is relative; a number with the metric's unit (or none) is absolute.

    Raises:
      ConfigError: not METRIC=NUMBER[UNIT], an unknown metric (did-you-mean), a unit of another kind,
        a negative or non-finite tolerance.
    """
    from quad_mj.cfgbase import closest

    units = metric_units()
    out: dict[str, Tolerance] = {}
    for i, item in enumerate(items or []):
        where = f"{source}[{i}]" if source != "--tol" else "--tol"
        m = _TOL.match(item) if isinstance(item, str) else None
        if m is None:
            raise ConfigError(f"{where}: '{item}' is not a tolerance: write METRIC=5% (relative) or METRIC=1mm "
                              "(absolute; '*' for every metric)")
        metric, num, unit = m["metric"], float(m["num"]), " ".join(m["unit"].split())
        if metric != "*" and metric not in units:
            hint = closest(metric, list(units))
            raise ConfigError(f"{where}: unknown metric '{metric}'" + (f" (did you mean '{hint}'?)" if hint else ""))
        if not math.isfinite(num) or num < 0:
            raise ConfigError(f"{where}: the tolerance in '{item}' must be a finite number >= 0")
        old = out.get(metric, out.get("*", Tolerance()))
        if unit == "%":
            out[metric] = Tolerance(rel=num / 100.0, abs=old.abs)
            continue
        if unit:
            own = units.get(metric, unit)
            if unit not in _UNITS or (metric != "*" and _UNITS[unit][0] != _UNITS.get(own, (own, 1.0))[0]):
                raise ConfigError(f"{where}: '{item}': {metric} is in {own}, not {unit}")
            num *= _UNITS[unit][1]
        out[metric] = Tolerance(rel=old.rel, abs=num)
    return out


@dataclass(frozen=True)
class Delta:
    """One metric of one row against the baseline."""

    row: str
    metric: str
    base: float | None
    now: float | None
    verdict: str  # same | better | worse | changed | missing | extra
    note: str = ""
    words: tuple[str, str] | None = None
    """For a metric that is a word (the flight's verdict): (baseline, now)."""

    @property
    def regression(self) -> bool:
        return self.verdict in ("worse", "changed", "missing")

    def change(self) -> str:
        if self.base is None or self.now is None:
            return ""
        d = self.now - self.base
        if self.base != 0:
            return f"{d:+.3g} ({100 * d / abs(self.base):+.3g} %)"
        return f"{d:+.3g}"


@dataclass
class BaselineReport:
    """What :func:`compare_rows` found. deltas: one per compared (row, metric), plus missing and
    extra rows and metrics; source: the baseline's path."""

    source: str
    deltas: list[Delta] = field(default_factory=list)

    @property
    def regressions(self) -> list[Delta]:
        return [d for d in self.deltas if d.regression]

    @property
    def ok(self) -> bool:
        return not self.regressions

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for d in self.deltas:
            out[d.verdict] = out.get(d.verdict, 0) + 1
        return out

    def lines(self) -> list[str]:
        """One line per regression (what the CLI prints)."""
        units = metric_units()
        out = []
        for d in self.regressions:
            if d.verdict == "missing" and d.metric == "*":
                out.append(f"baseline: row '{d.row}' is in the baseline but was not flown")
            elif d.verdict == "missing":
                out.append(f"baseline: {d.row}: {d.metric} is in the baseline but not in this run ({d.note})")
            elif d.metric == "verdict":
                out.append(f"baseline: {d.row}: the flight's verdict {d.verdict}: {d.note}")
            else:
                u = units.get(d.metric, "-")
                out.append(f"baseline: {d.row}: {d.metric} {d.verdict}: {format_value(d.base, u)} -> "
                           f"{format_value(d.now, u)}" + (f" {d.change()}" if d.change() else "")
                           + (f" ({d.note})" if d.note else ""))
        return out

    def table(self, *, all_rows: bool = False) -> str:
        """A markdown table: row, metric, baseline, now, change, verdict (only what is not
        ``same`` unless ``all_rows``), then a line of counts."""
        units = metric_units()
        rows = [d for d in self.deltas if all_rows or d.verdict != "same"]
        out = ["| row | metric | baseline | now | change | verdict |", "| --- | --- | ---: | ---: | ---: | --- |"]
        for d in rows:
            u = units.get(d.metric, "-")
            if d.words is not None:
                base, now = d.words
            else:
                base = "" if d.metric == "*" or d.base is None else format_value(d.base, u)
                now = "" if d.metric == "*" or d.now is None else format_value(d.now, u)
            out.append(f"| {d.row} | {d.metric} | {base} | {now} | {d.change()} | {d.verdict} |")
        counts = ", ".join(f"{n} {v}" for v, n in sorted(self.counts().items()))
        return "\n".join(out) + f"\n\nAgainst `{self.source}`: {counts or 'nothing compared'}.\n"


# --------------------------------------------------------------------------- reading a baseline


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ConfigError(f"baseline {path}: not a metrics.json ({type(e).__name__}: {e})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"baseline {path}: not a metrics.json (not a JSON object)")
    return data


def load_baseline(path: str | Path) -> dict[str, dict[str, Any]]:
    """The rows of a stored result: row name -> metrics.

    - a sweep folder (``results.csv``) or a ``.csv``: one row per run_id;
    - a run folder (``metrics.json``) or a ``.json``: one row, ``run``;
    - a compare folder (one run folder per controller): one row per controller.

    Raises:
      ConfigError: the path does not exist or is none of these (named in the message).
    """
    from quad_mj.analysis.table import read_results

    p = Path(path)
    if not p.exists():
        raise ConfigError(f"baseline {p}: no such file or folder")
    if p.is_dir():
        if (p / "results.csv").is_file():
            p = p / "results.csv"
        elif (p / "metrics.json").is_file():
            return {"run": _read_json(p / "metrics.json")}
        else:
            subs = sorted(d for d in p.iterdir() if (d / "metrics.json").is_file())
            if not subs:
                raise ConfigError(f"baseline {p}: not a run, compare or sweep folder (no metrics.json or results.csv)")
            return {d.name: _read_json(d / "metrics.json") for d in subs}
    if p.suffix == ".json":
        return {"run": _read_json(p)}
    try:
        rows = read_results(p)
    except QuadMjError as e:
        raise ConfigError(f"baseline {e}") from None
    if not rows:
        raise ConfigError(f"baseline {p}: no rows (not a sweep's results.csv, or an empty one)")
    out: dict[str, dict[str, Any]] = {}
    for i, r in enumerate(rows):
        key = str(r.get("run_id") or i)
        if key in out:
            raise ConfigError(f"baseline {p}: run_id '{key}' appears twice")
        out[key] = r
    return out


# --------------------------------------------------------------------------- comparing


def _delta(row: str, metric: str, base: Any, now: Any, tol: Tolerance) -> Delta:
    b, n = number(base), number(now)
    if b is None and n is None:
        return Delta(row, metric, b, n, "same")
    if metric in NO_DIRECTION:
        same = b is not None and n is not None and tol.same(b, n)
        return Delta(row, metric, b, n, "same" if same else "changed")
    if b is None:
        return Delta(row, metric, b, n, "better", "undefined before")
    if n is None:
        return Delta(row, metric, b, n, "worse", "undefined now")
    if tol.same(b, n):
        return Delta(row, metric, b, n, "same")
    return Delta(row, metric, b, n, "worse" if n > b else "better")


_RANK = {"tracked": 0, "lost": 1, "diverged": 2}


def _verdict_delta(row: str, base: str, now: str) -> Delta:
    """The flight's verdict against the baseline's: tracked < lost < diverged (worse is a regression)."""
    b, n = _RANK.get(base), _RANK.get(now)
    verdict = "same" if base == now else ("worse" if b is None or n is None or n > b else "better")
    return Delta(row, "verdict", None, None, verdict, f"{base} -> {now}" if base != now else "", (base, now))


def compare_rows(now: Mapping[str, Mapping[str, Any]], base: Mapping[str, Mapping[str, Any]], *,
                 tolerances: Mapping[str, Tolerance] | None = None, source: str = "baseline",
                 test: str = "paired", alpha: float = 0.01) -> BaselineReport:
    """Compare ``now`` (row name -> metrics) with ``base`` (as :func:`load_baseline` returns).

    Only the metrics of :data:`~quad_mj.analysis.metrics.METRIC_DOCS` are compared (a row's parameter
    columns are its identity, in its name). A row of the baseline that was not flown, and a
    metric of the baseline this run lacks, are regressions; a new row or metric is ``extra``.
    ``test="mannwhitney"`` compares the metrics' distributions instead of row pairs.
    """
    tols = dict(tolerances or {})
    default = tols.get("*", Tolerance())
    metrics = list(metric_units())
    rep = BaselineReport(source)
    if test == "mannwhitney":
        rep.deltas += _distributions(now, base, metrics, alpha)
        return rep
    if test != "paired":
        raise ConfigError(f"baseline test '{test}' is not one of: paired, mannwhitney")
    for name, brow in base.items():
        nrow = now.get(name)
        if nrow is None:
            rep.deltas.append(Delta(name, "*", None, None, "missing", "row not flown"))
            continue
        if isinstance(brow.get("verdict"), str) and isinstance(nrow.get("verdict"), str):
            rep.deltas.append(_verdict_delta(name, brow["verdict"], nrow["verdict"]))
        for m in metrics:
            if m not in brow:
                if m in nrow:  # a metric this run has and the baseline had not (an older version's)
                    rep.deltas.append(Delta(name, m, None, number(nrow[m]), "extra", "metric not in the baseline"))
                continue
            if m not in nrow:
                rep.deltas.append(Delta(name, m, number(brow[m]), None, "missing", "metric not produced"))
                continue
            rep.deltas.append(_delta(name, m, brow[m], nrow[m], tols.get(m, default)))
    for name in now:
        if name not in base:
            rep.deltas.append(Delta(name, "*", None, None, "extra", "row not in the baseline"))
    return rep


def mann_whitney_worse(now: Sequence[float], base: Sequence[float]) -> float:
    """One-sided p-value of "``now`` tends to be larger (worse) than ``base``" by the Mann-Whitney U
    test, normal approximation with tie correction and continuity correction (valid for about 8+
    values a side; exact enough for a CI gate). 1.0 when either side is empty or all values tie."""
    n1, n2 = len(now), len(base)
    if n1 == 0 or n2 == 0:
        return 1.0
    pooled = sorted([(v, 0) for v in now] + [(v, 1) for v in base])
    ranks = [0.0] * len(pooled)
    ties = 0.0
    i = 0
    while i < len(pooled):
        j = i
        while j + 1 < len(pooled) and pooled[j + 1][0] == pooled[i][0]:
            j += 1
        r = (i + j) / 2.0 + 1.0
        for k in range(i, j + 1):
            ranks[k] = r
        t = j - i + 1
        ties += t**3 - t
        i = j + 1
    r1 = sum(r for r, (_, side) in zip(ranks, pooled) if side == 0)
    u = r1 - n1 * (n1 + 1) / 2.0
    n = n1 + n2
    var = n1 * n2 / 12.0 * ((n + 1) - ties / (n * (n - 1))) if n > 1 else 0.0
    if var <= 0:
        return 1.0
    z = (u - n1 * n2 / 2.0 - 0.5) / math.sqrt(var)
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def _distributions(now: Mapping[str, Mapping[str, Any]], base: Mapping[str, Mapping[str, Any]],
                   metrics: list[str], alpha: float) -> list[Delta]:
    def groups(rows: Mapping[str, Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
        out: dict[str, list[Mapping[str, Any]]] = {}
        for r in rows.values():
            out.setdefault(str(r.get("controller.name", "all")), []).append(r)
        return out

    gn, gb = groups(now), groups(base)
    out: list[Delta] = []
    for g, brows in gb.items():
        nrows = gn.get(g)
        if nrows is None:
            out.append(Delta(g, "*", None, None, "missing", "no rows of this controller"))
            continue
        for m in metrics:
            if m in NO_DIRECTION or not any(m in r for r in brows):
                continue
            if not any(m in r for r in nrows):
                out.append(Delta(g, m, None, None, "missing", "metric not produced"))
                continue
            b, n = _values(brows, m), _values(nrows, m)
            p = mann_whitney_worse(n, b)
            bm, nm = aggregate("median", b), aggregate("median", n)
            verdict = "worse" if p < alpha else "same"
            out.append(Delta(g, m, bm, nm, verdict, f"medians; Mann-Whitney p = {p:.3g}"))
    for g in gn:
        if g not in gb:
            out.append(Delta(g, "*", None, None, "extra", "no rows of this controller in the baseline"))
    return out


def _values(rows: list[Mapping[str, Any]], metric: str) -> list[float]:
    """A metric's values over rows, undefined ones as +inf (never recovered: worse than any number)."""
    return [math.inf if v is None else v for v in (number(r.get(metric)) for r in rows)]
