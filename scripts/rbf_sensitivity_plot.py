"""Figure and table of the RBF sensitivity sweep (configs/sweeps/rbf_sensitivity.yaml).

    python scripts/rbf_sensitivity_plot.py runs/rbf_sens --out docs/rbf_sensitivity.png

For each network setting (sigma, number of centres, eta scale, w_max) one column of panels:
the metric against that setting with the other three at quad-mj's defaults (sigma 2, 5
centres, eta x1, w_max 20; solid, one line per disturbance scale) and the median over all
other settings (dashed). Prints a Markdown table: the default row, the best row per
disturbance scale (lowest worst-axis RMSE among the runs that recover within 2 s) and
every one-at-a-time row ("one sigma": only sigma differs from the default).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quad_mj.studies.sweeps import read_results

KEYS = ("controller.rbf.sigma", "controller.rbf.centers", "controller.rbf.eta_scale", "controller.rbf.w_max")
LABELS = {"controller.rbf.sigma": "sigma", "controller.rbf.centers": "centres",
          "controller.rbf.eta_scale": "eta scale", "controller.rbf.w_max": "w_max"}
DEFAULT = {"controller.rbf.sigma": 2.0, "controller.rbf.centers": 5, "controller.rbf.eta_scale": 1.0,
           "controller.rbf.w_max": 20.0}
SCALE = "disturbance.scale"
METRICS = (("rmse_x", 100.0, "RMSE x (cm)"), ("rmse_y", 100.0, "RMSE y (cm)"), ("rmse_z", 100.0, "RMSE z (cm)"),
           ("z_recovery_time", 1.0, "z recovery (s; top: never)"), ("chattering_index", 1.0, "chattering (N/s)"))
NEVER = 20.0  # s: where a run that never recovers is drawn


def _value(r: dict[str, Any], k: str) -> float:
    v = r[k]
    return float(len(v)) if isinstance(v, list) else float(v)


def _metric(r: dict[str, Any], m: str, f: float) -> float:
    v = r.get(m)
    if r["status"] != "completed" or v is None:
        return NEVER if m == "z_recovery_time" else math.nan
    return float(v) * f


def _is_default(r: dict[str, Any], skip: str | None = None) -> bool:
    return all(math.isclose(_value(r, k), DEFAULT[k]) for k in KEYS if k != skip)


def figure(rows: list[dict[str, Any]], out: Path) -> None:
    scales = sorted({float(r[SCALE]) for r in rows})
    fig = Figure(figsize=(4.0 * len(KEYS), 2.6 * len(METRICS)), layout="constrained")
    axs = fig.subplots(len(METRICS), len(KEYS), squeeze=False)
    colors = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for j, k in enumerate(KEYS):
        xs = sorted({_value(r, k) for r in rows})
        for i, (m, f, lab) in enumerate(METRICS):
            ax = axs[i][j]
            for c, sc in zip(colors, scales):
                mine = [r for r in rows if float(r[SCALE]) == sc]
                one = [np.nanmedian([_metric(r, m, f) for r in mine if _value(r, k) == x and _is_default(r, k)])
                       for x in xs]
                med = [np.nanmedian([_metric(r, m, f) for r in mine if _value(r, k) == x]) for x in xs]
                ax.plot(xs, one, "o-", color=c, label=f"{sc:g}x disturbance, others at default")
                ax.plot(xs, med, "s--", color=c, alpha=0.5, label=f"{sc:g}x, median over the others")
            ax.axvline(DEFAULT[k], color="0.6", lw=0.8)
            if k != "controller.rbf.centers":
                ax.set_xscale("log")
            ax.set_xticks(xs, [f"{x:g}" for x in xs])
            ax.minorticks_off()
            if m != "z_recovery_time":
                ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
            ax.set_ylabel(lab, fontsize=9)
            if i == len(METRICS) - 1:
                ax.set_xlabel(LABELS[k])
    axs[0][0].legend(fontsize=7, loc="best")
    fig.suptitle("GFTSM-RBF on the paper scenario: the network's settings (grey line: quad-mj's default)")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)


def _row(r: dict[str, Any], what: str = "") -> str:
    rec = r.get("z_recovery_time")
    cells = [what, f"{_value(r, 'controller.rbf.sigma'):g}", f"{_value(r, 'controller.rbf.centers'):g}",
             f"{_value(r, 'controller.rbf.eta_scale'):g}", f"{_value(r, 'controller.rbf.w_max'):g}",
             f"{float(r[SCALE]):g}x",
             " / ".join(f"{100 * float(r[f'rmse_{a}']):.3g}" if r.get(f"rmse_{a}") is not None else "—" for a in "xyz"),
             "never" if rec is None else f"{float(rec):.2f}",
             f"{float(r['chattering_index']):.3g}" if r.get("chattering_index") is not None else "—", r["status"][:9]]
    return "| " + " | ".join(cells) + " |"


def table(rows: list[dict[str, Any]]) -> str:
    head = ("| row | sigma | centres | eta x | w_max | disturbance | RMSE x / y / z (cm) | z recovery (s) "
            "| chattering (N/s) | status |\n|" + "---|" * 10)
    lines = [head]
    notes = []
    for sc in sorted({float(r[SCALE]) for r in rows}):
        mine = [r for r in rows if float(r[SCALE]) == sc]
        d = [r for r in mine if _is_default(r)]
        ok = [r for r in mine if r["status"] == "completed" and r.get("z_recovery_time") is not None
              and float(r["z_recovery_time"]) <= 2.0]
        best = min(ok, key=lambda r: max(float(r[f"rmse_{a}"]) for a in "xyz")) if ok else None
        lines += [_row(r, "default") for r in d]
        if best is not None:
            lines.append(_row(best, "best"))
        for k in KEYS:
            lines += [_row(r, f"one {LABELS[k]}") for r in mine if _is_default(r, k) and not _is_default(r)]
        notes.append(f"{sc:g}x disturbance: {len(ok)} of {len(mine)} settings recover within 2 s")
    return "\n".join(lines) + "\n\n" + "; ".join(notes) + ".\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path, help="the folder written by quad-mj sweep configs/sweeps/rbf_sensitivity.yaml")
    ap.add_argument("--out", type=Path, default=Path("docs/rbf_sensitivity.png"), help="the figure (PNG)")
    a = ap.parse_args(argv)
    try:
        rows = read_results(a.dir)
    except Exception as e:  # a missing or unreadable folder: one line
        print(f"rbf_sensitivity_plot: error: {e}", file=sys.stderr)
        return 2
    missing = [k for k in (*KEYS, SCALE) if rows and k not in rows[0]]
    if not rows or missing:
        print(f"rbf_sensitivity_plot: error: {a.dir}: not the rbf_sensitivity sweep (missing {missing or 'rows'})",
              file=sys.stderr)
        return 2
    figure(rows, a.out)
    print(table(rows), end="")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
