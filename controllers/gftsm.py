"""The conventional GFTSM baseline the paper compares with (its ref. [19]).

The paper does not reproduce it; the project's definition (errata page): the same
surfaces and switching term as GFTSM-RBF, with the model-based equivalent control of
Eq (2.12) computed from the *nominal* model (nominal mass and inertia, no knowledge of
the disturbances d) and a discontinuous robust term:

.. math:: u_{eq,i} = -f_i(x) + \\ddot x_{kd} - \\alpha_i \\dot e_i
          - \\beta_i \\frac{q_i}{r_i} \\max(|e_i|, \\epsilon)^{q_i/r_i - 1} \\dot e_i - k_i\\,\\mathrm{sign}(s_i)

The singular term is bounded by clamping |e| at ``eps`` (errata, Eq 2.10); k is an
assumed disturbance bound (``controller.gftsm.k_position``, ``k_attitude``). The sign
term is the source of the chattering the paper reports.

k_position defaults to 0.06 m/s^2, the paper's own bound of d4..d6 (the smallest k the
sliding condition allows). Measured on the paper scenario, the post-drop behaviour has a
threshold in k: up to 0.08 the baseline keeps tracking with the steady z offset the
paper's Figs 5-6 show (6.4 cm) and its attitude tracked (roll within 1.3 deg, Fig 9);
from 0.1 on, the sign term's chatter, whose lateral effect the nominal-mass thrust raises
by 1/0.7 after the drop, starts a saturated limit cycle (roll +-51 deg). The earlier
default 0.1 is kept as ``configs/paper_baseline_margin.yaml`` (docs/claims.md).

The roll and pitch references' second derivatives x_1d'', x_3d'' are not available
analytically (phi_d, theta_d come out of Eq 2.5); differentiating the position loop's
discontinuous output twice is ill-posed. Measured on the paper scenario, feeding the
filter's y'' forward (``attitude_feedforward: true``) makes the baseline chaotic: the
same run gives a z error of 0.1 m or of metres depending on the last bit of a
rounding, with 40-55 % of samples saturated. Off (the default), x_1d'' = x_3d'' = 0 in
u_eq, and the baseline is deterministic and behaves as the paper describes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from quad_mj.cfgbase import MAX_GAIN, check
from quad_mj.controllers.base import register
from quad_mj.controllers.cascade import MODE_MODEL, CascadeGFTSM


@dataclasses.dataclass
class GFTSMCfg:
    """The baseline's robust term and singular-term bound."""

    k_position: float = 0.06
    """Assumed bound of d4..d6, m/s^2 (the paper's: 0.06; see the module docstring)."""
    k_attitude: float = 0.3
    """Assumed bound of d1..d3, rad/s^2 (the paper's are 0.2)."""
    eps: float = 0.01
    """|e| is clamped below at eps in the singular derivative term (m or rad)."""
    attitude_feedforward: bool = False
    """Use the filter's phi_d'', theta_d'' as Eq (2.12)'s x_1d'', x_3d'' (see the module docstring)."""

    def validate(self, path: str) -> None:
        for k in ("k_position", "k_attitude"):
            v = getattr(self, k)
            check(0 <= v <= MAX_GAIN, f"{path}.{k}", f"must be in [0, {MAX_GAIN:g}], got {v}")
        check(0 < self.eps <= 1e3, f"{path}.eps", f"must be in (0, 1000], got {self.eps}")


@register("gftsm")
class GFTSM(CascadeGFTSM):
    """Model-based GFTSM with the nominal model and a sign() robust term.

    The tick is :func:`quad_mj.controllers.cascade.cascade_step` in ``MODE_MODEL``.
    """

    mode = MODE_MODEL

    def diagnostics(self) -> dict[str, Any]:
        return {"s": self.s.tolist()}


__all__ = ["GFTSM", "GFTSMCfg"]
