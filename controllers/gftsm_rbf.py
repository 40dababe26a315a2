"""GFTSM-RBF: the paper's controller (Ma, Han, Ding 2023, Steps 1-4).

Each channel's equivalent control is the output of an adaptive RBF network
``u_eq_i = W_i^T h(s_i, x_kd)`` (Eq 2.14 with Eq 2.12's network input), its weights adapted
online by ``W_i' = -eta_i s_i h_i`` (Eq 2.13 as derived on the errata page; see
:mod:`quad_mj.controllers.rbf`). No model of the vehicle or of the disturbances
enters u_eq: the network learns the drift, the disturbances and the mass change.
The tick itself is :func:`quad_mj.controllers.cascade.cascade_step` in ``MODE_RBF``.

``gftsm_rbf_robust`` is the same controller with the robust option set of
docs/robustness.md ("GFTSM-RBF for real plants") switched on: :data:`ROBUST_OPTIONS`, the
values ``configs/robust.yaml`` ships. The printed controller stays ``gftsm_rbf``.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

from quad_mj.controllers.base import register
from quad_mj.controllers.cascade import MODE_RBF, CascadeGFTSM

if TYPE_CHECKING:
    from quad_mj.config import ControllerCfg
    from quad_mj.vehicle.airframe import Airframe

__all__ = ["GFTSMRBF", "GFTSMRBFRobust", "ROBUST_OPTIONS", "robust_cfg"]

ROBUST_OPTIONS: dict[str, Any] = {
    "attitude.linear_zone": 0.108,         # rad: beta sig(e)^{q/r} linear inside (slope = alpha_2 at the edge)
    "attitude.boundary_layer": 0.0133,     # rad/s: delta sig(s)^{q/r} linear inside (slope = lambda_2 at the edge)
    "rbf.e_modification": 0.1,             # e-modification of the adaptive law (bounded weights)
    "actuators.phase_margin_deg": 40.0,    # the actuator rule's margin (default 45)
    "limits.hold_collective": "always",    # the mixer keeps the collective when roll/pitch torque saturates
    "limits.authority_tilt": False,        # the tilt limit is max_tilt_deg, not lowered from the nominal model
}
"""The robust option set (controller keys, relative to ``controller.``): each off in the paper
configs. The layers are the widths the actuator rule derives under a lag (so on lagged plants the
rule's plan is the default's), here also on ideal motors. The two limits keys act where the realistic
Monte Carlo lost its draws: a roll/pitch demand that saturates the rotors (sensor noise, gusts) no
longer moves the collective behind the altitude loop's back (the z losses), and the tilt limit is no
longer lowered from a mis-estimated nominal mass and inertia (to 14-20 deg on some draws, too little
to hold the drag of a 5 m/s wind). docs/robustness.md measures each option alone (also the ones left
out of the set: sigma-leakage, filtered derivatives, lag compensation) and the set."""


def robust_cfg(cfg: ControllerCfg) -> ControllerCfg:
    """``cfg`` with :data:`ROBUST_OPTIONS` set (a copy; cfg is not changed)."""
    out = dataclasses.replace(cfg)
    for key, value in ROBUST_OPTIONS.items():
        group, name = key.split(".")
        setattr(out, group, dataclasses.replace(getattr(out, group), **{name: value}))
    return out


@register("gftsm_rbf")
class GFTSMRBF(CascadeGFTSM):
    """GFTSM with six adaptive RBF networks estimating the equivalent control."""

    mode = MODE_RBF

    def diagnostics(self) -> dict[str, Any]:
        return {"rbf_weights": self.net.weights, "s": self.s.tolist()}


@register("gftsm_rbf_robust")
class GFTSMRBFRobust(GFTSMRBF):
    """GFTSM-RBF with the robust option set :data:`ROBUST_OPTIONS` on top of the config."""

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: object = None) -> None:
        super().__init__(airframe, robust_cfg(cfg), dt, params)
