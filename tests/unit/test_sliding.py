"""GFTSM math of Eqs (2.9)-(2.12): sig(), the surface, the switching term, the bounded
singular term (errata) and the finite reaching time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.controllers.sliding import (
    ChannelGains,
    reaching_time,
    sig,
    sig_lz,
    singular_term,
    surface,
    switching,
)
from quad_mj.errors import ConfigError

QR1 = 3 / 7  # the paper's q1/r1
QR2 = 3.5 / 7.5  # q2/r2: not a ratio of odd integers, only sig() defines it for e < 0


# ---------------------------------------------------------------------------- sig
def test_sig_of_negative_errors_is_the_real_odd_root():
    assert sig(-8.0, 1 / 3) == pytest.approx(-2.0, rel=1e-15)
    assert sig(8.0, 1 / 3) == pytest.approx(2.0, rel=1e-15)
    with np.errstate(invalid="ignore"):
        assert math.isnan(np.float64(-8.0) ** (1 / 3))  # what the paper's e^{q/r} gives in numpy
    assert sig(-0.3, QR2) == pytest.approx(-(0.3**QR2))
    assert not math.isnan(sig(-1e-12, QR2))


@pytest.mark.parametrize("a", [QR1, QR2, 1.0, 0.1, 2.0])
def test_sig_is_odd_and_monotone(a):
    x = np.linspace(0, 3, 301)
    np.testing.assert_array_equal([sig(-xi, a) for xi in x], [-sig(xi, a) for xi in x])
    e = np.concatenate([-x[::-1], x[1:]])
    v = np.array([sig(xi, a) for xi in e])
    assert np.all(np.diff(v) > 0)
    assert sig(0.0, a) == 0.0
    np.testing.assert_allclose(np.abs(v), np.abs(e) ** a)


def test_sig_with_linear_zone_is_continuous_and_linear_inside():
    eps = 0.05
    for a in (QR1, QR2):
        k = eps ** (a - 1)
        assert sig_lz(0.01, a, eps) == pytest.approx(k * 0.01)
        assert sig_lz(-0.01, a, eps) == pytest.approx(-k * 0.01)
        assert sig_lz(eps * (1 - 1e-12), a, eps) == pytest.approx(sig(eps, a), rel=1e-9)
        assert sig_lz(-0.2, a, eps) == sig(-0.2, a)
        assert sig_lz(-0.2, a, 0.0) == sig(-0.2, a)


# ---------------------------------------------------------------------------- Eq (2.9), (2.12)
@pytest.mark.parametrize("e, ed", [(-0.5, 0.2), (-0.01, -1.0), (0.3, -0.4), (0.0, 0.7), (-2.0, 0.0)])
def test_surface_eq_2_9(e, ed):
    alpha, beta = 4.5, 1.4
    s = surface(e, ed, alpha, beta, QR1)
    expected = ed + alpha * e + beta * math.copysign(abs(e) ** QR1, e)
    assert s == pytest.approx(expected, rel=1e-14, abs=1e-15)
    assert math.isfinite(surface(e, ed, 8.2, 2.5, QR2))
    # odd in (e, e')
    assert surface(-e, -ed, alpha, beta, QR1) == pytest.approx(-s, abs=1e-15)


def test_surface_of_negative_error_pushes_back():
    """At rest below the reference (e < 0, e' = 0), s < 0 and the switching term is positive."""
    s = surface(-0.2, 0.0, 4.5, 1.4, QR1)
    assert s < 0
    assert switching(s, 10.0, 2.0, QR1) > 0


@pytest.mark.parametrize("s", [-1.5, -0.01, 0.0, 0.02, 3.0])
def test_switching_eq_2_12(s):
    lam, delta = 10.0, 2.0
    assert switching(s, lam, delta, QR1) == pytest.approx(-lam * s - delta * sig(s, QR1), abs=1e-15)
    assert switching(-s, lam, delta, QR1) == pytest.approx(-switching(s, lam, delta, QR1), abs=1e-15)
    assert switching(s, lam, delta, QR1) * s <= 0  # always towards the surface


# ---------------------------------------------------------------------------- Eq (2.10)'s singular term
def test_singular_term_finite_across_zero_and_clamped_at_eps():
    beta, eps, ed = 2.5, 0.01, 0.3
    clamp = beta * QR2 * eps ** (QR2 - 1) * ed
    for e in np.concatenate([np.linspace(-0.02, 0.02, 401), [0.0, -0.0, 1e-300, -1e-300, 5e-324]]):
        v = singular_term(float(e), ed, beta, QR2, eps)
        assert math.isfinite(v)
        assert abs(v) <= abs(clamp) * (1 + 1e-12)
        if abs(e) <= eps:
            assert v == pytest.approx(clamp, rel=1e-12)
        else:
            assert v == pytest.approx(beta * QR2 * abs(e) ** (QR2 - 1) * ed, rel=1e-12)
    # the unbounded form would blow up: that is what the clamp is for
    assert beta * QR2 * 1e-12 ** (QR2 - 1) * ed > 1e4 * clamp


def test_singular_term_is_continuous_at_eps_and_linear_in_ed():
    eps = 0.01
    a = singular_term(eps * (1 + 1e-12), 1.0, 1.4, QR1, eps)
    b = singular_term(eps * (1 - 1e-12), 1.0, 1.4, QR1, eps)
    assert a == pytest.approx(b, rel=1e-9)
    assert singular_term(0.2, -2.0, 1.4, QR1, eps) == pytest.approx(-2 * singular_term(0.2, 1.0, 1.4, QR1, eps))


# ---------------------------------------------------------------------------- reaching time
def _integrate_reaching(s0: float, lam: float, delta: float, qr: float, dt: float = 2e-5) -> float:
    """RK4 on s' = -lam s - delta sig(s)^{q/r} until s crosses 0 (linear interpolation)."""

    def f(s: float) -> float:
        return -lam * s - delta * math.copysign(abs(s) ** qr, s)

    s, t = s0, 0.0
    sgn = math.copysign(1.0, s0)
    # RK4 stalls at a tiny discrete fixed point near s ~ (delta dt)^(1/(1-q/r)); from 10x that
    # the rest of the way takes a few dt (|s|^(1-q/r) / (delta (1-q/r))): count it as arrived
    tiny = 10.0 * (delta * dt) ** (1.0 / (1.0 - qr))
    while t < 100.0:
        if abs(s) < tiny:
            return t
        k1 = f(s)
        k2 = f(s + 0.5 * dt * k1)
        k3 = f(s + 0.5 * dt * k2)
        k4 = f(s + dt * k3)
        s_new = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if s_new * sgn <= 0:
            return t + dt * s / (s - s_new)
        s, t = s_new, t + dt
    raise AssertionError("never reached the surface")


def test_reaching_time_errata_example():
    """lambda 10, delta 2, s0 1.5, q/r 3/7 -> 0.348 s (errata), also by integration."""
    tr = reaching_time(1.5, 10.0, 2.0, 3 / 7)
    assert tr == pytest.approx(0.348, abs=5e-4)
    tn = _integrate_reaching(1.5, 10.0, 2.0, 3 / 7)
    assert tn == pytest.approx(tr, rel=0.01), f"formula {tr:.5f} s, integration {tn:.5f} s"


@pytest.mark.parametrize("s0, lam, delta, qr", [(-0.8, 20.0, 2.0, QR2), (0.05, 10.0, 0.5, QR1), (4.0, 1.0, 3.0, 0.2)])
def test_reaching_time_matches_integration(s0, lam, delta, qr):
    tr = reaching_time(s0, lam, delta, qr)
    tn = _integrate_reaching(s0, lam, delta, qr)
    assert tn == pytest.approx(tr, rel=0.01), f"formula {tr:.5f} s, integration {tn:.5f} s"
    assert reaching_time(-s0, lam, delta, qr) == tr


def test_reaching_time_is_finite_and_bounded_by_the_power_rate_term():
    """Finite-time: for any s0 t_r < |s0|^{1-q/r} / (delta (1 - q/r)) (the delta-only bound)."""
    for s0 in (0.1, 1.0, 10.0, 1e3):
        tr = reaching_time(s0, 10.0, 2.0, QR1)
        assert 0 < tr < abs(s0) ** (1 - QR1) / (2.0 * (1 - QR1))
    assert reaching_time(0.0, 10.0, 2.0, QR1) == 0.0


# ---------------------------------------------------------------------------- the gains' validation
@pytest.mark.parametrize("field, value, key", [
    ("alpha", 0.0, "pos.alpha"), ("lam", -1.0, "pos.lam"), ("eta", 0.0, "pos.eta"),
    ("beta", -0.1, "pos.beta"), ("delta", -2.0, "pos.delta"), ("linear_zone", -1.0, "pos.linear_zone"),
    ("q", 7.0, "pos.q"), ("q", 0.0, "pos.q"),
])
def test_channel_gains_validate(field, value, key):
    g = ChannelGains(**{field: value})
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        g.validate("pos")
    assert ChannelGains().qr == pytest.approx(3 / 7)
