"""Many vehicles at once: groups of runs in one MjModel, one compiled call per step.

:class:`BatchSimulation` flies N configs that share an airframe file and a time base
(physics and control rates, duration, integrator, log rate, RBF size) as N copies of the
airframe in one MjModel (built with ``mujoco.MjSpec``). Each vehicle is an ordinary
:class:`~quad_mj.simulation.Simulation` (a *lane*) whose workspaces are rebound to rows
of stacked arrays; MuJoCo's control callback then calls :func:`batch_step` once per
physics step, which runs the single-vehicle kernel
:func:`quad_mj.plant.closed_loop_core` for every vehicle. Controllers, gains,
disturbances, mass drops, references and initial states may differ per vehicle.

Measured here (``benchmarks/bench_throughput.py``): a group of a few tens of vehicles
per model, one process per core, beats one MjData per vehicle. The free bodies do not
interact, so each vehicle flies as it does alone (``tests/test_batch.py`` compares).

:func:`run_batched` splits any list of configs into compatible groups and runs them on
worker processes.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

import mujoco
import numpy as np

from quad_mj import plant
from quad_mj.airframe import scale_model, set_motor_dynamics
from quad_mj.config import Config
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.jit import njit
from quad_mj.simulation import Simulation, check_memory, control_callback, spin_up

__all__ = ["BatchSimulation", "batch_step", "group_key", "run_batched"]


def group_key(cfg: Config) -> tuple:
    """Configs with equal keys can share one BatchSimulation."""
    s = cfg.sim
    return (cfg.model.path, cfg.model.body, cfg.model.thrust_scale, cfg.model.inertia_scale, s.physics_hz,
            s.control_hz, s.duration, s.integrator, s.log_every, len(cfg.controller.rbf.centers),
            cfg.plant.motor_tau, cfg.plant.motor_dyntype)


@njit
def batch_step(tick: bool, t: float, qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray,
               ctrl: np.ndarray, afrc: np.ndarray, adr: np.ndarray, nu: int, SWs: np.ndarray, sws: int,
               refs: np.ndarray, ri: int, nref: int, CWS: np.ndarray, cs: int, n: int, logs: np.ndarray, li: int,
               n_log: int, ncols: int,
               codes: np.ndarray, div_row: np.ndarray, div_t: np.ndarray, nlogged: int) -> None:
    """:func:`quad_mj.plant.closed_loop_core` for every live vehicle v (all arrays flat).

    qpos, qvel, xmat (nbody*9), xfrc (nbody*6), ctrl, afrc (actuator_force): the group's MjData arrays; adr:
    (N, 4) int [qpos address, qvel address, body id, first actuator]; SWs, CWS: stacked
    workspaces of row lengths sws, cs; refs: (N, nref, 12) flat, tick row ri; logs: (N,
    n_log, ncols) flat, row li (< 0: no log); codes: (N,) divergence codes (0 = flying; a
    vehicle with a code is skipped, its ctrl zero); div_row, div_t: (N,) its log length and
    time at the divergence; nlogged: rows logged before this tick.
    """
    for v in range(adr.shape[0]):
        if codes[v] != 0:
            continue
        qa, va, b, ca = adr[v, 0], adr[v, 1], adr[v, 2], adr[v, 3]
        lo = (v * n_log + li) * ncols if li >= 0 else -1
        code = plant.closed_loop_core(tick, t, qpos, qa, qvel, va, xmat, 9 * b, xfrc, 6 * b, ctrl, afrc, ca, nu, SWs,
                                      v * sws, refs, (v * nref + ri) * 12, CWS, v * cs, n, logs, lo)
        if code != 0:
            codes[v] = code
            div_row[v] = li if li >= 0 else nlogged
            div_t[v] = t
            for i in range(nu):
                ctrl[ca + i] = 0.0
            if code == plant.NONFINITE_STATE:  # park it: a NaN would make MuJoCo reset every vehicle
                for i in range(7):
                    qpos[qa + i] = 0.0
                qpos[qa + 3] = 1.0
                qpos[qa + 2] = -1e3 - 10.0 * v
                for i in range(6):
                    qvel[va + i] = 0.0


@njit
def batch_clocked_step(qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray,
                       ctrl: np.ndarray, afrc: np.ndarray, adr: np.ndarray, nu: int, SWs: np.ndarray, sws: int,
                       refs: np.ndarray, nref: int, CWS: np.ndarray, cs: int, n: int, logs: np.ndarray, n_log: int,
                       ncols: int,
                       codes: np.ndarray, div_row: np.ndarray, div_t: np.ndarray, clock: np.ndarray,
                       dt: float) -> None:
    """The whole control callback of a batch in one compiled call: :func:`plant.claim_tick`,
    :func:`batch_step`, :func:`plant.end_tick` (time: :func:`plant.step_time`)."""
    t = plant.step_time(clock, dt)
    li = plant.claim_tick(clock)
    if li == plant.NOT_PENDING:
        return
    tick = li != plant.NO_TICK
    if not tick:
        li = -1
    batch_step(tick, t, qpos, qvel, xmat, xfrc, ctrl, afrc, adr, nu, SWs, sws, refs, clock[plant.C_RI], nref, CWS,
               cs, n, logs, li, n_log, ncols, codes, div_row, div_t, clock[plant.C_NLOGGED])
    if tick:
        plant.end_tick(clock, li, plant.OK)


class BatchSimulation:
    """N configs flown together in one MjModel (see the module docstring).

    Raises:
      ConfigError: the configs cannot share a model (different :func:`group_key`), or a
        controller is not one of the built-in cascade controllers.
    """

    def __init__(self, cfgs: Sequence[Config]) -> None:
        if not cfgs:
            raise ConfigError("batch: no configs")
        keys = {group_key(c) for c in cfgs}
        if len(keys) > 1:
            raise ConfigError("batch: configs differ in airframe or time base (model.path, sim.physics_hz, "
                              "sim.control_hz, sim.duration, sim.integrator, sim.log_every, rbf size, "
                              "plant.motor_tau, plant.motor_dyntype)")
        first = Simulation(cfgs[0])
        check_memory(first.n_log, first._buf.shape[1], 2 * len(cfgs))  # noqa: SLF001  (lanes' arenas + the group's logs)
        self.lanes = [first] + [Simulation(c, _like=first) for c in cfgs[1:]]
        for i, lane in enumerate(self.lanes):
            if not lane._lean:  # noqa: SLF001
                raise ConfigError(f"batch: run {i}: controller '{lane.cfg.controller.name}' is not a built-in "
                                  "cascade controller (run it one by one)")
        self.model = _group_model(first, len(self.lanes))
        scale_model(self.model, first.cfg.model.thrust_scale, first.cfg.model.inertia_scale)
        m = self.model
        m.opt.timestep = first.model.opt.timestep
        m.opt.integrator = first.model.opt.integrator
        self.data = mujoco.MjData(m)
        N, af = len(self.lanes), first.airframe
        self.nu = af.nu
        self.adr = np.zeros((N, 4), dtype=np.int64)
        self.SWs = np.stack([lane._SW for lane in self.lanes])  # noqa: SLF001
        self.CWS = np.stack([lane.controller.ws for lane in self.lanes])
        self.logs = np.zeros((N, *first._buf.shape))  # noqa: SLF001  (rows are written before they are read)
        self.codes = np.zeros(N, dtype=np.int64)
        self._div_row = np.zeros(N, dtype=np.int64)
        self._div_t = np.zeros(N)
        self._sw_flat, self._cw_flat = self.SWs.reshape(-1), self.CWS.reshape(-1)
        self._logs_flat = self.logs.reshape(-1)
        d = self.data
        self._flat = (d.qpos, d.qvel, d.xmat.reshape(-1), d.xfrc_applied.reshape(-1))
        self._n_centres = first._n_centres  # noqa: SLF001
        for v, lane in enumerate(self.lanes):
            prefix = "" if v == 0 else f"v{v}/"
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, prefix + af.body_name)
            jnt = int(m.body_jntadr[b])
            a0 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + af.rotors[0].name)
            self.adr[v] = (m.jnt_qposadr[jnt], m.jnt_dofadr[jnt], b, a0)
            lane._bind_workspace(self.SWs[v])  # noqa: SLF001
            lane.controller.bind(self.CWS[v])
            lane._buf = self.logs[v]  # noqa: SLF001
            lane._log_flat = lane._buf.reshape(-1)  # noqa: SLF001
            lane.model, lane.data, lane._body = m, self.data, b  # noqa: SLF001  (events act on the group)
        self.substeps = first.substeps
        self.n_steps = first.n_steps
        self.n_log = first.n_log
        self._log_every = first.cfg.sim.log_every
        self._drops: dict[int, list[int]] = {}
        for v, lane in enumerate(self.lanes):
            if lane._drop_step >= 0:  # noqa: SLF001
                self._drops.setdefault(lane._drop_step, []).append(v)  # noqa: SLF001
        self.reset()

    def reset(self) -> None:
        """All vehicles back to t = 0 (initial states, masses, controllers, empty logs)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for v, lane in enumerate(self.lanes):
            lane._restore_plant()  # noqa: SLF001
            x0, y0, z0 = lane.cfg.sim.initial_position
            yaw = lane.cfg.sim.initial_yaw
            qa = int(self.adr[v, 0])
            d.qpos[qa : qa + 7] = (x0, y0, z0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            lane.controller.reset()
            ca = int(self.adr[v, 3])
            d.ctrl[ca : ca + self.nu] = lane.airframe.hover_command
            spin_up(m, d, ca, self.nu)
            lane.status = "running"
            lane.n_logged = 0
        self.codes[:] = 0
        self._div_row[:] = 0
        self._div_t[:] = 0.0
        self.step_index = 0
        cps = 4 if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
        self._clock = plant.new_clock(self.substeps, self._log_every, self.n_log, cps)
        mujoco.mj_forward(m, d)


    @property
    def n_logged(self) -> int:
        """Log rows written so far (every live vehicle's)."""
        return int(self._clock[plant.C_NLOGGED])

    def run(self, progress: Callable[[float], None] | None = None, chunk: int = 2000) -> list[dict[str, Any]]:
        """Fly every vehicle to the end; return their logs (the documented dicts), in order."""
        m, d = self.model, self.data
        sub = self.substeps
        mj_step = mujoco.mj_step
        while self.step_index < self.n_steps:
            k0 = self.step_index
            k1 = min(k0 + chunk, self.n_steps)
            first = -(-k0 // sub) * sub
            t = np.arange(first, k1, sub) * m.opt.timestep
            self._refs = np.ascontiguousarray(np.stack([lane.reference.sample_array(t) for lane in self.lanes]))
            self._refs_flat, self._nref = self._refs.reshape(-1), self._refs.shape[1]
            self._clock[plant.C_RI] = 0
            qpos, qvel, xmat, xfrc = self._flat
            self._kargs = (qpos, qvel, xmat, xfrc, d.ctrl, d.actuator_force, self.adr, self.nu, self._sw_flat,
                           self.SWs.shape[1], self._refs_flat, self._nref, self._cw_flat, self.CWS.shape[1],
                           self._n_centres,
                           self._logs_flat, self.n_log, self.logs.shape[2], self.codes, self._div_row, self._div_t,
                           self._clock, float(m.opt.timestep))
            kern, args = batch_clocked_step, self._kargs

            def callback(m_: mujoco.MjModel, d_: mujoco.MjData, kern: Any = kern, args: tuple = args) -> None:
                kern(*args)  # all of it compiled

            warned: list[str] = []

            def on_warning(msg: str, warned: list[str] = warned) -> None:
                # MuJoCo resets the whole group's state after a bad value: every vehicle is lost
                warned.append(msg)
                self._clock[plant.C_CODE] = plant.MUJOCO_WARNING  # hold every vehicle from now on

            with control_callback(callback, on_warning):
                k = k0
                while k < k1:
                    for v in self._drops.get(k, ()):
                        if self.codes[v] == 0:
                            self.lanes[v].drop_mass()
                    stop = min([e for e in self._drops if k < e < k1], default=k1)
                    mj_step(m, d, stop - k)  # one C call per stretch without events
                    k = stop
            if warned:
                raise QuadMjError(f"batch: MuJoCo warned in the group ({warned[0]}); it resets every vehicle "
                                  "of the model, so the group's runs must fly one by one")
            self.step_index = k1
            if progress is not None:
                progress(k1 / self.n_steps)
        for v, lane in enumerate(self.lanes):
            code = int(self.codes[v])
            if code:
                lane.n_logged = int(self._div_row[v])
                lane.status = lane._status(lane.divergence_reason(code), float(self._div_t[v]))  # noqa: SLF001
            elif lane.status == "running":
                lane.status = "completed"
                lane.n_logged = self.n_logged
        return [lane.log() for lane in self.lanes]


_GROUPS: dict[tuple[str, float, str, int], mujoco.MjModel] = {}


def _group_model(lane: Simulation, n: int) -> mujoco.MjModel:
    """The lane's MJCF with n copies of its vehicle (copy i's names prefixed ``v{i}/``);
    compiled once per process, then copied."""
    p = lane.model_path
    pc = lane.cfg.plant
    key = (str(p), p.stat().st_mtime, lane.airframe.body_name, n, pc.motor_tau, pc.motor_dyntype)
    if key not in _GROUPS:
        if len(_GROUPS) > 8:
            _GROUPS.clear()
        _GROUPS[key] = _compile_group(lane, n)
    return copy.copy(_GROUPS[key])


def _compile_group(lane: Simulation, n: int) -> mujoco.MjModel:
    path = str(lane.model_path)
    pc = lane.cfg.plant
    spec = mujoco.MjSpec.from_file(path)
    set_motor_dynamics(spec, pc.motor_tau, pc.motor_dyntype)  # as load_model does for one vehicle
    for key in list(spec.keys):  # keyframes do not survive a change of nq
        spec.delete(key)
    name = lane.airframe.body_name
    for i in range(1, n):
        child = mujoco.MjSpec.from_file(path)
        set_motor_dynamics(child, pc.motor_tau, pc.motor_dyntype)
        spec.worldbody.add_frame().attach_body(child.body(name), f"v{i}/", "")
    return spec.compile()


def _run_group(cfgs: list[Config], reduce: Callable[[Config, dict[str, Any]], Any] | None = None) -> list[Any]:
    logs = BatchSimulation(cfgs).run()
    return logs if reduce is None else [reduce(c, lg) for c, lg in zip(cfgs, logs)]


def run_batched(cfgs: Sequence[Config], group_size: int = 8, workers: int | None = None,
                pool: Executor | None = None,
                reduce: Callable[[Config, dict[str, Any]], Any] | None = None) -> Iterator[tuple[int, Any]]:
    """Run every config in groups of at most ``group_size`` on ``workers`` processes
    (or on ``pool``, an executor kept warm by the caller).

    reduce: applied to (config, log) in the worker (e.g. the metrics), so that only its
    result travels back; a 20 s log at 1 kHz is ~5 MB.
    Yields (index into cfgs, log or reduce's result) as groups finish (any order).
    """
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(cfgs):
        groups.setdefault(group_key(c), []).append(i)
    jobs = [idx[j : j + group_size] for idx in groups.values() for j in range(0, len(idx), group_size)]
    workers = workers or os.cpu_count() or 1
    if pool is None and workers == 1:
        for job in jobs:
            yield from zip(job, _run_group([cfgs[i] for i in job], reduce))
        return
    own = pool is None
    ex = ProcessPoolExecutor(max_workers=workers) if own else pool
    assert ex is not None
    try:
        futs = {ex.submit(_run_group, [cfgs[i] for i in job], reduce): job for job in jobs}
        for f in as_completed(futs):
            yield from zip(futs[f], f.result())
    finally:
        if own:
            ex.shutdown()
