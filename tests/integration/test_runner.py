"""The runner of lanes: one closed loop for every controller, its declared workspaces, and
controllers anyone can add (compiled, from their own module) flying solo, batched, in a sweep
and in the viewer with the same numbers.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

import quad_mj
from quad_mj.analysis.results import log_docs_table
from quad_mj.config import load_config
from quad_mj.controllers.base import get_controller, runs_compiled
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.logspec import L_MASS_AFTER_WRENCH, L_THRUST, L_WRENCH_NU, LOG, log_columns
from quad_mj.sim import kernels as plant
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.runner import Runner
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle.mixer import M_PCOLS, MIXER

ROOT = Path(__file__).resolve().parents[2]
FORMATS = (ROOT / "docs" / "formats.md").read_text()  # the log table
CONTROLLERS = (ROOT / "docs" / "controllers.md").read_text()  # the controller examples
SHORT = ["sim.duration=1.5"]
BUILTINS = ("gftsm_rbf", "gftsm", "pid", "se3")


def _same(a: dict, b: dict) -> bool:
    keys = [k for k, v in a.items() if isinstance(v, np.ndarray) and v.dtype.kind == "f"]
    return a["status"] == b["status"] and all(np.array_equal(a[k], b[k]) for k in keys)


def _python_path(name: str, cfg):
    """An instance of built-in controller ``name`` whose update is overridden: the runner must run
    it through Python (runs_compiled is False), between the compiled step's two halves."""
    cls = get_controller(name)

    class Slow(cls):  # type: ignore[misc, valid-type]
        def update(self, t, state, ref):
            super().update(t, state, ref)

    af = Simulation(cfg).airframe
    c = Slow(af, cfg.controller, cfg.sim.substeps / cfg.sim.physics_hz)
    assert not runs_compiled(c)
    return c


def _example(name: str) -> str:
    m = re.search(r"```python\n# " + re.escape(name) + r"\n(.*?)```", CONTROLLERS, re.S)
    assert m, f"docs/controllers.md has no python example starting '# {name}'"
    return m.group(1)


@pytest.fixture
def user_module(tmp_path):
    """The compiled controller example of docs/controllers.md, written to a temporary file."""
    p = tmp_path / "my_ctrl.py"
    p.write_text(_example("my_ctrl.py"))
    return p


def _user_cfg(path: Path, *extra: str):
    return load_config(None, [f"controller.module={path}", "controller.name=pd", "trajectory.kind=hover",
                              "disturbance.enabled=false", "events.mass_drop.enabled=false",
                              "sim.initial_position=[0,0,1]", *SHORT, *extra])


# ----------------------------------------------------------------------------------- one closed loop
@pytest.mark.parametrize("name", BUILTINS)
def test_the_python_path_gives_the_compiled_path_bit_for_bit(name):
    """The same controller through its Python update (the step's two compiled halves around it)
    and inside the one compiled step: identical logs."""
    cfg = load_config(None, [f"controller.name={name}", *SHORT])
    fast = Simulation(cfg)
    assert fast.compiled
    slow = Simulation(cfg, controller=_python_path(name, cfg))
    assert not slow.compiled
    assert _same(fast.run(), slow.run())


@pytest.mark.parametrize("name", BUILTINS)
def test_the_native_callback_gives_the_python_callback_bit_for_bit(name):
    """MuJoCo calling the compiled step natively (no Python, GIL released) and a Python callback
    calling the same step: identical logs, solo and batched, with a mass drop and a divergence."""
    cfgs = [load_config(None, [f"controller.name={name}", *SHORT, "events.mass_drop.time=0.7"]),
            load_config(None, [f"controller.name={name}", *SHORT, "events.mass_drop.time=0.7",
                               "sim.box_max=[0.5, 50, 50]", "disturbance.scale=3"])]
    nat = Simulation(cfgs[0])
    assert nat.native
    py = Simulation(cfgs[0], native=False)
    assert not py.native
    assert _same(nat.run(), py.run())
    b_nat, b_py = BatchSimulation(cfgs), BatchSimulation(cfgs, native=False)
    assert b_nat.native and not b_py.native
    for x, y in zip(b_nat.run(), b_py.run()):
        assert _same(x, y)


def test_groups_on_threads_give_the_same_logs_as_one_by_one():
    """run_batched(threads=True): groups stepped natively from two threads at once (the GIL
    released in mj_step), each log bit-identical to the vehicle flown alone."""
    from quad_mj.sim.batch import run_batched

    cfgs = [load_config(None, [f"controller.name={n}", *SHORT, f"disturbance.scale={k}"])
            for n, k in zip(BUILTINS, (0.5, 1.0, 1.5, 2.0))]
    out = dict(run_batched(cfgs, group_size=2, workers=2, threads=True))
    assert sorted(out) == list(range(len(cfgs)))
    for i, c in enumerate(cfgs):
        assert _same(Simulation(c).run(), out[i]), i


def test_python_lanes_never_run_native():
    cfg = load_config(None, ["controller.name=gftsm", "sim.duration=0.01"])
    assert not Simulation(cfg, controller=_python_path("gftsm", cfg)).native


def test_a_batch_mixes_compiled_and_python_lanes_and_each_flies_as_alone():
    cfgs = [load_config(None, [f"controller.name={n}", *SHORT]) for n in BUILTINS]
    ctrls = [None, _python_path("gftsm", cfgs[1]), None, _python_path("se3", cfgs[3])]
    logs = BatchSimulation(cfgs, ctrls).run()
    for c, lg in zip(cfgs, logs):
        assert _same(Simulation(c).run(), lg), c.controller.name


def test_every_builtin_runs_compiled_in_the_step_of_its_own_kernel():
    """A run compiles only its controller's kernel (quad_mj.sim.stepgen): the two GFTSM controllers share
    the cascade's step, pid and se3 have their own; a batch of all four has one step with all three."""
    sims = {n: Simulation(load_config(None, [f"controller.name={n}", "sim.duration=0.01"])) for n in BUILTINS}
    assert all(s.compiled for s in sims.values())
    mods = {n: s._step_mod for n, s in sims.items()}  # noqa: SLF001
    assert mods["gftsm"] is mods["gftsm_rbf"] and mods["gftsm"].kinds == [0]
    assert mods["pid"].kinds == [1] and mods["se3"].kinds == [2]
    batch = BatchSimulation([load_config(None, [f"controller.name={n}", "sim.duration=0.01"]) for n in BUILTINS])
    assert batch._step_mod.kinds == [0, 1, 2]  # noqa: SLF001


def test_reset_is_the_one_reset_of_every_lane():
    cfgs = [load_config(None, [f"controller.name={n}", *SHORT]) for n in ("gftsm_rbf", "pid")]
    b = BatchSimulation(cfgs)
    first = b.run()
    b.reset()
    assert all(lane.status == "running" and lane.n_logged == 0 for lane in b.lanes)
    again = b.run()
    assert all(_same(x, y) for x, y in zip(first, again))


def test_a_finished_runners_arena_serves_the_next_one_and_it_flies_the_same_numbers():
    """A sweep worker's next group reuses the last group's arena (quad_mj.sim.arena): freed by reference
    counting alone (no lane holds its runner), cleared, and the flight is the same to the bit."""
    import gc

    cfgs = [load_config(None, [f"controller.name={n}", *SHORT]) for n in ("gftsm_rbf", "pid")]
    gc.disable()
    try:
        b = BatchSimulation(cfgs, stream=500)
        first = b.run_metrics()
        where = b.arena.__array_interface__["data"][0]
        del b
        again = BatchSimulation(cfgs, stream=500)
        assert again.arena.__array_interface__["data"][0] == where
        assert again.run_metrics() == first
    finally:
        gc.enable()


def test_a_lane_kept_after_its_runner_says_so():
    lane = Simulation(load_config(None, SHORT)).lanes[0]
    with pytest.raises(QuadMjError, match=r"lane 0: its runner is gone"):
        lane.drop_mass()


def test_lanes_sharing_a_runner_need_one_airframe_and_time_base():
    with pytest.raises(ConfigError, match=r"batch: configs differ in airframe or time base \(model.path"):
        Runner([load_config(), load_config(None, ["sim.duration=3"])])


# ----------------------------------------------------------------------------------- declared workspaces
def test_the_log_layout_comes_from_its_declaration():
    for nu in (1, 4, 6):
        lay = LOG.layout(n_act=nu)
        assert lay.offsets["thrust_applied"] == L_THRUST + nu
        assert lay.offsets["wrench"] == L_THRUST + L_WRENCH_NU * nu
        assert lay.offsets["mass"] == L_THRUST + L_WRENCH_NU * nu + L_MASS_AFTER_WRENCH
        assert log_columns(nu)["mass"] == slice(lay.size - 1, lay.size)
    assert log_docs_table() in FORMATS  # docs/formats.md's log table is the declaration's


def test_the_mixer_layout_is_linear_in_nu_as_its_kernels_index_it():
    for nu in (1, 4, 8):
        o = MIXER.layout(nu=nu).offsets
        unit = MIXER.layout(nu=1).offsets
        assert all(o[k] == unit[k] * nu for k in o)
        assert MIXER.field("P").dims({"nu": nu}) == (nu, M_PCOLS)


def test_no_kernel_indexes_a_workspace_with_a_literal_offset():
    """Kernels add named offsets to their base (st[so + S_X], ws[wo + KX + i]); a bare number
    right after the base would be an undeclared layout."""
    files = ["src/quad_mj/sim/kernels.py", "src/quad_mj/sim/step.py", "src/quad_mj/vehicle/mixer.py",
             "controllers/cascade.py",
             "controllers/pid.py", "controllers/se3.py", "controllers/filters.py", "controllers/rbf.py",
             "controllers/ticks.py"]
    bad = []
    for f in files:
        for i, line in enumerate((ROOT / f).read_text().splitlines(), 1):
            if re.search(r"\[(so|wo|ro|lo|o|co|ofc|out|lw) \+ \d", line):
                bad.append(f"{f}:{i}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_the_plant_workspace_views_are_the_kernels_offsets():
    sim = Simulation(load_config(None, ["sim.duration=0.01"]))
    p = sim.lane.p
    base = int(sim.lanes_table[0, plant.LN.plant])
    assert np.shares_memory(p.mass, sim.arena)
    assert sim.arena[base + plant.PL.mass] == p.mass[0] == pytest.approx(sim.airframe.mass)
    assert list(sim.arena[base + plant.PL.box_max : base + plant.PL.box_max + 3]) == sim.cfg.sim.box[1]


# ----------------------------------------------------------------------------------- user controllers
def test_a_user_compiled_controller_flies_solo_compiled(user_module):
    sim = Simulation(_user_cfg(user_module))
    assert sim.compiled and type(sim.controller).__name__ == "PD"
    log = sim.run()
    assert log["status"] == "completed"
    assert np.max(np.abs(log["pos"][:, 2] - 1.0)) < 1e-6  # hover at its start: U_t = m g exactly


def test_a_user_compiled_controller_flies_batched_beside_the_builtins(user_module):
    cfgs = [_user_cfg(user_module), load_config(None, SHORT), _user_cfg(user_module, "controller.params.kp=9",
                                                                        "sim.initial_position=[0,0,1.2]")]
    b = BatchSimulation(cfgs)
    assert all(lane.compiled for lane in b.lanes)
    logs = b.run()
    for c, lg in zip(cfgs, logs):
        assert _same(Simulation(c).run(), lg)
    assert not np.array_equal(logs[0]["pos"], logs[2]["pos"])  # its params reach its kernel


def test_a_user_compiled_controller_flies_in_a_sweep(user_module):
    spec = {"set": {"controller.module": str(user_module), "controller.name": "pd", "trajectory.kind": "hover",
                    "disturbance.enabled": False, "events.mass_drop.enabled": False,
                    "sim.initial_position": [0, 0, 1], "sim.duration": 1.0},
            "grid": {"controller.params.kp": [2.0, 4.0, 8.0]}}
    res = quad_mj.sweep(spec, workers=2, batch=3)
    assert len(res.rows) == 3 and all(r["status"] == "completed" for r in res.rows)


def test_a_user_compiled_controller_flies_in_the_viewer(user_module):
    from quad_mj.apps.viewer import ViewerApp

    app = ViewerApp(_user_cfg(user_module), host="127.0.0.1", port=0)
    try:
        sim = app.tracks[0].sim
        assert sim.compiled and type(sim.controller).__name__ == "PD"
    finally:
        app.stop(timeout=60)


def test_editing_the_user_kernel_compiles_a_new_step(tmp_path):
    from quad_mj.sim.stepgen import step_module

    names = []
    for gain in ("0.05", "0.06"):
        p = tmp_path / f"pd_{gain[-1]}.py"
        p.write_text(_example("my_ctrl.py").replace("-0.05 * st[so + S_ROLL]", f"-{gain} * st[so + S_ROLL]")
                     .replace('@register("pd")', f'@register("pd{gain[-1]}")'))
        quad_mj.controllers.load_module(str(p))
        mod = sys.modules[f"quad_mj_user_{p.stem}"]
        names.append(step_module([mod.pd_tick]).module.__name__)
    assert names[0] != names[1]


def test_a_kernel_that_is_not_module_level_is_one_config_error(user_module):
    from quad_mj.jit import njit
    from quad_mj.sim.stepgen import step_module

    @njit
    def local_tick(st, so, ref, ro, ws, wo):
        ws[wo] = 0.0

    with pytest.raises(ConfigError, match="controller kernel .*local_tick: must be a module-level function"):
        step_module([local_tick])


def test_the_python_prototype_example_flies_on_the_slow_path_with_the_same_log_format(tmp_path):
    p = tmp_path / "my_ctrl_py.py"
    p.write_text(_example("my_ctrl_py.py"))
    cfg = load_config(None, [f"controller.module={p}", "controller.name=pd_py", "trajectory.kind=hover",
                             "disturbance.enabled=false", "events.mass_drop.enabled=false",
                             "sim.initial_position=[0,0,1]", *SHORT])
    sim = Simulation(cfg)
    assert not sim.compiled
    log = sim.run()
    compiled = Simulation(load_config(None, SHORT)).run()
    assert log["status"] == "completed" and set(log) == set(compiled)
    assert np.max(np.abs(log["pos"][:, 2] - 1.0)) < 1e-6
