"""One lane's effects (wind rows, drag, sensors) as the closed loop will call them: the block and the
chunk rows reproduce the stand-alone models bit for bit, whatever the chunking, from sim.seed; the
kernels do nothing when an effect is off; sensing keeps the true state for the log."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quad_mj.config import load_config
from quad_mj.paths import resolve_model
from quad_mj.plant.drag import DragCfg, drag_loads, drag_params
from quad_mj.plant.sensors import Sensors, sense_tick
from quad_mj.plant.wind import Wind
from quad_mj.sim.effects import (
    NOISE_PER_TICK,
    TRUE,
    Effects,
    disable_native_fluid,
    effects_loads,
    effects_sense,
    effects_unsense,
    uses_native_fluid,
)
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model


def _setup(overrides: list[str], model: str = "paper_quad"):
    cfg = load_config(overrides=[f"model.path={model}", *overrides])
    m = load_model(resolve_model(model))
    af = airframe_from_model(m)
    return cfg, m, af, Effects(cfg, m, af.body_id)


ALL = ["wind.speed=4", "wind.turbulence=moderate", "wind.gusts[0].amplitude=3", "drag.body=true", "drag.rotor=true",
       "sensors.preset=onboard", "sensors.delay_ticks=2", "sim.control_hz=500", "sim.seed=42"]


def test_everything_off_is_disabled_and_the_kernels_do_nothing():
    cfg, m, af, fx = _setup([])
    assert not fx.enabled and not fx.sensing and fx.wind is None
    d = mujoco.MjData(m)
    d.qvel[:3] = (5.0, 1.0, 0.0)
    xf = np.arange(6.0)
    effects_loads(d.qvel, 0, d.xmat.reshape(-1), 9, np.array([3.0, 0.0, 0.0]), 0, d.actuator_force, 0, fx.block, 0,
               xf, 0)
    SW = np.arange(20.0)
    effects_sense(SW, 0, fx.block, 0, np.ones(15), 0, 0)
    effects_unsense(SW, 0, fx.block, 0)
    assert np.array_equal(xf, np.arange(6.0)) and np.array_equal(SW, np.arange(20.0))


@pytest.mark.parametrize("chunks", [[1000], [1, 999], [7, 300, 693]])
def test_wind_rows_and_noise_are_the_seeded_models_whatever_the_chunks(chunks):
    cfg, m, af, fx = _setup(ALL)
    ws, ss = np.random.SeedSequence(42).spawn(2)
    wind = Wind(cfg.wind, 0.001, np.random.default_rng(ws)).sample(1000)
    sens = Sensors(cfg.sensors, 0.002, np.random.default_rng(ss))
    ref_noise = sens.draw(500)
    rows, noise, k = [], [], 0
    for c in chunks:
        fx.prepare(k, k + c)
        rows.append(fx.wind_rows.reshape(-1, 3))
        noise.append(fx.noise)
        k += c
    assert np.array_equal(np.concatenate(rows), wind)
    assert np.array_equal(np.concatenate(noise), ref_noise)  # 500 ticks at 500 Hz: one every 2 steps
    assert sum(n.size for n in noise) == 500 * NOISE_PER_TICK
    fx.reset()
    fx.prepare(0, 1000)
    assert np.array_equal(fx.wind_rows.reshape(-1, 3), wind)  # reset: the same seed's draws again


def test_sensor_noise_does_not_change_the_wind():
    a = _setup(["wind.speed=4", "wind.turbulence=light", "drag.rotor=true"])[3]
    b = _setup(["wind.speed=4", "wind.turbulence=light", "drag.rotor=true", "sensors.preset=mocap"])[3]
    c = _setup(["wind.speed=4", "wind.turbulence=light", "drag.rotor=true", "sim.seed=1"])[3]
    for fx in (a, b, c):
        fx.prepare(0, 2000)
    assert np.array_equal(a.wind_rows, b.wind_rows) and not np.array_equal(a.wind_rows, c.wind_rows)


def test_lane_loads_is_drag_loads_with_the_lanes_parameters():
    cfg, m, af, fx = _setup(ALL, "x250")
    d = mujoco.MjData(m)
    d.qpos[3:7] = (0.9, 0.1, 0.2, -0.1)
    d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
    d.qvel[:6] = (2.0, -1.0, 0.3, 0.5, -0.2, 0.9)
    d.ctrl[:] = af.hover_command
    mujoco.mj_step(m, d)
    fx.prepare(0, 10)
    E = np.concatenate([np.full(5, np.nan), fx.block])  # the block at an offset of a bigger workspace
    xa = np.full(6, 0.5)
    effects_loads(d.qvel, 0, d.xmat.reshape(-1), 9, fx.wind_rows, 3 * 4, d.actuator_force, 0, E, 5, xa, 0)
    xb = np.full(6, 0.5)
    drag_loads(d.qvel, 0, d.xmat.reshape(-1), 9, fx.wind_rows, 3 * 4, d.actuator_force, 0,
               drag_params(m, af.body_id, DragCfg(body=True, rotor=True)), 0, np.zeros(6), 0, xb, 0)
    assert np.array_equal(xa, xb) and not np.allclose(xa, 0.5)


def test_sense_then_unsense_gives_the_controller_the_measurement_and_the_log_the_truth():
    cfg, m, af, fx = _setup(ALL)
    ref = Sensors(cfg.sensors, 0.002, np.random.default_rng(np.random.SeedSequence(42).spawn(2)[1]))
    fx.prepare(0, 40)  # 20 ticks
    rng = np.random.default_rng(3)
    SW = np.zeros(30)
    for tick in range(20):
        true = np.zeros(20)
        true[0] = 0.002 * tick
        true[1:7] = rng.normal(size=6)
        true[16] = 1.0
        SW[4:24] = true
        effects_sense(SW, 4, fx.block, 0, fx.noise, NOISE_PER_TICK * tick, tick)
        seen = np.zeros(20)
        sense_tick(true, 0, ref.P, ref.bias, fx.noise, NOISE_PER_TICK * tick, ref.ring, tick, seen, 0)
        assert np.array_equal(SW[4:24], seen)  # what the controller reads
        assert np.array_equal(fx.block[TRUE : TRUE + 20], true)
        effects_unsense(SW, 4, fx.block, 0)
        assert np.array_equal(SW[4:24], true)  # what the log and the checks read
    assert np.array_equal(SW[:4], np.zeros(4)) and np.array_equal(SW[24:], np.zeros(6))


def test_native_fluid_of_the_x2_is_detected_and_can_be_switched_off():
    m = load_model(resolve_model("x2"))
    assert uses_native_fluid(m) and not uses_native_fluid(load_model(resolve_model("paper_quad")))
    disable_native_fluid(m)
    assert not uses_native_fluid(m) and not m.opt.wind.any()
