"""The airframe, read from a compiled MJCF model: nothing about a vehicle is hard-coded.

Two actuation styles found in public models are understood, both as site actuators:

* **per-rotor site motors** (the paper's quad, Menagerie's Skydio X2): each actuator
  pushes along its site's z axis and carries the rotor's yaw reaction torque in
  ``gear[5]``;
* **net wrench** (Menagerie's Crazyflie 2): one thrust actuator plus three moment
  actuators on a body site.

Either way the map from actuator commands to the body wrench about the centre of mass
is linear, ``wrench = A @ u`` with ``wrench = (U_t, tau_x, tau_y, tau_z)`` (N, N m,
body frame), and is built here from the actuator gears, gains and site poses.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np

from quad_mj.errors import ModelError
from quad_mj.vehicle.mjcf import custom_numeric

__all__ = ["Rotor", "Airframe", "Authority", "scale_model", "airframe_from_model", "mass_properties", "rank_diagnosis",
           "apply_com_offset", "apply_mismatch"]

MAX_MOTOR_TAU = 10.0
"""s: the largest motor time constant accepted (MJCF dynprm[0], plant.motor_tau); real rotors have 5-100 ms."""


@dataclasses.dataclass(frozen=True)
class Authority:
    """What the actuators can do about hover (all from the allocation and the limits).

    torque: (3,) largest roll, pitch, yaw torque from the hover command along the mixer's
      pseudo-inverse direction, the other wrench components unchanged, N m (the smaller of
      the two signs). accel: (3,) the same as angular accelerations torque / I_ii, rad/s^2.
    headroom_up, headroom_down: smallest per-actuator room above / below its hover command
      over the actuators that carry thrust, command units (N for rotors).
    thrust_to_weight: largest collective thrust over the weight.
    midrange_lift: thrust of the mid-range command (lo + hi) / 2 of the actuators that make
      roll/pitch torque, over the weight: where the mixer's collective goes when it meets a
      roll/pitch demand beyond ``accel`` by driving rotors to opposite limits (0 for a
      net-wrench model, whose moment actuators carry no thrust).
    """

    torque: np.ndarray
    accel: np.ndarray
    headroom_up: float
    headroom_down: float
    thrust_to_weight: float
    midrange_lift: float

    @property
    def roll_pitch(self) -> float:
        """min(roll, pitch) angular acceleration at hover, rad/s^2."""
        return float(min(self.accel[0], self.accel[1]))

    @property
    def lift_factor(self) -> float:
        """max(1, midrange_lift): by how much a saturating roll/pitch demand can lift the vehicle."""
        return max(1.0, self.midrange_lift)


@dataclasses.dataclass(frozen=True)
class Rotor:
    """One actuator as the airframe sees it.

    position: (3,) site position relative to the CoM, m, body frame.
    axis: (3,) thrust direction, body frame (unit, zero for a pure moment actuator).
    yaw_per_newton: reaction torque about body z per unit command, m.
    spin: +1 counter-clockwise seen from above, -1 clockwise, 0 for a moment actuator.
    lo, hi: command limits (``ctrlrange``, narrowed by ``forcerange`` / gain when the
      actuator is force-limited and by ``actrange`` when a lagged one's activation is), N for a rotor.
    tau: motor time constant, s (MuJoCo's ``dynprm[0]`` of a ``filter`` / ``filterexact``
      actuator; 0 for an ideal actuator). act_adr: its activation's index in MjData.act (-1: none).
    """

    name: str
    actuator_id: int
    position: np.ndarray
    axis: np.ndarray
    yaw_per_newton: float
    spin: int
    lo: float
    hi: float
    tau: float = 0.0
    dyntype: str = "none"
    act_adr: int = -1


_DYNTYPES = {int(mujoco.mjtDyn.mjDYN_NONE): "none", int(mujoco.mjtDyn.mjDYN_FILTER): "filter",
             int(mujoco.mjtDyn.mjDYN_FILTEREXACT): "filterexact"}
"""The actuator dynamics quad-mj accepts (MuJoCo's dyntype -> name): none or a first-order lag."""


@dataclasses.dataclass(frozen=True)
class Airframe:
    """Mass properties and actuation of one free-flying vehicle (all SI, body frame).

    mass: kg (subtree of the free body). inertia: (3, 3) kg m^2 about the CoM.
    com_offset: (3,) CoM relative to the free body's frame origin, m.
    alloc: (4, nu) ``wrench = alloc @ ctrl``. lo, hi: (nu,) command limits.
    style: ``"rotors"`` or ``"wrench"``. rotor_inertia (kg m^2) and rotor_speed
    (rad/s) feed the plant's gyroscopic torque (MJCF custom numerics, 0 if absent).
    anchors: the model's active equality constraints that hold the vehicle to the world, one
    line each (:func:`anchors`; empty for a free-flying vehicle).
    """

    source: str
    body_name: str
    body_id: int
    qpos_adr: int
    qvel_adr: int
    mass: float
    inertia: np.ndarray
    com_offset: np.ndarray
    gravity: float
    rotors: tuple[Rotor, ...]
    alloc: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    style: str
    rotor_inertia: float
    rotor_speed: float
    anchors: tuple[str, ...] = ()

    @property
    def nu(self) -> int:
        return len(self.rotors)

    @property
    def motor_tau(self) -> np.ndarray:
        """(nu,) motor time constants, s (0: the actuator applies its command at once)."""
        return np.array([r.tau for r in self.rotors])

    @property
    def inertia_diag(self) -> np.ndarray:
        """(3,) Ix, Iy, Iz about the body axes, kg m^2 (the b_i = 1/I_i of Eq 2.3)."""
        return np.diag(self.inertia).copy()

    @property
    def weight(self) -> float:
        """m g, N."""
        return self.mass * self.gravity

    @property
    def max_thrust(self) -> float:
        """Largest collective thrust U_t the actuators can give with zero torque, N."""
        return float(self.alloc[0] @ np.where(self.alloc[0] > 0, self.hi, self.lo))

    @functools.cached_property
    def alloc_pinv(self) -> np.ndarray:
        """(nu, 4) ``pinv(alloc)``, command units per N and N m (read-only, computed once: an Airframe is frozen)."""
        return _read_only(np.linalg.pinv(self.alloc))

    @property
    def hover_command(self) -> np.ndarray:
        """(nu,) actuator commands that hover the vehicle (least-norm), N (a new array each call)."""
        return self.alloc_pinv @ np.array([self.weight, 0.0, 0.0, 0.0])

    @property
    def thrust_to_weight(self) -> float:
        return self.max_thrust / self.weight

    def nominal(self, mass_scale: float = 1.0, inertia_scale: float = 1.0) -> Airframe:
        """The airframe a controller is designed with when it gets the mass and inertia wrong: mass
        times ``mass_scale``, inertia tensor times ``inertia_scale``, all else (allocation, limits,
        CoM) as here. ``self`` itself when both are 1 (no mismatch: nothing changes)."""
        if mass_scale == 1.0 and inertia_scale == 1.0:
            return self
        return dataclasses.replace(self, mass=self.mass * mass_scale, inertia=self.inertia * inertia_scale)

    def authority(self) -> Authority:
        """The actuators' authority about the hover command (see :class:`Authority`; computed once per
        Airframe, its arrays read-only: the cascade, the mixer and the flyability checks of every lane ask)."""
        return self._authority

    @functools.cached_property
    def _authority(self) -> Authority:
        hover = self.hover_command
        head_lo, head_hi = hover - self.lo, self.hi - hover
        pinv = self.alloc_pinv
        torque = np.zeros(3)
        for k in (1, 2, 3):
            col = pinv[:, k]
            pos, neg = np.abs(np.where(col > 1e-12, col, 0.0)), np.abs(np.where(col < -1e-12, col, 0.0))
            with np.errstate(divide="ignore"):
                hp, hn = np.where(pos > 0, pos, 1.0), np.where(neg > 0, neg, 1.0)
                plus = min(np.min(np.where(pos > 0, head_hi / hp, np.inf)),
                           np.min(np.where(neg > 0, head_lo / hn, np.inf)))
                minus = min(np.min(np.where(pos > 0, head_lo / hp, np.inf)),
                            np.min(np.where(neg > 0, head_hi / hn, np.inf)))
            torque[k - 1] = min(float(plus), float(minus))  # both signs: the smaller
        accel = torque / np.diag(self.inertia)
        thr = np.abs(self.alloc[0]) > 0
        tilt = np.any(np.abs(self.alloc[1:3]) > 1e-12, axis=0)
        mid = 0.5 * (self.lo + self.hi)
        lift = float(self.alloc[0, thr & tilt] @ mid[thr & tilt]) / self.weight if np.any(thr & tilt) else 0.0
        return Authority(torque=_read_only(torque), accel=_read_only(accel), headroom_up=float(np.min(head_hi[thr])),
                         headroom_down=float(np.min(head_lo[thr])), thrust_to_weight=self.thrust_to_weight,
                         midrange_lift=lift)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _find_free_body(model: mujoco.MjModel, src: str, body: str | None) -> tuple[int, int]:
    """(body id, joint id) of the free-jointed body."""
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if body is not None:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise ModelError(f"{src}: no body named '{body}' (model.body)")
        js = [j for j in free if model.jnt_bodyid[j] == bid]
        if not js:
            raise ModelError(f"{src}: body '{body}' has no free joint")
        return bid, js[0]
    if not free:
        raise ModelError(f"{src}: no free joint: the vehicle body needs <freejoint/>")
    if len(free) > 1:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[j]) for j in free]
        raise ModelError(f"{src}: {len(free)} free bodies ({', '.join(map(str, names))}); set model.body")
    return int(model.jnt_bodyid[free[0]]), free[0]


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    return [b for b in range(model.nbody) if _is_descendant(model, b, root)]


def _is_descendant(model: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(model.body_parentid[b])
    return root == 0


def _moves_freely(model: mujoco.MjModel, b: int) -> bool:
    """Is body ``b`` (or a body it hangs from) on a free joint? (False: fixed to the world, or moved
    only by joints that are.)"""
    while b > 0:
        j0, nj = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        if any(model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE for j in range(j0, j0 + nj)):
            return True
        b = int(model.body_parentid[b])
    return False


def anchors(model: mujoco.MjModel, root: int) -> tuple[str, ...]:
    """The active (``eq_active0``) weld and connect constraints of ``model`` between the vehicle (the
    subtree of body ``root``) and the world or a body that does not move freely: one line each, e.g.
    ``equality 'tether' (weld) holds the vehicle to the world``. A constraint inside the vehicle, or
    to a free body (a slung payload), does not anchor it."""
    kinds = {int(mujoco.mjtEq.mjEQ_CONNECT): "connect", int(mujoco.mjtEq.mjEQ_WELD): "weld"}
    vehicle = set(_subtree(model, root))
    out = []
    for e in range(model.neq):
        kind = kinds.get(int(model.eq_type[e]))
        if kind is None or not model.eq_active0[e]:
            continue
        ids = (int(model.eq_obj1id[e]), int(model.eq_obj2id[e]))
        on_site = int(model.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE)
        b1, b2 = (int(model.site_bodyid[i]) if on_site else i for i in ids)
        if (b1 in vehicle) == (b2 in vehicle):
            continue
        other = b2 if b1 in vehicle else b1
        if _moves_freely(model, other):
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, e) or f"equality{e}"
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, other) or f"body{other}"
        to = ("the world" if other == 0 else
              f"mocap body '{body}' (moved by the user, not by the physics)" if model.body_mocapid[other] >= 0 else
              f"body '{body}' (fixed to the world)" if model.body_weldid[other] == 0 else
              f"body '{body}' (on joints to the world)")
        out.append(f"equality '{name}' ({kind}) holds the vehicle to {to}")
    return tuple(out)


def mass_properties(model: mujoco.MjModel, body: int, scratch: mujoco.MjData | None = None
                    ) -> tuple[float, np.ndarray, np.ndarray, mujoco.MjData]:
    """Mass (kg), inertia about the CoM (3, 3) kg m^2 and CoM offset (3,) m of the subtree of free body
    ``body``, in its frame placed at the identity pose (also the scratch MjData: ``scratch``, an MjData of
    ``model`` used for nothing else and overwritten, e.g. a runner's at a mass drop; None makes one)."""
    data = mujoco.MjData(model) if scratch is None else scratch
    data.qpos[:] = model.qpos0
    qadr = int(model.jnt_qposadr[model.body_jntadr[body]])
    data.qpos[qadr : qadr + 7] = (0, 0, 0, 1, 0, 0, 0)
    mujoco.mj_kinematics(model, data)
    bodies = _subtree(model, body)
    mass = float(sum(model.body_mass[b] for b in bodies))
    if mass <= 0:
        return mass, np.zeros((3, 3)), np.zeros(3), data
    com = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / mass
    inertia = np.zeros((3, 3))
    for b in bodies:
        R = data.ximat[b].reshape(3, 3)
        Ib = R @ np.diag(model.body_inertia[b]) @ R.T
        r = data.xipos[b] - com
        inertia += Ib + model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, inertia, com - data.xpos[body], data


def scale_model(model: mujoco.MjModel, thrust_scale: float = 1.0, inertia_scale: float = 1.0) -> None:
    """In place: thrust-carrying actuators' ctrlrange (and forcerange) times thrust_scale, every
    body's own inertia times inertia_scale (``model.thrust_scale``, ``model.inertia_scale``)."""
    if thrust_scale != 1.0:
        for a in range(model.nu):
            if np.any(model.actuator_gear[a, :3] != 0):
                model.actuator_ctrlrange[a] *= thrust_scale
                model.actuator_forcerange[a] *= thrust_scale
    if inertia_scale != 1.0:
        model.body_inertia[1:] *= inertia_scale


def apply_com_offset(model: mujoco.MjModel, body: int, offset: np.ndarray | list[float]) -> None:
    """In place: move body ``body``'s centre of mass by ``offset`` (3,) m in its own frame
    (``model.body_ipos``). Its inertia about the CoM is unchanged; MuJoCo recomputes every derived
    quantity (subtree CoM, xipos) from body_ipos at each step, so this needs no recompile; the
    compiler's shortcut ``body_sameframe`` (inertial frame = body frame, which skips that
    computation) and its ``body_simple`` flag are switched off for the body, else MuJoCo would
    keep the CoM where it was (and ``mj_setConst`` would refuse the model)."""
    model.body_ipos[body] += np.asarray(offset, dtype=float)
    model.body_sameframe[body] = int(mujoco.mjtSameFrame.mjSAMEFRAME_NONE)
    model.body_simple[body] = 0  # (mj_setConst, run by a mass drop, checks that no "simple" body lost its sameframe)


def apply_mismatch(model: mujoco.MjModel, af: Airframe, mass_scale: float = 1.0, inertia_scale: float = 1.0,
                   com_offset: np.ndarray | list[float] = (0.0, 0.0, 0.0)) -> tuple[Airframe, Airframe]:
    """Model mismatch: ``(plant, controller)`` airframes for the vehicle ``af`` of ``model``.

    The plant's CoM is moved by ``com_offset`` (m, body frame; :func:`apply_com_offset`, on
    ``model`` in place) and its airframe derived again (the true CoM, moment arms and
    hover); the controller keeps ``af`` (the CoM where the MJCF puts it) with its mass and
    inertia scaled (:meth:`Airframe.nominal`). With no mismatch both are ``af`` and the model
    is untouched.

    Raises:
      ConfigError: the offset CoM leaves the vehicle unable to hover (names plant.com_offset).
    """
    from quad_mj.errors import ConfigError

    controller = af.nominal(mass_scale, inertia_scale)
    off = np.asarray(com_offset, dtype=float)
    if not np.any(off != 0):
        return af, controller
    b = af.body_id
    ipos, same, simple = model.body_ipos[b].copy(), int(model.body_sameframe[b]), int(model.body_simple[b])
    apply_com_offset(model, b, off)
    try:
        plant = airframe_from_model(model, af.source, af.body_name)
    except ModelError as e:
        model.body_ipos[b], model.body_sameframe[b], model.body_simple[b] = ipos, same, simple
        raise ConfigError(f"plant.com_offset: {off.tolist()} m: {str(e).removeprefix(af.source + ': ')}") from None
    return plant, controller


_ROWS = ("thrust", "roll", "pitch", "yaw")


def rank_diagnosis(alloc: np.ndarray, rotors: list[Rotor] | tuple[Rotor, ...]) -> str:
    """Why a (4, nu) allocation is rank-deficient: the dependent rows and, for site motors whose
    yaw gears follow a side of the frame instead of alternating around it, which rotors share a
    side and spin and what the gear signs should be (one line)."""
    rank = int(np.linalg.matrix_rank(alloc, tol=1e-9 * np.abs(alloc).max()))
    scale = np.linalg.norm(alloc, axis=1, keepdims=True)
    u, sv, vt = np.linalg.svd((alloc / np.where(scale > 0, scale, 1.0)).T, full_matrices=True)
    y = vt[-1] / np.where(scale[:, 0] > 0, scale[:, 0], 1.0)  # y @ alloc = 0: the rows' dependence
    y[np.abs(y) < 1e-9 * np.abs(y).max()] = 0.0
    k = 3 if y[3] != 0 else int(np.argmax(np.abs(y) * scale[:, 0]))  # yaw is the usual culprit
    terms = [f"{-y[j] / y[k]:.4g} x {_ROWS[j]}" for j in range(4) if j != k and y[j] != 0]
    msg = (f"allocation matrix is rank-deficient (rank {rank} < 4): the {_ROWS[k]} row = "
           f"{' + '.join(terms) if terms else '0'}, so the actuators cannot produce independent thrust, "
           "roll, pitch and yaw")
    spinning = [r for r in rotors if r.spin != 0 and r.axis.any()]
    if k == 3 or (y[3] != 0 and len(spinning) == len(rotors) and len(rotors) % 2 == 0):
        for axis, sides in ((1, ("y < 0", "y > 0")), (0, ("x < 0", "x > 0"))):
            for side, label in ((-1, sides[0]), (1, sides[1])):
                grp = [r for r in spinning if np.sign(r.position[axis]) == side]
                for spin in (-1, 1):
                    same = [r.name for r in grp if r.spin == spin]
                    if len(grp) >= 2 and len(same) == len(grp):
                        az = sorted(spinning, key=lambda r: math.atan2(r.position[1], r.position[0]))
                        first = az[0].yaw_per_newton
                        mag = abs(first)
                        plan = [(r.name, (1 if (i % 2 == 0) == (first > 0) else -1) * mag) for i, r in enumerate(az)]
                        order = {r.name: i for i, r in enumerate(rotors)}
                        plan.sort(key=lambda p: order[p[0]])
                        neg = ", ".join(n for n, g in plan if g < 0)
                        pos = ", ".join(n for n, g in plan if g > 0)
                        return (f"{msg}: rotors {', '.join(same)} spin the same way "
                                f"({'cw' if spin < 0 else 'ccw'}) on the same side of the frame ({label}), so "
                                f"yaw torque also {'rolls' if axis == 1 else 'pitches'} the vehicle; spins must "
                                f"alternate around the frame (diagonal rotors share a spin): gear[5] = -{mag:.4g} "
                                f"for {neg} and +{mag:.4g} for {pos}")
    return msg


def airframe_from_model(model: mujoco.MjModel, source: str = "<model>", body: str | None = None) -> Airframe:
    """Derive the :class:`Airframe` of the free-flying vehicle in ``model``.

    The model is evaluated at ``qpos0`` with the vehicle frame at the identity pose.

    Raises:
      ModelError: no (or an ambiguous) free joint, an actuator that is neither a
        site motor nor a site moment, a bias or dynamics other than a first-order lag
        (``filter`` / ``filterexact`` with ``dynprm[0]`` > 0 s, ``filter`` not below the
        timestep), missing ``ctrlrange``, non-physical inertia,
        an allocation without roll, pitch or yaw authority, or a thrust range that
        cannot hover the vehicle. The message names the file and the element.
    """
    gvec = np.asarray(model.opt.gravity, dtype=float)
    g_norm = float(np.linalg.norm(gvec))
    if not (np.all(np.isfinite(gvec)) and gvec[2] < 0 and math.hypot(gvec[0], gvec[1]) <= 1e-9 * g_norm):
        raise ModelError(f"{source}: option gravity {gvec.tolist()}: must point along -z (quad-mj's frames are z up) "
                         "and be nonzero")
    bid, jid = _find_free_body(model, source, body)
    bname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, bid) or f"body{bid}"
    qadr = int(model.jnt_qposadr[jid])
    mass, inertia, com_offset, data = mass_properties(model, bid)
    if not mass > 0:
        raise ModelError(f"{source}: body '{bname}': total mass {mass} kg is not positive")
    com = data.xpos[bid] + com_offset
    ev = np.linalg.eigvalsh(inertia)
    if ev.min() <= 0 or ev[0] + ev[1] < ev[2] * (1 - 1e-9):
        raise ModelError(
            f"{source}: body '{bname}': non-physical inertia (principal moments {np.round(ev, 9).tolist()} kg m^2"
            " must be positive and satisfy the triangle inequality)"
        )

    rotors: list[Rotor] = []
    cols: list[np.ndarray] = []
    for a in range(model.nu):
        aname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}"
        where = f"{source}: actuator '{aname}'"
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_SITE:
            raise ModelError(f"{where}: is neither a site motor nor a site moment (transmission must be a site)")
        dyn = _DYNTYPES.get(int(model.actuator_dyntype[a]))
        if dyn is None or model.actuator_biastype[a] != 0:
            raise ModelError(f"{where}: has a bias or dynamics other than dyntype filter / filterexact; "
                             "quad-mj needs a force actuator, optionally with a first-order motor lag")
        tau = float(model.actuator_dynprm[a, 0]) if dyn != "none" else 0.0
        if dyn != "none" and not (math.isfinite(tau) and 0 < tau <= MAX_MOTOR_TAU):
            raise ModelError(f"{where}: dyntype {dyn}: dynprm[0] (the motor time constant) must be in "
                             f"(0, {MAX_MOTOR_TAU:g}] s, got {tau:g}")
        dt = float(model.opt.timestep)
        if dyn == "filter" and tau < dt * (1 - 1e-12):
            raise ModelError(f"{where}: dyntype filter: time constant {tau:g} s is below the timestep {dt:g} s "
                             "(explicit Euler overshoots there; use filterexact)")
        if model.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED:
            raise ModelError(f"{where}: gain type must be fixed")
        if not model.actuator_ctrllimited[a]:
            c_lo, c_hi = (float(v) for v in model.actuator_ctrlrange[a])
            if c_lo < c_hi:
                raise ModelError(f"{where}: its ctrlrange [{c_lo:g}, {c_hi:g}] is not applied (ctrllimited=\"false\", "
                                 "or <compiler autolimits=\"false\"> without ctrllimited=\"true\"); thrust limits "
                                 "are required")
            if c_lo != 0.0 or c_hi != 0.0:  # (MuJoCo leaves a control unlimited when its range is empty)
                raise ModelError(f"{where}: ctrlrange [{c_lo:g}, {c_hi:g}] is empty (its first number must be the "
                                 "smaller): MuJoCo then leaves the command unlimited; thrust limits are required")
            raise ModelError(f"{where}: has no ctrlrange; thrust limits are required")
        sid = int(model.actuator_trnid[a, 0])
        if model.actuator_trnid[a, 1] >= 0:  # refsite: gear acts in the refsite's frame (end-effector control)
            raise ModelError(f"{where}: has a refsite; quad-mj needs a plain site motor or site moment")
        if not _is_descendant(model, int(model.site_bodyid[sid]), bid):
            raise ModelError(f"{where}: its site is not on the free body '{bname}'")
        gain = float(model.actuator_gainprm[a, 0])
        gear = model.actuator_gear[a] * gain
        forcerange = model.actuator_forcerange[a] if model.actuator_forcelimited[a] else ()
        limits = [*model.actuator_ctrlrange[a], *forcerange]
        if not (np.all(np.isfinite(gear)) and np.all(np.isfinite(limits))):
            raise ModelError(f"{where}: gear, gain and ranges must be finite (gear {model.actuator_gear[a].tolist()}, "
                             f"gain {gain:g}, ctrlrange {model.actuator_ctrlrange[a].tolist()})")
        Rs = data.site_xmat[sid].reshape(3, 3)
        force = Rs @ gear[:3]
        moment = Rs @ gear[3:]
        r = data.site_xpos[sid] - com
        torque = np.cross(r, force) + moment
        col = np.array([force[2], torque[0], torque[1], torque[2]])
        if abs(force[0]) > 1e-9 or abs(force[1]) > 1e-9:
            raise ModelError(f"{where}: thrust is not along body z (tilted rotors are not supported)")
        lo, hi = (float(v) for v in model.actuator_ctrlrange[a])
        if model.actuator_forcelimited[a] and gain != 0:  # force = clamp(gain ctrl, forcerange): the tighter wins
            f_lo, f_hi = sorted(float(v) / gain for v in model.actuator_forcerange[a])
            lo, hi = max(lo, f_lo), min(hi, f_hi)
            if lo > hi:
                raise ModelError(f"{where}: ctrlrange and forcerange do not overlap")
        if dyn != "none" and model.actuator_actlimited[a]:  # force = gain act, act (the lagged command) in actrange
            a_lo, a_hi = (float(v) for v in model.actuator_actrange[a])
            lo, hi = max(lo, a_lo), min(hi, a_hi)
            if lo > hi:
                raise ModelError(f"{where}: ctrlrange and actrange do not overlap")
        fz = float(force[2])
        axis = force / np.linalg.norm(force) if np.linalg.norm(force) > 0 else np.zeros(3)
        ypn = float(moment[2])
        spin = 0 if fz == 0 else (-1 if ypn > 0 else 1)
        rotors.append(Rotor(aname, a, r.copy(), axis, ypn, spin, lo, hi, tau, dyn,
                            int(model.actuator_actadr[a]) if dyn != "none" else -1))
        cols.append(col)
    if not rotors:
        raise ModelError(f"{source}: no actuators: a multirotor needs thrust actuators")
    alloc = np.array(cols).T  # (4, nu)
    style = "rotors" if all(abs(c[0]) > 0 for c in cols) else "wrench"
    for row, name in ((0, "thrust"), (1, "roll"), (2, "pitch"), (3, "yaw")):
        if np.allclose(alloc[row], 0):
            raise ModelError(f"{source}: actuators: no {name} authority (allocation row {row} is zero)")
    if np.linalg.matrix_rank(alloc, tol=1e-9 * np.abs(alloc).max()) < 4:
        raise ModelError(f"{source}: actuators: {rank_diagnosis(alloc, rotors)}")
    lo = np.array([r.lo for r in rotors])
    hi = np.array([r.hi for r in rotors])
    g = g_norm
    af = Airframe(
        source=source, body_name=bname, body_id=bid, qpos_adr=qadr, qvel_adr=int(model.jnt_dofadr[jid]),
        mass=mass, inertia=inertia, com_offset=com_offset, gravity=g, rotors=tuple(rotors), alloc=alloc,
        lo=lo, hi=hi, style=style,
        rotor_inertia=custom_numeric(model, "quad_mj/rotor_inertia", source, 0.0, low=0.0),  # (kg m^2)
        rotor_speed=custom_numeric(model, "quad_mj/rotor_speed", source, 0.0),  # (rad/s, signed)
        anchors=anchors(model, bid),
    )
    hover = af.hover_command
    if af.max_thrust <= af.weight or np.any(hover < lo - 1e-9) or np.any(hover > hi + 1e-9):
        raise ModelError(
            f"{source}: actuators: thrust range cannot hover the vehicle (weight {af.weight:.4g} N, "
            f"max thrust {af.max_thrust:.4g} N)"
        )
    return af
