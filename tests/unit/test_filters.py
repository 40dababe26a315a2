"""The second-order filter that differentiates the desired attitude (y'' = w^2 (u - y) -
2 zeta w y'), discretized exactly for a zero-order-held input: its lag, its derivative
outputs and its stability at coarse steps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.controllers.filters import FilterCfg, SecondOrderFilter, expm
from quad_mj.errors import ConfigError


def _run(f: SecondOrderFilter, u, dt: float, n: int):
    """Step the filter with u(t_k), k = 0..n-1; rows (t_{k+1}, y, y', y'') after each step."""
    out = np.empty((n, 4))
    for k in range(n):
        f.step(u(k * dt))
        out[k] = ((k + 1) * dt, f.y, f.yd, f.ydd)
    return out


def test_defaults_document_a_20_ms_lag():
    cfg = FilterCfg()
    assert (cfg.omega, cfg.zeta) == (100.0, 1.0)
    assert 2 * cfg.zeta / cfg.omega == pytest.approx(0.020)


def test_first_step_starts_at_rest_at_the_input():
    f = SecondOrderFilter(FilterCfg(), 0.001)
    f.step(0.3)
    assert f.y == pytest.approx(0.3, abs=1e-15)
    assert f.yd == pytest.approx(0.0, abs=1e-12) and f.ydd == pytest.approx(0.0, abs=1e-9)
    f.reset()
    assert (f.y, f.yd, f.ydd) == (0.0, 0.0, 0.0)
    f.step(-1.0)
    assert f.y == pytest.approx(-1.0, abs=1e-15)


@pytest.mark.parametrize("omega, zeta, dt", [(100.0, 1.0, 0.001), (100.0, 1.0, 0.004), (50.0, 0.7, 0.001)])
def test_ramp_is_tracked_with_the_documented_lag(omega, zeta, dt):
    """For u = a t: y -> a (t - 2 zeta / omega - dt / 2) (the filter's lag plus the hold's half step), y' -> a."""
    a = 0.7
    f = SecondOrderFilter(FilterCfg(omega=omega, zeta=zeta), dt)
    n = int(round(1.0 / dt))
    r = _run(f, lambda t: a * t, dt, n)
    t, y, yd = r[-1, 0], r[-1, 1], r[-1, 2]
    lag = 2 * zeta / omega + dt / 2
    assert a * t - y == pytest.approx(a * lag, rel=1e-3), f"lag {(a * t - y) / a * 1e3:.3f} ms"
    # y' ripples within each hold interval by O((omega dt)^2); its end-of-interval value is that close to a
    assert yd == pytest.approx(a, rel=(omega * dt) ** 2)


def test_sine_is_tracked_with_the_documented_lag():
    A, w, dt = 0.3, 1.0, 0.001
    f = SecondOrderFilter(FilterCfg(), dt)
    r = _run(f, lambda t: A * math.sin(w * t), dt, 5000)
    r = r[r[:, 0] > 0.5]  # after the transient (~5 / omega)
    t, y = r[:, 0], r[:, 1]
    lag = 0.02 + dt / 2
    np.testing.assert_allclose(y, A * np.sin(w * (t - lag)), atol=2e-4 * A)  # gain 1 - (w/omega)^2
    assert np.abs(y - A * np.sin(w * t)).max() < 0.025 * A  # 20 ms of a 1 rad/s sine: ~2 %


def test_derivative_output_matches_the_analytic_derivative_of_a_slow_sine():
    A, w, dt = 0.3, 1.0, 0.001
    f = SecondOrderFilter(FilterCfg(), dt)
    r = _run(f, lambda t: A * math.sin(w * t), dt, 5000)
    r = r[r[:, 0] > 0.5]
    t, yd = r[:, 0], r[:, 2]
    err = np.abs(yd - A * w * np.cos(w * t)).max()
    assert err < 0.025 * A * w, f"max |y' - u'| = {err:.3g} (amplitude {A * w})"
    # and exactly the derivative of the lagged signal
    np.testing.assert_allclose(yd, A * w * np.cos(w * (t - 0.02 - dt / 2)), atol=2e-3 * A * w)


def test_second_derivative_output_matches_the_analytic_second_derivative_of_a_slow_sine():
    A, w, dt = 0.3, 1.0, 0.001
    f = SecondOrderFilter(FilterCfg(), dt)
    r = _run(f, lambda t: A * math.sin(w * t), dt, 5000)
    r = r[r[:, 0] > 0.5]
    t, ydd = r[:, 0], r[:, 3]
    err = np.abs(ydd + A * w * w * np.sin(w * (t - 0.02 - dt / 2))).max()
    assert err < 0.05 * A * w * w, f"max |y'' - u''(t - lag)| = {err:.3g} rad/s^2 (amplitude {A * w * w})"


def test_second_derivative_of_a_ramp_settles_to_zero_in_the_mean():
    """Over a hold interval the filter's true acceleration averages (y'_{k+1} - y'_k)/dt -> 0 for a ramp."""
    dt = 0.001
    f = SecondOrderFilter(FilterCfg(), dt)
    r = _run(f, lambda t: 0.7 * t, dt, 1000)
    assert abs((r[-1, 2] - r[-2, 2]) / dt) < 1e-6


def test_stable_and_critically_damped_at_dt_10ms_with_omega_300():
    """omega dt = 3: an explicit scheme would blow up; the exact discretization settles without overshoot."""
    dt = 0.01
    f = SecondOrderFilter(FilterCfg(omega=300.0, zeta=1.0), dt)
    f.step(0.0)
    r = _run(f, lambda t: 1.0, dt, 300)
    assert np.all(np.isfinite(r))
    y = r[:, 1]
    assert y.max() <= 1.0 + 1e-12, "a critically damped filter does not overshoot"
    assert np.all(np.diff(y) >= -1e-12)
    assert abs(y[-1] - 1.0) < 1e-12 and abs(r[-1, 2]) < 1e-9 and abs(r[-1, 3]) < 1e-8
    # a sine through the coarse filter stays bounded by its amplitude (plus nothing)
    f.reset()
    r = _run(f, lambda t: math.sin(3.0 * t), dt, 2000)
    assert np.abs(r[:, 1]).max() <= 1.0 + 1e-9


def test_expm_matches_eigendecomposition_and_is_a_semigroup():
    rng = np.random.default_rng(7)
    for scale in (0.1, 3.0, 50.0):
        B = rng.normal(size=(3, 3)) * scale
        S = -(B @ B.T) / scale  # symmetric negative semi-definite, norm up to ~1e2
        lam, V = np.linalg.eigh(S)
        np.testing.assert_allclose(expm(S), V @ np.diag(np.exp(lam)) @ V.T, atol=1e-11, rtol=1e-9)
    w = 300.0
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * w, w * w], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(expm(A * 0.004) @ expm(A * 0.006), expm(A * 0.01), atol=1e-10)
    np.testing.assert_array_equal(expm(np.zeros((3, 3))), np.eye(3))


@pytest.mark.parametrize("kw, key", [({"omega": 0.0}, "f.omega"), ({"zeta": -1.0}, "f.zeta")])
def test_filter_cfg_validate(kw, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        FilterCfg(**kw).validate("f")
