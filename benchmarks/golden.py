"""Record or check the golden logs: the paper scenario and the realistic-plant cases, every built-in controller.

    python benchmarks/golden.py record DIR   # writes DIR/<case>.npz
    python benchmarks/golden.py check DIR    # exit 1 unless every array is bit-identical

Bits are machine-specific (numba compiles for the host CPU): record and check on one machine.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

CASES: dict[str, dict] = {
    "ideal": {},
    "motor_tau_20ms": {"plant.motor_tau": 0.02},
    "wind_dryden": {"wind.speed": 3.0, "wind.turbulence": "moderate", "drag.body": True, "drag.rotor": True},
    "noise_onboard_delay": {"sensors.preset": "onboard", "sensors.delay_ticks": 2},
    "all_mild": {"plant.motor_tau": 0.02, "wind.speed": 3.0, "wind.turbulence": "moderate",
                 "wind.gusts": [{"time": 10.0, "duration": 1.0, "amplitude": 8.0, "direction_deg": 0.0}],
                 "drag.body": True, "drag.rotor": True, "sensors.preset": "mocap", "sensors.delay_ticks": 2,
                 "controller.nominal.mass_scale": 0.7, "controller.nominal.inertia_scale": 0.7},
}
CONTROLLERS = ("gftsm_rbf", "gftsm", "pid", "se3")
CONFIGS = ("paper", "paper_terminal")


def logs() -> dict[str, dict[str, np.ndarray]]:
    import quad_mj

    out: dict[str, dict[str, np.ndarray]] = {}
    for cfg in CONFIGS:
        for case, ov in CASES.items():
            if cfg != "paper" and case != "ideal":
                continue
            for c in CONTROLLERS:
                if cfg != "paper" and c not in ("gftsm_rbf", "gftsm"):
                    continue
                r = quad_mj.run(cfg, controller=c, overrides=dict(ov))
                out[f"{cfg}-{case}-{c}"] = {k: np.asarray(v) for k, v in r.log.items()}
    return out


def main(argv: list[str]) -> int:
    mode, folder = argv[1], Path(argv[2])
    got = logs()
    if mode == "record":
        folder.mkdir(parents=True, exist_ok=True)
        for name, arrays in got.items():
            np.savez(folder / f"{name}.npz", **arrays)
        print(f"recorded {len(got)} logs in {folder}")
        return 0
    bad = 0
    n = 0
    for name, arrays in got.items():
        ref = np.load(folder / f"{name}.npz", allow_pickle=False)
        for k in ref.files:
            n += 1
            a, b = ref[k], arrays.get(k)
            if b is None or a.shape != b.shape or a.dtype != b.dtype or a.tobytes() != np.asarray(b).tobytes():
                bad += 1
                print(f"DIFFERS {name}:{k}")
    print(f"{n - bad} of {n} arrays bit-identical over {len(got)} logs")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
