"""The closed loop: one runner of vehicle lanes, MuJoCo stepping them, the controllers in its callback.

A *lane* (:class:`Lane`) is one vehicle: its config, airframe, controller, reference,
disturbances and events, its workspaces and its log rows. A :class:`Runner` owns the
MjModel and MjData of 1..G lanes (G > 1: G copies of the airframe in one model, built with
``mujoco.MjSpec``; the free bodies do not interact) and advances them together. Each
physics step ``mj_step`` calls MuJoCo's control callback once per forward pass (four times
with RK4); the callback does its work on the first call of a step:

* every physics step, for every lane, the plant loads (the paper's disturbances d1..d6 and
  the rotor gyroscopic torque) into ``xfrc_applied``;
* every ``substeps`` physics steps (a control tick): the state read-out and its check, the
  controller's tick, the mixer into ``MjData.ctrl`` and a log row; between ticks ``ctrl``
  is held (zero-order hold, also under RK4).

When every lane's controller is compiled (:func:`quad_mj.controllers.base.runs_compiled`)
the callback is one compiled call, :func:`quad_mj.sim.step.runner_step` (or the generated
step of :mod:`quad_mj.sim.stepgen` when a controller comes from the user's module); otherwise
it calls that step's two halves and the Python ``update``s between them. Either way the
numbers are the same (``tests/integration/test_runner.py``). Timed events (the mass drop) fire between
steps; the reference is sampled once per chunk of steps. A lane that diverges (non-finite
state or output, farther than ``verdict.diverge_error`` from the reference, leaving the world
box, a MuJoCo warning) stops with its log up to that moment
and a status naming the time and the quantity; the others fly on. Nothing in the per-step
path allocates: every buffer lives in one arena allocated here.

:class:`quad_mj.sim.simulation.Simulation` is the runner of one lane and
:class:`quad_mj.sim.batch.BatchSimulation` the runner of G lanes; the viewer drives the same.
"""

from __future__ import annotations

import contextlib
import copy
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np

from quad_mj import notices
from quad_mj.config import Config, revalidate
from quad_mj.controllers.base import Controller, make_controller, resolve_controller
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.jit import JIT, active_dir
from quad_mj.sim import arena as arenas
from quad_mj.sim import kernels as plant
from quad_mj.sim import reduce
from quad_mj.sim.callback import _SHARED, control_callback
from quad_mj.sim.effects import disable_native_fluid, uses_native_fluid
from quad_mj.sim.kernels import LANE, LN
from quad_mj.sim.lane import Lane, controller_cfg, python_tick
from quad_mj.sim.load import LoadedVehicle, lifted, load_vehicle, spin_up
from quad_mj.sim.logbuf import check_memory
from quad_mj.sim.stepgen import compile_lock, compiled, mark_compiled, step_module
from quad_mj.vehicle.airframe import apply_mismatch, scale_model
from quad_mj.vehicle.groups import LanesCoupledError, group_model, lane_coupling
from quad_mj.vehicle.groups import lane_prefix as _prefix

__all__ = ["Runner", "controller_cfg", "group_key", "step_needs"]


def group_key(cfg: Config) -> tuple:
    """Configs with equal keys can fly as lanes of one runner (one airframe file, one time base)."""
    s = cfg.sim
    return (cfg.model.path, cfg.model.body, cfg.model.thrust_scale, cfg.model.inertia_scale, s.physics_hz,
            s.control_hz, s.duration, s.integrator, s.log_every, cfg.plant.motor_tau, cfg.plant.motor_dyntype,
            cfg.drag.body)


_GROUP_KEYS = ("model.path, model.body, model.thrust_scale, model.inertia_scale, sim.physics_hz, sim.control_hz, "
               "sim.duration, sim.integrator, sim.log_every, plant.motor_tau, plant.motor_dyntype, drag.body")


def _check_stream(stream: int | None) -> int | None:
    if stream is not None and (isinstance(stream, bool) or not isinstance(stream, int) or stream < 1):
        raise ConfigError(f"runner: stream must be an integer >= 1 (physics steps), got {stream!r}")
    return stream


def _check_configs(cfgs: Sequence[Config], checked: bool) -> None:
    """At least one config, each still valid (a Config changed after load_config fails here, naming
    the key; not checked again when ``checked``), all able to share one model (:func:`group_key`)."""
    if not cfgs:
        raise ConfigError("batch: no configs")
    for c in cfgs:
        if not checked or not isinstance(c, Config):
            revalidate(c)
    if len({group_key(c) for c in cfgs}) > 1:
        raise ConfigError(f"batch: configs differ in airframe or time base ({_GROUP_KEYS})")


def step_needs(lanes: Sequence[Lane]) -> tuple[list[Any], bool, bool]:
    """What the compiled step of these lanes must reach (:func:`quad_mj.sim.stepgen.step_module`'s
    arguments): the compiled lanes' controller kernels, whether any lane has drag on, any the sensors."""
    kernels = [type(lane.controller).compiled_kernel() for lane in lanes if lane.compiled]
    fx = [lane.effects for lane in lanes if lane.effects is not None]
    return kernels, any(e.drag_on for e in fx), any(e.sensing for e in fx)


class Runner:
    """1..G lanes stepped together by MuJoCo (see the module docstring).

    Args:
      cfgs: one config per lane; with more than one they must share the airframe file and the
        time base (:func:`group_key`).
      controllers: per lane, a controller instance to use instead of ``cfg.controller.name``
        (None: built from the config).
      checked: the configs are as load_config made and checked them, unchanged since (a sweep's
        run: :meth:`quad_mj.studies.spec.RunSpec.load`); they are not validated again.

    Raises:
      ConfigError, ModelError: bad config or airframe, or configs that cannot share a model.
    """

    def __init__(self, cfgs: Sequence[Config], controllers: Sequence[Controller | None] | None = None, *,
                 native: bool | None = None, stream: int | None = None, vehicle: LoadedVehicle | None = None,
                 checked: bool = False) -> None:
        """``vehicle``: the airframe already loaded for these configs (:func:`~quad_mj.sim.load.load_vehicle`,
        as the flyability checks did; a copy of its model flies); None loads it here."""
        self._native_wanted = native
        self.stream = _check_stream(stream)
        """None: the log holds the whole run; else physics steps per :meth:`advance` at most, the log
        holds that many steps' rows and :meth:`drain` hands them over after each call (a caller
        that reduces the log as it goes, such as a sweep, keeps no whole-run log)."""
        self._compiled = False
        self.install_callback = True
        """False: :meth:`advance` installs no control callback; the caller has installed one that
        steps this runner (:attr:`step_function` on :attr:`step_args`), e.g. one callback around
        threads that each step a runner (``benchmarks/bench_native.py``)."""
        self.before_stretch: Callable[[Runner], None] | None = None
        """Called by :meth:`advance` once a stretch's inputs are ready (:attr:`step_args` holds them),
        before MuJoCo steps it."""
        _check_configs(cfgs, checked)
        solo = self._load_vehicle(cfgs[0], vehicle)
        cfgs = [lifted(solo, self.airframe, cfg) for cfg in cfgs]
        self._build_model(solo, cfgs[0], len(cfgs))
        self._time_base(cfgs[0], stream, len(cfgs))
        self._check_plant(solo, cfgs)
        self._build_lanes(cfgs, controllers)
        self._build_arena()
        self._share_references()
        self._build_clock()
        self.reset()

    # ---- construction, in the order __init__ calls them --------------------------------
    def _load_vehicle(self, cfg0: Config, vehicle: LoadedVehicle | None) -> mujoco.MjModel:
        """The airframe's compiled model (one load, or ``vehicle``'s: shared, read only) and its Airframe."""
        if vehicle is None:
            vehicle = load_vehicle(cfg0)
        elif not vehicle.fits(cfg0):
            raise ConfigError(f"runner: the vehicle given was loaded for another model or time base ({_GROUP_KEYS})")
        self.model_path = vehicle.path
        self.airframe = vehicle.airframe
        return vehicle.model

    def _build_model(self, solo: mujoco.MjModel, cfg0: Config, G: int) -> None:
        """One lane flies a copy of ``solo``; G lanes a model of G copies of the airframe (refused when
        contacts or constraints would couple them)."""
        af, path = self.airframe, self.model_path
        if G == 1:
            self.model = copy.copy(solo)
        else:
            why = lane_coupling(solo, mujoco.mj_name2id(solo, mujoco.mjtObj.mjOBJ_BODY, af.body_name))
            if why is not None:
                raise LanesCoupledError(f"batch: {path}: {why}: constraint forces would couple the vehicles of one "
                                        "model, so they fly one by one (quad-mj sweep --batch does so by itself)")
            self.model = m = group_model(path, af.body_name, G, cfg0.plant.motor_tau, cfg0.plant.motor_dyntype)
            scale_model(m, cfg0.model.thrust_scale, cfg0.model.inertia_scale)
            m.opt.timestep, m.opt.integrator = solo.opt.timestep, solo.opt.integrator
        self.data = mujoco.MjData(self.model)
        self._scratch: mujoco.MjData | None = None

    def scratch_data(self) -> mujoco.MjData:
        """An MjData of :attr:`model` that flies nothing, made once: for computations at a pose of
        their own (:func:`quad_mj.vehicle.airframe.mass_properties`), which overwrite it."""
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.model)
        return self._scratch

    def _time_base(self, cfg0: Config, stream: int | None, G: int) -> None:
        """Substeps per control tick, physics steps, log rows (refused when the machine cannot hold them)."""
        sc = cfg0.sim
        self.substeps = sc.substeps
        self.dt_control = self.substeps / sc.physics_hz
        self.n_steps = int(round(sc.duration * sc.physics_hz))
        self.n_log = self.n_samples = (self.n_steps // self.substeps) // sc.log_every + 1
        if stream is not None:  # the most rows one advance(stream) can log: ceil(ceil(stream / sub) / every)
            ticks = -(-stream // self.substeps)
            self.n_log = min(self.n_log, -(-ticks // sc.log_every))
        self.ncols = plant.row_width(self.airframe.nu)
        check_memory(self.n_log, self.ncols, G)
        check_memory(self.n_samples, 5 if stream is not None else 0, G)  # (the metrics blocks' per-sample arrays)

    def _check_plant(self, solo: mujoco.MjModel, cfgs: list[Config]) -> None:
        """Refuse a CoM offset the vehicle cannot hover with, before touching the model; hand the
        body drag to the drag kernel (MuJoCo's own fluid model off)."""
        for cfg in cfgs:
            if any(cfg.plant.com_offset):
                apply_mismatch(copy.copy(solo), self.airframe, com_offset=cfg.plant.com_offset)
        if cfgs[0].drag.body and uses_native_fluid(self.model):  # the drag kernel applies MuJoCo's fluid model
            disable_native_fluid(self.model)

    def _build_lanes(self, cfgs: list[Config], controllers: Sequence[Controller | None] | None) -> None:
        """One :class:`~quad_mj.sim.lane.Lane` per config, with its controller (given, or built from
        the config for the nominal airframe)."""
        af = self.airframe
        ctrls = list(controllers) if controllers is not None else [None] * len(cfgs)
        ctrls = [c or make_controller(resolve_controller(cfg.controller),
                                      af.nominal(cfg.controller.nominal.mass_scale,
                                                 cfg.controller.nominal.inertia_scale),
                                      controller_cfg(cfg, self.dt_control), self.dt_control)
                 for c, cfg in zip(ctrls, cfgs)]
        self.lanes = [Lane(self, v, cfg, c, self._body(v)) for v, (cfg, c) in enumerate(zip(cfgs, ctrls))]

    def _build_arena(self) -> None:
        """The arena, per lane [PLANT | controller workspace | log rows | effects | metrics (a
        streaming runner's: :mod:`quad_mj.sim.reduce`)], and the lanes table the compiled step reads
        (offsets, actuators, kinds)."""
        m, af, ncols, G = self.model, self.airframe, self.ncols, len(self.lanes)
        S = plant.plant_layout(af.nu).size
        sizes = [lane.controller.ws.size if lane.compiled else plant.OUT.size for lane in self.lanes]
        esz = [lane.effects.block.size if lane.effects is not None else 0 for lane in self.lanes]
        msz = reduce.metrics_size(af.nu, self.n_samples) if self.stream is not None else 0
        total = sum(S + c + self.n_log * ncols + e + msz for c, e in zip(sizes, esz))
        self.arena = W = arenas.zeros(total)  # (an earlier runner's, cleared, when it is free)
        self.lanes_table = T = np.zeros((G, LANE.size), dtype=np.int64)
        self._step_mod = step_module(*step_needs(self.lanes))
        o = 0
        for v, (lane, C) in enumerate(zip(self.lanes, sizes)):
            so, co, lo = o, o + S, o + S + C
            eo = lo + self.n_log * ncols
            mo = eo + esz[v]
            o = mo + msz
            lane._bind(W, so, lo, self.n_log, ncols)
            if lane.effects is not None:
                lane.effects.bind(W, eo)
            T[v, LN.effects] = eo if lane.effects is not None else -1
            T[v, LN.metrics] = lane.metrics_at = mo if msz else -1
            c = lane.controller
            if lane.compiled:
                c.bind(W[co : co + C])  # type: ignore[attr-defined]
                out, kind = co + c.out_offset, self._step_mod.kind_of(type(c).compiled_kernel())  # type: ignore
            else:
                out, kind = co, -1
            b = lane.body
            jnt = int(m.body_jntadr[b])
            a0 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, _prefix(v) + af.rotors[0].name)
            T[v, [LN.qpos_adr, LN.qvel_adr, LN.body, LN.act_adr, LN.nu]] = (
                m.jnt_qposadr[jnt], m.jnt_dofadr[jnt], b, a0, af.nu)
            T[v, [LN.plant, LN.ctrl, LN.out, LN.kind, LN.log, LN.ncol, LN.park]] = (
                so, co, out, kind, lo, ncols, 1 if G > 1 else 0)
        self._py_lanes = [lane for lane in self.lanes if not lane.compiled]

    def _share_references(self) -> None:
        """Lanes with equal trajectories share one block of reference rows in X (sampled once per chunk)."""
        self._ref_first: list[int] = []  # the first lane of each block
        blocks = []
        for lane in self.lanes:
            j = next((j for j, f in enumerate(self._ref_first) if self.lanes[f].cfg.trajectory == lane.cfg.trajectory),
                     len(self._ref_first))
            if j == len(self._ref_first):
                self._ref_first.append(lane.index)
            blocks.append(j)
        self._ref_block = np.array(blocks, dtype=np.int64)  # lane -> its block

    def _build_clock(self) -> None:
        """The step clock (callback calls per mj_step: 4 with RK4), the timed mass drops, MjData's arrays."""
        m = self.model
        cps = 4 if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
        self.clock = plant.new_clock(self.substeps, self.lanes[0].cfg.sim.log_every, self.n_log, cps)
        self._dt = float(m.opt.timestep)
        self._X = np.zeros(0)
        self._drops: dict[int, list[Lane]] = {}
        for lane in self.lanes:
            if lane.drop_step >= 0:
                self._drops.setdefault(lane.drop_step, []).append(lane)
        d = self.data
        self._dargs = (d.qpos, d.qvel, d.xmat.reshape(-1), d.xfrc_applied.reshape(-1), d.ctrl, d.actuator_force)

    def _body(self, v: int) -> int:
        """Lane v's free body in the model."""
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, _prefix(v) + self.airframe.body_name)

    # ---- lifecycle ---------------------------------------------------------------------
    def reset(self) -> None:
        """Every lane back to t = 0: initial state, original mass, fresh controller, empty log."""
        m, d = self.model, self.data
        for lane in self.lanes:
            lane.restore_plant()
        mujoco.mj_resetData(m, d)
        T = self.lanes_table
        for v, lane in enumerate(self.lanes):
            x0, y0, z0 = lane.cfg.sim.initial_position
            yaw = lane.cfg.sim.initial_yaw
            qa, ca = int(T[v, LN.qpos_adr]), int(T[v, LN.act_adr])
            d.qpos[qa : qa + 7] = (x0, y0, z0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            lane.p.state[:] = 0.0
            if lane.effects is not None:
                lane.effects.reset()
            lane.controller.reset()
            d.ctrl[ca : ca + lane.airframe.nu] = lane.airframe.hover_command
            spin_up(m, d, ca, lane.airframe.nu)
            lane.status = "running"
            lane.reason = None
            lane.mj_warnings = 0
            lane.t_last = None
            lane.drained = False
            if lane.metrics_at >= 0:
                reduce.init_metrics(self.arena, lane.metrics_at, lane.airframe.nu, self.n_samples,
                                    lane.cfg.events.mass_drop.drop_time, lane.airframe.lo, lane.airframe.hi)
        T[:, LN.code] = 0
        T[:, LN.div_row] = 0
        T[:, LN.folded] = 0
        self.step_index = 0
        plant.reset_clock(self.clock)
        # (the logs are not cleared: rows past n_logged are never read, and are written before they are)
        mujoco.mj_forward(m, d)

    @property
    def n_logged(self) -> int:
        """Log rows written so far (by every lane still flying)."""
        return int(self.clock[plant.CK.n_logged])

    def drain(self) -> list[np.ndarray]:
        """A streaming runner's new log rows: per lane, the rows (n, n_cols) logged by the last
        :meth:`advance` (views, valid until the next advance; none once a lane has stopped), laid
        out by ``lane.cols``; the log buffer is then free for the next stretch."""
        if self.stream is None:
            raise QuadMjError("runner: drain() is for a runner made with stream=...")
        out = []
        for lane in self.lanes:
            if lane.drained:
                out.append(lane.buf[:0])
                continue
            rows = lane.buf[: lane.n_logged]
            if len(rows):
                lane.t_last = float(rows[-1, 0])
            lane.drained = lane.code != 0  # a lane that diverged logs no more rows
            out.append(rows)
        self.clock[plant.CK.n_logged] = 0
        np.minimum(self.lanes_table[:, LN.folded], 0, out=self.lanes_table[:, LN.folded])  # (-1: done; else 0)
        return out

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.step_index / self.lanes[0].cfg.sim.physics_hz

    @property
    def done(self) -> bool:
        """At the end of the run, or no lane flies any more."""
        return self.step_index >= self.n_steps or all(lane.status != "running" for lane in self.lanes)

    # ---- the control callback ----------------------------------------------------------
    @property
    def step_function(self) -> Callable[..., None]:
        """The compiled step of this runner's lanes (``runner_step`` of :mod:`quad_mj.sim.step`,
        generated per run by :mod:`quad_mj.sim.stepgen`); call it on :attr:`step_args`."""
        return self._step_mod.runner_step

    @property
    def step_args(self) -> tuple[Any, ...]:
        """The compiled step's arguments for the stretch being stepped: MjData's arrays (qpos, qvel,
        xmat, xfrc_applied, ctrl, actuator_force), the lanes table, the arena, the stretch's
        reference rows, the clock and the timestep (s)."""
        return (*self._dargs, self.lanes_table, self.arena, self._X, self.clock, self._dt)

    def _compiled_callback(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """All lanes compiled: the callback is one compiled call, no Python work around it (the
        step keeps time and bookkeeping in the clock; divergences are read after the stretch)."""
        kern, args = self.step_function, self.step_args

        def callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            kern(*args)

        return callback

    @property
    def native(self) -> bool:
        """Does MuJoCo call the compiled step natively (:mod:`quad_mj.sim.native`: no Python, the GIL
        released)? Yes when every lane's controller is compiled, numba is on and the native
        callback can read this MuJoCo's structs, unless the runner was made with ``native=False``."""
        if self._py_lanes or self._native_wanted is False:
            return False
        return native_callback(self._step_mod.runner_step) is not None

    @property
    def needs_compile(self) -> bool:
        """Will the first :meth:`advance` compile (this combination of controllers and effects is not
        in the cache folder's index, :func:`quad_mj.sim.stepgen.compiled`) rather than load machine code?
        Never with numba off (QUAD_MJ_NO_JIT=1: nothing compiles)."""
        return JIT and not self._compiled and not compiled(self._step_mod.name)

    def compile_estimate(self) -> float:
        """Rough seconds :meth:`compile` takes when it compiles (:func:`quad_mj.notices.estimate`)."""
        mod = self._step_mod
        return notices.estimate(mod.kinds, mod.n_user, mod.drag, mod.sensors)

    def compile_description(self) -> str:
        """What :meth:`compile` compiles, in words, and roughly for how long (a first run only)."""
        mod = self._step_mod
        names = sorted({lane.cfg.controller.name for lane in self.lanes if lane.compiled})
        fx = [w for w, on in (("drag", mod.drag), ("sensors", mod.sensors)) if on]
        what = (f"the closed loop for {', '.join(names) or 'Python controllers'}"
                + (f" with {' and '.join(fx)}" if fx else ""))
        return (f"compiling {what} (first run on this machine only, about {self.compile_estimate():.0f} s on 2 cores; "
                f"cached in {active_dir()}; `quad-mj warmup` compiles ahead)")

    def compile(self) -> bool:
        """Compile this runner's step now, or load it from the cache (the first :meth:`advance` does);
        a compile is announced first (:mod:`quad_mj.notices`) and entered in the cache folder's index.
        Whether this call compiled it (False: loaded, or compiled before, or by another process
        meanwhile: :func:`quad_mj.sim.stepgen.compile_lock`)."""
        if self._compiled:
            return False
        fresh = self.needs_compile
        if fresh:
            notices.announce(self.compile_description())
        # another process compiling the same step at once: wait for it, then load what it cached
        with compile_lock(self._step_mod.name) if fresh else contextlib.nullcontext():
            fresh = self.needs_compile
            t0 = time.perf_counter()
            if not self.native and JIT:  # the callback calls the step's compiled halves (or runner_step) from Python
                import numba

                mod = self._step_mod
                args = (*self._dargs, self.lanes_table, self.arena, self._X, self.clock, self._dt)
                if self._py_lanes:
                    mod.step_begin.compile(tuple(numba.typeof(a) for a in args))
                    li = numba.typeof(0)
                    mod.step_end.compile((li, *(numba.typeof(a) for a in (*args[:2], *args[4:]))))
                else:
                    mod.runner_step.compile(tuple(numba.typeof(a) for a in args))
            if fresh:
                mark_compiled(self._step_mod.name, time.perf_counter() - t0)
        self._compiled = True
        return fresh

    def _python_callback(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """Some lanes run a Python ``update``: the step's two compiled halves around them."""
        mod = self._step_mod
        qpos, qvel, xmat, xfrc, ctrl, afrc = self._dargs
        T, W, X, clock, dt = self.lanes_table, self.arena, self._X, self.clock, self._dt
        begin = (qpos, qvel, xmat, xfrc, ctrl, afrc, T, W, X, clock, dt)
        end = (qpos, qvel, ctrl, afrc, T, W, X, clock, dt)
        step_begin, step_end = mod.step_begin, mod.step_end
        lanes = [(lane, int(T[lane.index, LN.out]), int(T[lane.index, LN.ref])) for lane in self._py_lanes]
        NOT_PENDING, NO_TICK = plant.NOT_PENDING, plant.NO_TICK

        def callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            li = step_begin(*begin)
            if li == NOT_PENDING or li == NO_TICK:
                return
            t = float((clock[plant.CK.step] - 1) * dt)
            ro0 = int(clock[plant.CK.ri]) * plant.REF_W
            for lane, out, ref0 in lanes:
                if T[lane.index, LN.code] == 0:
                    python_tick(lane, t, W, out, X, ref0 + ro0)
            step_end(li, *end)

        return callback

    def _on_mj_warning(self, msg: str) -> None:
        """MuJoCo's warning handler while the runner steps. One lane: count the warning; the first
        one ends the run at the step it belongs to (MuJoCo then resets the state and runs
        ``mj_forward`` again: the clock's code makes the callback hold from then on, so no later
        sample is logged and no tick is counted twice). More lanes: MuJoCo's reset hits every
        vehicle of the model, so the stretch ends and :meth:`step` refuses the group."""
        clock = self.clock
        self._warned.append(msg)
        if len(self.lanes) > 1:
            clock[plant.CK.code] = plant.MUJOCO_WARNING  # hold every vehicle from now on
            return
        lane = self.lanes[0]
        lane.mj_warnings += 1
        if clock[plant.CK.code] != 0:
            return
        # QACC is checked after the step's forward pass (the tick is claimed), QPOS/QVEL before it
        step = max(int(clock[plant.CK.step]) - (1 if "QACC" in msg else 0), 0)
        clock[plant.CK.code] = plant.MUJOCO_WARNING
        clock[plant.CK.div_step] = step
        self.lanes_table[0, LN.code] = plant.MUJOCO_WARNING
        self.lanes_table[0, LN.div_row] = clock[plant.CK.n_logged]
        text = msg.split(" The simulation is unstable")[0].rstrip(".")
        lane.reason = (f"MuJoCo: {text}", step * self._dt)

    def _prepare_inputs(self, k0: int, k1: int) -> None:
        """Sample every lane's reference at the control ticks of physics steps [k0, k1) into X (once for
        lanes with equal trajectories: they read the same rows), then their effects' inputs."""
        sub = self.substeps
        first = -(-k0 // sub) * sub
        t = np.arange(first, k1, sub) * self.model.opt.timestep
        nref = len(t)
        parts = [self.lanes[v].reference.sample_array(t).reshape(-1) for v in self._ref_first]
        self.lanes_table[:, LN.ref] = self._ref_block * (nref * plant.REF_W)
        o = len(parts) * nref * plant.REF_W
        for v, lane in enumerate(self.lanes):  # then each lane's wind rows and sensor normals
            fx = lane.effects
            if fx is None:
                continue
            fx.prepare(k0, k1)
            self.lanes_table[v, LN.wind], self.lanes_table[v, LN.noise] = o, o + fx.wind_rows.size
            parts += [fx.wind_rows, fx.noise]
            o += fx.wind_rows.size + fx.noise.size
        X = (parts[0] if len(parts) == 1 else np.concatenate(parts)) if parts else np.zeros(0)
        self._X = np.ascontiguousarray(X)  # (one trajectory's rows: the sampled array itself)
        self.clock[plant.CK.ri] = 0
        self.clock[plant.CK.chunk0] = k0

    # ---- stepping ----------------------------------------------------------------------
    def advance(self, n: int) -> None:
        """Advance every lane up to ``n`` physics steps (fewer at the end of the run or when no lane
        flies any more); the lanes that diverged get their status.

        Raises:
          QuadMjError: MuJoCo warned while more than one lane shares the model (its reset of the
            state hits every vehicle: such runs must fly one by one).
          Exception: anything the controller or an event raised (``status`` says when).
        """
        if self.done:
            return
        if self.stream is not None and self.n_logged:
            raise QuadMjError("runner: a streaming runner's rows must be drained after every advance")
        self.compile()
        m, d = self.model, self.data
        k = self.step_index
        end = min(k + min(n, self.stream or n), self.n_steps)
        self._prepare_inputs(k, end)
        if self.before_stretch is not None:
            self.before_stretch(self)
        clock = self.clock
        clock[plant.CK.fold_at] = end - 1 if self.stream is not None else -1  # (the metrics folded then)
        reg = None
        if not self.install_callback:
            installed: Any = contextlib.nullcontext()
        elif self.native:  # MuJoCo calls the compiled step itself, finding this MjData's arrays in a registry
            nat = native_callback(self._step_mod.runner_step)
            assert nat is not None
            reg = nat.register(m, d, self.lanes_table, self.arena, self._X, clock)
            installed = _SHARED.installed(nat.pointer, self._on_mj_warning)
        else:
            cb = self._python_callback() if self._py_lanes else self._compiled_callback()
            installed = control_callback(cb, self._on_mj_warning)
        self._warned: list[str] = []
        mj_step = mujoco.mj_step
        try:
            with installed:
                while k < end and clock[plant.CK.code] == 0:
                    for lane in self._drops.get(k, ()):
                        if lane.code == 0:
                            lane.drop_mass()
                    stop = min([e for e in self._drops if k < e < end], default=end)
                    mj_step(m, d, stop - k)  # one C call for the stretch; the callback runs every step
                    k = stop
            if reg is not None and reg.code() != 0:
                from quad_mj.sim.native import CODE_NAMES

                raise QuadMjError(f"native control callback: {CODE_NAMES.get(reg.code(), reg.code())}")
        except Exception as e:
            k = int(clock[plant.CK.step])
            self.step_index = k
            for lane in self.lanes:
                if lane.status == "running":
                    lane.status = (f"failed at t={max(k - 1, 0) / lane.cfg.sim.physics_hz:.4f} s: "
                                   f"{type(e).__name__}: {e}")
            raise
        finally:
            if reg is not None:
                reg.close()
        if self._warned and len(self.lanes) > 1:
            raise QuadMjError(f"batch: MuJoCo warned in the group ({self._warned[0]}); it resets every vehicle "
                              "of the model, so the group's runs must fly one by one")
        if clock[plant.CK.code] != 0:  # no lane flies any more: the run ends at that step
            k = int(clock[plant.CK.div_step]) + 1
        self.step_index = k
        if self.stream is not None:  # rows the step could not fold (a MuJoCo warning stopped it): here
            reduce.fold_rest(self.lanes_table, self.arena, clock)
        for lane in self.lanes:
            lane.sync()
            if lane.status != "running":
                continue
            code = lane.code
            if code:
                what, t = lane.reason or (lane.divergence_reason(code), float(lane.p.div_t[0]))
                lane.reason = (what, t)
                lane.status = lane.status_text(what, t)
            elif k >= self.n_steps:
                lane.status = "completed"


def native_callback(step: Any) -> Any:
    """:func:`quad_mj.sim.native.native_callback`, imported on first use (it loads numba's C-callback machinery)."""
    from quad_mj.sim.native import native_callback as build
    return build(step)
