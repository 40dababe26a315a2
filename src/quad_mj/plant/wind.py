"""The air's velocity: a constant wind, discrete gusts and Dryden turbulence (world frame, m/s).

The field is sampled once per physics step, per chunk of steps, into a (K, 3) array of
world-frame air velocities ``v_air(t_k)`` (like the reference), so the closed loop reads
one row a step and no random number is drawn inside it. Everything random comes from a
``numpy.random.Generator`` seeded by the run (``sim.seed``): the same seed gives the same
bits, chunk by chunk, whatever the chunk lengths.

**Constant wind** ``speed`` (m/s) blowing *toward* the heading ``direction_deg``
(degrees from world +x toward +y; 0: the air moves along +x).

**Discrete gusts** (the "1-cosine" shapes of MIL-F-8785C section 3.7.5 and of the
FAA/EASA discrete gust): with ``tau = t - time`` and duration ``T``,

* ``one_minus_cosine``: ``A/2 (1 - cos(2 pi tau / T))`` for ``0 <= tau <= T``, 0 elsewhere
  (rises to ``A`` at ``T/2`` and returns to calm, FAA/CS-25 form);
* ``ramp_hold``: ``A/2 (1 - cos(pi tau / T))`` for ``0 <= tau <= T``, ``A`` after
  (MIL-F-8785C's gust, which rises over ``T`` and stays),

along the horizontal heading ``direction_deg`` plus a vertical part ``vertical`` (m/s
at full amplitude).

**Dryden turbulence** (MIL-F-8785C section 3.7.2 / MIL-HDBK-1797 low-altitude model,
the forms of MATLAB's "Dryden Wind Turbulence Model (Continuous)"): the components along
the mean wind (u), across it (v) and vertical (w) have the one-sided power spectral
densities (rad/s, over omega >= 0; their integrals are sigma^2)

* ``Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)``
* ``Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2``
  (and ``Phi_w`` likewise with ``L_w``, ``sigma_w``)

with, at the altitude ``h`` in feet (clamped to 10..1000 ft, the low-altitude model's
range): ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W20``,
``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``, and the wind speed at 20 ft
``W20`` = 15 / 30 / 45 kt for the light / moderate / severe levels. ``V`` is the airspeed
that carries the frozen turbulence past the vehicle (Taylor's hypothesis): the mean wind
speed, at least ``min_airspeed`` (a hovering vehicle in still air would freeze the field).

The shaping filters are sampled exactly at the step ``dt`` (not Euler-integrated): the
first-order u filter is an Ornstein-Uhlenbeck process, ``x_{k+1} = e^{-dt/T} x_k +
sqrt(1 - e^{-2 dt/T}) n_k``; the second-order v and w filters are state-space systems
whose discrete noise covariance is the exact integral ``int_0^dt e^{A s} B B^T e^{A' s} ds``
(Gauss-Legendre, exact to rounding for this integrand), started from their stationary
covariance. So the samples have exactly the continuous process's autocovariance at the
sample times (``tests/unit/test_wind.py`` checks the spectrum against the formulas above).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from quad_mj.cfgbase import check
from quad_mj.jit import njit

__all__ = ["GustCfg", "WindCfg", "TURBULENCE_W20", "dryden_params", "dryden_psd", "gust_profile", "Wind",
           "dryden_fill"]

KT = 0.514444
"""One knot in m/s."""
FT = 0.3048
"""One foot in m."""
TURBULENCE_W20 = {"light": 15.0 * KT, "moderate": 30.0 * KT, "severe": 45.0 * KT}
"""Wind speed at 20 ft (m/s) of MIL-HDBK-1797's low-altitude turbulence levels."""


@dataclasses.dataclass
class GustCfg:
    """One discrete gust."""

    time: float = 5.0
    """Start of the gust, s."""
    duration: float = 1.0
    """T, s: the whole gust (one_minus_cosine) or its rise (ramp_hold)."""
    amplitude: float = 3.0
    """Peak horizontal air speed A, m/s (along direction_deg)."""
    direction_deg: float = 0.0
    """Heading the gust blows toward, degrees from world +x toward +y."""
    vertical: float = 0.0
    """Peak vertical air speed, m/s (up positive), with the same shape."""
    shape: str = "one_minus_cosine"
    """``one_minus_cosine`` (rise and return) or ``ramp_hold`` (rise and stay)."""

    def validate(self, path: str) -> None:
        for k in ("time", "duration", "amplitude", "direction_deg", "vertical"):
            v = getattr(self, k)
            check(math.isfinite(v), f"{path}.{k}", f"must be finite, got {v}")
        check(self.time >= 0, f"{path}.time", f"must be >= 0 s, got {self.time}")
        check(self.duration > 0, f"{path}.duration", f"must be > 0 s, got {self.duration}")
        check(self.shape in ("one_minus_cosine", "ramp_hold"), f"{path}.shape",
              f"must be 'one_minus_cosine' or 'ramp_hold', got '{self.shape}'")


@dataclasses.dataclass
class WindCfg:
    """The air's velocity field: constant wind + gusts + Dryden turbulence (all off by default)."""

    speed: float = 0.0
    """Mean wind speed, m/s."""
    direction_deg: float = 0.0
    """Heading the mean wind blows toward, degrees from world +x toward +y."""
    turbulence: str = "none"
    """Dryden turbulence level: ``none``, ``light``, ``moderate`` or ``severe`` (MIL-HDBK-1797)."""
    altitude: float = 3.048
    """Height for the turbulence's scale lengths and intensities, m (clamped to 10-1000 ft)."""
    min_airspeed: float = 1.0
    """Lower bound on the airspeed V that carries the frozen turbulence, m/s."""
    gusts: list[GustCfg] = dataclasses.field(default_factory=list)
    """Discrete gusts, each :class:`GustCfg`."""

    def validate(self, path: str) -> None:
        for k in ("speed", "direction_deg", "altitude", "min_airspeed"):
            v = getattr(self, k)
            check(math.isfinite(v), f"{path}.{k}", f"must be finite, got {v}")
        check(self.speed >= 0, f"{path}.speed", f"must be >= 0 m/s, got {self.speed}")
        check(self.turbulence in ("none", *TURBULENCE_W20), f"{path}.turbulence",
              f"must be one of none, light, moderate, severe; got '{self.turbulence}'")
        check(self.altitude > 0, f"{path}.altitude", f"must be > 0 m, got {self.altitude}")
        check(self.min_airspeed > 0, f"{path}.min_airspeed", f"must be > 0 m/s, got {self.min_airspeed}")
        for i, g in enumerate(self.gusts):
            g.validate(f"{path}.gusts[{i}]")

    @property
    def enabled(self) -> bool:
        return self.speed > 0 or self.turbulence != "none" or bool(self.gusts)


def dryden_params(level: str, altitude: float) -> tuple[np.ndarray, np.ndarray]:
    """((3,) intensities sigma_u, sigma_v, sigma_w m/s, (3,) scale lengths L_u, L_v, L_w m) at altitude (m)."""
    h = min(max(altitude / FT, 10.0), 1000.0)  # ft, the low-altitude model's range
    k = 0.177 + 0.000823 * h
    lw = h * FT
    luv = h / k**1.2 * FT
    sw = 0.1 * TURBULENCE_W20[level]
    suv = sw / k**0.4
    return np.array([suv, suv, sw]), np.array([luv, luv, lw])


def dryden_psd(omega: np.ndarray, sigma: float, length: float, airspeed: float, axis: int) -> np.ndarray:
    """One-sided PSD (m/s)^2 / (rad/s) of Dryden component ``axis`` (0 u, 1 v, 2 w) at ``omega`` rad/s."""
    x = (length * np.asarray(omega, dtype=float) / airspeed) ** 2
    if axis == 0:
        return sigma**2 * 2.0 * length / (math.pi * airspeed) / (1.0 + x)
    return sigma**2 * length / (math.pi * airspeed) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


def _second_order(T: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact sampling of ``x'' + 2a x' + a^2 x = xi`` (a = 1/T, xi unit white noise): (Ad, chol(Qd), C, P0 chol).

    The output ``(x + sqrt(3) T x') / T^(3/2)`` has the unit-variance Dryden v/w spectrum.
    """
    a = 1.0 / T

    def expA(s: float) -> np.ndarray:  # e^{A s} for A = [[0, 1], [-a^2, -2a]] (double pole at -a)
        e = math.exp(-a * s)
        return e * np.array([[1.0 + a * s, s], [-a * a * s, 1.0 - a * s]])

    nodes, weights = np.polynomial.legendre.leggauss(24)
    Q = np.zeros((2, 2))
    for xg, wg in zip(nodes, weights):
        s = 0.5 * dt * (xg + 1.0)
        b = expA(s)[:, 1]  # e^{A s} B with B = (0, 1)
        Q += 0.5 * dt * wg * np.outer(b, b)
    P0 = np.diag([1.0 / (4.0 * a**3), 1.0 / (4.0 * a)])  # stationary covariance (Lyapunov solution)
    C = np.array([1.0, math.sqrt(3.0) * T]) / T**1.5
    return expA(dt), np.linalg.cholesky(Q), C, np.sqrt(P0)


@njit
def dryden_fill(X: np.ndarray, A: np.ndarray, Lq: np.ndarray, C: np.ndarray, sigma: np.ndarray,
                noise: np.ndarray, out: np.ndarray) -> None:
    """Advance the three shaping filters over len(out) steps, writing the gusts (K, 3) in wind axes.

    X (5,): states [u, v1, v2, w1, w2]; A (3, 2, 2), Lq (3, 2, 2): per axis the discrete
    transition and the Cholesky factor of its noise covariance (axis 0 uses A[0, 0, 0] and
    Lq[0, 0, 0] only); C (3, 2): output rows; sigma (3,); noise (K, 5) standard normals.
    Row k is the field at step k, then the state moves to step k + 1.
    """
    for k in range(out.shape[0]):
        out[k, 0] = sigma[0] * C[0, 0] * X[0]
        out[k, 1] = sigma[1] * (C[1, 0] * X[1] + C[1, 1] * X[2])
        out[k, 2] = sigma[2] * (C[2, 0] * X[3] + C[2, 1] * X[4])
        X[0] = A[0, 0, 0] * X[0] + Lq[0, 0, 0] * noise[k, 0]
        for ax in range(1, 3):
            i = 2 * ax - 1
            x1, x2 = X[i], X[i + 1]
            n1, n2 = noise[k, i], noise[k, i + 1]
            X[i] = A[ax, 0, 0] * x1 + A[ax, 0, 1] * x2 + Lq[ax, 0, 0] * n1
            X[i + 1] = A[ax, 1, 0] * x1 + A[ax, 1, 1] * x2 + Lq[ax, 1, 0] * n1 + Lq[ax, 1, 1] * n2


def gust_profile(t: np.ndarray, g: GustCfg) -> np.ndarray:
    """The gust's shape factor (0..1) at times t (s), :class:`GustCfg`'s formulas."""
    tau = np.asarray(t, dtype=float) - g.time
    inside = (tau >= 0) & (tau <= g.duration)
    if g.shape == "one_minus_cosine":
        return np.where(inside, 0.5 * (1.0 - np.cos(2.0 * math.pi * tau / g.duration)), 0.0)
    return np.where(inside, 0.5 * (1.0 - np.cos(math.pi * tau / g.duration)), np.where(tau > g.duration, 1.0, 0.0))


class Wind:
    """The air velocity of one run, sampled at the physics steps ``t_k = k dt``.

    Args:
      cfg: the run's :class:`WindCfg`.
      dt: physics step, s.
      rng: the run's generator (only the turbulence draws from it).
    """

    def __init__(self, cfg: WindCfg, dt: float, rng: np.random.Generator) -> None:
        self.cfg, self.dt, self.rng = cfg, dt, rng
        h = math.radians(cfg.direction_deg)
        self.mean = np.array([cfg.speed * math.cos(h), cfg.speed * math.sin(h), 0.0])
        """(3,) the constant wind, world frame, m/s."""
        self.airspeed = max(cfg.speed, cfg.min_airspeed)
        """V, m/s: the airspeed that carries the frozen turbulence."""
        c, s = (math.cos(h), math.sin(h)) if cfg.speed > 0 else (1.0, 0.0)
        self.axes = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        """(3, 3) wind axes (u along the mean wind, v to its left, w up) to world."""
        self.turbulent = cfg.turbulence != "none"
        if self.turbulent:
            self.sigma, self.length = dryden_params(cfg.turbulence, cfg.altitude)
            T = self.length / self.airspeed
            self._A = np.zeros((3, 2, 2))
            self._L = np.zeros((3, 2, 2))
            self._C = np.zeros((3, 2))
            self._A[0, 0, 0] = math.exp(-dt / T[0])  # Ornstein-Uhlenbeck, unit variance
            self._L[0, 0, 0] = math.sqrt(-math.expm1(-2.0 * dt / T[0]))
            self._C[0, 0] = 1.0
            p0 = [1.0]
            for ax in (1, 2):
                Ad, Lq, C, P0 = _second_order(float(T[ax]), dt)
                self._A[ax], self._L[ax], self._C[ax] = Ad, Lq, C
                p0 += [P0[0, 0], P0[1, 1]]
            self._p0 = np.array(p0)
        self._X = np.zeros(5)
        self.reset()

    def reset(self) -> None:
        """Back to t = 0; the turbulence state is drawn from its stationary distribution."""
        self._k = 0
        if self.turbulent:
            self._X[:] = self._p0 * self.rng.standard_normal(5)

    def fill(self, out: np.ndarray) -> None:
        """The air velocity (world, m/s) at the next ``len(out)`` physics steps into ``out`` (K, 3)."""
        K = out.shape[0]
        t = (self._k + np.arange(K)) * self.dt
        out[:] = self.mean
        if self.turbulent:
            g = np.empty((K, 3))
            dryden_fill(self._X, self._A, self._L, self._C, self.sigma, self.rng.standard_normal((K, 5)), g)
            out += g @ self.axes.T
        for gc in self.cfg.gusts:
            h = math.radians(gc.direction_deg)
            direction = np.array([gc.amplitude * math.cos(h), gc.amplitude * math.sin(h), gc.vertical])
            out += gust_profile(t, gc)[:, None] * direction
        self._k += K

    def sample(self, n: int) -> np.ndarray:
        """The next n steps' air velocity, (n, 3), world frame, m/s (a new array)."""
        out = np.empty((n, 3))
        self.fill(out)
        return out
