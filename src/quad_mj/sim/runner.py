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
numbers are the same (``tests/test_runner.py``). Timed events (the mass drop) fire between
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
import dataclasses
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quad_mj import notices
from quad_mj.config import Config, ControllerCfg, revalidate
from quad_mj.controllers.base import Controller, get_controller, load_module, make_controller, runs_compiled
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.jit import JIT, active_dir
from quad_mj.paths import resolve_model
from quad_mj.plant.disturbances import Disturbance
from quad_mj.plant.events import set_body_mass
from quad_mj.plant.wind import GustCfg
from quad_mj.references import Reference, make_reference
from quad_mj.sim import kernels as plant
from quad_mj.sim.effects import Effects, disable_native_fluid, uses_native_fluid
from quad_mj.sim.kernels import (
    L_BODY,
    L_CA,
    L_CO,
    L_CODE,
    L_DIVROW,
    L_EFF,
    L_KIND,
    L_LOG,
    L_NCOL,
    L_NOISE,
    L_NU,
    L_OUT,
    L_PARK,
    L_QA,
    L_REF,
    L_SO,
    L_VA,
    L_WIND,
    LANE,
)
from quad_mj.sim.stepgen import compiled, mark_compiled, step_module
from quad_mj.types import RefSample, State
from quad_mj.vehicle.airframe import (
    Airframe,
    airframe_from_model,
    apply_com_offset,
    apply_mismatch,
    load_model,
    mass_properties,
    scale_model,
)
from quad_mj.vehicle.groups import LanesCoupledError, floor_lift, group_model, lane_coupling
from quad_mj.vehicle.groups import lane_prefix as _prefix
from quad_mj.vehicle.mixer import Mixer, fill_mixer

__all__ = ["Runner", "Lane", "control_callback", "log_dict", "rows_dict", "lifted", "check_memory", "available_memory",
           "group_key", "INTEGRATORS"]

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _drop_warning(msg: str) -> None:
    """The warning handler when no run listens: MuJoCo's text is dropped (not printed and not
    appended to ./MUJOCO_LOG.TXT); the runs that step see their own warnings."""


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None] | None,
                     warning: Callable[[str], None] | None = None) -> Iterator[None]:
    """Install ``fn`` as MuJoCo's global control callback and ``warning`` as its warning
    handler (``mju_user_warning``: MuJoCo then neither prints nor writes MUJOCO_LOG.TXT);
    restore the previous ones on exit, also when an exception escapes."""
    if _SHARED.users:
        raise QuadMjError("a Python control callback cannot be installed while native runners step in other "
                          "threads (MuJoCo has one control callback)")
    prev = mujoco.get_mjcb_control()
    prev_w = mujoco.get_mju_user_warning()
    mujoco.set_mjcb_control(fn)
    mujoco.set_mju_user_warning(warning or _drop_warning)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(prev)
        mujoco.set_mju_user_warning(prev_w)


class _SharedNative:
    """The native callback installed once for every thread that steps a native runner.

    MuJoCo's control callback and warning handler are process-global. Runners stepping in
    several threads at once all use the same native callback (it finds each MjData's arrays
    in its registry), so it is installed when the first enters and restored when the last
    leaves; MuJoCo warnings are routed to the runner of the thread that raised them (MuJoCo
    calls the handler in the thread that steps)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.users = 0
        self.pointer: Any = None
        self.prev: Any = None
        self.prev_w: Any = None
        self.routes: dict[int, Callable[[str], None]] = {}

    def route(self, msg: str) -> None:
        fn = self.routes.get(threading.get_ident())
        if fn is not None:
            fn(msg)

    @contextlib.contextmanager
    def installed(self, pointer: Any, warning: Callable[[str], None]) -> Iterator[None]:
        tid = threading.get_ident()
        with self.lock:
            if self.users == 0:
                self.prev, self.prev_w = mujoco.get_mjcb_control(), mujoco.get_mju_user_warning()
                mujoco.set_mjcb_control(pointer)
                mujoco.set_mju_user_warning(self.route)
                self.pointer = pointer
            elif pointer is not self.pointer:
                raise QuadMjError("native runners of two different compiled steps cannot step in threads at once "
                                  "(MuJoCo has one control callback)")
            self.users += 1
            self.routes[tid] = warning
        try:
            yield
        finally:
            with self.lock:
                self.routes.pop(tid, None)
                self.users -= 1
                if self.users == 0:
                    mujoco.set_mjcb_control(self.prev)
                    mujoco.set_mju_user_warning(self.prev_w)
                    self.pointer = self.prev = self.prev_w = None


_SHARED = _SharedNative()


def available_memory() -> int | None:
    """Bytes the kernel says can be allocated without swapping (``MemAvailable`` of
    /proc/meminfo); None where that is not known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


#: a run holds its log once in the arena, once more as the log dict, and the CSV text
#: (~17 characters per value) while it is written: about 4x the log's float64 bytes
LOG_MEMORY_FACTOR = 4


def check_memory(n_rows: int, n_cols: int, copies: int = 1) -> None:
    """Refuse a log of ``n_rows`` x ``n_cols`` float64 (times ``copies`` runs) that the
    machine cannot hold (see :data:`LOG_MEMORY_FACTOR`), before anything is allocated.

    Raises:
      ConfigError: naming sim.duration, with the size needed and the size available.
    """
    need = LOG_MEMORY_FACTOR * 8 * n_rows * n_cols * copies
    avail = available_memory()
    if avail is not None and need > avail:
        raise ConfigError(f"sim.duration: the log ({n_rows} samples x {n_cols} columns"
                          + (f" x {copies} runs" if copies > 1 else "")
                          + f") needs about {need / 2**30:.3g} GiB, more than the {avail / 2**30:.3g} GiB "
                          "available; shorten sim.duration, lower sim.physics_hz or raise sim.log_every")


def spin_up(m: mujoco.MjModel, d: mujoco.MjData, ca: int, nu: int) -> None:
    """Start every lagged motor among actuators [ca, ca+nu) at its command in d.ctrl: the vehicle
    starts hovering with its motors spun up, not from a standstill (d.act = the command)."""
    for a in range(ca, ca + nu):
        adr = int(m.actuator_actadr[a])
        if adr >= 0:
            d.act[adr] = d.ctrl[a]


def lifted(m: mujoco.MjModel, af: Airframe, cfg: Config) -> Config:
    """``cfg``, or with ``sim.floor_lift`` and a start that touches the world (a floor), a copy
    whose start and trajectory (``trajectory.offset``) are raised by :func:`quad_mj.vehicle.groups.floor_lift`.

    Raises:
      ConfigError: naming sim.floor_lift, when no height up to 100 m clears the start.
    """
    if not cfg.sim.floor_lift:
        return cfg
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, af.body_name)
    dz = floor_lift(m, root, cfg.sim.initial_position, cfg.sim.initial_yaw, cfg.sim.floor_clearance)
    if dz == 0.0:
        return cfg
    out = copy.deepcopy(cfg)
    out.sim.initial_position[2] += dz
    out.trajectory.offset[2] += dz
    return out


def log_dict(buf: np.ndarray, cols: dict[str, slice], af: Airframe, status: str, controller: str,
             copy: bool = True) -> dict[str, Any]:
    """The documented log dict from rows ``buf`` (N, n_cols) laid out by ``cols``: copies, or
    (``copy=False``) views of ``buf``, for a caller that reduces the log before the buffer goes."""
    out: dict[str, Any] = {}
    for name, sl in cols.items():
        v = buf[:, sl].copy() if copy else buf[:, sl]
        out[name] = v[:, 0] if name in ("t", "mass") else v
    out["ctrl_range"] = np.stack([af.lo, af.hi], axis=1)
    out["actuator_names"] = np.array([r.name for r in af.rotors])
    out["status"] = status
    out["controller"] = controller
    return out


def rows_dict(rows: np.ndarray, cols: dict[str, slice]) -> dict[str, np.ndarray]:
    """Views of log rows (n, n_cols) laid out by ``cols``, by field (``t`` and ``mass`` (n,), the others (n, k))."""
    out = {}
    for name, sl in cols.items():
        v = rows[:, sl]
        out[name] = v[:, 0] if name in ("t", "mass") else v
    return out


def group_key(cfg: Config) -> tuple:
    """Configs with equal keys can fly as lanes of one runner (one airframe file, one time base)."""
    s = cfg.sim
    return (cfg.model.path, cfg.model.body, cfg.model.thrust_scale, cfg.model.inertia_scale, s.physics_hz,
            s.control_hz, s.duration, s.integrator, s.log_every, cfg.plant.motor_tau, cfg.plant.motor_dyntype,
            cfg.drag.body)


_GROUP_KEYS = ("model.path, model.body, model.thrust_scale, model.inertia_scale, sim.physics_hz, sim.control_hz, "
               "sim.duration, sim.integrator, sim.log_every, plant.motor_tau, plant.motor_dyntype, drag.body")


def controller_cfg(cfg: Config, dt_control: float) -> ControllerCfg:
    """``cfg.controller`` as the controller is built with: ``actuators.delay`` None (the default)
    becomes the sensors' delay, ``sensors.delay_ticks`` control periods of dt_control s (the actuator
    rule needs it; :mod:`quad_mj.controllers.lag`)."""
    c = cfg.controller
    if c.actuators.delay is None:
        c = dataclasses.replace(c, actuators=dataclasses.replace(c.actuators,
                                                                 delay=cfg.sensors.delay_ticks * dt_control))
    return c


def _controller_class(cfg: Config) -> type[Controller]:
    """The class of ``cfg.controller.name``, importing ``controller.module`` first when the name is not
    registered in this process (a worker that received the config, not loaded it)."""
    try:
        return get_controller(cfg.controller.name)
    except ConfigError:
        if not cfg.controller.module:
            raise
        load_module(cfg.controller.module)
        return get_controller(cfg.controller.name)


def step_needs(lanes: Sequence[Lane]) -> tuple[list[Any], bool, bool]:
    """What the compiled step of these lanes must reach (:func:`quad_mj.sim.stepgen.step_module`'s
    arguments): the compiled lanes' controller kernels, whether any lane has drag on, any the sensors."""
    kernels = [type(lane.controller).compiled_kernel() for lane in lanes if lane.compiled]
    fx = [lane.effects for lane in lanes if lane.effects is not None]
    return kernels, any(e.drag_on for e in fx), any(e.sensing for e in fx)


class Lane:
    """One vehicle of a :class:`Runner` (see the module docstring). Built by the runner only."""

    def __init__(self, runner: Runner, index: int, cfg: Config, controller: Controller, body: int) -> None:
        self.runner = runner
        self.index = index
        self.cfg = cfg
        af = self.airframe = runner.airframe
        nom = cfg.controller.nominal
        self.nominal = af.nominal(nom.mass_scale, nom.inertia_scale)
        """The airframe the controller is built with (model mismatch: ``controller.nominal``)."""
        self.controller = controller
        self.compiled = runs_compiled(controller)
        """True when the runner's compiled step runs this lane's controller (else its Python update)."""
        self.mixer = Mixer(self.nominal, cfg.controller.limits.hold_collective)
        self.reference: Reference = make_reference(cfg.trajectory)
        self.disturbance = Disturbance(cfg.disturbance)
        self.body = body
        self.state = State()
        """The state the controller saw at the last tick (updated after each call of step)."""
        self.ref = RefSample()
        self.status = "running"
        self.mj_warnings = 0
        """MuJoCo warnings raised while this lane stepped alone (the first one ends the run)."""
        self.reason: tuple[str, float] | None = None
        self.t_last: float | None = None
        """A streaming runner's lane: the time of the last row drained, s (None: none yet)."""
        self.drained = False
        """A streaming runner's lane: its last rows were drained (it stopped)."""
        m = runner.model
        self._mass0 = float(m.body_mass[body])
        self._inertia0 = m.body_inertia[body].copy()
        off = np.asarray(cfg.plant.com_offset, dtype=float)
        if np.any(off != 0):  # the plant's CoM moves, the controller keeps the MJCF's (apply_mismatch)
            apply_com_offset(m, body, off)
            self._plant0 = mass_properties(m, body)[:3]
        else:
            self._plant0 = (af.mass, af.inertia, af.com_offset)
        fx = Effects(cfg, m, body, str(runner.model_path))
        self.effects: Effects | None = fx if fx.enabled else None
        """The lane's wind, drag and sensors (:mod:`quad_mj.sim.effects`); None when all are off."""
        md = cfg.events.mass_drop
        sc = cfg.sim
        self.drop_step = int(round(md.time * sc.physics_hz)) if md.enabled and md.fraction > 0 else -1

    def _bind(self, W: np.ndarray, so: int, lo: int, n_log: int, ncols: int) -> None:
        """Take the arena blocks: the PLANT workspace at W[so:], the log rows at W[lo:]."""
        af, cfg = self.airframe, self.cfg
        self.p = plant.plant_layout(af.nu).views(W, so)
        """Named views of the lane's PLANT workspace (:data:`quad_mj.sim.kernels.PLANT`)."""
        self.buf = W[lo : lo + n_log * ncols].reshape(n_log, ncols)
        """The lane's log rows (n_log, ncols), written by the compiled step."""
        self.cols = plant.log_columns(af.nu)
        p = self.p
        fill_mixer(p.mixer, 0, self.mixer.P, self.mixer.lo, self.mixer.hi, self.mixer.hold)
        dist = self.disturbance
        p.dist_on[0] = 1.0 if dist.enabled else 0.0
        p.inertia[:] = af.inertia_diag
        p.gyro_h[0] = af.rotor_inertia * af.rotor_speed if cfg.plant.gyroscopic else 0.0
        p.dist_amp[:], p.dist_omega[:], p.dist_phase[:] = dist.amplitude, dist.omega, dist.phase
        off = af.com_offset
        p.com_on[0] = 0.0 if np.allclose(off, 0) else 1.0
        p.com[:] = off
        p.box_min[:], p.box_max[:] = cfg.sim.box
        p.div_err2[0] = cfg.verdict.diverge_error ** 2

    # ---- the plant's mass properties ----------------------------------------------------
    def restore_plant(self) -> None:
        """The vehicle body's original mass and inertia (after events), and the constants."""
        m, b = self.runner.model, self.body
        if m.body_mass[b] != self._mass0 or np.any(m.body_inertia[b] != self._inertia0):
            set_body_mass(m, self.runner.data, b, self._mass0, self._inertia0)
        self._set_plant(*self._plant0)  # the original vehicle's (with its CoM offset, if any)

    def update_plant(self) -> None:
        """The plant's true mass and inertia (the whole vehicle) into ``mass`` and the loads."""
        mass, inertia, com, _ = mass_properties(self.runner.model, self.body)
        self._set_plant(mass, inertia, com)

    def _set_plant(self, mass: float, inertia: np.ndarray, com: np.ndarray) -> None:
        m, b = self.runner.model, self.body
        self.mass = mass
        """The plant's true mass now (the vehicle's subtree), kg."""
        p = self.p
        p.mass[0] = mass
        p.inertia[:] = np.diag(inertia)
        r = com - m.body_ipos[b]  # vehicle CoM relative to the body's own CoM, body frame
        p.loff_on[0] = 0.0 if np.allclose(r, 0, atol=1e-12) else 1.0
        p.loff[:] = r

    def drop_mass(self, fraction: float | None = None) -> None:
        """Remove ``fraction`` of the vehicle's current mass now (default: the configured one).

        The mass comes off the free body (a payload at its CoM); with
        ``events.mass_drop.scale_inertia`` that body's inertia shrinks in proportion.

        Raises:
          ConfigError: the fraction is outside [0, 1) or more than the free body carries.
        """
        md = self.cfg.events.mass_drop
        f = md.fraction if fraction is None else fraction
        if not 0 <= f < 1:
            raise ConfigError(f"events.mass_drop.fraction: must be in [0, 1), got {f}")
        m, b = self.runner.model, self.body
        removed = f * self.mass
        root = float(m.body_mass[b])
        if removed >= root:
            raise ConfigError(f"events.mass_drop.fraction: {f:g} of the vehicle ({self.mass:.4g} kg) is more than "
                              f"its body '{self.airframe.body_name}' carries ({root:.4g} kg)")
        k = (root - removed) / root
        inertia = m.body_inertia[b] * k if md.scale_inertia else None
        set_body_mass(m, self.runner.data, b, root - removed, inertia)
        self.update_plant()

    # ---- the air ------------------------------------------------------------------------
    def add_gust(self, gust: GustCfg) -> None:
        """Add a discrete gust to this lane's wind without a restart (``gust.time`` >= now): the
        lane's config becomes a copy with it appended to ``wind.gusts``
        (:meth:`quad_mj.sim.effects.Effects.add_gust`, whose errors it raises; ConfigError without drag)."""
        if self.effects is None:
            raise ConfigError(f"wind.gusts[{len(self.cfg.wind.gusts)}]: the air acts on the vehicle only through "
                              "drag: a gust needs drag.rotor and/or drag.body on from the start of the run "
                              "(docs/robustness.md)")
        self.cfg = self.effects.add_gust(gust, self.runner.time)

    def air_velocity(self) -> np.ndarray:
        """(3,) the air velocity at the vehicle over the last physics step taken, world frame, m/s
        (the wind field is uniform in space); before the first step the mean wind; zeros without drag
        (the air then does not act)."""
        fx, r = self.effects, self.runner
        if fx is None or fx.wind is None:
            return np.zeros(3)
        rows = fx.wind_rows.size // 3
        i = r.step_index - 1 - int(r.clock[plant.C_K0])  # the last step's row in the last chunk
        if r.step_index == 0 or rows == 0:
            return fx.wind.mean.copy()
        return fx.air_velocity(min(max(i, 0), rows - 1))

    # ---- state and results --------------------------------------------------------------
    @property
    def code(self) -> int:
        """0 while flying, else the divergence code (:mod:`quad_mj.sim.kernels`)."""
        return int(self.runner.lanes_table[self.index, L_CODE])

    @property
    def n_logged(self) -> int:
        """Log rows written so far."""
        if self.code:
            return int(self.runner.lanes_table[self.index, L_DIVROW])
        return int(self.runner.clock[plant.C_NLOGGED])

    def sync(self) -> None:
        """The Controller attributes and ``state`` from the workspaces (after compiled steps)."""
        c = self.controller
        if self.compiled:
            c.read_outputs()  # type: ignore[attr-defined]
        st, ST = self.state, self.p.state
        for i, name in enumerate(State.__slots__):
            setattr(st, name, float(ST[i]))

    def divergence_reason(self, code: int) -> str:
        """The quantity behind a kernel's divergence code, in words (from the workspace)."""
        ST = self.p.state
        if code == plant.NONFINITE_STATE:
            for i, name in enumerate(State.__slots__[1:], start=1):
                if not math.isfinite(ST[i]):
                    return f"non-finite state: {name} = {ST[i]}"
            return "non-finite state"
        if code == plant.OUT_OF_BOX:
            (bx0, by0, bz0), (bx1, by1, bz1) = self.p.box_min.tolist(), self.p.box_max.tolist()
            return (f"position ({ST[1]:.3g}, {ST[2]:.3g}, {ST[3]:.3g}) m left the box "
                    f"[{bx0:g}, {bx1:g}] x [{by0:g}, {by1:g}] x [{bz0:g}, {bz1:g}]")
        if code == plant.OFF_TRACK:
            t = float(self.p.div_t[0])
            r = self.reference.sample_array(np.array([t]))[0, :3]
            e = math.dist(ST[1:4], r)
            return (f"position ({ST[1]:.3g}, {ST[2]:.3g}, {ST[3]:.3g}) m is {e:.4g} m from the reference "
                    f"({r[0]:.3g}, {r[1]:.3g}, {r[2]:.3g}) m, beyond verdict.diverge_error = "
                    f"{self.cfg.verdict.diverge_error:g} m")
        c = self.controller
        if self.compiled:
            c.read_outputs()  # type: ignore[attr-defined]
        return f"controller output is not finite (U_t={c.ut}, tau=({c.tx}, {c.ty}, {c.tz}))"

    def status_text(self, what: str, t: float) -> str:
        """The status of a lane that diverged at ``t`` (s) because of ``what``."""
        n = self.n_logged
        t_end = self.buf[n - 1, 0] if n else self.t_last  # (a streaming runner: the last drained row)
        end = f"the log ends at t={t_end:.4f} s" if t_end is not None else "nothing was logged"
        w = self.mj_warnings
        warn = f", {w} MuJoCo warning{'s' if w != 1 else ''}" if w else ""
        return f"diverged at t={t:.4f} s: {what} ({end}{warn})"

    def log_rows(self, idx: slice | np.ndarray, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """Logged samples ``idx`` (below ``n_logged``) of the named fields, without copying the whole
        log (views for a slice): for viewers that poll the log while it grows."""
        rows = self.buf[: self.n_logged][idx]
        out = {}
        for k in keys or tuple(self.cols):
            v = rows[:, self.cols[k]]
            out[k] = v[:, 0] if k in ("t", "mass") else v
        return out

    def log(self, copy: bool = True) -> dict[str, Any]:
        """The log so far as the documented dict of arrays: copies, or (``copy=False``) views of the
        runner's arena, valid until the runner is reset or gone (a worker reducing it to metrics:
        copying a 20 s, 1 kHz log costs more than its metrics).

        Raises:
          QuadMjError: a streaming runner (``stream=...``) keeps no whole-run log.
        """
        if self.runner.stream is not None:
            raise QuadMjError("runner: a streaming runner keeps no log (its rows are drained as it flies)")
        return log_dict(self.buf[: self.n_logged], self.cols, self.airframe,
                        self.status if self.status != "running" else "incomplete", self.cfg.controller.name,
                        copy)


class Runner:
    """1..G lanes stepped together by MuJoCo (see the module docstring).

    Args:
      cfgs: one config per lane; with more than one they must share the airframe file and the
        time base (:func:`group_key`).
      controllers: per lane, a controller instance to use instead of ``cfg.controller.name``
        (None: built from the config).

    Raises:
      ConfigError, ModelError: bad config or airframe, or configs that cannot share a model.
    """

    def __init__(self, cfgs: Sequence[Config], controllers: Sequence[Controller | None] | None = None, *,
                 native: bool | None = None, stream: int | None = None) -> None:
        self._native_wanted = native
        if stream is not None and (isinstance(stream, bool) or not isinstance(stream, int) or stream < 1):
            raise ConfigError(f"runner: stream must be an integer >= 1 (physics steps), got {stream!r}")
        self.stream = stream
        """None: the log holds the whole run; else physics steps per :meth:`advance` at most, the log
        holds that many steps' rows and :meth:`drain` hands them over after each call (a caller
        that reduces the log as it goes, such as a sweep, keeps no whole-run log)."""
        self._compiled = False
        if not cfgs:
            raise ConfigError("batch: no configs")
        for c in cfgs:  # a Config changed after load_config fails here, naming the key
            revalidate(c)
        if len({group_key(c) for c in cfgs}) > 1:
            raise ConfigError(f"batch: configs differ in airframe or time base ({_GROUP_KEYS})")
        G = len(cfgs)
        cfg0 = cfgs[0]
        sc = cfg0.sim
        self.model_path = path = resolve_model(cfg0.model.path)
        solo = self._vehicle_model(cfg0, path)
        self.airframe = af = airframe_from_model(solo, str(path), cfg0.model.body)
        cfgs = [lifted(solo, af, cfg) for cfg in cfgs]
        if G == 1:
            self.model = m = solo
        else:
            why = lane_coupling(solo, mujoco.mj_name2id(solo, mujoco.mjtObj.mjOBJ_BODY, af.body_name))
            if why is not None:
                raise LanesCoupledError(f"batch: {path}: {why}: constraint forces would couple the vehicles of one "
                                        "model, so they fly one by one (quad-mj sweep --batch does so by itself)")
            self.model = m = group_model(path, af.body_name, G, cfg0.plant.motor_tau, cfg0.plant.motor_dyntype)
            scale_model(m, cfg0.model.thrust_scale, cfg0.model.inertia_scale)
            m.opt.timestep, m.opt.integrator = solo.opt.timestep, solo.opt.integrator
        self.data = mujoco.MjData(m)
        self.substeps = sc.substeps
        self.dt_control = self.substeps / sc.physics_hz
        self.n_steps = int(round(sc.duration * sc.physics_hz))
        self.n_log = (self.n_steps // self.substeps) // sc.log_every + 1
        if stream is not None:  # the most rows one advance(stream) can log: ceil(ceil(stream / sub) / every)
            ticks = -(-stream // self.substeps)
            self.n_log = min(self.n_log, -(-ticks // sc.log_every))
        ncols = plant.row_width(af.nu)
        check_memory(self.n_log, ncols, G)
        for cfg in cfgs:  # refuse a CoM offset the vehicle cannot hover with, before touching the model
            if any(cfg.plant.com_offset):
                apply_mismatch(copy.copy(solo), af, com_offset=cfg.plant.com_offset)
        if cfg0.drag.body and uses_native_fluid(m):  # the drag kernel applies MuJoCo's fluid model itself
            disable_native_fluid(m)
        ctrls = list(controllers) if controllers is not None else [None] * G
        ctrls = [c or make_controller(_controller_class(cfg), af.nominal(cfg.controller.nominal.mass_scale,
                                                                         cfg.controller.nominal.inertia_scale),
                                      controller_cfg(cfg, self.dt_control), self.dt_control)
                 for c, cfg in zip(ctrls, cfgs)]
        self.lanes = [Lane(self, v, cfg, c, self._body(v)) for v, (cfg, c) in enumerate(zip(cfgs, ctrls))]
        # ---- the arena: per lane [PLANT | controller workspace | log rows] ------------------
        S = plant.plant_layout(af.nu).size
        sizes = [lane.controller.ws.size if lane.compiled else plant.OUT.size for lane in self.lanes]
        esz = [lane.effects.block.size if lane.effects is not None else 0 for lane in self.lanes]
        total = sum(S + c + self.n_log * ncols + e for c, e in zip(sizes, esz))
        self.arena = W = np.zeros(total)
        self.lanes_table = T = np.zeros((G, LANE.size), dtype=np.int64)
        self._step_mod = step_module(*step_needs(self.lanes))
        o = 0
        for v, (lane, C) in enumerate(zip(self.lanes, sizes)):
            so, co, lo = o, o + S, o + S + C
            eo = lo + self.n_log * ncols
            o = eo + esz[v]
            lane._bind(W, so, lo, self.n_log, ncols)
            if lane.effects is not None:
                lane.effects.bind(W, eo)
            T[v, L_EFF] = eo if lane.effects is not None else -1
            c = lane.controller
            if lane.compiled:
                c.bind(W[co : co + C])  # type: ignore[attr-defined]
                out, kind = co + c.out_offset, self._step_mod.kind_of(type(c).compiled_kernel())  # type: ignore
            else:
                out, kind = co, -1
            b = lane.body
            jnt = int(m.body_jntadr[b])
            a0 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, _prefix(v) + af.rotors[0].name)
            T[v, [L_QA, L_VA, L_BODY, L_CA, L_NU]] = (m.jnt_qposadr[jnt], m.jnt_dofadr[jnt], b, a0, af.nu)
            T[v, [L_SO, L_CO, L_OUT, L_KIND, L_LOG, L_NCOL, L_PARK]] = (so, co, out, kind, lo, ncols,
                                                                       1 if G > 1 else 0)
        self._py_lanes = [lane for lane in self.lanes if not lane.compiled]
        # lanes with equal trajectories share one block of reference rows in X (sampled once per chunk)
        self._ref_first: list[int] = []  # the first lane of each block
        blocks = []
        for lane in self.lanes:
            j = next((j for j, f in enumerate(self._ref_first) if self.lanes[f].cfg.trajectory == lane.cfg.trajectory),
                     len(self._ref_first))
            if j == len(self._ref_first):
                self._ref_first.append(lane.index)
            blocks.append(j)
        self._ref_block = np.array(blocks, dtype=np.int64)  # lane -> its block
        cps = 4 if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1  # callback calls per mj_step
        self.clock = plant.new_clock(self.substeps, sc.log_every, self.n_log, cps)
        self._dt = float(m.opt.timestep)
        self._X = np.zeros(0)
        self._drops: dict[int, list[Lane]] = {}
        for lane in self.lanes:
            if lane.drop_step >= 0:
                self._drops.setdefault(lane.drop_step, []).append(lane)
        d = self.data
        self._dargs = (d.qpos, d.qvel, d.xmat.reshape(-1), d.xfrc_applied.reshape(-1), d.ctrl, d.actuator_force)
        self.reset()

    @staticmethod
    def _vehicle_model(cfg: Config, path: Path) -> mujoco.MjModel:
        m = load_model(path, cfg.plant.motor_tau, cfg.plant.motor_dyntype)
        m.opt.timestep = 1.0 / cfg.sim.physics_hz
        if cfg.sim.integrator != "model":
            m.opt.integrator = INTEGRATORS[cfg.sim.integrator]
        scale_model(m, cfg.model.thrust_scale, cfg.model.inertia_scale)
        return m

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
            qa, ca = int(T[v, L_QA]), int(T[v, L_CA])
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
        T[:, L_CODE] = 0
        T[:, L_DIVROW] = 0
        self.step_index = 0
        plant.reset_clock(self.clock)
        # (the logs are not cleared: rows past n_logged are never read, and are written before they are)
        mujoco.mj_forward(m, d)

    @property
    def n_logged(self) -> int:
        """Log rows written so far (by every lane still flying)."""
        return int(self.clock[plant.C_NLOGGED])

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
        self.clock[plant.C_NLOGGED] = 0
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
    def _compiled_callback(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """All lanes compiled: the callback is one compiled call, no Python work around it (the
        step keeps time and bookkeeping in the clock; divergences are read after the stretch)."""
        kern, args = self._step_mod.runner_step, (*self._dargs, self.lanes_table, self.arena, self._X, self.clock,
                                                  self._dt)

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
        return _native_callback(self._step_mod.runner_step) is not None

    @property
    def needs_compile(self) -> bool:
        """Will the first :meth:`advance` compile (this combination of controllers and effects is not
        in the cache folder's index, :func:`quad_mj.sim.stepgen.compiled`) rather than load machine code?"""
        return not self._compiled and not compiled(self._step_mod.name)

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

    def compile(self) -> None:
        """Compile this runner's step now, or load it from the cache (the first :meth:`advance` does);
        a compile is announced first (:mod:`quad_mj.notices`) and entered in the cache folder's index."""
        if self._compiled:
            return
        fresh = self.needs_compile
        if fresh:
            notices.announce(self.compile_description())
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

    def _python_callback(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """Some lanes run a Python ``update``: the step's two compiled halves around them."""
        mod = self._step_mod
        qpos, qvel, xmat, xfrc, ctrl, afrc = self._dargs
        T, W, X, clock, dt = self.lanes_table, self.arena, self._X, self.clock, self._dt
        begin = (qpos, qvel, xmat, xfrc, ctrl, afrc, T, W, X, clock, dt)
        end = (qpos, qvel, ctrl, afrc, T, W, X, clock, dt)
        step_begin, step_end = mod.step_begin, mod.step_end
        lanes = [(lane, int(T[lane.index, L_OUT]), int(T[lane.index, L_REF])) for lane in self._py_lanes]
        NOT_PENDING, NO_TICK = plant.NOT_PENDING, plant.NO_TICK

        def callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            li = step_begin(*begin)
            if li == NOT_PENDING or li == NO_TICK:
                return
            t = float((clock[plant.C_STEP] - 1) * dt)
            ro0 = int(clock[plant.C_RI]) * plant.REF_W
            for lane, out, ref0 in lanes:
                if T[lane.index, L_CODE] == 0:
                    _python_tick(lane, t, W, out, X, ref0 + ro0)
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
            clock[plant.C_CODE] = plant.MUJOCO_WARNING  # hold every vehicle from now on
            return
        lane = self.lanes[0]
        lane.mj_warnings += 1
        if clock[plant.C_CODE] != 0:
            return
        # QACC is checked after the step's forward pass (the tick is claimed), QPOS/QVEL before it
        step = max(int(clock[plant.C_STEP]) - (1 if "QACC" in msg else 0), 0)
        clock[plant.C_CODE] = plant.MUJOCO_WARNING
        clock[plant.C_DIVSTEP] = step
        self.lanes_table[0, L_CODE] = plant.MUJOCO_WARNING
        self.lanes_table[0, L_DIVROW] = clock[plant.C_NLOGGED]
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
        self.lanes_table[:, L_REF] = self._ref_block * (nref * plant.REF_W)
        o = len(parts) * nref * plant.REF_W
        for v, lane in enumerate(self.lanes):  # then each lane's wind rows and sensor normals
            fx = lane.effects
            if fx is None:
                continue
            fx.prepare(k0, k1)
            self.lanes_table[v, L_WIND], self.lanes_table[v, L_NOISE] = o, o + fx.wind_rows.size
            parts += [fx.wind_rows, fx.noise]
            o += fx.wind_rows.size + fx.noise.size
        X = np.concatenate(parts) if parts else np.zeros(0)
        self._X = np.ascontiguousarray(X)
        self.clock[plant.C_RI] = 0
        self.clock[plant.C_K0] = k0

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
        clock = self.clock
        reg = None
        if self.native:  # MuJoCo calls the compiled step itself, finding this MjData's arrays in a registry
            nat = _native_callback(self._step_mod.runner_step)
            assert nat is not None
            reg = nat.register(m, d, self.lanes_table, self.arena, self._X, clock)
            installed: Any = _SHARED.installed(nat.pointer, self._on_mj_warning)
        else:
            cb = self._python_callback() if self._py_lanes else self._compiled_callback()
            installed = control_callback(cb, self._on_mj_warning)
        self._warned: list[str] = []
        mj_step = mujoco.mj_step
        try:
            with installed:
                while k < end and clock[plant.C_CODE] == 0:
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
            k = int(clock[plant.C_STEP])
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
        if clock[plant.C_CODE] != 0:  # no lane flies any more: the run ends at that step
            k = int(clock[plant.C_DIVSTEP]) + 1
        self.step_index = k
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


def _python_tick(lane: Lane, t: float, W: np.ndarray, out: int, X: np.ndarray, ro: int) -> None:
    """A Python controller's tick: the state and reference into its records, ``update``, and
    its wrench and attitude reference into its OUT block of the arena."""
    st, ST = lane.state, lane.p.state
    for i, name in enumerate(State.__slots__):
        setattr(st, name, float(ST[i]))
    ref = lane.ref
    for i, name in enumerate(RefSample.__slots__):
        setattr(ref, name, float(X[ro + i]))
    c = lane.controller
    c.update(t, st, ref)
    W[out : out + 7] = (c.ut, c.tx, c.ty, c.tz, c.roll_d, c.pitch_d, c.yaw_d)


_NATIVE: dict[int, Any] = {}
_NATIVE_LOCK = threading.Lock()


def _native_callback(step: Any) -> Any:
    """The native callback (:class:`quad_mj.sim.native.NativeCallback`) of a compiled step, built once
    per process (loaded from numba's cache after the first); None where it cannot be built (numba
    off, a MuJoCo whose structs it cannot read): the runner then calls the step from Python."""
    key = id(step)
    with _NATIVE_LOCK:  # threads starting at once build it once
        if key not in _NATIVE:
            try:
                from quad_mj.sim.native import NativeCallback, NativeError

                _NATIVE[key] = NativeCallback(step)
            except (NativeError, ImportError, OSError):
                _NATIVE[key] = None
        return _NATIVE[key]
