"""The adaptive RBF network of Step 4 (Eqs 2.13-2.14): one network per channel.

Each channel i has n Gaussian units on the 2-D input ``x = (s_i, x_kd)`` (Eq 2.12's
network input: the sliding variable and the channel's reference), scaled by
``input_scale``:

.. math:: h_j(x) = \\exp(-\\|x - c_j\\|^2 / \\sigma^2), \\qquad \\hat u = W^T h

A scalar centre c_j is the centre vector (c_j, c_j) (errata). The paper's centre list
``[-2.6, -1.2, 0, -1.2, -2.6]`` repeats two centres; the project uses
``[-2.6, -1.2, 0, 1.2, 2.6]``.

Adaptive law (errata, derived for quad-mj's acceleration-unit channels): with
``s' = (W^T h - u_eq) - lambda s - delta sig(s)^{q/r}`` and
``V = s^2/2 + ~W^T ~W / (2 eta)``,

.. math:: \\dot V = -\\lambda s^2 - \\delta |s|^{1+q/r} + \\tilde W^T (s h + \\dot W / \\eta) - s\\varepsilon

so ``W' = -eta s h`` cancels the cross term (the paper prints ``-(eta/m) s h``; in
torque units it would read ``-eta b s h``). The weights are kept bounded by projection
onto ``||W_i|| <= w_max`` (on by default) and an optional leakage ``-eta*leakage*W``.

Width: with the paper's sigma = 0.2 the units barely overlap and are ~0 once |x_kd|
exceeds ~0.5, so the network stops learning on most trajectories
(``tests/unit/test_rbf.py`` shows it). quad-mj's default is sigma = 2.0; the paper's value
stays selectable (``controller.rbf.sigma: 0.2``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mj.cfgbase import MAX_GAIN, check
from quad_mj.jit import njit

__all__ = ["RBFCfg", "RBFNetwork", "PAPER_CENTERS", "rbf_eval", "rbf_adapt", "rbf_step"]

PAPER_CENTERS = [-2.6, -1.2, 0.0, -1.2, -2.6]


@dataclasses.dataclass
class RBFCfg:
    """The RBF networks' shape (shared by all channels)."""

    centers: list[float] = dataclasses.field(default_factory=lambda: [-2.6, -1.2, 0.0, 1.2, 2.6])
    """Scalar centres c_j; unit j sits at (c_j, c_j) of the scaled input."""
    sigma: float = 2.0
    """Gaussian width (paper: 0.2; see the module docstring)."""
    input_scale: list[float] = dataclasses.field(default_factory=lambda: [1.0, 1.0])
    """The network input is (s * input_scale[0], x_kd * input_scale[1])."""
    w_max: float = 20.0
    """Projection radius of each channel's weight vector (0 disables projection)."""
    leakage: float = 0.0
    """sigma-modification gain: W' = -eta (s h + leakage W) (a robust option; 0 in the paper configs)."""
    e_modification: float = 0.0
    """e-modification gain nu (Narendra and Annaswamy 1987): W' = -eta (s h + nu |s| W), a leakage
    that vanishes with the surface (a robust option; 0: off)."""
    eta_scale: float = 1.0
    """Multiplies every channel's adaptation rate eta (both loops; for sensitivity studies)."""

    def validate(self, path: str) -> None:
        check(len(self.centers) >= 1, f"{path}.centers", "needs at least one centre")
        for k in ("centers", "input_scale"):
            v = getattr(self, k)
            check(all(math.isfinite(x) and abs(x) <= MAX_GAIN for x in v), f"{path}.{k}",
                  f"must be finite and within +-{MAX_GAIN:g}, got {v}")
        check(1e-6 <= self.sigma <= 1e6, f"{path}.sigma", f"must be in [1e-6, 1e6], got {self.sigma}")
        check(len(self.input_scale) == 2, f"{path}.input_scale", f"needs 2 values, got {len(self.input_scale)}")
        for k in ("w_max", "leakage"):
            v = getattr(self, k)
            check(0 <= v <= MAX_GAIN, f"{path}.{k}", f"must be in [0, {MAX_GAIN:g}], got {v}")
        check(math.isfinite(self.e_modification) and 0 <= self.e_modification <= MAX_GAIN, f"{path}.e_modification",
              f"must be in [0, {MAX_GAIN:g}], got {self.e_modification}")
        check(0 < self.eta_scale <= MAX_GAIN, f"{path}.eta_scale",
              f"must be in (0, {MAX_GAIN:g}], got {self.eta_scale}")


# The kernels work on one flat float64 buffer holding the centres C (n,) at oC and the
# weights W and last basis vectors H (n_channels x n, row-major) at oW and oH: no array
# views are made per call (numba reference-counts every view, which measured ~200 ns per
# call of six channels).


@njit(inline=True)
def rbf_eval(buf: np.ndarray, oW: int, oH: int, oC: int, n: int, i: int, s: float, xd: float, k: float,
             s1: float, s2: float) -> float:
    """Channel i's estimate W_i^T h(s, x_kd); stores h in H_i. k = -1/sigma^2; s1, s2: input scales."""
    a, b = s * s1, xd * s2
    out = 0.0
    w0, h0 = oW + i * n, oH + i * n
    for j in range(n):
        c = buf[oC + j]
        da, db = a - c, b - c
        hj = math.exp(k * (da * da + db * db))
        buf[h0 + j] = hj
        out += buf[w0 + j] * hj
    return out


@njit(inline=True)
def rbf_adapt(buf: np.ndarray, oW: int, oH: int, n: int, i: int, s: float, eta_dt: float, leak: float,
              wmax2: float, emod: float = 0.0) -> None:
    """One forward-Euler step of W_i' = -eta (s h + (leakage + emod |s|) W_i) with the stored h,
    then the projection onto ||W_i||^2 <= wmax2 (0: off)."""
    g = -eta_dt * s
    if emod != 0.0:  # e-modification (a robust option): the leakage scales with |s|
        leak = leak + emod * abs(s)
    lk = 1.0 - eta_dt * leak
    w0, h0 = oW + i * n, oH + i * n
    n2 = 0.0
    for j in range(n):
        wj = lk * buf[w0 + j] + g * buf[h0 + j]
        buf[w0 + j] = wj
        n2 += wj * wj
    if wmax2 > 0.0 and n2 > wmax2:
        f = math.sqrt(wmax2 / n2)
        for j in range(n):
            buf[w0 + j] *= f


@njit(inline=True)
def rbf_step(buf: np.ndarray, oW: int, oH: int, oC: int, n: int, i: int, s: float, xd: float, k: float, s1: float,
             s2: float, eta_dt: float, leak: float, wmax2: float, emod: float = 0.0) -> float:
    """:func:`rbf_eval` then :func:`rbf_adapt`: the estimate before the update (the hot path)."""
    out = rbf_eval(buf, oW, oH, oC, n, i, s, xd, k, s1, s2)
    rbf_adapt(buf, oW, oH, n, i, s, eta_dt, leak, wmax2, emod)
    return out


class RBFNetwork:
    """``n_channels`` independent RBF networks with the adaptive law above.

    Weights start at zero. ``output(i, s, xd)`` evaluates channel i and keeps its
    basis vector for the following ``adapt(i, s, eta, dt)``; ``step`` does both. The
    math lives in the compiled kernels :func:`rbf_eval`, :func:`rbf_adapt`,
    :func:`rbf_step`, which the fused closed loop calls directly on the same buffer.

    buf, offsets: an external flat buffer (a controller's workspace) holding C, W, H at
    (oC, oW, oH); by default the network owns one. ``W``, ``H`` (n_channels, n) and
    ``C`` (n,) are views into it.
    """

    def __init__(self, cfg: RBFCfg, n_channels: int, buf: np.ndarray | None = None,
                 offsets: tuple[int, int, int] | None = None) -> None:
        self.cfg = cfg
        self.n = len(cfg.centers)
        self.n_channels = n_channels
        if buf is None:
            buf = np.zeros(self.n + 2 * n_channels * self.n)
            offsets = (0, self.n, self.n + n_channels * self.n)
        assert offsets is not None
        self.buf = buf
        self.oC, self.oW, self.oH = offsets
        n, m = self.n, n_channels
        self.C = buf[self.oC : self.oC + n]
        self.C[:] = cfg.centers
        self.W = buf[self.oW : self.oW + m * n].reshape(m, n)
        self.H = buf[self.oH : self.oH + m * n].reshape(m, n)
        self.centers = self.C.tolist()
        self.k = -1.0 / (cfg.sigma * cfg.sigma)
        self.s1, self.s2 = (float(v) for v in cfg.input_scale)
        self.wmax2 = cfg.w_max * cfg.w_max
        self.leak = cfg.leakage
        self.emod = cfg.e_modification

    def reset(self) -> None:
        self.W[:] = 0.0

    @property
    def weights(self) -> np.ndarray:
        """(n_channels, n) copy of the weights."""
        return self.W.copy()

    @weights.setter
    def weights(self, value: np.ndarray) -> None:
        self.W[:] = np.asarray(value, dtype=float)

    def features(self, s: float, xd: float) -> np.ndarray:
        """(n,) basis vector h(x) for the input (s, x_kd) (not stored)."""
        a, b = s * self.s1, xd * self.s2
        return np.exp(self.k * ((a - self.C) ** 2 + (b - self.C) ** 2))

    def output(self, i: int, s: float, xd: float) -> float:
        """Channel i's estimate W_i^T h(s, x_kd); stores h for :meth:`adapt`."""
        return float(rbf_eval(self.buf, self.oW, self.oH, self.oC, self.n, i, s, xd, self.k, self.s1, self.s2))

    def adapt(self, i: int, s: float, eta: float, dt: float) -> None:
        """One forward-Euler step of W_i' = -eta (s h + (leakage + e_modification |s|) W_i), then projection."""
        rbf_adapt(self.buf, self.oW, self.oH, self.n, i, s, eta * dt, self.leak, self.wmax2, self.emod)

    def step(self, i: int, s: float, xd: float, eta_dt: float) -> float:
        """:meth:`output` then :meth:`adapt` (the estimate before the update)."""
        return float(rbf_step(self.buf, self.oW, self.oH, self.oC, self.n, i, s, xd, self.k, self.s1, self.s2,
                              eta_dt, self.leak, self.wmax2, self.emod))
