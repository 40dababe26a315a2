"""The measurement model as a specification: noise levels, the gyro bias's random walk,
the delay of exactly k ticks, one consistent state, reproducibility from the seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.errors import ConfigError
from quad_mj.plant.sensors import PRESETS, Sensors, SensorsCfg


def _states(n: int, seed: int = 3) -> np.ndarray:
    """n plausible true states (State slot order), consistent Euler rates and quaternion."""
    r = np.random.default_rng(seed)
    st = np.zeros((n, 20))
    st[:, 0] = np.arange(n) * 0.001
    st[:, 1:7] = r.normal(0, 1, (n, 6))
    st[:, 7:9] = r.uniform(-0.5, 0.5, (n, 2))
    st[:, 9] = r.uniform(-3, 3, n)
    st[:, 13:16] = r.normal(0, 1, (n, 3))
    roll, pitch, yaw = st[:, 7], st[:, 8], st[:, 9]
    p, q, rr = st[:, 13], st[:, 14], st[:, 15]
    st[:, 10] = p + (np.sin(roll) * q + np.cos(roll) * rr) * np.tan(pitch)
    st[:, 11] = np.cos(roll) * q - np.sin(roll) * rr
    st[:, 12] = (np.sin(roll) * q + np.cos(roll) * rr) / np.cos(pitch)
    st[:, 16:20] = _quat(roll, pitch, yaw)
    return st


def _quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2),
                              np.cos(yaw / 2), np.sin(yaw / 2))
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy], axis=1)


def test_without_noise_the_controller_sees_the_true_state() -> None:
    st = _states(500)
    out = Sensors(SensorsCfg(), 0.001, np.random.default_rng(0)).measure(st)
    assert np.array_equal(out[:, :10], st[:, :10]) and np.array_equal(out[:, 13:16], st[:, 13:16])
    assert np.allclose(out[:, 10:13], st[:, 10:13], rtol=0, atol=1e-12)
    assert np.allclose(out[:, 16:20], st[:, 16:20], rtol=0, atol=1e-12)


def test_white_noise_has_the_configured_standard_deviations() -> None:
    cfg = SensorsCfg(preset="custom", pos_std=0.01, vel_std=0.03, att_std=0.002, gyro_noise_density=0.001)
    n, dt = 100_000, 0.001
    st = np.zeros((n, 20))
    st[:, 16] = 1.0
    e = Sensors(cfg, dt, np.random.default_rng(5)).measure(st)
    for cols, std in ((slice(1, 4), 0.01), (slice(4, 7), 0.03), (slice(7, 10), 0.002),
                      (slice(13, 16), 0.001 / math.sqrt(dt))):
        x = e[:, cols]
        assert np.abs(x.mean(axis=0)).max() < 4 * std / math.sqrt(n)  # unbiased (4 sigma of the mean)
        assert x.std(axis=0) == pytest.approx([std] * 3, rel=0.02)


def test_the_gyro_bias_walks_with_the_configured_density_from_its_turn_on_value() -> None:
    walk, dt, n = 0.002, 0.002, 50_000
    cfg = SensorsCfg(preset="custom", gyro_bias_walk=walk, gyro_bias_std=0.01)
    st = np.zeros((n, 20))
    st[:, 16] = 1.0
    b = Sensors(cfg, dt, np.random.default_rng(9)).measure(st)[:, 13:16]  # no white noise: the bias itself
    steps = np.diff(b, axis=0)
    assert steps.std(axis=0) == pytest.approx([walk * math.sqrt(dt)] * 3, rel=0.02)
    assert np.abs(steps.mean(axis=0)).max() < 4 * walk * math.sqrt(dt) / math.sqrt(n)
    turn_on = np.concatenate([Sensors(cfg, dt, np.random.default_rng(s)).bias for s in range(1000)])
    assert turn_on.std() == pytest.approx(0.01, rel=0.08)


@pytest.mark.parametrize("k", [1, 2, 5])
def test_the_delay_is_exactly_k_ticks(k: int) -> None:
    st = _states(200)
    out = Sensors(SensorsCfg(delay_ticks=k), 0.001, np.random.default_rng(0)).measure(st)
    assert np.array_equal(out[k:, 1:10], st[:-k, 1:10])
    assert np.array_equal(out[:k, 1:10], np.repeat(st[:1, 1:10], k, axis=0))  # the first measurement held
    assert np.array_equal(out[:, 0], st[:, 0])  # the clock itself is not delayed


def test_a_noisy_measurement_is_one_consistent_state() -> None:
    e = Sensors(SensorsCfg(preset="onboard"), 0.001, np.random.default_rng(1)).measure(_states(300))
    roll, pitch, yaw = e[:, 7], e[:, 8], e[:, 9]
    assert np.all((yaw > -math.pi) & (yaw <= math.pi))
    assert np.allclose(e[:, 16:20], _quat(roll, pitch, yaw), atol=1e-12)
    assert np.allclose(np.linalg.norm(e[:, 16:20], axis=1), 1.0)
    q, r = e[:, 14], e[:, 15]
    assert np.allclose(e[:, 11], np.cos(roll) * q - np.sin(roll) * r)


def test_the_same_seed_gives_the_same_measurements() -> None:
    st = _states(400)
    a = Sensors(SensorsCfg(preset="mocap"), 0.001, np.random.default_rng(4)).measure(st)
    s = Sensors(SensorsCfg(preset="mocap"), 0.001, np.random.default_rng(4))
    b = np.concatenate([s.measure(st[:150]), s.measure(st[150:], tick0=150)])
    c = Sensors(SensorsCfg(preset="mocap"), 0.001, np.random.default_rng(5)).measure(st)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_presets_are_the_documented_levels() -> None:
    assert SensorsCfg(preset="mocap").levels() == PRESETS["mocap"]
    assert PRESETS["onboard"]["pos_std"] > 10 * PRESETS["mocap"]["pos_std"]
    assert not SensorsCfg().enabled and SensorsCfg(delay_ticks=2).enabled and SensorsCfg(preset="mocap").enabled


@pytest.mark.parametrize(("cfg", "match"), [
    (SensorsCfg(preset="gps"), "sensors.preset: must be none, mocap, onboard or custom"),
    (SensorsCfg(preset="custom", pos_std=-1.0), "sensors.pos_std: must be finite and >= 0"),
    (SensorsCfg(preset="custom", vel_std=math.nan), "sensors.vel_std: must be finite"),
    (SensorsCfg(preset="mocap", pos_std=0.1), "sensors.pos_std: is set, but preset 'mocap' fixes it"),
    (SensorsCfg(delay_ticks=-1), "sensors.delay_ticks: must be in 0..1000"),
])
def test_bad_sensor_settings_are_refused_by_key(cfg: SensorsCfg, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        cfg.validate("sensors")


# ---------------------------------------------------------------------------- the runner's kernels
def test_the_lane_kernel_gives_the_bits_of_the_separate_arrays_one() -> None:
    """sense_lane on one lane block (levels | bias | ring, at an offset inside a bigger workspace,
    noise rows of a per-chunk array) equals sense_tick on arrays of their own, bit for bit."""
    from quad_mj.plant.sensors import NP, sense_lane, sense_tick

    cfg = SensorsCfg(preset="onboard", delay_ticks=3)
    n = 400
    st = _states(n).reshape(-1)
    a = Sensors(cfg, 0.002, np.random.default_rng(9))
    b = Sensors(cfg, 0.002, np.random.default_rng(9))
    noise = a.draw(n)
    W = np.full(50 + b.block_size + 20, np.nan)  # the block sits at offset 50 of a lane workspace
    b.fill_block(W, 50)
    assert np.array_equal(W[50 + NP : 50 + NP + 3], b.bias) and not np.isnan(W[50 : 50 + b.block_size]).any()
    out_a, out_b = np.zeros(n * 20), np.zeros(n * 20 + 7)
    for k in range(n):
        sense_tick(st, 20 * k, a.P, a.bias, noise, 15 * k, a.ring, k, out_a, 20 * k)
        sense_lane(st, 20 * k, W, 50, noise, 15 * k, k, out_b, 7 + 20 * k)
    assert np.array_equal(out_a, out_b[7:])
    assert np.array_equal(a.bias, W[50 + NP : 50 + NP + 3])  # the bias walked the same way in the block
    assert np.isnan(W[:50]).all() and np.isnan(W[50 + b.block_size :]).all()  # nothing outside the block


@pytest.mark.parametrize("k", [0, 1, 4])
@pytest.mark.parametrize("width", [1, 7])
def test_delay_line_is_exactly_k_ticks(k: int, width: int) -> None:
    from quad_mj.plant.sensors import delay_line

    n = 30
    x = np.random.default_rng(k + width).normal(size=(n, width)).reshape(-1)
    ring = np.zeros(3 + (k + 1) * width)
    out = np.zeros(n * width)
    for t in range(n):
        delay_line(x, t * width, ring, 3, k + 1, width, k, t, out, t * width)
    X, Y = x.reshape(n, width), out.reshape(n, width)
    assert np.array_equal(Y[k:], X[: n - k])
    assert np.array_equal(Y[:k], np.repeat(X[:1], k, axis=0))  # before k ticks: the first value
    assert np.array_equal(ring[:3], np.zeros(3))
