"""One vehicle of a runner: its config, controller, reference, disturbance and plant effects, its
slice of the arena (state, log rows) and its status."""

from __future__ import annotations

import dataclasses
import math
import weakref
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from quad_mj.config import Config, ControllerCfg
from quad_mj.controllers.base import Controller, runs_compiled
from quad_mj.errors import ConfigError, QuadMjError
from quad_mj.plant.disturbances import Disturbance
from quad_mj.plant.events import set_body_mass
from quad_mj.plant.wind import GustCfg
from quad_mj.references import Reference, make_reference
from quad_mj.sim import kernels as plant
from quad_mj.sim.effects import Effects
from quad_mj.sim.kernels import (
    LN,
)
from quad_mj.sim.logbuf import log_dict
from quad_mj.types import RefSample, State
from quad_mj.vehicle.airframe import (
    Airframe,
    apply_com_offset,
    mass_properties,
)
from quad_mj.vehicle.mixer import Mixer, fill_mixer


class LaneHost(Protocol):
    """What a lane reads of the runner it belongs to (:class:`quad_mj.sim.runner.Runner` is one): the
    shared model and data, the airframe, the lanes table and clock, the time base."""

    model: mujoco.MjModel
    data: mujoco.MjData
    airframe: Airframe
    model_path: Path
    lanes_table: np.ndarray
    clock: np.ndarray
    stream: int | None

    @property
    def time(self) -> float: ...

    @property
    def step_index(self) -> int: ...


class Lane:
    """One vehicle of a runner (see the module docstring). Built by the runner only."""

    def __init__(self, runner: LaneHost, index: int, cfg: Config, controller: Controller, body: int) -> None:
        self._runner = weakref.ref(runner)  # (not the runner itself: no cycle keeps a finished runner's
        # arena alive until the garbage collector runs, so the next runner reuses it: quad_mj.sim.arena)
        self.index = index
        self.cfg = cfg
        af = self.airframe = runner.airframe
        nom = cfg.controller.nominal
        self.nominal = af.nominal(nom.mass_scale, nom.inertia_scale)
        """The airframe the controller is built with (model mismatch: ``controller.nominal``)."""
        self.controller = controller
        self.compiled = runs_compiled(controller)
        """True when the runner's compiled step runs this lane's controller (else its Python update)."""
        self.mixer = Mixer(self.nominal, controller.cfg.limits.hold_collective)
        """The mixer, holding the collective as the controller's own limits say (a variant such as
        ``gftsm_rbf_robust`` sets its limits on top of the run's ``controller`` section)."""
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
        self.metrics_at = -1
        """A streaming runner's lane: its metrics block's offset in the arena (:mod:`quad_mj.sim.reduce`)."""
        m = runner.model
        self._mass0 = float(m.body_mass[body])
        self._inertia0 = m.body_inertia[body].copy()
        off = np.asarray(cfg.plant.com_offset, dtype=float)
        if np.any(off != 0):  # the plant's CoM moves, the controller keeps the MJCF's (apply_mismatch)
            apply_com_offset(m, body, off)
            self._plant0 = mass_properties(m, body, runner.scratch_data())[:3]
        else:
            self._plant0 = (af.mass, af.inertia, af.com_offset)
        fx = Effects(cfg, m, body, str(runner.model_path))
        self.effects: Effects | None = fx if fx.enabled else None
        """The lane's wind, drag and sensors (:mod:`quad_mj.sim.effects`); None when all are off."""
        md = cfg.events.mass_drop
        sc = cfg.sim
        self.drop_step = int(round(md.time * sc.physics_hz)) if md.enabled and md.fraction > 0 else -1

    @property
    def runner(self) -> LaneHost:
        """The runner this lane belongs to.

        Raises:
          QuadMjError: the runner is gone (a lane lives as long as the runner that built it).
        """
        r = self._runner()
        if r is None:
            raise QuadMjError(f"lane {self.index}: its runner is gone (keep the runner while its lanes are used)")
        return r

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
        p.com_on[0] = 0.0 if bool(np.all(np.abs(off) <= 1e-8)) else 1.0  # (np.allclose(off, 0))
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
        mass, inertia, com, _ = mass_properties(self.runner.model, self.body, self.runner.scratch_data())
        self._set_plant(mass, inertia, com)

    def _set_plant(self, mass: float, inertia: np.ndarray, com: np.ndarray) -> None:
        m, b = self.runner.model, self.body
        self.mass = mass
        """The plant's true mass now (the vehicle's subtree), kg."""
        p = self.p
        p.mass[0] = mass
        p.inertia[:] = np.diag(inertia)
        r = com - m.body_ipos[b]  # vehicle CoM relative to the body's own CoM, body frame
        p.loff_on[0] = 0.0 if bool(np.all(np.abs(r) <= 1e-12)) else 1.0  # (np.allclose(r, 0, atol=1e-12))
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
        i = r.step_index - 1 - int(r.clock[plant.CK.chunk0])  # the last step's row in the last chunk
        if r.step_index == 0 or rows == 0:
            return fx.wind.mean.copy()
        return fx.air_velocity(min(max(i, 0), rows - 1))

    # ---- state and results --------------------------------------------------------------
    @property
    def code(self) -> int:
        """0 while flying, else the divergence code (:mod:`quad_mj.sim.kernels`)."""
        return int(self.runner.lanes_table[self.index, LN.code])

    @property
    def n_logged(self) -> int:
        """Log rows written so far."""
        if self.code:
            return int(self.runner.lanes_table[self.index, LN.div_row])
        return int(self.runner.clock[plant.CK.n_logged])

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


def controller_cfg(cfg: Config, dt_control: float) -> ControllerCfg:
    """``cfg.controller`` as the controller is built with: ``actuators.delay`` None (the default)
    becomes the sensors' delay, ``sensors.delay_ticks`` control periods of dt_control s (the actuator
    rule needs it; :mod:`quad_mj.controllers.lag`)."""
    c = cfg.controller
    if c.actuators.delay is None:
        c = dataclasses.replace(c, actuators=dataclasses.replace(c.actuators,
                                                                 delay=cfg.sensors.delay_ticks * dt_control))
    return c


def python_tick(lane: Lane, t: float, W: np.ndarray, out: int, X: np.ndarray, ro: int) -> None:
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
