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
(``tests/test_rbf.py`` shows it). quad-mj's default is sigma = 2.0; the paper's value
stays selectable (``controller.rbf.sigma: 0.2``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mj.cfgbase import check

__all__ = ["RBFCfg", "RBFNetwork", "PAPER_CENTERS"]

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
    """sigma-modification gain: W' = -eta (s h + leakage W)."""

    def validate(self, path: str) -> None:
        check(len(self.centers) >= 1, f"{path}.centers", "needs at least one centre")
        check(self.sigma > 0, f"{path}.sigma", f"must be > 0, got {self.sigma}")
        check(len(self.input_scale) == 2, f"{path}.input_scale", f"needs 2 values, got {len(self.input_scale)}")
        check(self.w_max >= 0, f"{path}.w_max", f"must be >= 0, got {self.w_max}")
        check(self.leakage >= 0, f"{path}.leakage", f"must be >= 0, got {self.leakage}")


class RBFNetwork:
    """``n_channels`` independent RBF networks with the adaptive law above.

    Weights start at zero. ``output(i, s, xd)`` evaluates channel i and keeps its
    basis vector for the following ``adapt(i, s, eta, dt)``. Scalar Python on lists:
    this runs every control tick for six channels and is faster than small numpy
    calls (``benchmarks/bench_closed_loop.py``).
    """

    def __init__(self, cfg: RBFCfg, n_channels: int) -> None:
        self.cfg = cfg
        self.centers = [float(c) for c in cfg.centers]
        self.n = len(self.centers)
        self.n_channels = n_channels
        self._k = -1.0 / (cfg.sigma * cfg.sigma)
        self._s1, self._s2 = (float(v) for v in cfg.input_scale)
        self._wmax2 = cfg.w_max * cfg.w_max
        self._leak = cfg.leakage
        self._w = [[0.0] * self.n for _ in range(n_channels)]
        self._h = [[0.0] * self.n for _ in range(n_channels)]
        self._rng = range(self.n)

    def reset(self) -> None:
        for w in self._w:
            w[:] = [0.0] * self.n

    @property
    def weights(self) -> np.ndarray:
        """(n_channels, n) copy of the weights."""
        return np.array(self._w)

    @weights.setter
    def weights(self, value: np.ndarray) -> None:
        value = np.asarray(value, dtype=float)
        for i in range(self.n_channels):
            self._w[i][:] = value[i].tolist()

    def features(self, s: float, xd: float) -> np.ndarray:
        """(n,) basis vector h(x) for the input (s, x_kd) (not stored)."""
        a, b = s * self._s1, xd * self._s2
        return np.array([math.exp(self._k * ((a - c) ** 2 + (b - c) ** 2)) for c in self.centers])

    def output(self, i: int, s: float, xd: float) -> float:
        """Channel i's estimate W_i^T h(s, x_kd); stores h for :meth:`adapt`."""
        a, b = s * self._s1, xd * self._s2
        k = self._k
        h = self._h[i]
        w = self._w[i]
        exp = math.exp
        out = 0.0
        for j, c in enumerate(self.centers):
            da, db = a - c, b - c
            hj = exp(k * (da * da + db * db))
            h[j] = hj
            out += w[j] * hj
        return out

    def adapt(self, i: int, s: float, eta: float, dt: float) -> None:
        """One forward-Euler step of W_i' = -eta (s h + leakage W_i), then projection."""
        w = self._w[i]
        h = self._h[i]
        g = -eta * dt * s
        if self._leak:
            lk = 1.0 - eta * dt * self._leak
            for j in self._rng:
                w[j] = lk * w[j] + g * h[j]
        else:
            for j in self._rng:
                w[j] += g * h[j]
        if self._wmax2:
            n2 = 0.0
            for v in w:
                n2 += v * v
            if n2 > self._wmax2:
                f = math.sqrt(self._wmax2 / n2)
                for j in self._rng:
                    w[j] *= f
