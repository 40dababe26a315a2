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
    from quad_mj.airframe import Airframe
    from quad_mj.config import ControllerCfg

__all__ = ["GFTSMRBF", "GFTSMRBFRobust", "ROBUST_OPTIONS", "robust_cfg"]

ROBUST_OPTIONS: dict[str, Any] = {
    "attitude.boundary_layer": 0.05,       # rad/s: switching term delta sig(s)^{q/r} linear inside
    "attitude.linear_zone": 0.02,          # rad: surface term beta sig(e)^{q/r} linear inside
    "attitude.derivative_filter": 100.0,   # rad/s: low-pass on the angle-rate errors
    "position.derivative_filter": 30.0,    # rad/s: low-pass on the velocity errors
    "rbf.e_modification": 0.5,             # e-modification of the adaptive law
    "rbf.leakage": 0.01,                   # sigma-modification
    "actuators.lag_compensation": True,    # lead on the z and attitude commands
}
"""The robust option set (controller keys, relative to ``controller.``): each off in the paper
configs. docs/robustness.md measures each alone and all together."""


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
