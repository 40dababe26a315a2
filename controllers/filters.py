"""The filter that differentiates the desired attitude (Eq 2.5's phi_d, theta_d).

The attitude surfaces need phi_d', phi_d'' (Eqs 2.7-2.10), which Eq (2.5) does not
give. quad-mj passes phi_d and theta_d through a critically damped second-order
low-pass

.. math:: \\ddot y = \\omega^2 (u - y) - 2 \\zeta \\omega \\dot y

discretized exactly for a zero-order-held input (stable for any control period), and
uses (y, y', y'') as the attitude reference, y'' being the mean acceleration over the
last period (the filter state's end-of-period acceleration is biased by
-omega^2 dt/2 u' for a held input). Only the GFTSM baseline can use y'', and only with
``controller.gftsm.attitude_feedforward: true`` (see :mod:`quad_mj.controllers.gftsm`).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from quad_mj.cfgbase import check
from quad_mj.jit import njit
from quad_mj.workspace import Field, Workspace

__all__ = ["FilterCfg", "SecondOrderFilter", "expm", "filter_coefficients", "filter_step"]


@dataclasses.dataclass
class FilterCfg:
    """The desired-attitude derivative filter."""

    omega: float = 100.0
    """Natural frequency, rad/s."""
    zeta: float = 1.0
    """Damping ratio."""

    def validate(self, path: str) -> None:
        check(0 < self.omega <= 1e6, f"{path}.omega", f"must be in (0, 1e6] rad/s, got {self.omega}")
        check(0 < self.zeta <= 1e3, f"{path}.zeta", f"must be in (0, 1000], got {self.zeta}")


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small square matrix (scaling and squaring, Taylor 20)."""
    norm = float(np.abs(M).sum(axis=1).max())
    k = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    A = M / (2.0**k)
    E = np.eye(M.shape[0])
    term = np.eye(M.shape[0])
    for n in range(1, 21):
        term = term @ A / n
        E = E + term
    for _ in range(k):
        E = E @ E
    return E


def filter_coefficients(cfg: FilterCfg, dt: float) -> np.ndarray:
    """(8,) [Phi00, Phi01, Gam0, Phi10, Phi11, Gam1, 1/dt, 0] for period dt (a copy)."""
    return _coefficients(cfg.omega, cfg.zeta, dt).copy()


@functools.lru_cache(maxsize=64)
def _coefficients(w: float, z: float, dt: float) -> np.ndarray:
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, w * w], [0.0, 0.0, 0.0]])
    E = expm(A * dt)
    return np.array([*E[0], *E[1], 1.0 / dt, 0.0])


FILTER_STATE = Workspace("filter", [
    Field("y", (1,), "input units", "the filtered signal"), Field("yd", (1,), "per s", "its rate"),
    Field("ydd", (1,), "per s^2", "its second derivative (the period's mean)"),
    Field("primed", (1,), "-", "0 until the first step (which starts at rest at the input)"),
])
"""One filter's state in a flat buffer."""
F_Y, F_YD, F_YDD, F_PRIMED = FILTER_STATE.offsets("y", "yd", "ydd", "primed")
FILTER_COEFFS = Workspace("filter_coefficients", [
    Field("phi0", (2,), "-", "first row of the state transition e^{A dt}"), Field("gam0", (1,), "-", "its input gain"),
    Field("phi1", (2,), "-", "second row"), Field("gam1", (1,), "-", "its input gain"),
    Field("inv_dt", (1,), "1/s", "1 / dt"), Field("spare", (1,), "-", "unused"),
])
"""The filter's coefficients (:func:`filter_coefficients`)."""
FC_PHI0, FC_GAM0, FC_PHI1, FC_GAM1, FC_INVDT = FILTER_COEFFS.offsets("phi0", "gam0", "phi1", "gam1", "inv_dt")


@njit(inline=True)
def filter_step(buf: np.ndarray, o: int, u: float, fc: np.ndarray, ofc: int) -> None:
    """Advance one filter by dt with input u held.

    buf[o:o+4]: the state [y, y', y'', primed]; fc[ofc:ofc+8]: filter_coefficients.
    """
    if buf[o + F_PRIMED] == 0.0:  # the first call starts at rest at u
        buf[o + F_Y] = u
        buf[o + F_YD] = 0.0
        buf[o + F_PRIMED] = 1.0
    y, yd = buf[o + F_Y], buf[o + F_YD]
    ny = fc[ofc + FC_PHI0] * y + fc[ofc + FC_PHI0 + 1] * yd + fc[ofc + FC_GAM0] * u
    nyd = fc[ofc + FC_PHI1] * y + fc[ofc + FC_PHI1 + 1] * yd + fc[ofc + FC_GAM1] * u
    buf[o + F_Y] = ny
    buf[o + F_YD] = nyd
    buf[o + F_YDD] = (nyd - yd) * fc[ofc + FC_INVDT]  # y'' as the period's mean: the end-of-period value of the
    # filter state is biased by -omega^2 dt/2 u' for a held input (found by tests/unit/test_filters.py)


class SecondOrderFilter:
    """Exact ZOH discretization of the filter above.

    ``step(u)`` advances one period ``dt``; read ``y`` (the filtered signal), ``yd``
    (its rate) and ``ydd`` (its second derivative). The state may live in an external
    flat buffer (``buf`` at offset ``o``, coefficients at ``ofc``: a controller's
    workspace); ``F`` (4,) and ``FC`` (8,) are views.
    """

    def __init__(self, cfg: FilterCfg, dt: float, buf: np.ndarray | None = None, o: int = 0,
                 ofc: int | None = None) -> None:
        if buf is None:
            buf, o, ofc = np.zeros(12), 0, 4
        elif ofc is None:
            raise ValueError("SecondOrderFilter: an external buffer needs the coefficients' offset ofc")
        self.buf, self.o, self.ofc = buf, o, ofc
        self.F = buf[o : o + 4]
        self.FC = buf[ofc : ofc + 8]
        self.FC[:] = filter_coefficients(cfg, dt)

    def reset(self) -> None:
        self.F[:] = 0.0

    def step(self, u: float) -> None:
        filter_step(self.buf, self.o, u, self.buf, self.ofc)

    @property
    def y(self) -> float:
        return float(self.F[0])

    @property
    def yd(self) -> float:
        return float(self.F[1])

    @property
    def ydd(self) -> float:
        return float(self.F[2])
