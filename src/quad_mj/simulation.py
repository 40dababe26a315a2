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

Nothing in the per-step path creates arrays, dicts or objects: names are resolved to
ids and buffers preallocated in ``__init__``; scalar math uses Python floats.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from typing import Any

import mujoco
import numpy as np

from quad_mj.airframe import Airframe, airframe_from_model, load_model
from quad_mj.config import Config
from quad_mj.controllers.base import Controller, get_controller
from quad_mj.disturbances import Disturbance
from quad_mj.errors import ConfigError, DivergenceError
from quad_mj.events import set_body_mass
from quad_mj.mixer import Mixer
from quad_mj.paths import resolve_model
from quad_mj.references import Reference, make_reference
from quad_mj.types import RefSample, State

__all__ = ["Simulation", "control_callback", "LOG_VECTORS"]

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

# log columns: name -> width (thrust is n_actuators wide and added per model)
LOG_VECTORS: tuple[tuple[str, int], ...] = (
    ("t", 1), ("pos", 3), ("vel", 3), ("pos_ref", 3), ("vel_ref", 3), ("att", 3), ("att_ref", 3),
    ("omega", 3), ("wrench", 4), ("mass", 1),
)


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None] | None) -> Iterator[None]:
    """Install ``fn`` as MuJoCo's global control callback; restore the previous one on exit."""
    prev = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(fn)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(prev)


class Simulation:
    """One vehicle, one controller, one reference: the paper's closed loop.

    Args:
      cfg: the run's :class:`~quad_mj.config.Config`.
      controller: a controller instance to use instead of ``cfg.controller.name``.

    Raises:
      ConfigError, ModelError: bad config or airframe.
    """

    def __init__(self, cfg: Config, controller: Controller | None = None) -> None:
        self.cfg = cfg
        sc = cfg.sim
        path = resolve_model(cfg.model.path)
        self.model_path = path
        self.model = load_model(path)
        m = self.model
        m.opt.timestep = 1.0 / sc.physics_hz
        if sc.integrator != "model":
            m.opt.integrator = _INTEGRATORS[sc.integrator]
        self.data = mujoco.MjData(m)
        self.airframe: Airframe = airframe_from_model(m, str(path), cfg.model.body)
        af = self.airframe
        self.mixer = Mixer(af)
        self.reference: Reference = make_reference(cfg.trajectory)
        self.disturbance = Disturbance(cfg.disturbance, af.inertia_diag)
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
        self._qpos = self.data.qpos[af.qpos_adr : af.qpos_adr + 7]
        self._qvel = self.data.qvel[af.qvel_adr : af.qvel_adr + 6]
        self._xmat = self.data.xmat[b]
        self._xfrc = self.data.xfrc_applied[b]
        self._ctrl = self.data.ctrl
        off = af.com_offset
        self._com = None if np.allclose(off, 0) else off.tolist()
        self._gyro_h = af.rotor_inertia * af.rotor_speed if cfg.plant.gyroscopic else 0.0
        self._loads = self.disturbance.enabled or self._gyro_h != 0.0
        self._box = (*sc.box_min, *sc.box_max)

        # preallocated log: one row per logged control tick
        self.n_log = (self.n_steps // self.substeps) // sc.log_every + 1
        self._cols: dict[str, slice] = {}
        c = 0
        for name, w in (*LOG_VECTORS[:-1], ("thrust", af.nu), LOG_VECTORS[-1]):
            self._cols[name] = slice(c, c + w)
            c += w
        self._buf = np.zeros((self.n_log, c))
        self._thrust_cols = self._cols["thrust"]
        md = cfg.events.mass_drop
        self._drop_step = int(round(md.time * sc.physics_hz)) if md.enabled and md.fraction > 0 else -1
        self.reset()

    # ---- lifecycle ---------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0: initial state, original mass, fresh controller, empty log."""
        m, d = self.model, self.data
        if m.body_mass[self._body] != self._mass0 or np.any(m.body_inertia[self._body] != self._inertia0):
            set_body_mass(m, d, self._body, self._mass0, self._inertia0)
        mujoco.mj_resetData(m, d)
        x0, y0, z0 = self.cfg.sim.initial_position
        yaw = self.cfg.sim.initial_yaw
        self._qpos[:] = (x0, y0, z0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.mass = self._mass0
        """The plant's true mass now, kg."""
        self.controller.reset()
        self.step_index = 0
        self.n_logged = 0
        self.status = "running"
        self._tick_count = 0
        self._pending = False
        self._tick = False
        self._divergence: tuple[str, float] | None = None
        self._buf[:] = 0.0
        self._ctrl[:] = self.airframe.hover_command
        self._warnings0 = [w.number for w in d.warning]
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
        """Remove ``fraction`` of the current mass now (default: the configured one)."""
        md = self.cfg.events.mass_drop
        f = md.fraction if fraction is None else fraction
        if not 0 <= f < 1:
            raise ConfigError(f"events.mass_drop.fraction: must be in [0, 1), got {f}")
        b = self._body
        new_mass = float(self.model.body_mass[b]) * (1.0 - f)
        inertia = self.model.body_inertia[b] * (1.0 - f) if md.scale_inertia else None
        set_body_mass(self.model, self.data, b, new_mass, inertia)
        self.mass = self.mass - (float(self.model.body_mass[b]) / (1.0 - f) - new_mass) if f < 1 else self.mass
        self.mass = float(self.model.body_subtreemass[b])

    # ---- the control callback ----------------------------------------------------------
    def _callback(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if not self._pending:  # RK4's later stages: hold ctrl and loads
            return
        self._pending = False
        if self._loads:
            self._apply_loads(d.time)
        if self._tick:
            self._control(d.time)

    def _apply_loads(self, t: float) -> None:
        dist = self.disturbance
        R = self._xmat
        xfrc = self._xfrc
        bx = by = 0.0
        h = self._gyro_h
        if h:  # -omega x (0, 0, h) in the body frame
            p, q, _ = self._qvel[3:6].tolist()
            bx, by = -q * h, p * h
        if dist.enabled:
            dd = dist.evaluate(t)
            I = dist._I  # noqa: SLF001
            mass = self.mass
            xfrc[0] = mass * dd[3]
            xfrc[1] = mass * dd[4]
            xfrc[2] = mass * dd[5]
            tx, ty, tz = I[0] * dd[0] + bx, I[1] * dd[1] + by, I[2] * dd[2]
        else:
            tx, ty, tz = bx, by, 0.0
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R.tolist()
        xfrc[3] = r00 * tx + r01 * ty + r02 * tz
        xfrc[4] = r10 * tx + r11 * ty + r12 * tz
        xfrc[5] = r20 * tx + r21 * ty + r22 * tz

    def _read_state(self, t: float) -> State:
        st = self.state
        x, y, z, qw, qx, qy, qz = self._qpos.tolist()
        vx, vy, vz, p, q, r = self._qvel.tolist()
        if self._com is not None:
            R = self._xmat.tolist()
            ox, oy, oz = self._com
            wx = R[0] * p + R[1] * q + R[2] * r
            wy = R[3] * p + R[4] * q + R[5] * r
            wz = R[6] * p + R[7] * q + R[8] * r
            cx = R[0] * ox + R[1] * oy + R[2] * oz
            cy = R[3] * ox + R[4] * oy + R[5] * oz
            cz = R[6] * ox + R[7] * oy + R[8] * oz
            x, y, z = x + cx, y + cy, z + cz
            vx, vy, vz = vx + wy * cz - wz * cy, vy + wz * cx - wx * cz, vz + wx * cy - wy * cx
        # ZYX Euler angles from the wxyz quaternion
        roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        sp = 2.0 * (qw * qy - qz * qx)
        pitch = math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp))
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # Euler rates = W(roll, pitch) @ omega_body
        sr, cr = math.sin(roll), math.cos(roll)
        cp = math.cos(pitch)
        tp = math.tan(pitch)
        st.t = t
        st.x, st.y, st.z, st.vx, st.vy, st.vz = x, y, z, vx, vy, vz
        st.roll, st.pitch, st.yaw = roll, pitch, yaw
        st.droll = p + (sr * q + cr * r) * tp
        st.dpitch = cr * q - sr * r
        st.dyaw = (sr * q + cr * r) / cp
        st.p, st.q, st.r = p, q, r
        st.qw, st.qx, st.qy, st.qz = qw, qx, qy, qz
        return st

    def _control(self, t: float) -> None:
        st = self._read_state(t)
        if not math.isfinite(st.x + st.y + st.z + st.vx + st.vy + st.vz + st.p + st.q + st.r + st.qw):
            self._diverge("non-finite state", t)
            return
        bx0, by0, bz0, bx1, by1, bz1 = self._box
        if not (bx0 < st.x < bx1 and by0 < st.y < by1 and bz0 < st.z < bz1):
            self._diverge(f"position ({st.x:.3g}, {st.y:.3g}, {st.z:.3g}) m left the box "
                          f"[{bx0:g}, {bx1:g}] x [{by0:g}, {by1:g}] x [{bz0:g}, {bz1:g}]", t)
            return
        ref = self.reference.sample(t, self.ref)
        c = self.controller
        c.update(t, st, ref)
        ut, tx, ty, tz = c.ut, c.tx, c.ty, c.tz
        if not math.isfinite(ut + tx + ty + tz):
            self._diverge(f"controller output is not finite (U_t={ut}, tau=({tx}, {ty}, {tz}))", t)
            return
        self.mixer.mix(ut, tx, ty, tz, self._ctrl)
        k = self._tick_count
        self._tick_count = k + 1
        if k % self.cfg.sim.log_every == 0 and self.n_logged < self.n_log:
            i = self.n_logged
            row = self._buf[i]
            row[:25] = (t, st.x, st.y, st.z, st.vx, st.vy, st.vz, ref.x, ref.y, ref.z, ref.vx, ref.vy, ref.vz,
                        st.roll, st.pitch, st.yaw, c.roll_d, c.pitch_d, c.yaw_d, st.p, st.q, st.r, ut, tx, ty)
            row[25] = tz
            row[self._thrust_cols] = self._ctrl
            row[-1] = self.mass
            self.n_logged = i + 1

    def _diverge(self, what: str, t: float) -> None:
        if self._divergence is None:
            self._divergence = (what, t)
        self._ctrl[:] = 0.0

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
        sub = self.substeps
        drop = self._drop_step
        k = self.step_index
        end = min(k + n, self.n_steps)
        mj_step = mujoco.mj_step
        with control_callback(self._callback):
            while k < end:
                if k == drop:
                    self.drop_mass()
                self._tick = k % sub == 0
                self._pending = True
                mj_step(m, d)
                k += 1
                if self._divergence is not None:
                    break
        self.step_index = k
        self._check_warnings()
        if self._divergence is not None:
            what, t = self._divergence
            self.status = f"diverged at t={t:.4f} s: {what}"
            raise DivergenceError(self.status, t)
        if k >= self.n_steps:
            self.status = "completed"

    def _check_warnings(self) -> None:
        d = self.data
        for i, w in enumerate(d.warning):
            if w.number != self._warnings0[i]:
                name = mujoco.mjtWarning(i).name
                # MuJoCo resets the state after a bad qacc; the first sample that went back in time marks it
                t = self._buf[: self.n_logged, 0]
                back = np.nonzero(np.diff(t) <= 0)[0]
                if back.size:
                    self.n_logged = int(back[0]) + 1
                when = float(t[self.n_logged - 1]) if self.n_logged else 0.0
                if self._divergence is None:
                    self._divergence = (f"MuJoCo warning {name} (time index {w.lastinfo})", when)
                self._warnings0[i] = w.number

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
    def log(self) -> dict[str, Any]:
        """The log so far as the documented dict of arrays (copies)."""
        buf = self._buf[: self.n_logged]
        out: dict[str, Any] = {}
        for name, sl in self._cols.items():
            v = buf[:, sl].copy()
            out[name] = v[:, 0] if name in ("t", "mass") else v
        af = self.airframe
        out["ctrl_range"] = np.stack([af.lo, af.hi], axis=1)
        out["actuator_names"] = np.array([r.name for r in af.rotors])
        out["status"] = self.status if self.status != "running" else "incomplete"
        out["controller"] = self.cfg.controller.name
        return out

    def vehicle_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """((3,) position m, (4,) wxyz quaternion) of the vehicle body now (copies)."""
        b = self._body
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()
