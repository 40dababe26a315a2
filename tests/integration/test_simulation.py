"""The closed loop: one controller update per control tick (also under RK4, where MuJoCo
calls mjcb_control four times per step), zero-order hold between ticks, a callback that
never outlives a step, determinism, divergence handling, the log's layout, and a hot
loop that allocates nothing."""

from __future__ import annotations

import gc
import math
import os
import re
import subprocess
import sys
import tracemalloc

import mujoco
import numpy as np
import pytest
from conftest import PAPER_MASS, HoldController, quad_mjcf, quat_zyx

import quad_mj.sim.runner as runner
from quad_mj.config import load_config
from quad_mj.controllers.gftsm import GFTSM
from quad_mj.controllers.gftsm_rbf import GFTSMRBF
from quad_mj.errors import ConfigError, DivergenceError
from quad_mj.sim.simulation import Simulation

RATES = ["sim.duration=0.1", "sim.physics_hz=1000", "sim.control_hz=250"]


def _counting(ctrl):
    """Wrap ctrl.update on the instance; returns the list whose length counts the calls."""
    calls = []
    orig = ctrl.update

    def update(t, state, ref):
        calls.append(t)
        orig(t, state, ref)

    ctrl.update = update
    return calls


def _airframe_and_dt(cfg):
    probe = Simulation(cfg)
    return probe.airframe, probe.dt_control


@pytest.fixture
def count_callbacks(monkeypatch):
    """Counts every mjcb_control call (and the ctrl it leaves) by wrapping what step() installs."""
    rec = {"calls": 0, "ctrl": [], "xfrc": []}
    orig = runner.control_callback

    def wrapped(fn, *rest):
        def cb(m, d):
            fn(m, d)
            rec["calls"] += 1
            rec["ctrl"].append(d.ctrl.copy())
            rec["xfrc"].append(d.xfrc_applied.copy())

        return orig(cb, *rest)

    monkeypatch.setattr(runner, "control_callback", wrapped)
    return rec


# ---------------------------------------------------------------------------- control ticks
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_controller_updates_once_per_control_tick(integrator, count_callbacks):
    """physics 1000 Hz, control 250 Hz, 0.1 s: 100 steps, 25 updates; 1 or 4 callbacks per step."""
    cfg = load_config(overrides=[*RATES, f"sim.integrator={integrator}"])
    af, dt = _airframe_and_dt(cfg)
    assert dt == pytest.approx(0.004)
    ctrl = GFTSMRBF(af, cfg.controller, dt)
    calls = _counting(ctrl)
    sim = Simulation(cfg, controller=ctrl)
    count_callbacks["calls"] = 0
    log = sim.run()
    assert sim.step_index == 100 and log["status"] == "completed"
    assert len(calls) == 25
    np.testing.assert_allclose(calls, np.arange(25) * 0.004, atol=1e-12)  # at the tick times
    assert count_callbacks["calls"] == (4 if integrator == "rk4" else 1) * 100
    assert len(log["t"]) == 25


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_output_is_held_between_ticks(integrator, count_callbacks):
    cfg = load_config(overrides=[*RATES, f"sim.integrator={integrator}"])
    sim = Simulation(cfg)
    count_callbacks["calls"] = 0
    after = []
    while not sim.done:
        sim.step(1)
        after.append(sim.data.ctrl.copy())
    after = np.array(after)
    changed = [k for k in range(1, len(after)) if not np.array_equal(after[k], after[k - 1])]
    assert changed and all(k % 4 == 0 for k in changed), changed
    assert len(changed) >= 20  # the controller really acts at every tick
    # within one RK4 step the four forward passes see the same ctrl and the same loads
    per = 4 if integrator == "rk4" else 1
    ctrl = np.array(count_callbacks["ctrl"]).reshape(100, per, -1)
    xfrc = np.array(count_callbacks["xfrc"]).reshape(100, per, -1)
    assert np.all(ctrl == ctrl[:, :1]) and np.all(xfrc == xfrc[:, :1])


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_compiled_and_interpreted_paths_agree(integrator):
    """The fused kernel (built-in controller) and the Python update path give the same numbers."""
    cfg = load_config(overrides=["sim.duration=0.3", "sim.control_hz=250", f"sim.integrator={integrator}"])
    lean = Simulation(cfg).run()
    af, dt = _airframe_and_dt(cfg)
    ctrl = GFTSMRBF(af, cfg.controller, dt)
    calls = _counting(ctrl)
    interp = Simulation(cfg, controller=ctrl).run()
    assert len(calls) == 75
    for k, v in lean.items():
        if isinstance(v, np.ndarray) and v.dtype.kind == "f":
            np.testing.assert_array_equal(v, interp[k], err_msg=k)


_NO_JIT_RUN = """
import sys
import numpy as np
from quad_mj.config import load_config
from quad_mj.sim.simulation import Simulation
log = Simulation(load_config(overrides=sys.argv[2:])).run()
np.savez(sys.argv[1], **{k: v for k, v in log.items() if isinstance(v, np.ndarray) and v.dtype.kind == "f"})
"""


@pytest.mark.parametrize("controller", ["gftsm_rbf", "gftsm"])
def test_compiled_kernels_agree_with_plain_python(controller, tmp_path):
    """quad_mj.jit: QUAD_MJ_NO_JIT=1 runs the same functions uncompiled; the numbers must agree
    (this also catches stale on-disk kernel caches)."""
    overrides = ["sim.duration=0.3", "events.mass_drop.time=0.15", f"controller.name={controller}"]
    out = tmp_path / "nojit.npz"
    env = {**os.environ, "QUAD_MJ_NO_JIT": "1"}
    subprocess.run([sys.executable, "-c", _NO_JIT_RUN, str(out), *overrides], check=True, env=env, cwd=tmp_path,
                   timeout=120)
    ref = np.load(out)
    log = Simulation(load_config(overrides=overrides)).run()
    assert log["status"] == "completed"
    for k in ref.files:
        np.testing.assert_allclose(log[k], ref[k], rtol=1e-9, atol=1e-12, err_msg=k)


def test_a_subclass_overriding_update_is_called():
    cfg = load_config(overrides=["sim.duration=0.1"])
    af, dt = _airframe_and_dt(cfg)

    class Halved(GFTSMRBF):
        calls = 0

        def update(self, t, state, ref):
            Halved.calls += 1
            super().update(t, state, ref)

    Simulation(cfg, controller=Halved(af, cfg.controller, dt)).run()
    assert Halved.calls == 100


def test_control_rate_must_divide_the_physics_rate():
    with pytest.raises(ConfigError, match=r"sim\.control_hz: must be an integer divisor of sim\.physics_hz"):
        load_config(overrides=["sim.physics_hz=1000", "sim.control_hz=300"])
    with pytest.raises(ConfigError, match=r"sim\.control_hz"):
        load_config(overrides=["sim.physics_hz=1000", "sim.control_hz=2000"])
    assert load_config(overrides=["sim.control_hz=500"]).sim.substeps == 2


# ---------------------------------------------------------------------------- the global callback
def test_callback_is_removed_after_step():
    sim = Simulation(load_config(overrides=RATES))
    sim.step(10)
    assert mujoco.get_mjcb_control() is None
    sim.run()
    assert mujoco.get_mjcb_control() is None


def test_callback_is_removed_when_the_controller_raises():
    cfg = load_config(overrides=RATES)
    af, dt = _airframe_and_dt(cfg)
    ctrl = GFTSM(af, cfg.controller, dt)

    def boom(t, state, ref):
        raise RuntimeError("controller exploded")

    ctrl.update = boom
    sim = Simulation(cfg, controller=ctrl)
    with pytest.raises(RuntimeError, match="controller exploded"):
        sim.step(10)
    assert mujoco.get_mjcb_control() is None


def test_a_previous_callback_is_restored():
    def mine(m, d):
        pass

    sim = Simulation(load_config(overrides=RATES))
    mujoco.set_mjcb_control(mine)
    try:
        sim.step(5)
        assert mujoco.get_mjcb_control() is mine
    finally:
        mujoco.set_mjcb_control(None)


# ---------------------------------------------------------------------------- determinism
def _assert_logs_equal(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert np.array_equal(a[k], b[k]), k
        else:
            assert a[k] == b[k], k


def test_same_config_gives_bit_identical_logs():
    cfg = load_config(overrides=["sim.duration=0.5", "events.mass_drop.time=0.25"])
    a, b = Simulation(cfg).run(), Simulation(cfg).run()
    assert len(a["t"]) == 500
    _assert_logs_equal(a, b)


def test_chunking_does_not_matter():
    cfg = load_config(overrides=["sim.duration=0.4", "sim.control_hz=500", "events.mass_drop.time=0.2"])
    whole = Simulation(cfg).run()
    one = Simulation(cfg)
    while not one.done:
        one.step(1)
    _assert_logs_equal(whole, one.log())
    odd = Simulation(cfg)
    while not odd.done:
        odd.step(7)
    _assert_logs_equal(whole, odd.log())
    assert whole["status"] == "completed"


def test_reset_replays_the_same_run():
    cfg = load_config(overrides=["sim.duration=0.3", "events.mass_drop.time=0.1"])
    sim = Simulation(cfg)
    first = sim.run()
    sim.reset()
    assert sim.step_index == 0 and sim.n_logged == 0 and sim.status == "running"
    _assert_logs_equal(first, sim.run())


# ---------------------------------------------------------------------------- divergence
def test_leaving_the_box_stops_the_run_with_a_named_time_and_quantity():
    """A 5 cm box in x on the helix (x_d = sin(0.5 t)): out at about 0.2 s."""
    cfg = load_config(overrides=["sim.duration=2", "sim.box_max=[0.05, 50, 50]"])
    sim = Simulation(cfg)
    with pytest.raises(DivergenceError) as ei:
        sim.step(sim.n_steps)
    err = ei.value
    assert re.fullmatch(r"diverged at t=\d+\.\d{4} s: position \(0\.05\d*, .*\) m left the box "
                        r"\[-inf, 0\.05\] x \[-inf, 50\] x \[-inf, 50\] \(the log ends at t=\d+\.\d{4} s\)",
                        sim.status), sim.status
    assert str(err) == sim.status
    assert 0.1 < err.time < 0.4
    assert f"t={err.time:.4f} s" in sim.status
    log = sim.log()
    assert log["status"] == sim.status
    assert len(log["t"]) > 0 and log["t"][-1] < err.time <= log["t"][-1] + 0.001 + 1e-12
    assert np.all(log["pos"][:, 0] < 0.05)  # the log stops before the excursion
    assert sim.done and mujoco.get_mjcb_control() is None
    # run() swallows it and returns the log kept so far
    log2 = Simulation(cfg).run()
    assert log2["status"] == sim.status
    np.testing.assert_array_equal(log2["t"], log["t"])


def test_non_finite_controller_output_stops_the_run():
    cfg = load_config(overrides=["sim.duration=0.2"])
    af, dt = _airframe_and_dt(cfg)
    ctrl = HoldController(af, cfg.controller, dt)
    sim = Simulation(cfg, controller=ctrl)
    sim.step(50)
    ctrl.nan = True
    with pytest.raises(DivergenceError, match=r"diverged at t=0\.0500 s: controller output is not finite"):
        sim.step(50)
    assert sim.status.startswith("diverged at t=0.0500 s: controller output is not finite (U_t=nan")
    assert len(sim.log()["t"]) == 50
    np.testing.assert_array_equal(sim.data.ctrl, 0.0)  # motors cut


def test_non_finite_state_stops_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo would append its warning to ./MUJOCO_LOG.TXT
    sim = Simulation(load_config(overrides=["sim.duration=0.2"]))
    sim.step(20)
    sim.data.qvel[0] = math.nan
    with pytest.raises(DivergenceError, match=r"diverged at t=0\.0200 s: MuJoCo: Nan, Inf or huge value in QVEL"):
        sim.step(20)
    assert sim.status.startswith("diverged")
    assert np.all(np.isfinite(sim.log()["pos"]))
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


# ---------------------------------------------------------------------------- the log
def test_log_layout_and_units():
    """7.5 s of the paper scenario: every documented array, shape and unit, and the drop at 7 s."""
    cfg = load_config(overrides=["sim.duration=7.5"])
    sim = Simulation(cfg)
    log = sim.run()
    n = 7500
    assert log["status"] == "completed" and log["controller"] == "gftsm_rbf"
    assert log["t"].shape == (n,) and log["mass"].shape == (n,)
    for k in ("pos", "vel", "pos_ref", "vel_ref", "att", "att_ref", "omega"):
        assert log[k].shape == (n, 3), k
    assert log["thrust"].shape == (n, 4) and log["wrench"].shape == (n, 4)
    assert log["ctrl_range"].shape == (4, 2) and list(log["actuator_names"]) == ["rotor1", "rotor2", "rotor3", "rotor4"]
    np.testing.assert_allclose(log["t"], np.arange(n) * 0.001, atol=1e-12)  # s
    t = log["t"]
    # the project's helix (errata), m and m/s
    np.testing.assert_allclose(log["pos_ref"], np.column_stack([np.sin(0.5 * t), 1 - np.cos(0.5 * t), 0.1 * t]),
                               atol=1e-12)
    np.testing.assert_allclose(log["vel_ref"], np.column_stack([0.5 * np.cos(0.5 * t), 0.5 * np.sin(0.5 * t),
                                                                np.full(n, 0.1)]), atol=1e-12)
    np.testing.assert_allclose(log["att_ref"][:, 2], 0.5 * np.sin(0.5 * t), atol=1e-12)  # psi_d, rad
    np.testing.assert_array_equal(log["pos"][0], [0.0, 0.0, 0.0])
    assert np.abs(log["pos"] - log["pos_ref"]).max() < 0.5  # it flies the helix (m, not mm)
    # thrust: actuator commands in N, inside the ctrlrange; wrench[:, 0] the commanded U_t in N
    np.testing.assert_array_equal(log["ctrl_range"], [[0.0, 2.5]] * 4)
    assert log["thrust"].min() >= 0.0 and log["thrust"].max() <= 2.5
    assert np.median(log["wrench"][:, 0]) == pytest.approx(PAPER_MASS * 9.81, rel=0.1)
    inside = np.all((log["thrust"] > 1e-6) & (log["thrust"] < 2.5 - 1e-6), axis=1)
    assert inside.mean() > 0.9
    np.testing.assert_allclose(log["thrust"][inside] @ sim.airframe.alloc.T, log["wrench"][inside], atol=1e-9)
    # the mass drop at 7 s
    assert np.all(log["mass"][t < 7.0 - 1e-9] == PAPER_MASS)
    np.testing.assert_allclose(log["mass"][t >= 7.0 - 1e-9], 0.7 * PAPER_MASS, rtol=1e-12)
    assert np.sum(t >= 7.0 - 1e-9) == 500


def test_log_every_thins_the_log():
    log = Simulation(load_config(overrides=["sim.duration=0.2", "sim.log_every=4"])).run()
    np.testing.assert_allclose(log["t"], np.arange(50) * 0.004, atol=1e-12)


def test_hot_loop_allocates_nothing_that_persists():
    sim = Simulation(load_config(overrides=["sim.duration=5"]))
    sim.step(100)  # compilation, caches
    tracemalloc.start()
    try:
        sim.step(2000)  # warm-up under tracing: per-chunk buffers (the sampled reference) are replaced, not added
        gc.collect()
        before = tracemalloc.get_traced_memory()[0]
        sim.step(2000)
        gc.collect()
        growth = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert growth < 10_000, f"{growth} bytes retained over 2000 steps"


# ---------------------------------------------------------------------------- what the controller sees
class _Recorder(HoldController):
    def update(self, t, state, ref) -> None:
        super().update(t, state, ref)
        self.seen = {k: getattr(state, k) for k in state.__slots__}
        self.seen_ref = {k: getattr(ref, k) for k in ref.__slots__}


def test_controller_sees_com_state_zyx_euler_angles_and_euler_rates(tmp_path):
    """types.State: CoM position/velocity (world), ZYX angles, Euler rates = W(phi, theta) omega_body."""
    xml = quad_mjcf().replace('<inertial pos="0 0 0"', '<inertial pos="0.05 -0.02 0.03"')
    path = tmp_path / "offset.xml"
    path.write_text(xml)
    cfg = load_config(overrides=["sim.duration=1", f"model.path={path}", "disturbance.enabled=false"])
    af, dt = _airframe_and_dt(cfg)
    ctrl = _Recorder(af, cfg.controller, dt)
    sim = Simulation(cfg, controller=ctrl)
    sim.step(10)
    roll, pitch, yaw = 0.3, -0.2, 2.5
    omega = np.array([0.5, -0.4, 0.7])
    b = af.body_id
    sim.data.qpos[:7] = (0.3, -0.1, 2.0, *quat_zyx(roll, pitch, yaw))
    sim.data.qvel[:] = (0.1, 0.2, 0.3, *omega)
    t = sim.data.time
    sim.step(1)  # the callback saw the state set above (xipos etc. are still from that forward pass)
    s = ctrl.seen
    assert s["t"] == pytest.approx(t)
    np.testing.assert_allclose([s["x"], s["y"], s["z"]], sim.data.xipos[b], atol=1e-12)
    v = np.zeros(6)
    mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_BODY, b, v, 0)
    np.testing.assert_allclose([s["vx"], s["vy"], s["vz"]], v[3:], atol=1e-12)
    np.testing.assert_allclose([s["roll"], s["pitch"], s["yaw"]], [roll, pitch, yaw], atol=1e-12)
    np.testing.assert_allclose([s["p"], s["q"], s["r"]], omega, atol=1e-15)
    sr, cr, tp, cp = math.sin(roll), math.cos(roll), math.tan(pitch), math.cos(pitch)
    W = np.array([[1, sr * tp, cr * tp], [0, cr, -sr], [0, sr / cp, cr / cp]])
    np.testing.assert_allclose([s["droll"], s["dpitch"], s["dyaw"]], W @ omega, atol=1e-12)
    np.testing.assert_allclose([s["qw"], s["qx"], s["qy"], s["qz"]], quat_zyx(roll, pitch, yaw), atol=1e-15)
    # and the reference sample of that tick is the helix at t
    r = ctrl.seen_ref
    np.testing.assert_allclose([r["x"], r["y"], r["z"]], [math.sin(0.5 * t), 1 - math.cos(0.5 * t), 0.1 * t],
                               atol=1e-12)


def test_log_rows_are_the_logs_samples_without_a_copy():
    sim = Simulation(load_config(overrides=["sim.duration=0.2"]))
    sim.step(150)
    full = sim.log()
    part = sim.log_rows(slice(10, 20))
    assert set(part) == {"t", "pos", "vel", "pos_ref", "vel_ref", "att", "att_ref", "omega", "wrench", "thrust",
                         "thrust_applied", "mass"}
    for k, v in part.items():
        assert np.array_equal(v, full[k][10:20]), k
    assert np.shares_memory(part["pos"], sim._buf)  # noqa: SLF001  (a view: no copy of the log)
    assert sim.log_rows(slice(0, 1000), ("t",))["t"].shape == (sim.n_logged,)  # never past what is logged
