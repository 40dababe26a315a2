"""The motor map: read a finished ``configs/sweeps/motor_map.yaml`` sweep and print the table of
docs/airframes.md ("The motor map").

    quad-mj sweep configs/sweeps/motor_map.yaml --out runs/motor_map --batch 10
    python scripts/motor_map.py runs/motor_map

"holds" means, for GFTSM-RBF and PID: completed, RMSE below 5 cm on every axis after 2 s and z back
within 2 s of the mass drop; for GFTSM and SE(3), which keep a z offset after the drop by design:
completed with x and y RMSE below 5 cm.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

TW = {"0.375": 1.5, "0.5": 2.0, "0.75": 3.0, "1.0": 4.0}


def _f(v: str) -> float:
    return float(v) if v not in ("", None) else float("nan")


def holds(r: dict[str, str]) -> bool:
    """The map's criterion (module docstring)."""
    if r["status"] != "completed":
        return False
    xy = max(_f(r["rmse_x"]), _f(r["rmse_y"])) < 0.05
    if r["controller.name"] in ("gftsm", "se3"):
        return xy
    return xy and _f(r["rmse_z"]) < 0.05 and _f(r["z_recovery_time"]) <= 2.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path)
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.sweep / "results.csv")))
    ctrls = ["gftsm_rbf", "gftsm", "pid", "se3"]
    cell = {(r["plant.motor_tau"], r["model.thrust_scale"], r["controller.name"]): r for r in rows}
    taus = sorted({r["plant.motor_tau"] for r in rows}, key=float)
    scales = sorted({r["model.thrust_scale"] for r in rows}, key=float)
    print("| motor tau (ms) | T/W | " + " | ".join(f"{c}: RMSE x / y / z cm, recovery s" for c in ctrls) + " |")
    print("| ---: | ---: | " + " | ".join("---" for _ in ctrls) + " |")
    for t in taus:
        for k in scales:
            out = []
            for c in ctrls:
                r = cell.get((t, k, c))
                if r is None:
                    out.append("-")
                    continue
                rec = _f(r["z_recovery_time"])
                txt = (f"{100 * _f(r['rmse_x']):.2f} / {100 * _f(r['rmse_y']):.2f} / {100 * _f(r['rmse_z']):.2f}, "
                       f"{'never' if rec != rec else f'{rec:.2f}'}")
                out.append(("**holds** " if holds(r) else "fails ") + txt)
            print(f"| {1000 * float(t):.0f} | {TW.get(k, float(k) * 4):.1f} | " + " | ".join(out) + " |")


if __name__ == "__main__":
    main()
