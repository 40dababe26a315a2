"""The authority map: read a finished ``configs/sweeps/authority.yaml`` sweep, print the table
of docs/airframes.md and draw docs/authority_map.png.

    quad-mj sweep configs/sweeps/authority.yaml --out runs/authority --batch 8
    python scripts/authority_map.py runs/authority [--figure docs/authority_map.png]

For each run the airframe (the X2 with model.thrust_scale and model.inertia_scale applied) is
read back to give its thrust-to-weight ratio and its roll/pitch angular acceleration at hover;
"flies" means, for GFTSM-RBF: completed, RMSE below 5 cm on every axis after 2 s and z back
within 2 s of the mass drop (the targets of the paper's claims); for the GFTSM baseline, which
keeps a z error after the drop by design: completed with x and y RMSE below 5 cm.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from quad_mj.config import load_config
from quad_mj.sim.simulation import Simulation


def _f(v: str) -> float:
    return float(v) if v not in ("", None) else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--figure", type=Path, default=None)
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.sweep / "results.csv")))
    auth: dict[tuple[str, str], tuple[float, float, float]] = {}
    for r in rows:
        key = (r["model.thrust_scale"], r["model.inertia_scale"])
        if key not in auth:
            cfg = load_config(None, ["model.path=x2", "sim.duration=0.001", f"model.thrust_scale={key[0]}",
                                     f"model.inertia_scale={key[1]}"])
            af = Simulation(cfg).airframe
            au = af.authority()
            auth[key] = (au.thrust_to_weight, au.roll_pitch, Simulation(cfg).controller.max_tilt_deg)
    ctrls = sorted({r["controller.name"] for r in rows}, key=lambda c: c != "gftsm_rbf")
    print("| T/W | roll/pitch rad/s^2 | tilt limit deg | " + " | ".join(
        f"{c}: RMSE x / y / z cm, recovery s, saturation" for c in ctrls) + " |")
    print("| ---: | ---: | ---: | " + " | ".join("---" for _ in ctrls) + " |")
    table: dict[tuple[str, str], dict[str, dict[str, str]]] = {}
    for r in rows:
        table.setdefault((r["model.thrust_scale"], r["model.inertia_scale"]), {})[r["controller.name"]] = r
    flies: dict[str, list[tuple[float, float, bool]]] = {c: [] for c in ctrls}
    for key in sorted(table, key=lambda k: (auth[k][0], -auth[k][1])):
        tw, rp, tilt = auth[key]
        cells = []
        for c in ctrls:
            r = table[key].get(c)
            if r is None:
                cells.append("-")
                continue
            e = [100 * _f(r[f"rmse_{a}"]) for a in "xyz"]
            rec = _f(r["z_recovery_time"])
            if c == "gftsm":  # the baseline keeps a z error after the drop by design (the paper's claim)
                ok = r["status"] == "completed" and max(e[:2]) < 5
            else:
                ok = r["status"] == "completed" and max(e) < 5 and rec <= 2
            flies[c].append((tw, rp, ok))
            mark = "**flies**" if ok else ("diverged" if r["status"] != "completed" else "fails")
            rec_s = f"{rec:.2f}" if np.isfinite(rec) else "never"
            cells.append(f"{mark} {e[0]:.2f} / {e[1]:.2f} / {e[2]:.2f}, {rec_s}, {_f(r['saturation_fraction']):.2f}")
        print(f"| {tw:.2f} | {rp:.1f} | {tilt:.1f} | " + " | ".join(cells) + " |")
    for c in ctrls:
        for tw in sorted({p[0] for p in flies[c]}):
            pts = sorted((p for p in flies[c] if p[0] == tw), key=lambda p: p[1])
            ok = [p[1] for p in pts if p[2]]
            print(f"{c}: T/W {tw:.2f}: flies at roll/pitch authority {', '.join(f'{a:.0f}' for a in ok) or 'none'}")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(ctrls), figsize=(5.2 * len(ctrls), 4.2), sharey=True)
        for ax, c in zip(np.atleast_1d(axes), ctrls):
            for tw, rp, ok in flies[c]:
                ax.scatter(tw, rp, marker="o" if ok else "x", s=60, color="tab:green" if ok else "tab:red")
            x2 = auth[("1.0", "1.0")]
            ax.scatter(x2[0], x2[1], s=220, facecolors="none", edgecolors="k")
            ax.annotate("Skydio X2", (x2[0], x2[1]), xytext=(6, 6), textcoords="offset points")
            ax.set_yscale("log")
            ax.set_xlabel("thrust-to-weight")
            crit = "x, y RMSE < 5 cm" if c == "gftsm" else "RMSE < 5 cm, recovery <= 2 s"
            ax.set_title(f"{c}: o flies ({crit}), x fails", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
        np.atleast_1d(axes)[0].set_ylabel("roll/pitch authority at hover (rad/s^2)")
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=110)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
