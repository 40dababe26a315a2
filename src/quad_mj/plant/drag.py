"""Aerodynamic drag from the air-relative velocity: the body (MuJoCo's ellipsoid fluid model) and the rotors.

Both act on the vehicle through ``MjData.xfrc_applied`` (world frame, at the free body's
CoM), computed per physics step from the lane's own air velocity (a row of
:meth:`quad_mj.plant.wind.Wind.fill`), because the batched runner flies many vehicles in one
MjModel whose ``opt.wind`` is one vector for all of them. Nothing here reads
``opt.density``, ``opt.viscosity`` or ``opt.wind``: they stay 0 and MuJoCo's own passive
fluid force stays off, so the drag is never counted twice.

**Body drag: MuJoCo's fluid model, per lane.** Body by body (the free body and the bodies
welded to it), MuJoCo's own rule picks the model (mujoco.readthedocs.io, "Fluid forces";
``engine_passive.c``), and :func:`drag_loads` evaluates the same formulas on ``v`` = the
element's velocity minus the lane's wind and ``w`` = its angular velocity, both in the
element's frame:

* a body with geoms marked ``fluidshape="ellipsoid"`` (``fluidcoef`` C_blunt, C_slender,
  C_ang, C_kutta, C_magnus; MuJoCo's defaults ``0.5 0.25 1.5 1.0 1.0``): each such geom is an
  ellipsoid of semi-axes ``s`` (MuJoCo's ``mju_geomSemiAxes``), :func:`ellipsoid_fluid`:

  - added mass (the velocity terms): ``f += (rho m_v * v) x w``, ``tau += (rho m_v * v) x v +
    (rho I_v * w) x w`` (m_v, I_v: MuJoCo's virtual mass and inertia, ``geom_fluid[6:12]``);
  - viscous and quadratic drag: ``f -= [mu 3 pi D + rho |v| (C_blunt A_proj + C_slender
    (A_max - A_proj))] v``, ``tau -= [mu pi D^3 + rho |I_visc * w|] w``, with ``D = 2/3 (s0 +
    s1 + s2)``, ``A_max = pi d_max d_mid``, ``A_proj`` the area projected along v,
    ``I_visc,i = C_ang II_i + C_slender (I_max - II_i)``, ``II_i = 8/15 pi s_i max(s_j, s_k)^4``;
  - Magnus lift ``C_magnus rho V w x v`` (V the volume) and Kutta lift ``C_kutta rho A_proj
    cos(alpha) (n x v) x v`` (n the normal of the projected area);

  MuJoCo's quadratic drag ``rho |v| A C_blunt v`` has no 1/2: ``C_blunt = 0.5`` is a textbook
  ``C_D = 1``. The force acts at the geom's centre (so also a torque about the CoM);
* a body without such geoms: its equivalent inertia box, sides ``b_i = sqrt(6 (I_j + I_k -
  I_i) / m)``, :func:`inertia_box_fluid`: ``f_i = -3 pi d mu v_i - rho/2 b_j b_k |v_i| v_i``,
  ``tau_i = -pi d^3 mu w_i - rho b_i (b_j^4 + b_k^4) |w_i| w_i / 64`` (d the mean side), in
  the body's inertial frame, at its CoM.

``tests/unit/test_drag.py`` checks :func:`drag_loads` against MuJoCo's own ``qfrc_passive`` with
``opt.wind`` set (still air and wind, every bundled airframe): equal to rounding, so the body
drag IS MuJoCo's model, with a wind of each lane's own. The box sides are fixed when the
block is built: after a mass drop MuJoCo's own box would shrink, this one does not.

**Rotor drag** (the "H-force" of a rotor in edgewise flow: Faessler, Franchi, Scaramuzza 2018,
"Differential flatness of quadrotor dynamics subject to rotor drag", RA-L 3(2); Kai et al.
2017; RotorPy's ``rotor_drag``): each thrust-carrying actuator i, of applied thrust ``T_i``
(N: ``actuator_force`` times its gear's thrust component), at hub position ``p_i`` with thrust
axis ``a_i`` (body frame), feels

    F_i = -k_r T_i (v_i - (a_i . v_i) a_i),   v_i = R^T (v_origin - v_wind) + w x p_i

(body frame, at the hub, so also a torque ``(p_i - c) x F_i`` about the CoM c). ``k_r`` is in
s/m (newtons of drag per newton of thrust per m/s of in-plane airspeed). Summed over the
rotors near hover (sum T_i = m g) this is Faessler's ``-R D R^T v`` with ``D = k_r g`` (1/s)
in the rotor plane. RotorPy's per-rotor form ``-k_d Omega_i v_perp`` is thrust-proportional
to first order about hover, ``k_r = k_d / (k_eta Omega_hover)``. The thrust used is the one
MuJoCo applied over the previous physics step (the control callback's ``actuator_force``):
a one-step lag, 1 ms at the paper's rate. The induced-inflow term along the axis (RotorPy's
``k_z``) and the flapping moment are not modelled.

Coefficients per bundled airframe: ``models/*/README.md`` (value and source); ``k_r`` lives in
the MJCF as the custom numeric ``quad_mj/rotor_drag`` (``drag.rotor_coef`` overrides it).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from quad_mj.cfgbase import check
from quad_mj.errors import ModelError
from quad_mj.jit import njit
from quad_mj.vehicle.mjcf import custom_numeric

__all__ = ["DragCfg", "drag_params", "drag_size", "drag_loads", "ellipsoid_fluid", "geom_semiaxes",
           "fluid_elements", "inertia_box_fluid", "H", "EL", "RT", "AIR_DENSITY", "AIR_VISCOSITY"]

MINVAL = 1e-15
"""MuJoCo's mjMINVAL (the guard of its divisions)."""
AIR_DENSITY = 1.225
"""kg/m^3: ISA sea level, 15 deg C (ISO 2533)."""
AIR_VISCOSITY = 1.789e-5
"""Pa s: dynamic viscosity of air at 15 deg C (ISA)."""

H, EL, RT = 10, 28, 8
"""Parameter block layout: header H [body on, rotor on, density, viscosity, n_el, n_rot, k_r,
CoM (3) of the free body from its frame origin, body frame]; then n_el fluid elements of EL
[kind (0: a fluidshape ellipsoid, 1: a body's inertia box); centre (3) from the body origin,
body frame; R (9, row major: body = R @ element frame); semi-axes or box sides (3); MuJoCo's
geom_fluid (12, ellipsoids)]; then n_rot rotors of RT [actuator index from the lane's first,
thrust per unit actuator_force, hub (3) from the body origin, thrust axis (3), body frame]."""


MAX_ROTOR_COEF = 10.0
"""The largest rotor drag coefficient k_r accepted, s/m (``drag.rotor_coef`` or the model's numeric)."""


@dataclasses.dataclass
class DragCfg:
    """Aerodynamic drag of the vehicle in the (moving) air (off by default)."""

    body: bool = False
    """Body drag: MuJoCo's ellipsoid fluid model on the airframe's ``fluidshape="ellipsoid"`` geoms."""
    rotor: bool = False
    """Rotor drag: ``-k_r T_i`` times the in-plane air-relative velocity at each rotor hub."""
    rotor_coef: float | None = None
    """k_r, s/m; null: the airframe's ``quad_mj/rotor_drag`` custom numeric (models/*/README.md)."""
    density: float = AIR_DENSITY
    """Air density rho, kg/m^3 (ISA sea level)."""
    viscosity: float = AIR_VISCOSITY
    """Air dynamic viscosity mu, Pa s (ISA, 15 deg C)."""

    def validate(self, path: str) -> None:
        check(0 < self.density <= 2000.0, f"{path}.density", f"must be in (0, 2000] kg/m^3, got {self.density}")
        check(0 <= self.viscosity <= 1.0, f"{path}.viscosity", f"must be in [0, 1] Pa s, got {self.viscosity}")
        if self.rotor_coef is not None:
            check(0 <= self.rotor_coef <= MAX_ROTOR_COEF, f"{path}.rotor_coef",
                  f"must be in [0, {MAX_ROTOR_COEF:g}] s/m (or null: the airframe's), got {self.rotor_coef}")

    @property
    def enabled(self) -> bool:
        return self.body or self.rotor


def drag_size(n_el: int, n_rot: int) -> int:
    """Length of a parameter block for n_el fluid elements and n_rot rotors."""
    return H + EL * n_el + RT * n_rot


def geom_semiaxes(model: mujoco.MjModel, g: int) -> np.ndarray:
    """(3,) the ellipsoid semi-axes MuJoCo's fluid model gives geom g (``mju_geomSemiAxes``), m:
    a sphere's radius thrice, a capsule's (r, r, half-length + r), a cylinder's (r, r,
    half-length), any other geom's three sizes (an ellipsoid's semi-axes, a box's half-sides, a
    mesh's equivalent box)."""
    s = model.geom_size[g]
    t = int(model.geom_type[g])
    G = mujoco.mjtGeom
    if t == G.mjGEOM_SPHERE:
        return np.array([s[0], s[0], s[0]])
    if t == G.mjGEOM_CAPSULE:
        return np.array([s[0], s[0], s[1] + s[0]])
    if t == G.mjGEOM_CYLINDER:
        return np.array([s[0], s[0], s[1]])
    return np.array(s[:3], dtype=float)


def _welded_subtree(model: mujoco.MjModel, body: int) -> list[int]:
    """The free body and its descendants that are welded to it (no joint on the way)."""
    out = []
    for b in range(model.nbody):
        c, ok = b, True
        while c != body and c > 0:
            if model.body_jntnum[c] > 0:
                ok = False
            c = int(model.body_parentid[c])
        if c == body and ok:
            out.append(b)
    return out


def fluid_elements(model: mujoco.MjModel, body: int) -> list[tuple[int, int]]:
    """What MuJoCo's fluid model acts on for the vehicle (the free body and the bodies welded to
    it, each with mass): ``(0, geom)`` for every geom marked fluidshape="ellipsoid" of a body that
    has one, else ``(1, body)``: that body's inertia box (MuJoCo's rule, body by body)."""
    out: list[tuple[int, int]] = []
    for b in _welded_subtree(model, body):
        if model.body_mass[b] < 1e-15:  # mjMINVAL: MuJoCo skips it
            continue
        gs = [g for g in range(model.body_geomadr[b], model.body_geomadr[b] + model.body_geomnum[b])
              if model.geom_fluid[g, 0] > 0]
        out += [(0, g) for g in gs] if gs else [(1, b)]
    return out


def drag_params(model: mujoco.MjModel, body: int, cfg: DragCfg, source: str = "<model>") -> np.ndarray:
    """The parameter block of :func:`drag_loads` for the free body ``body`` of ``model`` (built at
    the model's current body_ipos and masses, so after any CoM offset).

    Raises:
      ModelError: rotor drag on with neither ``drag.rotor_coef`` nor the ``quad_mj/rotor_drag``
        numeric (names the file).
    """
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    qadr = int(model.jnt_qposadr[model.body_jntadr[body]])
    data.qpos[qadr : qadr + 7] = (0, 0, 0, 1, 0, 0, 0)
    mujoco.mj_kinematics(model, data)
    o = data.xpos[body].copy()
    elements = fluid_elements(model, body) if cfg.body else []
    rotors = []
    k_r = 0.0
    if cfg.rotor:
        if cfg.rotor_coef is not None:
            k_r = cfg.rotor_coef
        else:
            coef = custom_numeric(model, "quad_mj/rotor_drag", source, low=0.0, high=MAX_ROTOR_COEF, unit="s/m")
            if coef is None:
                raise ModelError(f"{source}: drag.rotor: the model has no custom numeric 'quad_mj/rotor_drag' "
                                 "(set drag.rotor_coef, s/m)")
            k_r = coef
        vehicle = set(_welded_subtree(model, body))
        acts = [a for a in range(model.nu) if int(model.site_bodyid[model.actuator_trnid[a, 0]]) in vehicle]
        for a in acts:  # (a model of several vehicles: this one's actuators, indexed from its first)
            sid = int(model.actuator_trnid[a, 0])
            Rs = data.site_xmat[sid].reshape(3, 3)
            f = Rs @ model.actuator_gear[a, :3]  # force per unit actuator_force, body frame
            if np.linalg.norm(f) > 0:
                rotors.append((a - acts[0], float(np.linalg.norm(f)), data.site_xpos[sid] - o, f / np.linalg.norm(f)))
    P = np.zeros(drag_size(len(elements), len(rotors)))
    P[0], P[1] = float(cfg.body), float(cfg.rotor)
    P[2], P[3], P[4], P[5], P[6] = cfg.density, cfg.viscosity, len(elements), len(rotors), k_r
    P[7:10] = data.xipos[body] - o
    for i, (kind, k) in enumerate(elements):
        e = H + EL * i
        P[e] = kind
        if kind == 0:
            P[e + 13 : e + 16] = geom_semiaxes(model, k)
            P[e + 1 : e + 4] = data.geom_xpos[k] - o
            P[e + 4 : e + 13] = data.geom_xmat[k]
            P[e + 16 : e + 28] = model.geom_fluid[k]
        else:
            inertia, mass = model.body_inertia[k], float(model.body_mass[k])
            for j in range(3):  # the equivalent inertia box's sides (MuJoCo's mj_inertiaBoxFluidModel)
                P[e + 13 + j] = math.sqrt(max(1e-15, inertia[(j + 1) % 3] + inertia[(j + 2) % 3] - inertia[j])
                                          / mass * 6.0)
            P[e + 1 : e + 4] = data.xipos[k] - o
            P[e + 4 : e + 13] = data.ximat[k]
    for j, (a, gain, p, ax) in enumerate(rotors):
        r = H + EL * len(elements) + RT * j
        P[r], P[r + 1] = a, gain
        P[r + 2 : r + 5], P[r + 5 : r + 8] = p, ax
    return P


@njit
def inertia_box_fluid(vx: float, vy: float, vz: float, wx: float, wy: float, wz: float, P: np.ndarray, e: int,
                      rho: float, mu: float, out: np.ndarray, oo: int) -> None:
    """MuJoCo's inertia-box fluid force on one body, in its inertial frame: out[oo:oo+3] torque,
    out[oo+3:oo+6] force, for air-relative velocity v at the body's CoM and angular velocity w (inertial frame);
    box sides b at P[e + 13:e + 16] (``b_i = sqrt(6 (I_j + I_k - I_i) / m)``)."""
    b0, b1, b2 = P[e + 13], P[e + 14], P[e + 15]
    diam = (b0 + b1 + b2) / 3.0
    tv = -math.pi * diam * diam * diam * mu
    fv = -3.0 * math.pi * diam * mu
    out[oo + 0] = tv * wx - rho * b0 * (b1**4 + b2**4) * abs(wx) * wx / 64.0
    out[oo + 1] = tv * wy - rho * b1 * (b0**4 + b2**4) * abs(wy) * wy / 64.0
    out[oo + 2] = tv * wz - rho * b2 * (b0**4 + b1**4) * abs(wz) * wz / 64.0
    out[oo + 3] = fv * vx - 0.5 * rho * b1 * b2 * abs(vx) * vx
    out[oo + 4] = fv * vy - 0.5 * rho * b0 * b2 * abs(vy) * vy
    out[oo + 5] = fv * vz - 0.5 * rho * b0 * b1 * abs(vz) * vz


@njit
def ellipsoid_fluid(vx: float, vy: float, vz: float, wx: float, wy: float, wz: float, P: np.ndarray, e: int,
                    rho: float, mu: float, out: np.ndarray, oo: int) -> None:
    """MuJoCo's ellipsoid fluid force on one ellipsoid, in its own frame: out[oo:oo+3] torque (N m),
    out[oo+3:oo+6] force (N), for air-relative velocity v (m/s) and angular velocity w (rad/s), both in
    the geom frame; P[e:]: one element block (semi-axes at e + 13, geom_fluid at e + 16)."""
    s0, s1, s2 = P[e + 13], P[e + 14], P[e + 15]
    cf = e + 16
    interaction, blunt, slender, ang, kutta, magnus = P[cf], P[cf + 1], P[cf + 2], P[cf + 3], P[cf + 4], P[cf + 5]
    # added mass (the velocity terms; MuJoCo leaves the acceleration terms out)
    lx, ly, lz = rho * P[cf + 6] * vx, rho * P[cf + 7] * vy, rho * P[cf + 8] * vz
    ax, ay, az = rho * P[cf + 9] * wx, rho * P[cf + 10] * wy, rho * P[cf + 11] * wz
    tx = (ly * vz - lz * vy) + (ay * wz - az * wy)
    ty = (lz * vx - lx * vz) + (az * wx - ax * wz)
    tz = (lx * vy - ly * vx) + (ax * wy - ay * wx)
    fx = ly * wz - lz * wy
    fy = lz * wx - lx * wz
    fz = lx * wy - ly * wx
    # viscous, quadratic drag and lift
    volume = 4.0 / 3.0 * math.pi * s0 * s1 * s2
    d_max = max(max(s0, s1), s2)
    d_min = min(min(s0, s1), s2)
    d_mid = s0 + s1 + s2 - d_max - d_min
    a_max = math.pi * d_max * d_mid
    mg = magnus * rho * volume
    mx, my, mz = (wy * vz - wz * vy) * mg, (wz * vx - wx * vz) * mg, (wx * vy - wy * vx) * mg
    # the projected area along v and the Kutta lift, in MuJoCo's normalized form (unit v, semi-axes / d_max)
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    inv_speed = 1.0 / speed if speed > MINVAL else 0.0
    hx, hy, hz = vx * inv_speed, vy * inv_speed, vz * inv_speed
    inv_dmax = 1.0 / d_max if d_max > MINVAL else 0.0
    n0, n1, n2 = s0 * inv_dmax, s1 * inv_dmax, s2 * inv_dmax
    a_raw, b_raw, c_raw = (n1 * n2) ** 2, (n2 * n0) ** 2, (n0 * n1) ** 2
    proj_num = a_raw * hx * hx + b_raw * hy * hy + c_raw * hz * hz
    inv_num = 1.0 / proj_num if proj_num > MINVAL else 0.0
    pa, pb, pc = a_raw * inv_num, b_raw * inv_num, c_raw * inv_num
    proj_denom = pa * pa * hx * hx + pb * pb * hy * hy + pc * pc * hz * hz
    a_proj = math.pi * d_max * d_max * math.sqrt(proj_num * proj_denom)
    nx, ny, nz = pa * hx, pb * hy, pc * hz
    cos_alpha = 1.0 / proj_denom if proj_denom > MINVAL else 0.0
    kc = kutta * rho * cos_alpha * a_proj
    cx, cy, cz = (ny * vz - nz * vy) * kc, (nz * vx - nx * vz) * kc, (nx * vy - ny * vx) * kc
    kx, ky, kz = cy * vz - cz * vy, cz * vx - cx * vz, cx * vy - cy * vx
    eq_d = 2.0 / 3.0 * (s0 + s1 + s2)
    i_max = 8.0 / 15.0 * math.pi * d_mid * d_max**4
    ii0 = 8.0 / 15.0 * math.pi * s0 * max(s1, s2) ** 4
    ii1 = 8.0 / 15.0 * math.pi * s1 * max(s2, s0) ** 4
    ii2 = 8.0 / 15.0 * math.pi * s2 * max(s0, s1) ** 4
    m0 = wx * (ang * ii0 + slender * (i_max - ii0))
    m1 = wy * (ang * ii1 + slender * (i_max - ii1))
    m2 = wz * (ang * ii2 + slender * (i_max - ii2))
    drag_lin = mu * 3.0 * math.pi * eq_d + rho * speed * (a_proj * blunt + slender * (a_max - a_proj))
    drag_ang = mu * math.pi * eq_d**3 + rho * math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    out[oo + 0] = interaction * (tx - drag_ang * wx)
    out[oo + 1] = interaction * (ty - drag_ang * wy)
    out[oo + 2] = interaction * (tz - drag_ang * wz)
    out[oo + 3] = interaction * (fx + mx + kx - drag_lin * vx)
    out[oo + 4] = interaction * (fy + my + ky - drag_lin * vy)
    out[oo + 5] = interaction * (fz + mz + kz - drag_lin * vz)


@njit
def drag_loads(qvel: np.ndarray, va: int, xmat: np.ndarray, xa: int, wind: np.ndarray, wo: int,
               afrc: np.ndarray, ca: int, P: np.ndarray, po: int, tmp: np.ndarray, to: int, xfrc: np.ndarray,
               fa: int) -> None:
    """ADD the body and rotor drag of one vehicle to xfrc[fa:fa+6] (world force, world torque about
    the free body's CoM, as MuJoCo's ``xfrc_applied``).

    qvel[va:va+6]: the free joint's velocity (origin velocity, world; angular velocity, body);
    xmat[xa:xa+9]: the body's orientation; wind[wo:wo+3]: the air velocity here now (world, m/s);
    afrc[ca:]: the lane's actuator forces (``MjData.actuator_force``); P[po:]: the block of
    :func:`drag_params`; tmp[to:to+6]: scratch. Allocates nothing.
    """
    R0, R1, R2, R3, R4, R5, R6, R7, R8 = (xmat[xa], xmat[xa + 1], xmat[xa + 2], xmat[xa + 3], xmat[xa + 4],
                                          xmat[xa + 5], xmat[xa + 6], xmat[xa + 7], xmat[xa + 8])
    dx, dy, dz = qvel[va] - wind[wo], qvel[va + 1] - wind[wo + 1], qvel[va + 2] - wind[wo + 2]
    ux = R0 * dx + R3 * dy + R6 * dz  # air-relative velocity of the body origin, body frame
    uy = R1 * dx + R4 * dy + R7 * dz
    uz = R2 * dx + R5 * dy + R8 * dz
    wx, wy, wz = qvel[va + 3], qvel[va + 4], qvel[va + 5]
    cx, cy, cz = P[po + 7], P[po + 8], P[po + 9]
    Fx = Fy = Fz = Tx = Ty = Tz = 0.0
    n_el, n_rot = int(P[po + 4]), int(P[po + 5])
    if P[po] != 0.0:
        rho, mu = P[po + 2], P[po + 3]
        for i in range(n_el):
            e = po + H + EL * i
            px, py, pz = P[e + 1], P[e + 2], P[e + 3]
            bx = ux + wy * pz - wz * py  # the element centre's air-relative velocity, body frame
            by = uy + wz * px - wx * pz
            bz = uz + wx * py - wy * px
            g0, g1, g2, g3, g4, g5, g6, g7, g8 = (P[e + 4], P[e + 5], P[e + 6], P[e + 7], P[e + 8], P[e + 9],
                                                  P[e + 10], P[e + 11], P[e + 12])
            lx, ly, lz = g0 * bx + g3 * by + g6 * bz, g1 * bx + g4 * by + g7 * bz, g2 * bx + g5 * by + g8 * bz
            ax, ay, az = g0 * wx + g3 * wy + g6 * wz, g1 * wx + g4 * wy + g7 * wz, g2 * wx + g5 * wy + g8 * wz
            if P[e] == 0.0:
                ellipsoid_fluid(lx, ly, lz, ax, ay, az, P, e, rho, mu, tmp, to)
            else:
                inertia_box_fluid(lx, ly, lz, ax, ay, az, P, e, rho, mu, tmp, to)
            fx = g0 * tmp[to + 3] + g1 * tmp[to + 4] + g2 * tmp[to + 5]
            fy = g3 * tmp[to + 3] + g4 * tmp[to + 4] + g5 * tmp[to + 5]
            fz = g6 * tmp[to + 3] + g7 * tmp[to + 4] + g8 * tmp[to + 5]
            rx, ry, rz = px - cx, py - cy, pz - cz
            Fx += fx
            Fy += fy
            Fz += fz
            Tx += g0 * tmp[to + 0] + g1 * tmp[to + 1] + g2 * tmp[to + 2] + ry * fz - rz * fy
            Ty += g3 * tmp[to + 0] + g4 * tmp[to + 1] + g5 * tmp[to + 2] + rz * fx - rx * fz
            Tz += g6 * tmp[to + 0] + g7 * tmp[to + 1] + g8 * tmp[to + 2] + rx * fy - ry * fx
    if P[po + 1] != 0.0:
        k = P[po + 6]
        for j in range(n_rot):
            r = po + H + EL * n_el + RT * j
            thrust = P[r + 1] * afrc[ca + int(P[r])]
            px, py, pz = P[r + 2], P[r + 3], P[r + 4]
            ax, ay, az = P[r + 5], P[r + 6], P[r + 7]
            bx = ux + wy * pz - wz * py
            by = uy + wz * px - wx * pz
            bz = uz + wx * py - wy * px
            along = ax * bx + ay * by + az * bz
            c = -k * thrust
            fx, fy, fz = c * (bx - along * ax), c * (by - along * ay), c * (bz - along * az)
            rx, ry, rz = px - cx, py - cy, pz - cz
            Fx += fx
            Fy += fy
            Fz += fz
            Tx += ry * fz - rz * fy
            Ty += rz * fx - rx * fz
            Tz += rx * fy - ry * fx
    xfrc[fa] += R0 * Fx + R1 * Fy + R2 * Fz
    xfrc[fa + 1] += R3 * Fx + R4 * Fy + R5 * Fz
    xfrc[fa + 2] += R6 * Fx + R7 * Fy + R8 * Fz
    xfrc[fa + 3] += R0 * Tx + R1 * Ty + R2 * Tz
    xfrc[fa + 4] += R3 * Tx + R4 * Ty + R5 * Tz
    xfrc[fa + 5] += R6 * Tx + R7 * Ty + R8 * Tz
