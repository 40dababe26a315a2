"""The closed loop: MuJoCo steps the plant, the controller runs in its control callback.

:class:`Simulation` owns the MjModel and MjData of one vehicle. Each physics step
``mj_step`` calls ``mjcb_control`` once per forward pass (four times with RK4, at
intermediate times); the callback does its work only on the first call of a step:

* every physics step it writes the plant loads (the paper's disturbances d1..d6 and
  the rotor gyroscopic torque) to ``xfrc_applied``;
* every ``substeps`` physics steps (a control tick) it reads the state, samples the
  reference, runs the controller, mixes the wrench into ``MjData.ctrl`` and logs a
  sample; between ticks ``ctrl`` is held (zero-order hold, also under RK4).

The callback is process-global in MuJoCo: :func:`control_callback` installs it for the
duration of :meth:`Simulation.step` and always restores the previous one, also when an
exception escapes. Timed events (the mass drop) fire between steps. Divergence
(non-finite state, a MuJoCo warning, leaving the box) stops the run; the log up to
that moment is kept and the status names the time and the quantity.

Two paths, same numbers: for the built-in cascade controllers each physics step is
one call of the compiled :func:`quad_mj.plant.closed_loop_step` (the lean path); any
other :class:`~quad_mj.controllers.base.Controller` runs through its Python
``update`` with the same compiled read-out, loads, mixer and logging around it. The
reference is sampled once per chunk of steps (``Reference.sample_array``) for both.
Nothing in the per-step path creates arrays, dicts or objects: names are resolved to
ids and every buffer is preallocated in ``__init__``.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from typing import Any

import mujoco
import numpy as np

from quad_mj import plant
from quad_mj.airframe import Airframe, airframe_from_model, load_model, mass_properties, scale_model
from quad_mj.config import Config
from quad_mj.controllers.base import Controller, get_controller
from quad_mj.controllers.cascade import CascadeGFTSM
from quad_mj.disturbances import Disturbance
from quad_mj.errors import ConfigError, DivergenceError
from quad_mj.events import set_body_mass
from quad_mj.mixer import Mixer, fill_mixer, mix_kernel
from quad_mj.paths import resolve_model
from quad_mj.references import Reference, make_reference
from quad_mj.types import RefSample, State

__all__ = ["Simulation", "control_callback", "log_dict", "LOG_VECTORS", "check_memory", "available_memory"]

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

LOG_VECTORS = plant.LOG_VECTORS  # the log's columns (defined beside the kernel that writes them)


def _count_warning(msg: str) -> None:
    """The warning handler when no simulation listens: MuJoCo's text is dropped (not printed
    and not appended to ./MUJOCO_LOG.TXT); the runs that step see their own warnings."""


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None] | None,
                     warning: Callable[[str], None] | None = None) -> Iterator[None]:
    """Install ``fn`` as MuJoCo's global control callback and ``warning`` as its warning
    handler (``mju_user_warning``: MuJoCo then neither prints nor writes MUJOCO_LOG.TXT);
    restore the previous ones on exit."""
    prev = mujoco.get_mjcb_control()
    prev_w = mujoco.get_mju_user_warning()
    mujoco.set_mjcb_control(fn)
    mujoco.set_mju_user_warning(warning or _count_warning)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(prev)
        mujoco.set_mju_user_warning(prev_w)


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


def log_dict(buf: np.ndarray, cols: dict[str, slice], af: Airframe, status: str, controller: str) -> dict[str, Any]:
    """The documented log dict (copies) from rows ``buf`` (N, n_cols) laid out by ``cols``."""
    out: dict[str, Any] = {}
    for name, sl in cols.items():
        v = buf[:, sl].copy()
        out[name] = v[:, 0] if name in ("t", "mass") else v
    out["ctrl_range"] = np.stack([af.lo, af.hi], axis=1)
    out["actuator_names"] = np.array([r.name for r in af.rotors])
    out["status"] = status
    out["controller"] = controller
    return out


def _uses_builtin_tick(c: Controller) -> bool:
    """Does ``c`` compute exactly :func:`cascade_step` (so the fused kernel may stand in for it)?

    Any override of ``update``, ``tick`` or ``equivalent`` (in a subclass or on the
    instance) sends the controller through its Python ``update`` instead.
    """
    if not isinstance(c, CascadeGFTSM):
        return False
    names = ("update", "tick", "equivalent", "read_outputs")
    if any(n in vars(c) for n in names):
        return False
    return all(getattr(type(c), n) is getattr(CascadeGFTSM, n) for n in names)


class Simulation:
    """One vehicle, one controller, one reference: the paper's closed loop.

    Args:
      cfg: the run's :class:`~quad_mj.config.Config`.
      controller: a controller instance to use instead of ``cfg.controller.name``.

    Raises:
      ConfigError, ModelError: bad config or airframe.
    """

    def __init__(self, cfg: Config, controller: Controller | None = None, *,
                 _like: Simulation | None = None) -> None:
        self.cfg = cfg
        sc = cfg.sim
        if _like is not None:  # the batched runner's lanes: same airframe file, shared model (read only)
            path, self.model, self.airframe = _like.model_path, _like.model, _like.airframe
            m = self.model
        else:
            path = resolve_model(cfg.model.path)
            self.model = m = load_model(path, cfg.plant.motor_tau, cfg.plant.motor_dyntype)
            m.opt.timestep = 1.0 / sc.physics_hz
            if sc.integrator != "model":
                m.opt.integrator = _INTEGRATORS[sc.integrator]
            scale_model(m, cfg.model.thrust_scale, cfg.model.inertia_scale)
            self.airframe = airframe_from_model(m, str(path), cfg.model.body)
        self.model_path = path
        self.data = mujoco.MjData(m)
        af = self.airframe
        self.mixer = Mixer(af, cfg.controller.limits.hold_collective)
        self.reference: Reference = make_reference(cfg.trajectory)
        self.disturbance = Disturbance(cfg.disturbance)
        self.substeps = sc.substeps
        self.dt_control = self.substeps / sc.physics_hz
        self.controller = controller or get_controller(cfg.controller.name)(af, cfg.controller, self.dt_control)
        self.n_steps = int(round(sc.duration * sc.physics_hz))
        self.state = State()
        self.ref = RefSample()

        b = af.body_id
        self._body = b
        self._mass0 = float(m.body_mass[b])
        self._inertia0 = m.body_inertia[b].copy()
        d = self.data
        self._qpos = d.qpos[af.qpos_adr : af.qpos_adr + 7]
        self._qvel = d.qvel[af.qvel_adr : af.qvel_adr + 6]
        self._xmat = d.xmat[b]
        self._xfrc = d.xfrc_applied[b]
        self._ctrl = d.ctrl
        self._afrc = d.actuator_force
        # preallocated log: one row per logged control tick
        self.n_log = (self.n_steps // self.substeps) // sc.log_every + 1
        self._cols = plant.log_columns(af.nu)
        ncols = plant.row_width(af.nu)
        if _like is None:
            check_memory(self.n_log, ncols)
        self._log_every = sc.log_every
        self._w7 = np.zeros(7)
        # one arena for the fused kernel: [sim workspace | controller workspace | log] (fewer
        # arguments per call: numba's dispatch costs ~0.1 us per array argument)
        c = self.controller
        builtin = isinstance(c, CascadeGFTSM)
        S, C = plant.sim_size(af.nu), c.ws.size if builtin else 1
        arena = np.zeros(S + C + self.n_log * ncols)
        self._arena, self._co, self._lo0 = arena, S, S + C
        self._cws = arena[S : S + C]
        if builtin:
            self._cws[:] = c.ws
            c.bind(self._cws)
        self._n_centres = c.layout.n if builtin else 0
        self._buf = arena[S + C :].reshape(self.n_log, ncols)
        self._log_flat = self._buf.reshape(-1)
        # the sim workspace: state, loads, CoM offset, box, mixer
        self._bind_workspace(arena[:S])
        v = plant.sim_views_py(self._SW, af.nu)
        fill_mixer(self._SW, plant.MIX, self.mixer.P, self.mixer.lo, self.mixer.hi, self.mixer.hold)
        dist = self.disturbance
        self._LP[0] = 1.0 if dist.enabled else 0.0
        self._LP[2:5] = af.inertia_diag
        self._LP[5] = af.rotor_inertia * af.rotor_speed if cfg.plant.gyroscopic else 0.0
        self._LP[6:12], self._LP[12:18], self._LP[18:24] = dist.amplitude, dist.omega, dist.phase
        off = af.com_offset
        v["COM"][:] = (0.0 if np.allclose(off, 0) else 1.0, *off)
        v["BOX"][:] = (*sc.box_min, *sc.box_max)
        self._lean = _uses_builtin_tick(c)
        """True when the fused compiled step serves this controller (see the module docstring)."""
        self._refs = np.zeros((0, 12))
        self._refs_flat = self._refs.reshape(-1)
        cps = 4 if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1  # callback calls per mj_step
        self._clock = plant.new_clock(self.substeps, sc.log_every, self.n_log, cps)
        self._dt = float(m.opt.timestep)
        md = cfg.events.mass_drop
        self._drop_step = int(round(md.time * sc.physics_hz)) if md.enabled and md.fraction > 0 else -1
        self.reset()

    def _bind_workspace(self, SW: np.ndarray) -> None:
        """Run on workspace ``SW`` (plant.sim_size(nu),) from now on (content kept as is)."""
        self._SW = SW
        v = plant.sim_views_py(SW, self.airframe.nu)
        self._ST, self._LP, self._FLAGS, self._LOFF = v["ST"], v["LP"], v["FLAGS"], v["LOFF"]

    # ---- lifecycle ---------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0: initial state, original mass, fresh controller, empty log."""
        m, d = self.model, self.data
        self._restore_plant()
        mujoco.mj_resetData(m, d)
        x0, y0, z0 = self.cfg.sim.initial_position
        yaw = self.cfg.sim.initial_yaw
        self._qpos[:] = (x0, y0, z0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self._ST[:] = 0.0
        self.controller.reset()
        self.step_index = 0
        plant.reset_clock(self._clock)
        self.status = "running"
        self._divergence: tuple[str, float] | None = None
        self.mj_warnings = 0
        """MuJoCo warnings raised while this run stepped (the first one ends the run)."""
        # (the log is not cleared: rows past n_logged are never read, and are written before they are)
        self._ctrl[:] = self.airframe.hover_command
        spin_up(m, d, 0, self.airframe.nu)
        mujoco.mj_forward(m, d)

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.step_index / self.cfg.sim.physics_hz

    @property
    def done(self) -> bool:
        return self.step_index >= self.n_steps or self.status != "running"

    # ---- events ------------------------------------------------------------------------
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
        b = self._body
        removed = f * self.mass
        root = float(self.model.body_mass[b])
        if removed >= root:
            raise ConfigError(f"events.mass_drop.fraction: {f:g} of the vehicle ({self.mass:.4g} kg) is more than "
                              f"its body '{self.airframe.body_name}' carries ({root:.4g} kg)")
        k = (root - removed) / root
        inertia = self.model.body_inertia[b] * k if md.scale_inertia else None
        set_body_mass(self.model, self.data, b, root - removed, inertia)
        self._update_plant()

    def _restore_plant(self) -> None:
        """The vehicle body's original mass and inertia (after events), and the constants."""
        m, b = self.model, self._body
        if m.body_mass[b] != self._mass0 or np.any(m.body_inertia[b] != self._inertia0):
            set_body_mass(m, self.data, b, self._mass0, self._inertia0)
        af = self.airframe  # the original vehicle: its mass properties are the airframe's
        self._set_plant(af.mass, af.inertia, af.com_offset)

    def _update_plant(self) -> None:
        """The plant's true mass and inertia (the whole vehicle) into ``mass`` and the loads."""
        mass, inertia, com, _ = mass_properties(self.model, self._body)
        self._set_plant(mass, inertia, com)

    def _set_plant(self, mass: float, inertia: np.ndarray, com: np.ndarray) -> None:
        m, b = self.model, self._body
        self.mass = mass
        """The plant's true mass now (the vehicle's subtree), kg."""
        self._LP[1] = mass
        self._LP[2:5] = np.diag(inertia)
        r = com - m.body_ipos[b]  # vehicle CoM relative to the body's own CoM, body frame
        self._LOFF[:] = (0.0 if np.allclose(r, 0, atol=1e-12) else 1.0, *r)

    # ---- the control callback ----------------------------------------------------------
    @property
    def n_logged(self) -> int:
        """Log rows written so far."""
        return int(self._clock[plant.C_NLOGGED])

    @n_logged.setter
    def n_logged(self, value: int) -> None:
        self._clock[plant.C_NLOGGED] = value

    def _lean_callback(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The lean path's control callback: one compiled call, no Python work around it (the
        kernel keeps time and bookkeeping in its clock; a divergence is read after the stretch)."""
        kern, args = plant.clocked_step, self._kargs

        def callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            kern(*args)

        return callback

    def _callback(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        clock = self._clock
        t = float(plant.step_time(clock, self._dt))
        li = plant.claim_tick(clock)
        if li == plant.NOT_PENDING:  # RK4's later stages, or diverged: hold ctrl and loads
            return
        tick = li != plant.NO_TICK
        code = self._interpreted_step(tick, t, li if tick else -1)
        if tick:
            plant.end_tick(clock, li, code)
            if code != plant.OK:
                self._diverge(code, t)

    def _interpreted_step(self, tick: bool, t: float, li: int) -> int:
        """The lean step's pieces one by one, with the controller's Python ``update``."""
        plant.apply_loads(t, self._qvel, 0, self._xmat, 0, self._SW, 0, self._xfrc, 0)
        if not tick:
            return plant.OK
        ST = self._ST
        plant.read_state(t, self._qpos, 0, self._qvel, 0, self._xmat, 0, self._SW, 0)
        code = plant.check_state(self._SW, 0)
        if code != plant.OK:
            return code
        st = self.state
        for i, name in enumerate(State.__slots__):
            setattr(st, name, float(ST[i]))
        ro = int(self._clock[plant.C_RI]) * 12
        ref = self.ref
        for i, name in enumerate(RefSample.__slots__):
            setattr(ref, name, float(self._refs_flat[ro + i]))
        c = self.controller
        c.update(t, st, ref)
        w = self._w7
        w[:] = (c.ut, c.tx, c.ty, c.tz, c.roll_d, c.pitch_d, c.yaw_d)
        if not math.isfinite(w[0] + w[1] + w[2] + w[3]):
            return plant.NONFINITE_OUTPUT
        nu = self.airframe.nu
        clipped = mix_kernel(self._SW, plant.MIX, nu, w[0], w[1], w[2], w[3], self._ctrl, 0)
        self._FLAGS[0] = 1.0 if clipped else 0.0
        if li >= 0:
            plant.log_row(self._log_flat, li * self._buf.shape[1], self._SW, 0, self._refs_flat, ro, w, 0,
                          self._ctrl, self._afrc, 0, nu)
        return plant.OK

    def _sync_controller(self) -> None:
        """After lean steps: the Controller attributes and ``state`` from the workspaces."""
        c = self.controller
        if isinstance(c, CascadeGFTSM):
            c.read_outputs()
        st = self.state
        for i, name in enumerate(State.__slots__):
            setattr(st, name, float(self._ST[i]))

    def _diverge(self, code: int, t: float) -> None:
        if self._divergence is None:
            self._divergence = (self.divergence_reason(code), t)
        self._ctrl[:] = 0.0

    def divergence_reason(self, code: int) -> str:
        """The quantity behind a kernel's divergence code, in words (from the workspace)."""
        ST = self._ST
        if code == plant.NONFINITE_STATE:
            for i, name in enumerate(State.__slots__[1:], start=1):
                if not math.isfinite(ST[i]):
                    return f"non-finite state: {name} = {ST[i]}"
            return "non-finite state"
        if code == plant.OUT_OF_BOX:
            bx0, by0, bz0, bx1, by1, bz1 = self._SW[plant.BOX : plant.BOX + 6].tolist()
            return (f"position ({ST[1]:.3g}, {ST[2]:.3g}, {ST[3]:.3g}) m left the box "
                    f"[{bx0:g}, {bx1:g}] x [{by0:g}, {by1:g}] x [{bz0:g}, {bz1:g}]")
        c = self.controller
        if isinstance(c, CascadeGFTSM):
            c.read_outputs()
        return f"controller output is not finite (U_t={c.ut}, tau=({c.tx}, {c.ty}, {c.tz}))"

    def _on_mj_warning(self, msg: str) -> None:
        """MuJoCo's warning handler while this run steps: count the warning; the first one
        ends the run at the step it belongs to (MuJoCo then resets the state and runs
        ``mj_forward`` again: the clock's divergence code makes the callback hold from then
        on, so no later sample is logged and no tick is counted twice)."""
        self.mj_warnings += 1
        clock = self._clock
        if clock[plant.C_CODE] != 0:
            return
        # QACC is checked after the step's forward pass (the tick is claimed), QPOS/QVEL before it
        step = max(int(clock[plant.C_STEP]) - (1 if "QACC" in msg else 0), 0)
        clock[plant.C_CODE] = plant.MUJOCO_WARNING
        clock[plant.C_DIVSTEP] = step
        text = msg.split(" The simulation is unstable")[0].rstrip(".")
        self._divergence = (f"MuJoCo: {text}", step * self._dt)

    def _status(self, what: str, t: float) -> str:
        """The status of a run that diverged at ``t`` (s) because of ``what``."""
        n = self.n_logged
        end = f"the log ends at t={self._buf[n - 1, 0]:.4f} s" if n else "nothing was logged"
        warn = f", {self.mj_warnings} MuJoCo warning{'s' if self.mj_warnings != 1 else ''}" if self.mj_warnings else ""
        return f"diverged at t={t:.4f} s: {what} ({end}{warn})"

    def _prepare_refs(self, k0: int, k1: int) -> None:
        """Sample the reference at the control ticks of physics steps [k0, k1)."""
        sub = self.substeps
        first = -(-k0 // sub) * sub
        ticks = np.arange(first, k1, sub)
        self._refs = np.ascontiguousarray(self.reference.sample_array(ticks * self.model.opt.timestep))
        self._refs_flat = self._refs.reshape(-1)
        self._clock[plant.C_RI] = 0
        self._kargs = (self._qpos, self._qvel, self._xmat, self._xfrc, self._ctrl, self._afrc, self._arena, self._co,
                       self._n_centres, self._refs_flat, self._lo0, self._clock, self._dt)

    # ---- stepping ----------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance up to ``n`` physics steps (fewer at the end of the run).

        Raises:
          DivergenceError: the state diverged; ``status`` says when and why, and the
            log holds every sample up to then.
        """
        if self.status != "running":
            return
        m, d = self.model, self.data
        drop = self._drop_step
        k = self.step_index
        end = min(k + n, self.n_steps)
        mj_step = mujoco.mj_step
        self._prepare_refs(k, end)
        clock = self._clock
        try:
            with control_callback(self._lean_callback() if self._lean else self._callback, self._on_mj_warning):
                while k < end and clock[plant.C_CODE] == 0:
                    if k == drop:
                        self.drop_mass()
                    stop = drop if k < drop < end else end
                    mj_step(m, d, stop - k)  # one C call for the stretch; the callback runs every step
                    k = stop
        except Exception as e:
            k = int(clock[plant.C_STEP])
            self.step_index = k
            self.status = f"failed at t={max(k - 1, 0) / self.cfg.sim.physics_hz:.4f} s: {type(e).__name__}: {e}"
            raise
        if clock[plant.C_CODE] != 0:  # diverged in the stretch: the run ends at that step
            k = int(clock[plant.C_DIVSTEP]) + 1
            if self._divergence is None:  # the lean path: the reason from the workspace
                self._divergence = (self.divergence_reason(int(clock[plant.C_CODE])),
                                    float(self._SW[plant.FLAGS + 1]))
        self.step_index = k
        self._sync_controller()
        if self._divergence is not None:
            what, t = self._divergence
            self.status = self._status(what, t)
            raise DivergenceError(self.status, t)
        if k >= self.n_steps:
            self.status = "completed"

    def run(self, progress: Callable[[float], None] | None = None, chunk: int = 2000) -> dict[str, Any]:
        """Run to the configured duration (or divergence); return the log.

        progress: called with the fraction done after each chunk of physics steps.
        """
        while not self.done:
            try:
                self.step(chunk)
            except DivergenceError:
                break
            if progress is not None:
                progress(self.step_index / self.n_steps)
        return self.log()

    # ---- results -----------------------------------------------------------------------
    def log_rows(self, idx: slice | np.ndarray, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """Logged samples ``idx`` (below ``n_logged``) of the named fields, without copying
        the whole log (views for a slice): for viewers that poll the log while it grows.

        keys: log field names (default: every per-sample field); shapes as in :meth:`log`.
        """
        rows = self._buf[: self.n_logged][idx]
        out = {}
        for k in keys or tuple(self._cols):
            v = rows[:, self._cols[k]]
            out[k] = v[:, 0] if k in ("t", "mass") else v
        return out

    def log(self) -> dict[str, Any]:
        """The log so far as the documented dict of arrays (copies)."""
        return log_dict(self._buf[: self.n_logged], self._cols, self.airframe,
                        self.status if self.status != "running" else "incomplete", self.cfg.controller.name)

    def vehicle_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """((3,) position m, (4,) wxyz quaternion) of the vehicle body now (copies)."""
        b = self._body
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()
