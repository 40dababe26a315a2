"""PNG figures of run logs, reproducing the paper's Figures 5-10.

Headless by construction: figures are built with matplotlib's object API
(:class:`matplotlib.figure.Figure` on an Agg canvas), never through pyplot, so no
display, no global backend switch and no figure manager is involved. Angles are
plotted in degrees; the mass-drop instant is a dashed vertical line. Every file is
written atomically (temp file + os.replace).
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quad_mj.analysis.metrics import wrap_angle
from quad_mj.analysis.results import actuator_names, safe_name, samples_2d, write_bytes

__all__ = ["CONTROLLER_COLORS", "CONTROLLER_LABELS", "DPI", "comparison_figures", "single_run_figures"]

CONTROLLER_COLORS: dict[str, str] = {"gftsm_rbf": "#1f77b4", "gftsm": "#d62728", "pid": "#2ca02c", "se3": "#9467bd",
                                     "reference": "#222222"}
CONTROLLER_LABELS: dict[str, str] = {"gftsm_rbf": "GFTSM-RBF", "gftsm": "GFTSM", "pid": "PID", "se3": "SE(3)"}
DPI = 120

Log = Mapping[str, Any]
# one plotted series: (legend label, colour, line style, t (n,), values (n, k))
_Line = tuple[str, str, str, np.ndarray, np.ndarray]

_REF_STYLE = "--"
_DROP_COLOR = "0.35"
_MAX_POINTS = 4000  # per plotted series; the axes are ~900 px wide


# --------------------------------------------------------------------------- helpers


def _colors(names: Sequence[str]) -> dict[str, str]:
    """Colour per run name: CONTROLLER_COLORS, then unused tab10 colours in order."""
    used = set(CONTROLLER_COLORS.values())
    spare = [c for c in (to_hex(colormaps["tab10"](i)) for i in range(10)) if c not in used]
    others = [n for n in names if n not in CONTROLLER_COLORS]
    return {n: CONTROLLER_COLORS.get(n) or spare[others.index(n) % len(spare)] for n in names}


def _label(name: str, log: Log) -> str:
    label = CONTROLLER_LABELS.get(name, name)
    return label + " (diverged)" if str(log.get("status", "")).startswith("diverged") else label


def _arr(log: Log, key: str, ncols: int = 0) -> np.ndarray:
    """``log['t']`` as (N,), other fields as float (N, k); an empty (0, ncols) array if unusable."""
    t = np.asarray(log.get("t", np.empty(0)), dtype=float).reshape(-1)
    if key == "t":
        return t
    arr = samples_2d(log, key, t.shape[0])
    return np.empty((0, ncols)) if arr is None else arr


def _drop_label(logs: Mapping[str, Log], t_drop: float, explicit: str | None) -> str:
    """``explicit``, else 'mass −30 %' computed from the first log's mass trace, else 'mass drop'."""
    if explicit is not None:
        return explicit
    for log in logs.values():
        t, m = _arr(log, "t"), _arr(log, "mass").reshape(-1)
        if m.size and m.size == t.size:
            before = m[t < t_drop]
            m0 = before[-1] if before.size else m[0]
            frac = (m[-1] - m0) / m0 if m0 else 0.0
            if np.isfinite(frac) and abs(frac) > 1e-9:
                return f"mass {'−' if frac < 0 else '+'}{abs(frac) * 100:.3g} %"
    return "mass drop"


def save_figure(fig: Figure, path: Path) -> Path:
    """Render ``fig`` with Agg and write it to ``path`` as PNG (atomically); returns the path."""
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    write_bytes(path, buf.getvalue())
    return path


def _minmax(t: np.ndarray, y: np.ndarray, max_points: int = _MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Min-max decimation of one series for plotting: ``max_points // 2`` buckets keep their
    extreme samples, so the drawn envelope (chattering included) matches the full series."""
    n = t.shape[0]
    if n <= max_points:
        return t, y
    m = max_points // 2
    b = n // m
    blocks = y[: m * b].reshape(m, b)
    base = np.arange(m) * b
    idx = np.sort(np.column_stack([base + blocks.argmin(axis=1), base + blocks.argmax(axis=1)]), axis=1)
    keep = np.concatenate([[0], idx.ravel(), np.arange(m * b, n), [n - 1]])
    keep = keep[np.concatenate([[True], np.diff(keep) > 0])]  # drop repeats, keep order
    return t[keep], y[keep]


def _stacked(
    path: Path,
    title: str,
    ylabels: Sequence[str],
    lines: Sequence[_Line],
    t_drop: float | None,
    drop_label: str,
    hlines: Sequence[Sequence[float]] | None = None,
) -> Path:
    """One subplot per component (ylabels), every line drawn in each; shared time axis.

    Fixed margins instead of a layout engine (which draws the figure twice), and the legend
    above the axes, where it never hides data.
    """
    k = len(ylabels)
    ncols = 1 if k <= 4 else 2
    nrows = -(-k // ncols)
    width, height = (8.0 if ncols == 1 else 11.0), 1.4 + 1.9 * nrows
    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(
        left=0.9 / width,
        right=1 - 0.25 / width,
        bottom=0.55 / height,
        top=1 - 0.95 / height,
        hspace=0.12,
        wspace=0.22,
    )
    axes: list[Axes] = list(fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel())
    fig.suptitle(title, y=1 - 0.08 / height, va="top")
    t_all = [ln[3] for ln in lines if ln[3].size]
    for i, ax in enumerate(axes):
        if i >= k:
            ax.set_visible(False)
            axes[i - ncols].xaxis.set_tick_params(labelbottom=True)
            axes[i - ncols].set_xlabel("t [s]")
            continue
        for label, color, style, t, y in lines:
            if y.shape[1] > i:
                lw = 1.3 if style == _REF_STYLE else 1.0
                tt, yy = _minmax(t, y[:, i])
                ax.plot(tt, yy, style, color=color, lw=lw, label=label if i == 0 else "_nolegend_")
        if hlines is not None and i < len(hlines):
            for j, v in enumerate(hlines[i]):
                lab = "limit" if i == 0 and j == 0 else "_nolegend_"
                ax.axhline(v, color="0.55", ls=":", lw=1.0, label=lab)
        if t_drop is not None:
            lab = drop_label if i == 0 else "_nolegend_"
            ax.axvline(t_drop, color=_DROP_COLOR, ls="--", lw=1.0, label=lab)
        ax.set_ylabel(ylabels[i])
        ax.grid(True, alpha=0.35)
        if t_all:
            lo, hi = min(float(t[0]) for t in t_all), max(float(t[-1]) for t in t_all)
            if hi <= lo:  # one instant (a run that diverged at t = 0): a 1 s window around it
                lo, hi = lo - 0.5, lo + 0.5
            ax.set_xlim(lo, hi)
    for ax in axes[-ncols:]:
        ax.set_xlabel("t [s]")
    if not t_all:
        axes[0].text(0.5, 0.5, "no samples logged", transform=axes[0].transAxes, ha="center", va="center")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(
            handles,
            labels,
            loc="upper center",
            bbox_to_anchor=(0.5, 1 - 0.42 / height),
            ncol=min(len(handles), 5),
            fontsize="small",
            frameon=False,
        )
    return save_figure(fig, path)


def _reference_log(logs: Mapping[str, Log]) -> Log | None:
    """The first log that has samples (all runs share the reference)."""
    return next((log for log in logs.values() if _arr(log, "t").size), next(iter(logs.values()), None))


def _attitude_slots(names: Sequence[str]) -> list[tuple[str, int]]:
    """(name, figure number 8 or 9): gftsm_rbf -> 8, gftsm -> 9, others fill the free slots."""
    fixed = {"gftsm_rbf": 8, "gftsm": 9}
    free = [s for s in (8, 9) if s not in {fixed[n] for n in names if n in fixed}]
    slots = [(n, fixed[n] if n in fixed else (free.pop(0) if free else 9)) for n in names]
    return sorted(slots, key=lambda s: s[1])


# --------------------------------------------------------------------------- figures


def _fig5(
    path: Path, logs: Mapping[str, Log], colors: dict[str, str], t_drop: float | None, drop_label: str
) -> Path:
    """3-D trajectories (every ``stride``-th sample: positions are smooth) against the reference."""
    fig = Figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    ref = _reference_log(logs)
    r = _arr(ref, "pos_ref", 3) if ref is not None else np.empty((0, 3))
    if r.size:
        r = r[:: max(1, r.shape[0] // _MAX_POINTS)]
        ax.plot(*r.T, _REF_STYLE, color=CONTROLLER_COLORS["reference"], lw=1.3, label="reference")
    drop_pts = []
    for name, log in logs.items():
        p, t = _arr(log, "pos", 3), _arr(log, "t")
        ax.plot(
            *p[:: max(1, p.shape[0] // _MAX_POINTS)].T, color=colors[name], lw=1.0, label=_label(name, log)
        )
        if p.size:
            ax.scatter(*p[:1].T, color=colors[name], marker="o", s=18)
            if t_drop is not None and t[0] <= t_drop <= t[-1]:
                drop_pts.append((p[int(np.searchsorted(t, t_drop))], colors[name]))
    for i, (pt, color) in enumerate(drop_pts):
        lab = f"{drop_label} (t = {t_drop:g} s)" if i == 0 else "_nolegend_"
        ax.scatter(*pt, color=color, edgecolors="k", marker="X", s=60, label=lab)
    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(5))
        axis.set_label_text(f"{name} [m]")
    ax.set_title("Fig. 5 — 3-D trajectory tracking (o: start)")
    ax.legend(loc="upper left", fontsize="small")
    return save_figure(fig, path)


def comparison_figures(
    logs: Mapping[str, Log],
    out_dir: Path,
    mass_drop_time: float | None,
    mass_drop_label: str | None = None,
) -> list[Path]:
    """Write the paper's Figures 5-10 for the runs in ``logs`` (name -> log) into ``out_dir``.

    Files: fig5_trajectory_3d, fig6_position, fig7_position_error, fig8_/fig9_attitude_<name>
    (gftsm_rbf -> fig8, gftsm -> fig9, other names fill fig8 then fig9 in order),
    fig10_control_inputs (commanded wrench) and fig10b_rotor_thrusts (applied actuator
    commands with their limits), all ``.png``. mass_drop_time: s, or None (no marker).
    mass_drop_label: legend text of the marker; default computed from the logs' mass,
    e.g. 'mass −30 %'. Returns the paths written, in that order.
    """
    out_dir = Path(out_dir)
    names = list(logs)
    colors = _colors(names)
    t_drop = None if mass_drop_time is None else float(mass_drop_time)
    drop = _drop_label(logs, t_drop, mass_drop_label) if t_drop is not None else ""
    ref_color = CONTROLLER_COLORS["reference"]
    ref = _reference_log(logs)
    ref_lines: list[_Line] = []
    if ref is not None:
        ref_lines = [("reference", ref_color, _REF_STYLE, _arr(ref, "t"), _arr(ref, "pos_ref", 3))]

    def runs(values: Callable[[Log], np.ndarray]) -> list[_Line]:
        return [(_label(n, log), colors[n], "-", _arr(log, "t"), values(log)) for n, log in logs.items()]

    def pos_err(log: Log) -> np.ndarray:
        p, r = _arr(log, "pos", 3), _arr(log, "pos_ref", 3)
        return p - r if p.shape == r.shape else np.empty((0, 3))

    paths = [_fig5(out_dir / "fig5_trajectory_3d.png", logs, colors, t_drop, drop)]
    paths.append(
        _stacked(
            out_dir / "fig6_position.png",
            "Fig. 6 — Position",
            ["x [m]", "y [m]", "z [m]"],
            [*runs(lambda log: _arr(log, "pos", 3)), *ref_lines],
            t_drop,
            drop,
        )
    )
    paths.append(
        _stacked(
            out_dir / "fig7_position_error.png",
            "Fig. 7 — Position tracking error (pos − pos_ref)",
            ["e_x [m]", "e_y [m]", "e_z [m]"],
            runs(pos_err),
            t_drop,
            drop,
        )
    )
    for name, num in _attitude_slots(names):
        log = logs[name]
        t, att, att_ref = _arr(log, "t"), _arr(log, "att", 3), _arr(log, "att_ref", 3)
        if att.shape == att_ref.shape and att.size:
            # yaw: plot the unwrapped reference and reference + wrapped error, so no ±180° jumps
            att_ref = att_ref.copy()
            att_ref[:, 2] = np.unwrap(att_ref[:, 2])
            att = att.copy()
            att[:, 2] = att_ref[:, 2] + wrap_angle(att[:, 2] - att_ref[:, 2])
        lines: list[_Line] = [
            (_label(name, log), colors[name], "-", t, np.degrees(att)),
            ("reference", ref_color, _REF_STYLE, t, np.degrees(att_ref)),
        ]
        paths.append(
            _stacked(
                out_dir / f"fig{num}_attitude_{safe_name(name)}.png",
                f"Fig. {num} — Attitude tracking, {CONTROLLER_LABELS.get(name, name)}",
                ["roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]"],
                lines,
                t_drop,
                drop,
            )
        )
    paths.append(
        _stacked(
            out_dir / "fig10_control_inputs.png",
            "Fig. 10 — Control inputs (commanded)",
            ["U_t [N]", "τ_x [N m]", "τ_y [N m]", "τ_z [N m]"],
            runs(lambda log: _arr(log, "wrench", 4)),
            t_drop,
            drop,
        )
    )
    act_names: list[str] = []
    limits: list[list[float]] = []
    for log in logs.values():
        names_i = actuator_names(log)
        n_act = len(names_i)
        if n_act > len(act_names):
            act_names = names_i
            rng = np.asarray(log.get("ctrl_range", np.empty((0, 2))), dtype=float).reshape(-1, 2)
            limits = [list(r) for r in rng] if len(rng) == n_act else []
    paths.append(
        _stacked(
            out_dir / "fig10b_rotor_thrusts.png",
            "Fig. 10b — Actuator commands (applied, after clipping)",
            [f"{a} [N]" for a in act_names] or ["command [N]"],
            runs(lambda log: _arr(log, "thrust")),
            t_drop,
            drop,
            hlines=limits or None,
        )
    )
    return paths


def single_run_figures(
    log: Log, out_dir: Path, mass_drop_time: float | None, mass_drop_label: str | None = None
) -> list[Path]:
    """The same figure set for one run, named after ``log['controller']`` (see comparison_figures)."""
    name = str(log.get("controller") or "run")
    return comparison_figures({name: log}, out_dir, mass_drop_time, mass_drop_label)
