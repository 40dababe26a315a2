"""GFTSM-RBF: the paper's controller (Eqs 2.9-2.14).

The equivalent control of every channel is the output of its own adaptive RBF
network, ``u_eq ~= W_i^T h_i(s_i, x_kd)`` (Eq 2.14), with the weights adapted
online by ``W_i' = -eta_i s_i h_i`` (Eq 2.13 as derived on the errata page; see
:mod:`quad_mj.controllers.rbf`). No model of the vehicle or of the disturbances
enters u_eq: the network learns the drift, the disturbances and the mass change.
The tick itself is :func:`quad_mj.controllers.cascade.cascade_step` in ``MODE_RBF``.
"""

from __future__ import annotations

from typing import Any

from quad_mj.controllers.base import register
from quad_mj.controllers.cascade import MODE_RBF, CascadeGFTSM


@register("gftsm_rbf")
class GFTSMRBF(CascadeGFTSM):
    """GFTSM with six adaptive RBF networks estimating the equivalent control."""

    mode = MODE_RBF

    def diagnostics(self) -> dict[str, Any]:
        return {"rbf_weights": self.net.weights, "s": self.s.tolist()}
