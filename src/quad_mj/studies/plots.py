"""Summary figures and the summary table of a sweep folder (``quad-mj sweep-plot DIR``).

Reads ``DIR/results.csv`` (and ``DIR/sweep.yaml`` for the base controller when the
controller is not varied) and writes PNGs into ``DIR/plots/``:

* ``metrics_by_controller.png``: box plot with the runs as points, per controller, of
  each metric of :data:`PLOT_METRICS`;
* ``vs_<key>.png`` for every varied scalar key: each metric against the key, per
  controller (colours from :data:`~quad_mj.analysis.figures.CONTROLLER_COLORS`); a scatter for a
  continuous key (numeric with more than :data:`CATEGORICAL_MAX` distinct values),
  boxes for a categorical one; list-valued keys (``disturbance.phase``) are skipped;
* ``paired.png`` when exactly two controllers ran the same draws (``repeat_over``):
  each run of one against its twin of the other, per metric, with the diagonal;
* ``recovery_cdf.png`` when there is a mass drop: the fraction of runs recovered
  within t after the drop, per controller.

Only completed runs are plotted; divergences and errors are counted in the titles.
Headless: :class:`matplotlib.figure.Figure` on an Agg canvas, never pyplot.
:func:`summary_table` is the Markdown table of ``quad-mj sweep-plot DIR --summary``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from quad_mj.analysis.figures import CONTROLLER_COLORS, CONTROLLER_LABELS, save_figure
from quad_mj.analysis.metrics import METRIC_DOCS
from quad_mj.analysis.results import safe_name
from quad_mj.analysis.table import RESULTS_FILE, read_results
from quad_mj.errors import QuadMjError
from quad_mj.studies.spec import SPEC_FILE, is_finite_number

__all__ = ["PLOT_METRICS", "SUMMARY_METRICS", "CATEGORICAL_MAX", "RECOVERY_LIMIT", "sweep_plots", "summary_table"]

#: metrics drawn against every varied key
PLOT_METRICS: tuple[str, ...] = ("rmse_x", "rmse_y", "rmse_z", "z_recovery_time", "steady_err_z",
                                 "chattering_index", "saturation_fraction")
#: metrics of the summary table (median and 95th percentile)
SUMMARY_METRICS: tuple[str, ...] = ("rmse_z", "z_recovery_time", "steady_err_z", "chattering_index")
#: a numeric key with at most this many distinct values is drawn as categories
CATEGORICAL_MAX = 8
#: s: "recovered" in the summary means z_recovery_time <= this
RECOVERY_LIMIT = 2.0
GROUP_KEY = "controller.name"
PLOTS_DIR = "plots"

Row = Mapping[str, Any]


# --------------------------------------------------------------------------- data


_is_num = is_finite_number


def _meta_columns(rows: Sequence[Row]) -> list[str]:
    """The varied-key columns: those between run_id (and sample) and status."""
    if not rows:
        return []
    cols = list(rows[0])
    start = 1 + (cols[1] == "sample" if len(cols) > 1 else 0)
    return cols[start : cols.index("status")] if "status" in cols else []


def _base_controller(folder: Path) -> str:
    """The controller of every run when it is not varied: ``set`` in DIR/sweep.yaml, else the base's."""
    p = folder / SPEC_FILE
    try:
        spec = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
        fixed = (spec.get("set") or {}).get(GROUP_KEY)
        if isinstance(fixed, str):
            return fixed
        from quad_mj.config import load_config

        return load_config(spec.get("base")).controller.name
    except Exception:  # noqa: BLE001 (a label only)
        return "runs"


def _groups(rows: Sequence[Row], default: str) -> list[str]:
    """Controller names: the paper's first (CONTROLLER_LABELS order), then the others sorted."""
    names = set(str(r.get(GROUP_KEY) or default) for r in rows)
    known = [n for n in CONTROLLER_LABELS if n in names]
    return known + sorted(names - set(known))


def _group_of(r: Row, default: str) -> str:
    return str(r.get(GROUP_KEY) or default)


def _colors(names: Sequence[str]) -> dict[str, str]:
    used = set(CONTROLLER_COLORS.values())
    spare = [c for c in (to_hex(colormaps["tab10"](i)) for i in range(10)) if c not in used]
    others = [n for n in names if n not in CONTROLLER_COLORS]
    return {n: CONTROLLER_COLORS.get(n) or spare[others.index(n) % len(spare)] for n in names}


def _label(name: str) -> str:
    return CONTROLLER_LABELS.get(name, name)


def _unit(metric: str) -> str:
    u = METRIC_DOCS.get(metric, ("", ""))[0]
    return f"{metric} ({u})" if u and u != "-" else metric


_HUGE = 1e300


def _percentile(vals: Sequence[float], q: float) -> float | None:
    """The q-th percentile (linear interpolation); inf if it falls on or next to an infinite value."""
    if not len(vals):
        return None
    v = np.minimum(np.asarray(vals, dtype=float), _HUGE)
    p = float(np.percentile(v, q))
    return math.inf if p > 1e-3 * _HUGE else p


# --------------------------------------------------------------------------- the table


def _fmt(v: float | None) -> str:
    if v is None:
        return "–"
    if math.isinf(v):
        return "not recovered"
    return f"{v:.4g}"


def summary_table(results_csv: str | Path) -> str:
    """Markdown: per controller, run counts, median and p95 of :data:`SUMMARY_METRICS`, recovery rate.

    Percentiles are over the completed runs; for ``z_recovery_time`` a completed run that
    never re-enters the band counts as infinitely slow. "Recovered within 2 s" counts
    over all runs (diverged and failed runs did not recover). With two controllers that
    ran the same draws, a paired comparison follows (never recovering is the slowest).

    Raises:
      QuadMjError: no results.csv, not a results file, or no rows in it.
    """
    path = Path(results_csv)
    folder = path if path.is_dir() else path.parent
    rows = read_results(path)
    if not rows:
        raise QuadMjError(f"{path / RESULTS_FILE if path.is_dir() else path}: no runs recorded yet")
    default = _base_controller(folder)
    names = _groups(rows, default)
    by = {n: [r for r in rows if _group_of(r, default) == n] for n in names}
    head = "| | " + " | ".join(_label(n) for n in names) + " |"
    lines = [head, "|---|" + "---:|" * len(names)]

    def line(label: str, cells: list[str]) -> None:
        lines.append(f"| {label} | " + " | ".join(cells) + " |")

    line("runs", [str(len(by[n])) for n in names])
    for st in ("completed", "diverged", "error"):
        line(st if st != "error" else "errors", [str(sum(r["status"] == st for r in by[n])) for n in names])
    for m in SUMMARY_METRICS:
        unit = METRIC_DOCS[m][0]
        vals: dict[str, list[float]] = {}
        for n in names:
            done = [r for r in by[n] if r["status"] == "completed"]
            if m == "z_recovery_time":
                vals[n] = [float(r[m]) if _is_num(r.get(m)) else math.inf for r in done]
            else:
                vals[n] = [float(r[m]) for r in done if _is_num(r.get(m))]
        for q, qn in ((50, "median"), (95, "p95")):
            line(f"{m} {qn} ({unit})", [_fmt(_percentile(vals[n], q)) for n in names])
    rec = []
    for n in names:
        ok = sum(1 for r in by[n] if r["status"] == "completed" and _is_num(r.get("z_recovery_time"))
                 and r["z_recovery_time"] <= RECOVERY_LIMIT)
        tot = len(by[n])
        rec.append(f"{100 * ok / tot:.1f} % ({ok}/{tot})" if tot else "–")
    line(f"recovered within {RECOVERY_LIMIT:g} s", rec)
    text = "\n".join(lines) + "\n"
    text += ("\nPercentiles over the completed runs; z_recovery_time is the time from the mass drop until "
             "|e_z| stays inside the recovery band (0.02 m), \"not recovered\" where the percentile falls on "
             "runs that never get back into it.\n")
    pairs = _pairs(rows, default)
    if pairs is not None:
        a, b, twins = pairs
        out = [f"\nPaired over {len(twins)} draws that both completed ({_label(a)} vs {_label(b)}): "]
        parts = []
        for m in SUMMARY_METRICS:
            if m == "z_recovery_time":  # never recovering is the slowest
                both = [(_or_inf(x.get(m)), _or_inf(y.get(m))) for x, y in twins]
            else:
                both = [(x[m], y[m]) for x, y in twins if _is_num(x.get(m)) and _is_num(y.get(m))]
            if both:
                better = sum(1 for x, y in both if x < y)
                parts.append(f"{_label(a)} lower {m} in {better}/{len(both)}")
        text += out[0] + "; ".join(parts) + ".\n"
    return text


def _or_inf(v: Any) -> float:
    return float(v) if _is_num(v) else math.inf


def _pairs(rows: Sequence[Row], default: str) -> tuple[str, str, list[tuple[Row, Row]]] | None:
    """(controller a, controller b, [(row a, row b)]) for runs that differ only in the controller."""
    names = _groups(rows, default)
    if len(names) != 2 or not rows or GROUP_KEY not in rows[0]:
        return None
    a, b = names
    keys = [k for k in ("sample", *_meta_columns(rows)) if k != GROUP_KEY and k in rows[0]]

    def key(r: Row) -> str:
        return repr([r.get(k) for k in keys])

    ra = {key(r): r for r in rows if r.get(GROUP_KEY) == a and r["status"] == "completed"}
    rb = {key(r): r for r in rows if r.get(GROUP_KEY) == b and r["status"] == "completed"}
    twins = [(ra[k], rb[k]) for k in ra if k in rb]
    return (a, b, twins) if twins else None


# --------------------------------------------------------------------------- figures




def _grid(n: int, title: str, max_cols: int = 4, *, legend: bool = False, xlabels: bool = False,
          title_lines: int = 1) -> tuple[Figure, list[Axes]]:
    """A figure of ``n`` axes, at most ``max_cols`` a row, with fixed margins in inches (no layout
    engine: matplotlib's constrained layout laid each figure out again pass by pass, a third of a
    sweep plot's seconds); ``legend``: room for one row of legend under the axes; ``xlabels``: for
    an axis label (and rotated category ticks) under each row; ``title_lines``: of each axes' title."""
    cols = min(n, max_cols)
    nrows = math.ceil(n / cols)
    width = 3.6 * cols
    under = 0.75 if xlabels else 0.4  # in: tick labels (and an axis label) under each row
    over = 0.2 + 0.2 * title_lines  # in: each axes' title
    bottom = under + (0.45 if legend else 0.0)
    top = 0.35 + over  # the figure's title, then the first row's
    height = 3.0 * nrows + 0.6 + (0.45 if legend else 0.0)
    fig = Figure(figsize=(width, height))
    gap = under + over  # between rows
    axes_h = (height - bottom - top - (nrows - 1) * gap) / nrows
    fig.subplots_adjust(left=0.75 / width, right=1 - 0.2 / width, bottom=bottom / height, top=1 - top / height,
                        wspace=1.0 / 2.6, hspace=gap / axes_h)
    axs = fig.subplots(nrows, cols, squeeze=False).ravel().tolist()
    for ax in axs[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig, axs[:n]


def _log_scale(ax: Axes, values: Sequence[float]) -> None:
    v = np.asarray([x for x in values if x > 0])
    if v.size and v.size == len(values) and v.max() / v.min() > 100:
        ax.set_yscale("log")


def _status_note(rows: Sequence[Row]) -> str:
    n = len(rows)
    div = sum(r["status"] == "diverged" for r in rows)
    err = sum(r["status"] == "error" for r in rows)
    bad = (f", {div} diverged" if div else "") + (f", {err} errors" if err else "")
    return f"{n} runs{bad}; completed runs shown" if bad else f"{n} runs, all completed"


def _boxes(ax: Axes, data: list[list[float]], positions: list[float], color: str, width: float,
           rng: np.random.Generator) -> None:
    keep = [(d, p) for d, p in zip(data, positions) if d]
    if not keep:
        return
    bp = ax.boxplot([d for d, _ in keep], positions=[p for _, p in keep], widths=width, patch_artist=True,
                    showfliers=False, manage_ticks=False)
    for patch in bp["boxes"]:
        patch.set(facecolor=color, alpha=0.25, edgecolor=color)
    for part in ("whiskers", "caps", "medians"):
        for line in bp[part]:
            line.set_color(color)
    for d, p in keep:
        ax.scatter(p + rng.uniform(-0.3, 0.3, len(d)) * width, d, s=8, color=color, alpha=0.6, linewidths=0)


def _by_controller(rows: Sequence[Row], names: list[str], colors: dict[str, str], default: str,
                   path: Path) -> Path:
    fig, axs = _grid(len(PLOT_METRICS), f"Metrics per controller ({_status_note(rows)})")
    rng = np.random.default_rng(0)
    for ax, m in zip(axs, PLOT_METRICS):
        allv = []
        for i, n in enumerate(names):
            v = [float(r[m]) for r in rows if _group_of(r, default) == n and r["status"] == "completed"
                 and _is_num(r.get(m))]
            allv += v
            _boxes(ax, [v], [float(i)], colors[n], 0.6, rng)
            missing = sum(1 for r in rows if _group_of(r, default) == n and r["status"] == "completed"
                          and not _is_num(r.get(m)))
            if missing:
                ax.text(i, 0.5, f"undefined\nin {missing} runs", transform=ax.get_xaxis_transform(),
                        ha="center", va="center", fontsize=8, color=colors[n])
        ax.set_xticks(range(len(names)), [_label(n) for n in names])
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.set_title(_unit(m), fontsize=10)
        _log_scale(ax, allv)
        ax.grid(True, axis="y", alpha=0.3)
    return save_figure(fig, path)


def _vs_key(rows: Sequence[Row], key: str, names: list[str], colors: dict[str, str], default: str,
            path: Path) -> Path | None:
    done = [r for r in rows if r["status"] == "completed"]
    xs = [r.get(key) for r in done]
    if not xs or any(isinstance(x, (list, dict)) for x in xs):
        return None
    distinct = list(dict.fromkeys(xs))
    continuous = all(_is_num(x) for x in xs) and len(distinct) > CATEGORICAL_MAX
    fig, axs = _grid(len(PLOT_METRICS), f"Metrics against {key} ({_status_note(rows)})", legend=True, xlabels=True)
    rng = np.random.default_rng(0)
    cats: list[Any] = []
    if not continuous:
        cats = sorted(distinct, key=lambda v: (not _is_num(v), v if _is_num(v) else str(v)))
    for ax, m in zip(axs, PLOT_METRICS):
        allv: list[float] = []
        for i, n in enumerate(names):
            pts = [(r.get(key), float(r[m])) for r in done if _group_of(r, default) == n and _is_num(r.get(m))]
            allv += [y for _, y in pts]
            if continuous:
                if pts:
                    ax.scatter([x for x, _ in pts], [y for _, y in pts], s=10, color=colors[n], alpha=0.7,
                               linewidths=0, label=_label(n))
            else:
                w = 0.8 / len(names)
                off = (i - (len(names) - 1) / 2) * w
                data = [[y for x, y in pts if x == c] for c in cats]
                _boxes(ax, data, [j + off for j in range(len(cats))], colors[n], w * 0.9, rng)
        if not continuous:
            ax.set_xticks(range(len(cats)), [str(c) for c in cats], rotation=30 if len(cats) > 4 else 0)
            ax.set_xlim(-0.6, len(cats) - 0.4)
        ax.set_xlabel(key, fontsize=9)
        ax.set_title(_unit(m), fontsize=10)
        _log_scale(ax, allv)
        ax.grid(True, alpha=0.3)
    handles = [fig.axes[0].scatter([], [], color=colors[n], label=_label(n)) for n in names]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncols=len(names), frameon=False)
    return save_figure(fig, path)


def _paired(pairs: tuple[str, str, list[tuple[Row, Row]]], colors: dict[str, str], path: Path) -> Path:
    a, b, twins = pairs
    metrics = [m for m in PLOT_METRICS if m in SUMMARY_METRICS or m == "saturation_fraction"]
    fig, axs = _grid(len(metrics), f"Paired runs: same draws, {_label(a)} vs {_label(b)} ({len(twins)} pairs)",
                     max_cols=len(metrics), xlabels=True, title_lines=2)
    for ax, m in zip(axs, metrics):
        pts = [(float(y[m]), float(x[m])) for x, y in twins if _is_num(x.get(m)) and _is_num(y.get(m))]
        if not pts:
            na = sum(_is_num(x.get(m)) for x, _ in twins)
            nb = sum(_is_num(y.get(m)) for _, y in twins)
            ax.text(0.5, 0.5, f"no pair with both defined\n{_label(a)}: {na}/{len(twins)}\n"
                    f"{_label(b)}: {nb}/{len(twins)}", transform=ax.transAxes, ha="center", va="center")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(_unit(m), fontsize=10)
            continue
        xb, ya = np.array(pts).T
        below = int(np.sum(ya < xb))
        ax.scatter(xb, ya, s=10, color=colors[a], alpha=0.7, linewidths=0)
        lo, hi = float(min(xb.min(), ya.min())), float(max(xb.max(), ya.max()))
        ax.plot([lo, hi], [lo, hi], color="0.4", lw=1, ls="--")
        if lo > 0 and hi / lo > 100:
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel(_label(b), fontsize=9)
        ax.set_ylabel(_label(a), fontsize=9)
        only_a = sum(1 for x, y in twins if _is_num(x.get(m)) and not _is_num(y.get(m)))
        only_b = sum(1 for x, y in twins if _is_num(y.get(m)) and not _is_num(x.get(m)))
        extra = "".join(f"; defined for {_label(n)} only in {k}" for k, n in ((only_a, a), (only_b, b)) if k)
        ax.set_title(f"{_unit(m)}\n{_label(a)} lower in {below}/{len(pts)}{extra}", fontsize=10)
        ax.grid(True, alpha=0.3)
    return save_figure(fig, path)


def _recovery_cdf(rows: Sequence[Row], names: list[str], colors: dict[str, str], default: str,
                  path: Path) -> Path | None:
    if not any(_is_num(r.get("z_recovery_time")) for r in rows):
        return None
    fig = Figure(figsize=(6.4, 4.2))
    fig.subplots_adjust(left=0.75 / 6.4, right=1 - 0.2 / 6.4, bottom=0.6 / 4.2, top=1 - 0.45 / 4.2)
    ax = fig.subplots()
    tmax = RECOVERY_LIMIT * 1.2
    for n in names:
        t = [float(r["z_recovery_time"]) for r in rows if _group_of(r, default) == n and r["status"] == "completed"
             and _is_num(r.get("z_recovery_time"))]
        tmax = max([tmax, *(1.05 * v for v in t)])
    for n in names:
        mine = [r for r in rows if _group_of(r, default) == n]
        t = np.sort([float(r["z_recovery_time"]) for r in mine if r["status"] == "completed"
                     and _is_num(r.get("z_recovery_time"))])
        if not mine:
            continue
        frac = np.arange(1, t.size + 1) / len(mine)
        last = frac[-1] if t.size else 0.0
        ax.step(np.r_[0.0, t, tmax], np.r_[0.0, frac, last], where="post", color=colors[n],
                label=f"{_label(n)} ({t.size}/{len(mine)} recover)")
    ax.axvline(RECOVERY_LIMIT, color="0.4", lw=1, ls="--")
    ax.set_xlim(0, tmax)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("z_recovery_time: s after the mass drop until |e_z| stays within the recovery band")
    ax.set_ylabel("fraction of runs recovered")
    ax.set_title(f"Recovery after the mass drop ({_status_note(rows)})")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right")
    return save_figure(fig, path)


def sweep_plots(folder: str | Path) -> list[Path]:
    """Write the summary figures of a sweep folder into ``folder/plots/``; return their paths.

    Raises:
      QuadMjError: no results.csv, not a results file, no rows in it, ``folder/plots`` is not a
        folder, or a figure cannot be written (one line; the figures already written stay).
    """
    folder = Path(folder)
    rows = read_results(folder / RESULTS_FILE)
    if not rows:
        raise QuadMjError(f"{folder / RESULTS_FILE}: no runs recorded yet")
    out = folder / PLOTS_DIR
    if out.exists() and not out.is_dir():
        raise QuadMjError(f"{out}: exists and is not a folder (the figures go there)")
    try:
        return _draw(folder, rows, out)
    except OSError as e:
        raise QuadMjError(f"{e.filename2 or e.filename or out}: cannot write the figure: {e.strerror or e}") from None


def _draw(folder: Path, rows: Sequence[Row], out: Path) -> list[Path]:
    default = _base_controller(folder)
    names = _groups(rows, default)
    colors = _colors(names)
    paths = [_by_controller(rows, names, colors, default, out / "metrics_by_controller.png")]
    for key in _meta_columns(rows):
        if key == GROUP_KEY:
            continue
        p = _vs_key(rows, key, names, colors, default, out / f"vs_{safe_name(key)}.png")
        if p is not None:
            paths.append(p)
    pairs = _pairs(rows, default)
    if pairs is not None:
        paths.append(_paired(pairs, colors, out / "paired.png"))
    p = _recovery_cdf(rows, names, colors, default, out / "recovery_cdf.png")
    if p is not None:
        paths.append(p)
    return paths
