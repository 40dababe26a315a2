"""The adaptive RBF network of Eqs (2.13)-(2.14): Gaussian units on the 2-D input
(s, x_kd) with centres (c_j, c_j), the width question of the errata, and the adaptive
law W' = -eta s h that makes V = s^2/2 + ||W - W*||^2 / (2 eta) decrease."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.controllers.rbf import PAPER_CENTERS, RBFCfg, RBFNetwork
from quad_mj.errors import ConfigError

CENTERS = [-2.6, -1.2, 0.0, 1.2, 2.6]


def _h(s: float, xd: float, sigma: float, centers=CENTERS, scale=(1.0, 1.0)) -> np.ndarray:
    a, b = s * scale[0], xd * scale[1]
    return np.array([math.exp(-((a - c) ** 2 + (b - c) ** 2) / sigma**2) for c in centers])


# ---------------------------------------------------------------------------- features
def test_default_centres_are_the_corrected_paper_list():
    assert RBFCfg().centers == CENTERS
    assert PAPER_CENTERS == [-2.6, -1.2, 0.0, -1.2, -2.6]  # as printed, kept for reference
    assert RBFCfg().sigma == 2.0


@pytest.mark.parametrize("sigma", [0.2, 2.0, 0.7])
def test_features_are_gaussians_centred_on_the_diagonal(sigma):
    net = RBFNetwork(RBFCfg(sigma=sigma), 1)
    rng = np.random.default_rng(4)
    for s, xd in rng.uniform(-3, 3, size=(50, 2)):
        np.testing.assert_allclose(net.features(s, xd), _h(s, xd, sigma), rtol=1e-11, atol=1e-300)
    # unit j peaks (h = 1) exactly at (c_j, c_j) and is symmetric about it
    for j, c in enumerate(CENTERS):
        assert net.features(c, c)[j] == 1.0
        assert net.features(c + 0.3, c - 0.1)[j] == pytest.approx(net.features(c - 0.3, c + 0.1)[j])
        assert net.features(c + 0.3, c - 0.1)[j] == pytest.approx(net.features(c + 0.1, c - 0.3)[j])


def test_input_scale_scales_the_input():
    net = RBFNetwork(RBFCfg(input_scale=[2.0, 0.5]), 1)
    np.testing.assert_allclose(net.features(0.3, 1.7), _h(0.3, 1.7, 2.0, scale=(2.0, 0.5)), rtol=1e-13)


def test_output_is_w_dot_h():
    net = RBFNetwork(RBFCfg(), 3)
    W = np.arange(15, dtype=float).reshape(3, 5) / 7 - 1
    net.weights = W
    for i in range(3):
        assert net.output(i, 0.4, -1.1) == pytest.approx(W[i] @ _h(0.4, -1.1, 2.0), rel=1e-13)
    np.testing.assert_array_equal(net.weights, W)


def test_paper_sigma_cannot_learn_away_from_the_origin():
    """Errata: with sigma = 0.2 every unit is ~0 once |x_kd| > 0.5 (for s ~ 0)."""
    paper = RBFNetwork(RBFCfg(sigma=0.2), 1)
    default = RBFNetwork(RBFCfg(), 1)
    xs = np.concatenate([np.linspace(-5, -0.5, 91), np.linspace(0.5, 5, 91)])
    ss = np.linspace(-0.05, 0.05, 5)
    hp = np.array([[paper.features(s, x).max() for s in ss] for x in xs])
    hd = np.array([[default.features(s, x).max() for s in ss] for x in xs])
    far = np.abs(xs) >= 0.75
    # largest unit output: ~2e-3 at |x_kd| = 0.5 (the unit at (0, 0)), < 1e-6 from 0.75 on
    assert hp.max() < 2.5e-3, hp.max()
    assert hp[far].max() < 1e-6, hp[far].max()
    # so the adaptive law W' = -eta s h has nothing to act on there, whereas sigma = 2 keeps
    # units of order 0.1 over the helix' references (|x_kd| <= 2) and beyond
    assert hd.min() > 0.04, hd.min()
    assert hd[np.abs(xs) <= 2.0].min() > 0.3


# ---------------------------------------------------------------------------- the adaptive law
def _lyapunov_run(eta_sign: float = 1.0, n: int = 5000, dt: float = 1e-3):
    """One channel: s' = (W^T h - u_eq) - lam s - delta sig(s)^{q/r}, u_eq = W*^T h(s, x_kd)."""
    lam, delta, qr, eta = 10.0, 2.0, 3 / 7, 10.5
    w_star = np.array([1.5, -2.0, 3.0, 0.5, -1.0])
    xd = 0.8
    net = RBFNetwork(RBFCfg(w_max=0.0), 1)  # projection off: the bare law
    s = 0.5
    V = np.empty(n + 1)
    dissipation = 0.0
    for k in range(n):
        W = net.weights[0]
        V[k] = 0.5 * s * s + np.sum((W - w_star) ** 2) / (2 * eta)
        u_hat = net.output(0, s, xd)
        u_eq = w_star @ net.features(s, xd)
        net.adapt(0, s, eta_sign * eta, dt)
        dissipation += dt * (lam * s * s + delta * abs(s) ** (1 + qr))
        s += dt * (u_hat - u_eq - lam * s - delta * math.copysign(abs(s) ** qr, s))
    V[n] = 0.5 * s * s + np.sum((net.weights[0] - w_star) ** 2) / (2 * eta)
    return V, dissipation, dt


def test_adaptive_law_decreases_the_lyapunov_function():
    V, dissipation, dt = _lyapunov_run()
    dV = np.diff(V)
    assert dV.max() <= 10 * dt**2, f"V increased by {dV.max():.3g} in one step (dt^2 = {dt**2:g})"
    assert V[-1] < 0.7 * V[0], f"V {V[0]:.4f} -> {V[-1]:.4f}"
    # and by what V' = -lam s^2 - delta |s|^{1+q/r} predicts (the cross term cancels)
    assert V[0] - V[-1] == pytest.approx(dissipation, rel=0.02)


def test_wrong_sign_of_the_adaptive_law_increases_v():
    """The test above can fail: with W' = +eta s h, V grows."""
    V, _, _ = _lyapunov_run(eta_sign=-1.0, n=1500)
    assert V[-1] > V[0]


def test_adapt_is_forward_euler_of_minus_eta_s_h():
    net = RBFNetwork(RBFCfg(w_max=0.0), 2)
    W0 = np.array([[0.1, -0.2, 0.3, 0.0, 0.5], [1.0, 1.0, 1.0, 1.0, 1.0]])
    net.weights = W0
    net.output(0, 0.3, 1.0)
    net.adapt(0, 0.3, 10.5, 0.001)
    np.testing.assert_allclose(net.weights[0], W0[0] - 10.5 * 0.001 * 0.3 * _h(0.3, 1.0, 2.0), rtol=1e-13)
    np.testing.assert_array_equal(net.weights[1], W0[1])  # channels are independent


def test_projection_keeps_the_weights_in_the_ball():
    w_max = 2.0
    net = RBFNetwork(RBFCfg(w_max=w_max), 1)
    rng = np.random.default_rng(5)
    for _ in range(2000):
        s, xd = rng.uniform(-3, 3, 2)
        net.output(0, s, xd)
        net.adapt(0, 50.0 * s, 20.0, 0.01)  # violent adaptation
        assert np.linalg.norm(net.weights[0]) <= w_max * (1 + 1e-12)
    assert np.linalg.norm(net.weights[0]) == pytest.approx(w_max)  # it did hit the bound
    # projection is radial: the direction of an over-long weight vector is kept
    net.weights = np.array([[3.0, 4.0, 0.0, 0.0, 0.0]])
    net.output(0, 10.0, 10.0)  # h ~ 0 there: the law itself changes nothing
    net.adapt(0, 0.0, 1.0, 0.01)
    np.testing.assert_allclose(net.weights[0], [1.2, 1.6, 0, 0, 0], rtol=1e-12)


def test_leakage_shrinks_the_weights():
    W0 = np.array([[1.0, -2.0, 0.5, 3.0, -1.0]])
    net = RBFNetwork(RBFCfg(leakage=0.5, w_max=0.0), 1)
    net.weights = W0
    net.output(0, 0.0, 0.0)
    for _ in range(100):
        net.adapt(0, 0.0, 10.0, 0.001)  # s = 0: only the leakage acts
    np.testing.assert_allclose(net.weights, W0 * (1 - 10.0 * 0.001 * 0.5) ** 100, rtol=1e-12)
    # without leakage nothing moves at s = 0
    net2 = RBFNetwork(RBFCfg(leakage=0.0, w_max=0.0), 1)
    net2.weights = W0
    net2.output(0, 0.0, 0.0)
    net2.adapt(0, 0.0, 10.0, 0.001)
    np.testing.assert_array_equal(net2.weights, W0)


def test_reset_zeros_the_weights():
    net = RBFNetwork(RBFCfg(), 6)
    assert not net.weights.any() and net.weights.shape == (6, 5)
    net.weights = np.ones((6, 5))
    net.reset()
    np.testing.assert_array_equal(net.weights, np.zeros((6, 5)))


def test_fused_step_equals_output_then_adapt():
    if not hasattr(RBFNetwork, "step"):
        pytest.skip("RBFNetwork.step not in this version")
    cfg = RBFCfg(w_max=3.0, leakage=0.1)
    a, b = RBFNetwork(cfg, 1), RBFNetwork(cfg, 1)
    rng = np.random.default_rng(6)
    eta, dt = 14.5, 0.001
    for s, xd in rng.uniform(-2, 2, size=(500, 2)) * [5, 1]:
        ua = a.output(0, s, xd)
        a.adapt(0, s, eta, dt)
        ub = b.step(0, s, xd, eta * dt)
        assert ub == pytest.approx(ua, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(b.weights, a.weights, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("kw, key", [
    ({"sigma": 0.0}, "rbf.sigma"), ({"centers": []}, "rbf.centers"), ({"input_scale": [1.0]}, "rbf.input_scale"),
    ({"w_max": -1.0}, "rbf.w_max"), ({"leakage": -0.1}, "rbf.leakage"), ({"eta_scale": 0.0}, "rbf.eta_scale"),
])
def test_rbf_cfg_validate(kw, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        RBFCfg(**kw).validate("rbf")
