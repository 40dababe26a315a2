"""The mixer inverts the allocation exactly inside the actuator box and, outside it,
saturates by priority: roll/pitch torque (direction kept) > collective thrust > yaw."""

from __future__ import annotations

import numpy as np
import pytest

from quad_mj.paths import bundled_models
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mixer import Mixer
from quad_mj.vehicle.mjcf import load_model


@pytest.fixture
def mixer(paper_airframe):
    return Mixer(paper_airframe)


def _mix(mixer, w):
    out = np.zeros(mixer.nu)
    clipped = mixer.mix(*w, out)
    return out, clipped


def test_round_trip_of_random_feasible_wrenches(mixer):
    """wrench -> commands -> wrench, for wrenches produced by commands inside [lo, hi]."""
    rng = np.random.default_rng(1)
    for _ in range(500):
        u_true = rng.uniform(mixer.lo + 1e-6, mixer.hi - 1e-6)
        w = mixer.A @ u_true
        u, clipped = _mix(mixer, w)
        assert not clipped and not mixer.clipped
        np.testing.assert_allclose(u, u_true, atol=1e-12)
        np.testing.assert_allclose(mixer.wrench(u), w, atol=1e-12)


def test_wrench_of_batches(mixer):
    rng = np.random.default_rng(2)
    U = rng.uniform(0, 2.5, size=(7, 4))
    np.testing.assert_allclose(mixer.wrench(U), U @ mixer.A.T)
    np.testing.assert_allclose(mixer.wrench(U[0]), mixer.A @ U[0])


def test_saturation_keeps_every_command_in_range(mixer):
    rng = np.random.default_rng(3)
    n_clipped = 0
    for _ in range(500):
        w = (rng.uniform(-5, 20), *rng.uniform(-2, 2, 2), rng.uniform(-0.5, 0.5))
        u, clipped = _mix(mixer, w)
        n_clipped += clipped
        assert np.all(u >= mixer.lo - 1e-12) and np.all(u <= mixer.hi + 1e-12), (w, u)
        assert np.all(np.isfinite(u))
    assert n_clipped > 400  # the sample really exercised the saturated path
    assert mixer.clip_count == n_clipped


def test_yaw_is_sacrificed_first(mixer):
    """Thrust 5 N, roll 0.1 N m, yaw 0.5 N m: yaw cannot be met, thrust and roll are exact."""
    u, clipped = _mix(mixer, (5.0, 0.1, 0.0, 0.5))
    assert clipped and mixer.clipped
    ut, tx, ty, tz = mixer.wrench(u)
    assert ut == pytest.approx(5.0, abs=1e-9)
    assert tx == pytest.approx(0.1, abs=1e-9)
    assert ty == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < tz < 0.5  # same sign, reduced
    # and as much of it as the box allows: at least one rotor is at a limit
    assert np.any(np.isclose(u, mixer.lo) | np.isclose(u, mixer.hi))


def test_thrust_is_sacrificed_second(mixer):
    """12 N exceeds the 10 N maximum: roll and pitch stay exact, thrust is clipped, yaw gives way."""
    u, clipped = _mix(mixer, (12.0, 0.1, 0.05, 0.02))
    assert clipped
    ut, tx, ty, tz = mixer.wrench(u)
    assert tx == pytest.approx(0.1, abs=1e-9)
    assert ty == pytest.approx(0.05, abs=1e-9)
    # the collective thrust (equal shares on top of the roll/pitch commands, yaw 0) is raised
    # until the most loaded rotor reaches 2.5 N: the roll/pitch part is +-2 tau_x, +-2 tau_y per rotor
    rp = np.array([2 * 0.05, -2 * 0.1, -2 * 0.05, 2 * 0.1])
    assert ut == pytest.approx(4 * (2.5 - rp.max()), abs=1e-9) and ut < 10.0
    assert u.max() == pytest.approx(2.5)
    assert 0.0 <= tz <= 0.02 + 1e-12  # yaw only from what is left (here nothing in its direction)


def test_thrust_is_raised_to_keep_attitude_authority(mixer):
    """Near-zero thrust with a roll torque: the torque wins and the thrust goes up."""
    u, clipped = _mix(mixer, (0.5, 0.1, 0.0, 0.0))
    assert clipped
    ut, tx, ty, _ = mixer.wrench(u)
    assert tx == pytest.approx(0.1, abs=1e-9) and ty == pytest.approx(0.0, abs=1e-9)
    assert ut == pytest.approx(0.8, abs=1e-9)  # F4 - F2 = 0.4 with F2 >= 0


@pytest.mark.parametrize("tx, ty", [(1.0, 0.5), (-2.0, 0.3), (0.4, -3.0), (5.0, 5.0)])
def test_infeasible_roll_pitch_keeps_its_direction(mixer, tx, ty):
    """|tau| beyond what the rotors can give: (tau_x, tau_y) is scaled, never rotated."""
    u, clipped = _mix(mixer, (5.0, tx, ty, 0.1))
    assert clipped
    _, ax, ay, _ = mixer.wrench(u)
    a = np.hypot(ax, ay) / np.hypot(tx, ty)
    assert 0 < a < 1
    np.testing.assert_allclose([ax, ay], [a * tx, a * ty], atol=1e-9)
    # the scale is the largest possible: some rotor pair is at its limits
    assert np.sum(np.isclose(u, mixer.lo, atol=1e-9) | np.isclose(u, mixer.hi, atol=1e-9)) >= 2


def test_clipped_flag_resets_on_a_feasible_wrench(mixer, paper_airframe):
    _mix(mixer, (20.0, 0.0, 0.0, 0.0))
    assert mixer.clipped and mixer.clip_count == 1
    u, clipped = _mix(mixer, (paper_airframe.weight, 0.0, 0.0, 0.0))
    assert not clipped and not mixer.clipped and mixer.clip_count == 1
    np.testing.assert_allclose(u, paper_airframe.hover_command, atol=1e-12)


def test_saturate_agrees_with_mix_and_is_identity_when_feasible(mixer):
    w = (6.0, 0.05, -0.03, 0.01)
    u, clipped = _mix(mixer, w)
    assert not clipped
    np.testing.assert_allclose(mixer.saturate(*w), u, atol=1e-12)


@pytest.mark.parametrize("name", sorted(bundled_models()))
def test_every_bundled_airframe_mixes_within_its_box(name):
    """Round trip where the least-norm solution is feasible; commands always in [lo, hi];
    roll/pitch direction kept under saturation."""
    p = bundled_models()[name]
    af = airframe_from_model(load_model(p), str(p))
    mx = Mixer(af)
    rng = np.random.default_rng(9)
    out = np.zeros(mx.nu)
    n_exact = 0
    for _ in range(300):
        w = mx.A @ rng.uniform(mx.lo, mx.hi)
        if not mx.mix(*w, out):
            n_exact += 1
            np.testing.assert_allclose(mx.A @ out, w, atol=1e-9 * max(1.0, np.abs(w).max()))
        assert np.all(out >= mx.lo - 1e-12) and np.all(out <= mx.hi + 1e-12)
    assert n_exact > 100
    mag = np.abs(mx.A) @ (mx.hi - mx.lo)  # per-row reach, to build mostly infeasible wrenches
    n_clipped = 0
    for _ in range(100):
        w = rng.uniform(-1, 1, 4) * mag + [af.weight, 0, 0, 0]
        mx.mix(*w, out)
        assert np.all(out >= mx.lo - 1e-12) and np.all(out <= mx.hi + 1e-12)
        _, ax, ay, _ = mx.A @ out
        n_clipped += mx.clipped
        if mx.clipped:
            # never rotated: (ax, ay) is a non-negative multiple of (tx, ty)
            assert abs(ax * w[2] - ay * w[1]) <= 1e-7 * np.hypot(*w[1:3]) ** 2 + 1e-12
            assert ax * w[1] + ay * w[2] >= -1e-12
    assert n_clipped > 50
