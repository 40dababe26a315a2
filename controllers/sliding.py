"""Global fast terminal sliding-mode math shared by every controller (Eqs 2.9-2.12).

All functions take and return Python floats (they run per channel per control tick).

* ``sig(e, a) = sign(e) |e|^a`` — the paper's ``e^{q/r}`` (errata: for the non-integer
  q2 = 3.5, r2 = 7.5 only this form is defined; numpy's ``e**a`` is NaN for e < 0).
* Eq (2.9) surface: ``s = e' + alpha e + beta sig(e)^{q/r}``.
* Eq (2.12) switching term: ``u_sw = -lambda s - delta sig(s)^{q/r}``.
* Eq (2.10)'s derivative term ``beta (q/r) |e|^{q/r-1} e'`` is singular at e = 0
  (errata); :func:`singular_term` bounds it by clamping ``|e| -> max(|e|, eps)``.
"""

from __future__ import annotations

import dataclasses
import math

from quad_mj.cfgbase import MAX_GAIN, check
from quad_mj.jit import njit

__all__ = ["ChannelGains", "sig", "sig_lz", "sig_lz_k", "surface", "switching", "singular_term", "reaching_time"]


@dataclasses.dataclass
class ChannelGains:
    """Gains of one loop (position: the paper's set 1; attitude: set 2).

    alpha, beta: surface gains of Eq (2.9), 1/s and 1/s^(1-q/r).
    q, r: the terminal exponent q/r (0 < q < r). lam, delta: switching gains of
    Eq (2.12), 1/s and (units of s)^(1-q/r)/s; in quad-mj they act on the channel's
    acceleration (see the errata table of docs/equations.md). eta: RBF adaptation rate (Eq 2.13).
    """

    alpha: float = 4.5
    beta: float = 1.4
    q: float = 3.0
    r: float = 7.0
    lam: float = 10.0
    delta: float = 2.0
    eta: float = 10.5
    linear_zone: float = 0.0
    """Boundary layer eps (m or rad for e; the same number, in the units of s, for s):
    inside |x| < eps, sig(x)^{q/r} is replaced by eps^{q/r-1} x (continuous at eps),
    capping the terminal terms' gain near 0. It applies to both terminal terms of the
    channel: beta sig(e)^{q/r} in the surface (Eq 2.9) and delta sig(s)^{q/r} in the
    switching term (Eq 2.12). 0 keeps the paper's pure form (docs/equations.md, errata: what a layer
    does and does not cure on the position loop)."""
    boundary_layer: float = 0.0
    """Robust option (docs/robustness.md, "GFTSM-RBF for real plants"): boundary layer phi of the
    switching terms only, in the units of s: inside |s| < phi, delta sig(s)^{q/r} becomes the line
    delta phi^{q/r-1} s and the baseline's -k sign(s) becomes -k s / phi (a saturation). 0: the
    printed form (or linear_zone's layer, which also acts on the surface)."""
    derivative_filter: float = 0.0
    """Robust option: cutoff of a first-order low-pass on the error rate e' (Eq 2.7) before it
    enters the surface, rad/s (exact discretization; 0: off, the printed e')."""

    def validate(self, path: str) -> None:
        for k in ("alpha", "lam", "eta"):
            v = getattr(self, k)
            check(0 < v <= MAX_GAIN, f"{path}.{k}", f"must be in (0, {MAX_GAIN:g}], got {v}")
        for k in ("beta", "delta"):
            v = getattr(self, k)
            check(0 <= v <= MAX_GAIN, f"{path}.{k}", f"must be in [0, {MAX_GAIN:g}], got {v}")
        check(0 <= self.linear_zone <= 1e3, f"{path}.linear_zone", f"must be in [0, 1000], got {self.linear_zone}")
        check(self.r <= 1e3, f"{path}.r", f"must be in (q, 1000], got {self.r}")
        check(math.isfinite(self.boundary_layer) and 0 <= self.boundary_layer <= 1e3, f"{path}.boundary_layer",
              f"must be in [0, 1000] (units of s; 0 = off), got {self.boundary_layer}")
        check(math.isfinite(self.derivative_filter) and 0 <= self.derivative_filter <= MAX_GAIN,
              f"{path}.derivative_filter",
              f"must be in [0, {MAX_GAIN:g}] rad/s (0 = off), got {self.derivative_filter}")
        check(0 < self.q < self.r, f"{path}.q", f"need 0 < q < r, got q={self.q}, r={self.r}")

    @property
    def qr(self) -> float:
        return self.q / self.r


@njit
def sig(e: float, a: float) -> float:
    """sign(e) |e|^a, defined for every real e (the paper's e^{q/r})."""
    return math.copysign(abs(e) ** a, e)


@njit
def sig_lz(e: float, a: float, eps: float) -> float:
    """sig(e)^a outside |e| < eps, the line eps^(a-1) e inside (eps = 0: plain sig)."""
    ae = abs(e)
    if ae < eps:
        return eps ** (a - 1.0) * e
    return math.copysign(ae**a, e)


@njit(inline=True)
def sig_lz_k(e: float, a: float, eps: float, k: float) -> float:
    """:func:`sig_lz` with ``k = eps**(a-1)`` precomputed (the hot-loop form)."""
    ae = abs(e)
    if ae < eps:
        return k * e
    return math.copysign(ae**a, e)


@njit
def surface(e: float, ed: float, alpha: float, beta: float, qr: float, eps: float = 0.0) -> float:
    """Eq (2.9): s = e' + alpha e + beta sig(e)^{q/r} (with an optional boundary layer eps)."""
    return ed + alpha * e + beta * sig_lz(e, qr, eps)


@njit
def switching(s: float, lam: float, delta: float, qr: float) -> float:
    """Eq (2.12): u_sw = -lambda s - delta sig(s)^{q/r}."""
    return -lam * s - delta * math.copysign(abs(s) ** qr, s)


@njit(inline=True)
def singular_term(e: float, ed: float, beta: float, qr: float, eps: float) -> float:
    """Eq (2.10)'s beta (q/r) |e|^{q/r-1} e', with |e| clamped below by eps (errata)."""
    ae = abs(e)
    return beta * qr * (ae if ae > eps else eps) ** (qr - 1.0) * ed


def reaching_time(s0: float, lam: float, delta: float, qr: float) -> float:
    """Time for s' = -lam s - delta sig(s)^{q/r} to reach s = 0 from s0, s.

    t_r = r / (lam (r - q)) ln((lam |s0|^{(r-q)/r} + delta) / delta)   (errata's form
    of the paper's bound after Eq 2.20). Example: lam 10, delta 2, s0 1.5, q/r 3/7
    gives 0.348 s.
    """
    p = 1.0 - qr
    return 1.0 / (lam * p) * math.log((lam * abs(s0) ** p + delta) / delta)
