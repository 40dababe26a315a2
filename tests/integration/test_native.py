"""The native control callback (quad_mj.sim.native): the same numbers as a Python callback,
solo and from two threads at once, errors recorded instead of raised, the registry's
refusals, the on-disk cache, and mujoco.rollout driving it."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import cold_steps_cache

from quad_mj.config import load_config
from quad_mj.errors import DivergenceError
from quad_mj.jit import JIT, njit
from quad_mj.paths import resolve_model
from quad_mj.sim import native
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.runner import Runner
from quad_mj.sim.simulation import Simulation

pytestmark = pytest.mark.skipif(not JIT, reason="the native callback needs numba")

N_LOG = 64


@njit
def toy_step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):  # noqa: ANN001, ANN201
    """Every lane v = (qpos adr, qvel adr, body, first actuator, nu): a PD hover on z from
    X = [hover, kp, kd, z_ref, force amplitude] plus a roll term from xmat, a sinusoidal
    side force in xfrc, one log row per call in W (z, afrc, xmat zz, t); clock[0] counts calls.
    clock[1] != 0 makes it divide by clock[2] (an integer division by zero raises)."""
    k = clock[0]
    clock[0] = k + 1
    if clock[1] != 0:
        clock[3] = k // clock[2]
    t = k * dt
    for v in range(lanes.shape[0]):
        qa, va, b, ca, nu = lanes[v, 0], lanes[v, 1], lanes[v, 2], lanes[v, 3], lanes[v, 4]
        z, vz = qpos[qa + 2], qvel[va + 2]
        u = X[0] + X[1] * (X[3] - z) - X[2] * vz + 0.01 * xmat[9 * b + 7]
        for i in range(nu):
            ctrl[ca + i] = u
        xfrc[6 * b] = X[4] * math.sin(7.0 * t)
        row = (k % N_LOG) * 4 * lanes.shape[0] + 4 * v
        W[row], W[row + 1], W[row + 2], W[row + 3] = z, afrc[ca], xmat[9 * b + 8], t


@njit
def other_step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):  # noqa: ANN001, ANN201
    """Counts calls in clock[0] and nothing else."""
    clock[0] += 1


@njit
def bad_step(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):  # noqa: ANN001, ANN201
    """Treats lanes as 1-D: does not compile for the fixed signature."""
    clock[0] = lanes[0] + qpos.foo


@pytest.fixture(scope="module")
def cb() -> native.NativeCallback:
    return native.NativeCallback(toy_step)


@pytest.fixture(scope="module")
def model(paper_xml: Path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(paper_xml))


def _arrays(m: mujoco.MjModel, z_ref: float = 1.2, amp: float = 0.05) -> tuple[np.ndarray, ...]:
    lanes = np.array([[0, 0, 1, 0, m.nu]], dtype=np.int64)
    W = np.zeros(N_LOG * 4)
    X = np.array([1.14777, 2.0, 0.8, z_ref, amp])
    clock = np.zeros(4, dtype=np.int64)
    return lanes, W, X, clock


def _fresh(m: mujoco.MjModel) -> mujoco.MjData:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    return d


def _result(d: mujoco.MjData, arrays: tuple[np.ndarray, ...]) -> list[np.ndarray]:
    return [d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), d.xfrc_applied.copy(), d.actuator_force.copy(),
            *(a.copy() for a in arrays)]


def _python_run(cb: native.NativeCallback, m: mujoco.MjModel, n: int, **kw: float) -> list[np.ndarray]:
    d, arrays = _fresh(m), _arrays(m, **kw)
    with cb.register(m, d, *arrays) as reg:
        mujoco.set_mjcb_control(cb.python_callback(reg))
        try:
            mujoco.mj_step(m, d, n)
        finally:
            mujoco.set_mjcb_control(None)
    return _result(d, arrays)


def _same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes() for x, y in zip(a, b))


def test_offsets_are_found_and_hold_for_other_models(model: mujoco.MjModel) -> None:
    off = native.struct_offsets()
    assert set(off) == {"qpos", "qvel", "xmat", "xfrc_applied", "ctrl", "actuator_force", "timestep"}
    assert len(set(off.values())) == len(off)
    d = mujoco.MjData(model)
    for f in ("qpos", "qvel", "xmat", "xfrc_applied", "ctrl", "actuator_force"):
        word = np.frombuffer(native.ctypes.string_at(d._address + off[f], 8), dtype=np.int64)[0]
        assert word == getattr(d, f).ctypes.data, f


def test_native_equals_python_callback_bit_for_bit(cb: native.NativeCallback, model: mujoco.MjModel) -> None:
    n = 500
    ref = _python_run(cb, model, n)
    d, arrays = _fresh(model), _arrays(model)
    with cb.register(model, d, *arrays) as reg, cb.installed():
        mujoco.mj_step(model, d, n)
        assert reg.code() == native.OK and reg.calls() == n
    got = _result(d, arrays)
    assert got[-1][0] == n  # the step ran once per physics step
    assert abs(got[0][2] - 1.0) > 1e-4 and np.any(got[3] != 0)  # it moved the vehicle and pushed it
    assert _same(got, ref)


def test_two_threads_at_once_give_each_data_its_own_solo_result(cb: native.NativeCallback,
                                                                model: mujoco.MjModel) -> None:
    n = 3000
    kws = [{"z_ref": 1.3, "amp": 0.02}, {"z_ref": 0.7, "amp": 0.08}]
    refs = [_python_run(cb, model, n, **kw) for kw in kws]
    datas = [_fresh(model) for _ in kws]
    arrays = [_arrays(model, **kw) for kw in kws]
    regs = [cb.register(model, d, *a) for d, a in zip(datas, arrays)]
    try:
        with cb.installed(), ThreadPoolExecutor(2) as pool:
            list(pool.map(lambda d: mujoco.mj_step(model, d, n), datas))
        assert [r.code() for r in regs] == [native.OK, native.OK]
    finally:
        for r in regs:
            r.close()
    for d, a, ref in zip(datas, arrays, refs):
        assert _same(_result(d, a), ref)
    assert not np.array_equal(refs[0][0], refs[1][0])  # the two runs differ, so a mix-up would show


def test_mj_step_with_the_native_callback_releases_the_gil(cb: native.NativeCallback,
                                                           model: mujoco.MjModel) -> None:
    """While one thread is inside a long mj_step(m, d, n) with the native callback, Python
    code keeps running in the main thread (it could not if the call held the GIL)."""
    d, arrays = _fresh(model), _arrays(model)
    n = 100_000
    with cb.register(model, d, *arrays) as reg, cb.installed(), ThreadPoolExecutor(1) as pool:
        fut = pool.submit(mujoco.mj_step, model, d, n)
        seen = set()
        while not fut.done():
            seen.add(reg.calls())  # Python running here while the other thread steps
        fut.result()
        assert reg.calls() == n
    assert any(0 < c < n for c in seen), "the main thread never ran while mj_step was running"
    assert arrays[3][0] == n


def test_registering_and_closing_while_another_thread_steps(cb: native.NativeCallback,
                                                            model: mujoco.MjModel) -> None:
    """One thread steps its MjData in many short stretches while the main thread registers
    and closes others, and steps them: the stepping thread's run is its solo run, and no
    call is lost or misrouted."""
    n, stretch = 3000, 10
    ref = _python_run(cb, model, n)
    native.reset_misses()
    d, arrays = _fresh(model), _arrays(model)
    reg = cb.register(model, d, *arrays)

    def fly() -> None:
        for _ in range(n // stretch):
            mujoco.mj_step(model, d, stretch)

    try:
        with cb.installed(), ThreadPoolExecutor(1) as pool:
            fut = pool.submit(fly)
            churned = 0
            while not fut.done() or churned < 20:
                e = _fresh(model)
                a = _arrays(model)
                with cb.register(model, e, *a):
                    mujoco.mj_step(model, e, 3)
                assert a[3][0] == 3
                churned += 1
            fut.result()
        assert reg.code() == native.OK and reg.calls() == n
    finally:
        reg.close()
    assert native.misses()[0] == 0
    assert _same(_result(d, arrays), ref)


def test_a_raising_step_is_recorded_and_mujoco_keeps_stepping(cb: native.NativeCallback,
                                                              model: mujoco.MjModel) -> None:
    d = _fresh(model)
    lanes, W, X, clock = _arrays(model)
    clock[1] = 1  # divide by clock[2] = 0
    with cb.register(model, d, lanes, W, X, clock) as reg, cb.installed():
        mujoco.mj_step(model, d, 10)
        assert reg.code() == native.STEP_RAISED
        assert clock[0] == 1  # the step ran once, then was held
        assert reg.calls() == 10 and d.time == pytest.approx(10 * model.opt.timestep)
        with pytest.raises(native.NativeError, match="raised an exception"):
            reg.check()
        clock[1] = 0
        reg.clear()
        mujoco.mj_step(model, d, 5)
        assert reg.code() == native.OK and clock[0] == 6


def test_unregistered_data_is_counted_not_stepped(cb: native.NativeCallback, model: mujoco.MjModel) -> None:
    native.reset_misses()
    d = _fresh(model)
    with cb.installed():
        mujoco.mj_step(model, d, 7)
    count, last = native.misses()
    assert count == 7 and last == d._address
    native.reset_misses()
    assert native.misses() == (0, 0)


def test_closed_registration_is_no_longer_stepped(cb: native.NativeCallback, model: mujoco.MjModel) -> None:
    native.reset_misses()
    d, arrays = _fresh(model), _arrays(model)
    reg = cb.register(model, d, *arrays)
    with cb.installed():
        mujoco.mj_step(model, d, 3)
        reg.close()
        reg.close()  # idempotent
        assert not reg.open
        mujoco.mj_step(model, d, 4)
    assert arrays[3][0] == 3 and native.misses()[0] == 4
    with cb.register(model, d, *arrays) as again:  # the data can be registered again
        assert again.open
    native.reset_misses()


def test_other_model_and_other_callback_are_recorded(cb: native.NativeCallback, model: mujoco.MjModel) -> None:
    d, arrays = _fresh(model), _arrays(model)
    other = native.NativeCallback(other_step)
    with cb.register(model, d, *arrays) as reg:
        with other.installed():
            mujoco.mj_step(model, d, 2)
        assert reg.code() == native.WRONG_CALLBACK and arrays[3][0] == 0
        reg.clear()
        twin = mujoco.MjModel.from_xml_path(str(resolve_model("paper_quad")))  # installed or checkout
        with cb.installed():
            mujoco.mj_step(twin, d, 2)
        assert reg.code() == native.WRONG_MODEL and arrays[3][0] == 0


@pytest.mark.parametrize("which, bad, message", [
    ("lanes", np.zeros((1, 5)), "lanes must be a writeable C-contiguous 2-D int64"),
    ("lanes", np.zeros(5, dtype=np.int64), "lanes must be a writeable C-contiguous 2-D int64"),
    ("W", np.zeros(20)[::2], "W must be a writeable C-contiguous 1-D float64"),
    ("X", np.zeros(3, dtype=np.float32), "X must be a writeable C-contiguous 1-D float64"),
    ("clock", [0, 0, 0, 0], "clock must be a numpy array, not list"),
])
def test_bad_arrays_are_refused(cb: native.NativeCallback, model: mujoco.MjModel, which: str, bad: object,
                                message: str) -> None:
    d = _fresh(model)
    lanes, W, X, clock = _arrays(model)
    args = {"lanes": lanes, "W": W, "X": X, "clock": clock} | {which: bad}
    with pytest.raises(native.NativeError, match=message):
        cb.register(model, d, **args)


def test_double_registration_and_foreign_data_and_plain_functions_are_refused(
        cb: native.NativeCallback, model: mujoco.MjModel) -> None:
    d, arrays = _fresh(model), _arrays(model)
    with cb.register(model, d, *arrays):
        with pytest.raises(native.NativeError, match="already registered"):
            cb.register(model, d, *_arrays(model))
    small = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body>"
                                           "</worldbody></mujoco>")
    with pytest.raises(native.NativeError, match="not made for this MjModel"):
        cb.register(small, d, *arrays)
    with pytest.raises(native.NativeError, match="not a numba-jitted function"):
        native.NativeCallback(toy_step.py_func)
    with pytest.raises(native.NativeError, match="'bad_step' does not compile for step"):
        native.NativeCallback(bad_step)


def test_offsets_that_do_not_hold_and_closed_slots_are_refused(cb: native.NativeCallback, model: mujoco.MjModel,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    d, arrays = _fresh(model), _arrays(model)
    off = dict(native._offsets())
    with cb.register(model, d, *arrays) as reg:
        pass
    with pytest.raises(native.NativeError, match="slot .* is closed"):
        reg.update(X=np.zeros(3))
    monkeypatch.setattr(native, "_OFFSETS", off | {"qvel": off["qvel"] + 8})
    with pytest.raises(native.NativeError, match=r"mjData.qvel is not at byte \d+ of this MjData"):
        cb.register(model, d, *arrays)
    monkeypatch.setattr(native, "_OFFSETS", off | {"timestep": off["timestep"] + 8})
    with pytest.raises(native.NativeError, match="mjModel.opt.timestep is not at byte"):
        cb.register(model, d, *arrays)


def test_without_numba_the_native_callback_is_refused_in_one_line(tmp_path: Path) -> None:
    code = ("from quad_mj import native\n"
            "try:\n    native.NativeCallback(None)\nexcept native.NativeError as e:\n    print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env=dict(os.environ, QUAD_MJ_NO_JIT="1"))
    assert r.stdout.strip() == "native: the native callback needs numba (QUAD_MJ_NO_JIT=1 is set)"


def test_installed_restores_the_previous_callback(cb: native.NativeCallback) -> None:
    def mine(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        pass

    mujoco.set_mjcb_control(mine)
    try:
        with cb.installed():
            assert mujoco.get_mjcb_control() is cb.pointer
        assert mujoco.get_mjcb_control() is mine
    finally:
        mujoco.set_mjcb_control(None)


def test_rollout_calls_the_native_callback_every_step(cb: native.NativeCallback, model: mujoco.MjModel) -> None:
    """mujoco.rollout steps its own per-thread MjData with mj_step: registered, they get the
    callback once per step; its state output is what the callback flew."""
    from mujoco import rollout

    nbatch, nstep = 4, 200
    datas = [_fresh(model) for _ in range(2)]
    arrays = [_arrays(model) for _ in datas]
    regs = [cb.register(model, d, *a) for d, a in zip(datas, arrays)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, datas[0], x0, spec)
    try:
        with cb.installed(), rollout.Rollout(nthread=2) as r:
            state, _ = r.rollout(model, datas, np.tile(x0, (nbatch, 1)), nstep=nstep)
        assert sum(reg.calls() for reg in regs) == nbatch * nstep
        assert [reg.code() for reg in regs] == [native.OK, native.OK]
    finally:
        for reg in regs:
            reg.close()
    # every trajectory starts from x0 and sees the same X, but each data's clock runs on
    # across the trajectories it flew, so compare the first trajectory with a solo flight
    solo = _python_run(cb, model, nstep)
    qpos_adr = 1  # FULLPHYSICS: time, then qpos
    assert any(np.array_equal(state[b, -1, qpos_adr : qpos_adr + model.nq], solo[0]) for b in range(nbatch))



@pytest.mark.slow
@pytest.mark.cold_cache
def test_the_compiled_callback_is_cached_across_processes(tmp_path: Path) -> None:
    script = tmp_path / "steps.py"
    script.write_text(textwrap.dedent("""
        import json, sys
        from quad_mj.sim import native
        from quad_mj.jit import njit

        @njit
        def count(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt):
            clock[0] += 1

        cb = native.NativeCallback(count)
        print(json.dumps({"from_cache": cb.from_cache, "seconds": cb.build_seconds}))
    """))
    env = dict(os.environ, QUAD_MJ_CACHE_DIR=str(cold_steps_cache(tmp_path / "cache")))
    runs = [subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, check=True)
            for _ in range(2)]
    import json

    first, second = (json.loads(r.stdout.strip().splitlines()[-1]) for r in runs)
    assert not first["from_cache"] and second["from_cache"]



@pytest.mark.slow
@pytest.mark.cold_cache
def test_two_processes_needing_the_same_step_at_once_compile_it_once(tmp_path: Path) -> None:
    """Two cold processes start the same run together (a CI job's two test workers, runs started in
    parallel): one compiles the step, the other waits for it and loads it (stepgen.compile_lock)."""
    script = tmp_path / "fly.py"
    # a Python controller: its step (the plant's halves around the Python tick) is the quickest to compile
    script.write_text(textwrap.dedent("""
        import pathlib, sys, time
        from quad_mj.config import load_config
        from quad_mj.controllers.base import Controller, register
        from quad_mj.sim.simulation import Simulation

        @register("hold_lock_test")
        class Hold(Controller):
            name = "hold_lock_test"
            def reset(self):
                pass
            def update(self, t, state, ref):
                self.ut, self.tx, self.ty, self.tz = self.airframe.weight, 0.0, 0.0, 0.0

        sim = Simulation(load_config(overrides=["controller.name=hold_lock_test", "sim.duration=0.05"]))
        go = pathlib.Path(sys.argv[1])
        while not go.exists():  # both processes are ready before either compiles
            time.sleep(0.01)
        print("compiled" if sim.compile() else "loaded")
        sim.run()
    """))
    env = dict(os.environ, QUAD_MJ_CACHE_DIR=str(cold_steps_cache(tmp_path / "cache")))
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, str(script), str(go)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for _ in range(2)]
    go.write_text("1")  # (each waits for it after its imports: they compile within a second of each other)
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-2000:] for _, e in outs]
    said = sorted(o.strip().splitlines()[-1] for o, _ in outs)
    assert said == ["compiled", "loaded"]


BUILTINS = ("gftsm_rbf", "gftsm", "pid", "se3")


def _logs(runner: Runner) -> list[dict]:
    try:
        runner.run()
    except DivergenceError:
        pass
    return [lane.log() for lane in runner.lanes]


def _same_logs(a: list[dict], b: list[dict]) -> bool:
    return len(a) == len(b) and all(x.keys() == y.keys() and all(
        x[k].tobytes() == y[k].tobytes() if isinstance(x[k], np.ndarray) else x[k] == y[k] for k in x)
        for x, y in zip(a, b))


@pytest.mark.parametrize("overrides", [
    ["sim.duration=1.5", "events.mass_drop.time=0.8"], ["sim.duration=0.5", "sim.integrator=rk4"],
    ["sim.duration=1", "sim.box_max=[0.02, 0.02, 0.02]"], ["sim.duration=1", "sim.log_every=10"]],
    ids=["mass drop", "rk4", "leaves the box", "log every 10"])
@pytest.mark.parametrize("controller", BUILTINS)
def test_the_runner_solo_through_the_native_callback_logs_bit_for_bit(controller: str, overrides: list[str]) -> None:
    """The runner's native path (MuJoCo calls its compiled step) against its Python callback."""
    cfg = load_config(overrides=[*overrides, f"controller.name={controller}"])
    ref = _logs(Simulation(cfg, native=False))
    sim = Simulation(cfg)
    assert sim.native
    got = _logs(sim)
    assert sim.step_index > 0
    assert _same_logs(got, ref)
    assert got[0]["status"].startswith("diverged") == ("box_max" in " ".join(overrides))


def _mixed(n: int, seed: int, duration: float = 1.5) -> list:
    """n configs cycling through the built-in controllers, each its own disturbance scale and
    mass-drop time."""
    rng = np.random.default_rng(seed)
    return [load_config(overrides=[f"sim.duration={duration}", f"controller.name={BUILTINS[i % len(BUILTINS)]}",
                                   f"disturbance.scale={rng.uniform(0.5, 2):.4f}",
                                   f"events.mass_drop.time={rng.uniform(0.3, 0.9 * duration):.3f}"])
            for i in range(n)]


def test_a_batch_through_the_native_callback_logs_bit_for_bit() -> None:
    cfgs = _mixed(6, 1)
    ref = BatchSimulation(cfgs, native=False).run()
    bs = BatchSimulation(cfgs)
    assert bs.native
    assert _same_logs(bs.run(), ref)


def test_batches_on_two_threads_at_once_log_their_solo_runs() -> None:
    """Two groups, each on its own thread, stepped at the same time through the one installed
    native callback (the runner installs it once for all threads), log what each logs alone."""
    groups = [_mixed(4, 2), _mixed(4, 3)]
    refs = [BatchSimulation(c, native=False).run() for c in groups]
    runners = [BatchSimulation(c) for c in groups]
    with ThreadPoolExecutor(2) as pool:
        got = list(pool.map(lambda r: r.run(), runners))
    assert all(_same_logs(g, r) for g, r in zip(got, refs))
    assert not _same_logs(refs[0], refs[1])
