"""GFTSM-RBF: the paper's controller (Eqs 2.9-2.14).

The equivalent control of every channel is the output of its own adaptive RBF
network, ``u_eq ~= W_i^T h_i(s_i, x_kd)`` (Eq 2.14), with the weights adapted
online by ``W_i' = -eta_i s_i h_i`` (Eq 2.13 as derived on the errata page; see
:mod:`quad_mj.controllers.rbf`). No model of the vehicle or of the disturbances
enters u_eq: the network learns the drift, the disturbances and the mass change.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from quad_mj.controllers.base import register
from quad_mj.controllers.cascade import CascadeGFTSM
from quad_mj.controllers.rbf import RBFNetwork

if TYPE_CHECKING:
    from quad_mj.airframe import Airframe
    from quad_mj.config import ControllerCfg


@register("gftsm_rbf")
class GFTSMRBF(CascadeGFTSM):
    """GFTSM with six adaptive RBF networks estimating the equivalent control."""

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float) -> None:
        super().__init__(airframe, cfg, dt)
        self.net = RBFNetwork(cfg.rbf, 6)

    def reset(self) -> None:
        super().reset()
        self.net.reset()

    def equivalent(self, i: int, e: float, ed: float, s: float, xd: float, acc_d: float, f_model: float) -> float:
        u = self.net.output(i, s, xd)  # Eq (2.14): W^T h(x), x = (s, x_kd)
        self.net.adapt(i, s, self._eta[i], self.dt)  # Eq (2.13), errata sign and gain
        return u

    def diagnostics(self) -> dict[str, Any]:
        return {"rbf_weights": self.net.weights, "s": list(self.s)}
