"""The robustness study's tables and figures (docs/robustness.md) from its sweep folders.

    python scripts/robustness_report.py --cases runs/robustness --mc runs/robustness_mc \
        --levels runs/robustness_lag runs/robustness_delay runs/robustness_wind --figures docs

prints the Markdown tables (cases x controllers, the Monte Carlo summary and its paired
comparisons, the level sweeps) and, with ``--figures DIR``, writes robustness_cases.png,
robustness_levels.png and robustness_mc.png there. Any folder may be left out.
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from quad_mj.studies.sweeps import read_results

CONTROLLERS = ("gftsm_rbf", "gftsm", "pid", "se3")
LABEL = {"gftsm_rbf": "GFTSM-RBF", "gftsm": "GFTSM", "pid": "PID", "se3": "SE(3)"}
COLOR = {"gftsm_rbf": "tab:blue", "gftsm": "tab:orange", "pid": "tab:green", "se3": "tab:red"}
LOST_RMSE = 0.5
"""m: a run whose RMSE on some axis exceeds this has lost the trajectory (counted with divergences)."""
RECOVERY_S = 2.0
"""s: the paper's claim, z back within the 2 cm band after the drop."""

Row = dict[str, Any]


def lost(r: Row) -> bool:
    """Diverged, failed, or an axis' RMSE above :data:`LOST_RMSE` m (the vehicle lost the helix)."""
    if r["status"] != "completed":
        return True
    return any(r[f"rmse_{a}"] is None or r[f"rmse_{a}"] > LOST_RMSE for a in "xyz")


def recovered(r: Row) -> bool:
    """z back within 2 cm of the reference for good within :data:`RECOVERY_S` s of the drop."""
    t = r["z_recovery_time"]
    return r["status"] == "completed" and t is not None and t <= RECOVERY_S


def _f(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{digits}g}"


def _s(v: Any) -> str:
    """A recovery time: seconds to 2 decimals, or ``never``."""
    return "never" if v is None else f"{v:.2f} s"


def _p(vals: Sequence[float], q: float) -> float | None:
    if not vals:
        return None
    s = sorted(vals)
    k = (len(s) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def case_table(rows: list[Row]) -> str:
    """One line per case and controller: the study's metrics."""
    cases = list(dict.fromkeys(r["case"] for r in rows))
    by = {(r["case"], r["controller.name"]): r for r in rows}
    out = ["| case | controller | rmse x / y / z (m) | z recovery (s) | chattering applied (N/s) | saturation "
           "| status |",
           "| --- | --- | --- | ---: | ---: | ---: | --- |"]
    for c in cases:
        for n in CONTROLLERS:
            r = by.get((c, n))
            if r is None:
                continue
            rec = r["z_recovery_time"]
            status = "diverged" if r["status"] == "diverged" else ("lost" if lost(r) else "ok")
            out.append(f"| {c} | {LABEL[n]} | {_f(r['rmse_x'])} / {_f(r['rmse_y'])} / {_f(r['rmse_z'])} | "
                       f"{_s(rec)} | {_f(r['chattering_index_applied'])} | "
                       f"{_f(r['saturation_fraction'], 2)} | {status} |")
    return "\n".join(out)


def headline_table(rows: list[Row]) -> str:
    """Cases x controllers: rmse_z (m), with the z recovery time in brackets; lost or diverged."""
    cases = list(dict.fromkeys(r["case"] for r in rows))
    by = {(r["case"], r["controller.name"]): r for r in rows}
    out = ["| case | " + " | ".join(LABEL[n] for n in CONTROLLERS) + " |",
           "| --- |" + " ---: |" * len(CONTROLLERS)]
    for c in cases:
        cells = []
        for n in CONTROLLERS:
            r = by.get((c, n))
            if r is None:
                cells.append("")
                continue
            rec = r["z_recovery_time"]
            tag = "diverged" if r["status"] == "diverged" else ("lost" if lost(r) else "")
            cells.append(f"{_f(r['rmse_z'])} ({_s(rec)})"
                         + (f" {tag}" if tag else ""))
        out.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def level_table(rows: list[Row], key: str, unit: str) -> str:
    """A level sweep: per level, per controller rmse_z, recovery, applied chattering, saturation."""
    levels = sorted({r[key] for r in rows})
    by = {(r[key], r["controller.name"]): r for r in rows}
    out = [f"| {key} ({unit}) | " + " | ".join(LABEL[n] for n in CONTROLLERS) + " |",
           "| ---: |" + " --- |" * len(CONTROLLERS)]
    for v in levels:
        cells = []
        for n in CONTROLLERS:
            r = by.get((v, n))
            if r is None:
                cells.append("")
                continue
            rec = r["z_recovery_time"]
            tag = " diverged" if r["status"] == "diverged" else (" lost" if lost(r) else "")
            cells.append(f"{_f(r['rmse_z'])} m, {_s(rec)}, "
                         f"{_f(r['chattering_index_applied'])} N/s, sat {_f(r['saturation_fraction'], 2)}{tag}")
        out.append(f"| {v:g} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def mc_summary(rows: list[Row], where: str = "") -> str:
    """Per controller over the Monte Carlo's draws: counts, percentiles, the claims' fractions."""
    by = {n: [r for r in rows if r["controller.name"] == n] for n in CONTROLLERS}
    lines = [f"| {where or 'all draws'} | " + " | ".join(LABEL[n] for n in CONTROLLERS) + " |",
             "| --- |" + " ---: |" * len(CONTROLLERS)]

    def line(label: str, f: Any) -> None:
        lines.append(f"| {label} | " + " | ".join(f(by[n]) for n in CONTROLLERS) + " |")

    def pct(rs: list[Row], pred: Any) -> str:
        k = sum(1 for r in rs if pred(r))
        return f"{100.0 * k / len(rs):.1f} % ({k}/{len(rs)})" if rs else "-"

    def q(metric: str, qq: float) -> Any:
        return lambda rs: _f(_p([r[metric] for r in rs if r["status"] == "completed" and r[metric] is not None], qq))

    line("runs", lambda rs: str(len(rs)))
    line("diverged", lambda rs: str(sum(r["status"] == "diverged" for r in rs)))
    line(f"lost (diverged or an axis' RMSE > {LOST_RMSE} m)", lambda rs: pct(rs, lost))
    line(f"z recovered within {RECOVERY_S:g} s", lambda rs: pct(rs, recovered))
    for m, u in (("rmse_x", "m"), ("rmse_z", "m"), ("chattering_index_applied", "N/s"),
                 ("saturation_fraction", "-")):
        line(f"{m} median ({u})", q(m, 0.5))
        line(f"{m} p95 ({u})", q(m, 0.95))
    return "\n".join(lines)


def mc_bins(rows: list[Row]) -> str:
    """Lost and recovered draws per controller, binned by the drawn motor lag and wind speed."""
    out = ["| motor_tau | wind.speed | draws | " + " | ".join(f"{LABEL[n]} lost / recovered" for n in CONTROLLERS)
           + " |", "| --- | --- | ---: |" + " ---: |" * len(CONTROLLERS)]
    for tl, th, tn in ((0.0, 0.008, "< 8 ms"), (0.008, math.inf, ">= 8 ms")):
        for wl, wh, wn in ((0.0, 2.0, "< 2 m/s"), (2.0, 4.0, "2-4 m/s"), (4.0, math.inf, ">= 4 m/s")):
            b = [r for r in rows if tl <= r["plant.motor_tau"] < th and wl <= r["wind.speed"] < wh]
            cells = []
            for n in CONTROLLERS:
                bn = [r for r in b if r["controller.name"] == n]
                cells.append(f"{sum(map(lost, bn))} / {sum(map(recovered, bn))}")
            out.append(f"| {tn} | {wn} | {len(b) // len(CONTROLLERS)} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def mc_paired(rows: list[Row]) -> str:
    """GFTSM-RBF against each other controller on the same draws."""
    by = {(r["sample"], r["controller.name"]): r for r in rows}
    samples = sorted({r["sample"] for r in rows})
    out = []
    for other in CONTROLLERS[1:]:
        pairs = [(by[(s, "gftsm_rbf")], by[(s, other)]) for s in samples
                 if (s, "gftsm_rbf") in by and (s, other) in by]
        both = [(a, b) for a, b in pairs if a["status"] == b["status"] == "completed"]
        z = sum(a["rmse_z"] < b["rmse_z"] for a, b in both)
        ch = sum(a["chattering_index_applied"] < b["chattering_index_applied"] for a, b in both)
        rec_a = sum(recovered(a) and not recovered(b) for a, b in pairs)
        rec_b = sum(recovered(b) and not recovered(a) for a, b in pairs)
        lost_a = sum(lost(a) and not lost(b) for a, b in pairs)
        lost_b = sum(lost(b) and not lost(a) for a, b in pairs)
        out.append(f"* vs {LABEL[other]} ({len(pairs)} draws, {len(both)} both completed): GFTSM-RBF lower "
                   f"rmse_z in {z}/{len(both)}, lower applied chattering in {ch}/{len(both)}; recovers z "
                   f"within 2 s where {LABEL[other]} does not in {rec_a}, the reverse in {rec_b}; loses "
                   f"the helix where {LABEL[other]} does not in {lost_a}, the reverse in {lost_b}.")
    return "\n".join(out)


def _fig_cases(rows: list[Row], path: Path) -> None:
    import matplotlib.pyplot as plt
    import numpy as np

    cases = list(dict.fromkeys(r["case"] for r in rows))
    by = {(r["case"], r["controller.name"]): r for r in rows}
    fig, axes = plt.subplots(1, 3, figsize=(16, 0.38 * len(cases) + 1.8), sharey=True)
    y = np.arange(len(cases))
    h = 0.8 / len(CONTROLLERS)
    for ax, (m, title) in zip(axes, (("rmse_z", "rmse_z (m)"), ("z_recovery_time", "z recovery after the drop (s)"),
                                     ("chattering_index_applied", "chattering of the applied thrust (N/s)"))):
        for j, n in enumerate(CONTROLLERS):
            vals = []
            for c in cases:
                r = by.get((c, n))
                v = None if r is None else r[m]
                if m == "z_recovery_time" and r is not None and v is None:
                    v = 13.0  # never recovered: drawn at the end of the run (20 s - 7 s)
                vals.append(np.nan if v is None else v)
            ax.barh(y + (j - 1.5) * h, vals, height=h, color=COLOR[n], label=LABEL[n])
        ax.set_xscale("log" if m != "z_recovery_time" else "linear")
        if m == "z_recovery_time":
            ax.axvline(RECOVERY_S, color="k", ls="--", lw=0.8)
            ax.set_xlim(0, 13.5)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, cases, fontsize=8)
    axes[0].invert_yaxis()
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].text(13.0, len(cases) - 0.5, "13 = never", ha="right", fontsize=7)
    fig.suptitle("The paper scenario under each effect alone and all together (configs/sweeps/robustness.yaml)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig_levels(levels: list[tuple[str, str, list[Row]]], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(levels), figsize=(5 * len(levels), 7), squeeze=False)
    for j, (key, unit, rows) in enumerate(levels):
        for n in CONTROLLERS:
            rs = sorted((r for r in rows if r["controller.name"] == n), key=lambda r: r[key])
            x = [r[key] * (1000.0 if key == "plant.motor_tau" else 1.0) for r in rs]
            axes[0, j].plot(x, [r["rmse_z"] for r in rs], "o-", color=COLOR[n], label=LABEL[n])
            axes[1, j].plot(x, [r["chattering_index_applied"] for r in rs], "o-", color=COLOR[n])
        xl = f"{key} ({'ms' if key == 'plant.motor_tau' else unit})"
        axes[0, j].set_yscale("log")
        axes[1, j].set_yscale("log")
        axes[0, j].set_title(f"rmse_z vs {key}", fontsize=10)
        axes[1, j].set_title("chattering of the applied thrust", fontsize=10)
        axes[1, j].set_xlabel(xl)
        axes[0, j].set_ylabel("m")
        axes[1, j].set_ylabel("N/s")
        for a in axes[:, j]:
            a.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig_mc(rows: list[Row], path: Path) -> None:
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
    ok = [r for r in rows if r["status"] == "completed"]
    for m, ax in zip(("rmse_z", "chattering_index_applied"), axes[:2]):
        data = [[r[m] for r in ok if r["controller.name"] == n and r[m] is not None] for n in CONTROLLERS]
        bp = ax.boxplot(data, whis=(5, 95), showfliers=True, patch_artist=True)
        for patch, n in zip(bp["boxes"], CONTROLLERS):
            patch.set_facecolor(COLOR[n])
            patch.set_alpha(0.5)
        ax.set_xticks(range(1, len(CONTROLLERS) + 1), [LABEL[n] for n in CONTROLLERS])
        ax.set_yscale("log")
        ax.set_title(f"{m} over the completed draws (whiskers 5-95 %)", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    edges = np.array([0.0, 0.004, 0.008, 0.012, 0.02, 0.03, 0.05001])
    ax = axes[2]
    for n in CONTROLLERS:
        rs = [r for r in rows if r["controller.name"] == n]
        frac = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            b = [r for r in rs if lo <= r["plant.motor_tau"] < hi]
            frac.append(100.0 * sum(recovered(r) for r in b) / len(b) if b else np.nan)
        ax.step(1000 * edges, [*frac, frac[-1]], where="post", color=COLOR[n], label=LABEL[n])
    ax.set_xlabel("plant.motor_tau (ms)")
    ax.set_ylabel("% of draws with z back within 2 cm in 2 s")
    ax.set_title("z recovery after the drop vs the drawn motor lag", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Monte Carlo over every effect at random levels, paired draws (configs/sweeps/robustness_mc.yaml)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=Path, help="folder of configs/sweeps/robustness.yaml")
    ap.add_argument("--mc", type=Path, help="folder of configs/sweeps/robustness_mc.yaml")
    ap.add_argument("--levels", type=Path, nargs="*", default=[],
                    help="folders of robustness_motor_lag.yaml, robustness_delay.yaml, robustness_wind.yaml")
    ap.add_argument("--figures", type=Path, help="write the figures into this folder")
    ap.add_argument("--controllers", help="comma-separated controllers, in table order (default: the four built-in; "
                                          "docs/firmware.md adds the firmware's)")
    a = ap.parse_args(argv)
    global CONTROLLERS
    if a.controllers:
        CONTROLLERS = tuple(a.controllers.split(","))
        LABEL.update({n: n for n in CONTROLLERS if n not in LABEL})
    if a.cases:
        rows = read_results(a.cases)
        order = list(yaml.safe_load((a.cases / "sweep.yaml").read_text()).get("cases", {}))  # the file's order
        rows.sort(key=lambda r: (order.index(r["case"]) if r["case"] in order else len(order),
                                 CONTROLLERS.index(r["controller.name"])))
        print("## Cases (rmse_z, z recovery)\n\n" + headline_table(rows) + "\n")
        print("## Cases (every metric)\n\n" + case_table(rows) + "\n")
        if a.figures:
            _fig_cases(rows, a.figures / "robustness_cases.png")
    levels = []
    for folder in a.levels:
        rows = read_results(folder)
        key = next(k for k in ("plant.motor_tau", "sensors.delay_ticks", "wind.speed") if k in rows[0])
        unit = {"plant.motor_tau": "s", "sensors.delay_ticks": "ticks", "wind.speed": "m/s"}[key]
        levels.append((key, unit, rows))
        print(f"## Levels of {key}\n\n" + level_table(rows, key, unit) + "\n")
    if a.figures and levels:
        _fig_levels(levels, a.figures / "robustness_levels.png")
    if a.mc:
        rows = read_results(a.mc)
        print("## Monte Carlo\n\n" + mc_summary(rows) + "\n")
        fast = [r for r in rows if r["plant.motor_tau"] < 0.008]
        print(mc_summary(fast, "draws with motor_tau < 8 ms") + "\n")
        print("By motor lag and wind (lost / z recovered within 2 s, of the draws in the bin):\n\n"
              + mc_bins(rows) + "\n")
        print("Paired, all draws:\n\n" + mc_paired(rows) + "\n")
        print("Paired, draws with motor_tau < 8 ms:\n\n" + mc_paired(fast) + "\n")
        rbf_fast = [r for r in fast if r["controller.name"] == "gftsm_rbf"]
        if rbf_fast:
            print(f"GFTSM-RBF, motor_tau < 8 ms: median wall time "
                  f"{statistics.median(r['wall_time_s'] for r in rbf_fast):.3g} s/run")
        if a.figures:
            _fig_mc(rows, a.figures / "robustness_mc.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
