"""Can this airframe fly the default scenario? The checks ``quad-mj inspect`` prints and
``quad-mj run`` applies before simulating.

The thresholds come from the authority study (``configs/sweeps/authority.yaml``, the map
in ``docs/airframes.md``): the Skydio X2 with its thrust limits and inertia scaled over
thrust-to-weight 1.5-5 and roll/pitch authority 20-400 rad/s^2, both controllers, the
default config (with the cascade's authority-aware tilt limit).
"""

from __future__ import annotations

import dataclasses

from quad_mj.vehicle.airframe import Airframe

__all__ = ["Check", "Verdict", "judge", "TW_OK", "TW_FAIL", "RP_OK", "RP_FAIL", "YAW_OK", "YAW_FAIL", "TAU_OK",
           "TAU_FAIL"]

TW_OK, TW_FAIL = 1.5, 1.36
"""Thrust-to-weight: >= TW_OK flies; below TW_FAIL 35 deg of tilt at 90 % thrust cannot hold altitude."""
RP_OK, RP_FAIL = 30.0, 20.0
"""Roll/pitch angular acceleration at hover, rad/s^2: GFTSM-RBF flew the scenario at every point of the
map with >= 31.9 and at none with <= 20 (docs/airframes.md)."""
TAU_OK, TAU_FAIL = 0.04, 0.08
"""Motor time constant, s: with the actuator rule GFTSM-RBF tracks the scenario within 5 cm up to
TAU_OK; up to TAU_FAIL it flies but slower than the helix needs (the map in docs/airframes.md)."""
YAW_OK, YAW_FAIL = 3.0, 1.5
"""Yaw angular acceleration at hover, rad/s^2 (the scenario peaks at 0.33; yaw was lost at 1, held at 2)."""


@dataclasses.dataclass(frozen=True)
class Check:
    """One check: its label (with the measured value), level ('ok', 'warn', 'fail') and requirement."""

    label: str
    level: str
    requirement: str


@dataclasses.dataclass(frozen=True)
class Verdict:
    """The checks and the overall level: 'can fly', 'marginal' or 'unable'."""

    checks: tuple[Check, ...]

    @property
    def level(self) -> str:
        levels = {c.level for c in self.checks}
        return "unable" if "fail" in levels else ("marginal" if "warn" in levels else "can fly")

    def summary(self) -> str:
        """One line: the verdict and the checks that are not ok."""
        bad = [c for c in self.checks if c.level == ("fail" if self.level == "unable" else "warn")]
        why = "; ".join(f"{c.label}: {c.requirement}" for c in bad)
        if self.level == "unable":
            return f"unable to fly the default scenario ({why})"
        if self.level == "marginal":
            return f"marginal for the default scenario ({why})"
        return "can fly the default scenario"


def _level(value: float, ok: float, fail: float) -> str:
    return "ok" if value >= ok else ("warn" if value >= fail else "fail")


def _level_below(value: float, ok: float, fail: float) -> str:
    return "ok" if value <= ok else ("warn" if value <= fail else "fail")


def judge(af: Airframe) -> Verdict:
    """The checks of an airframe against the default scenario (``configs/paper.yaml``): authority,
    motor lag, and (a fail) each equality constraint that holds it to the world."""
    au = af.authority()
    tw, rp, yaw = au.thrust_to_weight, au.roll_pitch, float(au.accel[2])
    tau = float(af.motor_tau.max(initial=0.0))
    held = tuple(Check(a, "fail", "a free-flying vehicle (active=\"false\" or remove it; --force flies it held)")
                 for a in af.anchors)
    return Verdict((*held,
        Check(f"thrust-to-weight {tw:.2f}", _level(tw, TW_OK, TW_FAIL),
              f"needs >= {TW_OK} ({TW_FAIL} holds 35 deg of tilt at 90 % thrust)"),
        Check(f"roll/pitch authority {rp:.3g} rad/s^2", _level(rp, RP_OK, RP_FAIL),
              f"needs >= {RP_OK:g} rad/s^2 (below {RP_FAIL:g} the helix is not tracked; docs/airframes.md)"),
        Check(f"yaw authority {yaw:.3g} rad/s^2", _level(yaw, YAW_OK, YAW_FAIL),
              f"needs >= {YAW_OK:g} rad/s^2 (the scenario peaks at 0.33 rad/s^2; yaw tracking is lost near 1)"),
        Check(f"motor time constant {1000 * tau:.3g} ms", _level_below(tau, TAU_OK, TAU_FAIL),
              f"needs <= {1000 * TAU_OK:g} ms (the actuator rule slows the cascade to the motors; above "
              f"{1000 * TAU_FAIL:g} ms it is too slow for the helix; docs/airframes.md)"),
    ))
