"""The environment's per-step math, compiled: action -> wrench (three action spaces, with the
body-rate loop), the state read-out, and observation + reward + box check in one call.

No gymnasium here (the compiled parts load without it). The only kernel of another module
called here is :func:`quad_mj.vehicle.mixer.mix_kernel`, whose file is part of quad-mj's numba cache
key; this file's own changes numba catches itself (see :mod:`quad_mj.jit` on the cache trap).

Action maps, each component of ``a`` clipped to [-1, 1] first (``docs/gym.md``):

* ``ROTORS``: per actuator, hover-centred and piecewise linear: ``a = -1 -> lo``,
  ``0 -> hover command``, ``+1 -> hi``; the wrench is ``A @ u`` (A: the airframe's (4, nu)
  allocation).
* ``THRUST_TORQUE``: collective ``U_t`` with the same hover-centred map onto
  ``[0, max_thrust]`` (``a0 = 0`` hovers), torques ``tau_i = a_i tau_max_i`` with ``tau_max``
  the airframe's authority (:class:`quad_mj.vehicle.airframe.Authority` ``torque``, N m).
* ``THRUST_RATES``: ``U_t`` as above; body-rate setpoint ``w_sp = a w_max`` (rad/s), and the
  rate loop (acceleration units, like the pid baseline's inner loop)::

      e     = w_sp - w
      alpha = K_p e + I
      tau   = J alpha + w x (J w)          (J: the nominal inertia; the gyroscopic term cancelled)
      I    += K_i e dt, |I_i| <= I_max_i
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.jit import njit
from quad_mj.sim.kernels import com_shift, write_state
from quad_mj.vehicle.mixer import mix_kernel

ROTORS, THRUST_TORQUE, THRUST_RATES = 0, 1, 2

# parameter vector P of action_wrench (sizes for nu actuators; see action_params)
P_W, P_TMAX, P_DT = 0, 1, 2  # weight N, max thrust N, control period s
P_TAU = 3  # (3,) torque authority, N m
P_WMAX = 6  # (3,) rate limits, rad/s
P_KP, P_KI, P_ILIM = 9, 12, 15  # (3,) each
P_J = 18  # (9,) inertia, row major, kg m^2
P_A = 27  # (4 * nu,) allocation, row major
# then hover (nu,), lo (nu,), hi (nu,)


def action_params(nu: int) -> int:
    """Length of the parameter vector for nu actuators."""
    return P_A + 7 * nu


@njit
def _clip1(x: float) -> float:
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x  # (NaN passes through: the simulation reports a non-finite output)


@njit
def thrust_from_action(a: float, weight: float, tmax: float) -> float:
    """Collective thrust, N, for a in [-1, 1]: -1 -> 0, 0 -> weight (hover), 1 -> tmax."""
    a = _clip1(a)
    return weight * (1.0 + a) if a < 0.0 else weight + a * (tmax - weight)


@njit
def action_from_thrust(ut: float, weight: float, tmax: float) -> float:
    """Inverse of :func:`thrust_from_action` (clipped to [-1, 1])."""
    a = ut / weight - 1.0 if ut < weight else (ut - weight) / (tmax - weight)
    return _clip1(a)


@njit
def action_wrench(mode: int, nu: int, a: np.ndarray, P: np.ndarray, I: np.ndarray, p: float, q: float, r: float,
                  out: np.ndarray) -> None:
    """Wrench (U_t N, tau N m body) for action a into out (4,); advances the rate integrator I (3,)
    in THRUST_RATES mode. p, q, r: the body rates at this tick, rad/s. Allocates nothing."""
    if mode == ROTORS:
        ah, al, ahi = P_A + 4 * nu, P_A + 5 * nu, P_A + 6 * nu
        for k in range(4):
            out[k] = 0.0
        for i in range(nu):
            x = _clip1(a[i])
            h = P[ah + i]
            u = h + x * (P[ahi + i] - h) if x >= 0.0 else h + x * (h - P[al + i])
            for k in range(4):
                out[k] += P[P_A + k * nu + i] * u
        return
    out[0] = thrust_from_action(a[0], P[P_W], P[P_TMAX])
    if mode == THRUST_TORQUE:
        for k in range(3):
            out[1 + k] = _clip1(a[1 + k]) * P[P_TAU + k]
        return
    w0, w1, w2 = p, q, r
    dt = P[P_DT]
    al0 = al1 = al2 = 0.0
    for k in range(3):
        w = w0 if k == 0 else (w1 if k == 1 else w2)
        e = _clip1(a[1 + k]) * P[P_WMAX + k] - w
        alk = P[P_KP + k] * e + I[k]
        lim = P[P_ILIM + k]
        ik = I[k] + P[P_KI + k] * e * dt
        I[k] = max(-lim, min(lim, ik))
        if k == 0:
            al0 = alk
        elif k == 1:
            al1 = alk
        else:
            al2 = alk
    J = P_J
    jw0 = P[J] * w0 + P[J + 1] * w1 + P[J + 2] * w2
    jw1 = P[J + 3] * w0 + P[J + 4] * w1 + P[J + 5] * w2
    jw2 = P[J + 6] * w0 + P[J + 7] * w1 + P[J + 8] * w2
    out[1] = P[J] * al0 + P[J + 1] * al1 + P[J + 2] * al2 + (w1 * jw2 - w2 * jw1)
    out[2] = P[J + 3] * al0 + P[J + 4] * al1 + P[J + 5] * al2 + (w2 * jw0 - w0 * jw2)
    out[3] = P[J + 6] * al0 + P[J + 7] * al1 + P[J + 8] * al2 + (w0 * jw1 - w1 * jw0)


@njit
def read_state(t: float, qpos: np.ndarray, qa: int, qvel: np.ndarray, va: int, com: np.ndarray,
               st: np.ndarray) -> None:
    """The state in :class:`quad_mj.types.State` slot order into st (20,), from the free joint's
    qpos[qa:qa+7] and qvel[va:va+6]: the simulation's read-out (:func:`quad_mj.sim.kernels.write_state`),
    with the rotation taken from the normalised quaternion (an env steps without MuJoCo's xmat).
    com (3,): CoM offset from the body frame origin, m, body frame."""
    x, y, z = qpos[qa], qpos[qa + 1], qpos[qa + 2]
    qw, qx, qy, qz = qpos[qa + 3], qpos[qa + 4], qpos[qa + 5], qpos[qa + 6]
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    vx, vy, vz = qvel[va], qvel[va + 1], qvel[va + 2]
    p, q, r = qvel[va + 3], qvel[va + 4], qvel[va + 5]
    ox, oy, oz = com[0], com[1], com[2]
    if ox != 0.0 or oy != 0.0 or oz != 0.0:
        x, y, z, vx, vy, vz = com_shift(
            x, y, z, vx, vy, vz, p, q, r,
            1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
            2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
            2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy), ox, oy, oz)
    write_state(st, 0, t, x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r)


@njit
def _wrap(x: float) -> float:
    """x wrapped to (-pi, pi]."""
    return math.pi - (math.pi - x) % (2.0 * math.pi)


# reward weights W (see docs/gym.md)
R_ALIVE, R_POS, R_VEL, R_YAW, R_RATE, R_DACTION = range(6)


@njit
def observe(sm: np.ndarray, st: np.ndarray, ref: np.ndarray, ro: int, quat: bool, a: np.ndarray,
            a_prev: np.ndarray, box: np.ndarray, W: np.ndarray, dt: float, out: np.ndarray) -> tuple[float, bool]:
    """Observation of the measured state sm (20,) into out (float32), and (reward, outside the
    box) of the true state st (20,), against the reference row ref[ro:ro+12] (RefSample slot
    order); a: the action just applied, a_prev: the one before; box (6,): min xyz, max xyz, m;
    W: reward weights; dt: env step, s.

    Layout: e_p (3) m, e_v (3) m/s (world, state - reference), e_yaw (1) rad wrapped to
    (-pi, pi], attitude (9: R body->world row major, or 4: wxyz with w >= 0), body rates (3)
    rad/s, previous action (len(a)).
    """
    for i in range(3):
        out[i] = sm[1 + i] - ref[ro + i]
        out[3 + i] = sm[4 + i] - ref[ro + 3 + i]
    out[6] = _wrap(sm[9] - ref[ro + 9])
    qw, qx, qy, qz = sm[16], sm[17], sm[18], sm[19]
    k = 7
    if quat:
        if qw < 0.0:
            qw, qx, qy, qz = -qw, -qx, -qy, -qz
        out[7], out[8], out[9], out[10] = qw, qx, qy, qz
        k = 11
    else:
        out[7] = 1.0 - 2.0 * (qy * qy + qz * qz)
        out[8] = 2.0 * (qx * qy - qw * qz)
        out[9] = 2.0 * (qx * qz + qw * qy)
        out[10] = 2.0 * (qx * qy + qw * qz)
        out[11] = 1.0 - 2.0 * (qx * qx + qz * qz)
        out[12] = 2.0 * (qy * qz - qw * qx)
        out[13] = 2.0 * (qx * qz - qw * qy)
        out[14] = 2.0 * (qy * qz + qw * qx)
        out[15] = 1.0 - 2.0 * (qx * qx + qy * qy)
        k = 16
    out[k], out[k + 1], out[k + 2] = sm[13], sm[14], sm[15]
    k += 3
    da = 0.0
    for i in range(a.shape[0]):
        out[k + i] = a[i]
        d = a[i] - a_prev[i]
        da += d * d
    ep0, ep1, ep2 = st[1] - ref[ro], st[2] - ref[ro + 1], st[3] - ref[ro + 2]
    ev0, ev1, ev2 = st[4] - ref[ro + 3], st[5] - ref[ro + 4], st[6] - ref[ro + 5]
    ey = _wrap(st[9] - ref[ro + 9])
    p, q, r = st[13], st[14], st[15]
    ep = math.sqrt(ep0 * ep0 + ep1 * ep1 + ep2 * ep2)
    ev = math.sqrt(ev0 * ev0 + ev1 * ev1 + ev2 * ev2)
    wn = math.sqrt(p * p + q * q + r * r)
    rew = dt * (W[R_ALIVE] - W[R_POS] * ep - W[R_VEL] * ev - W[R_YAW] * abs(ey) - W[R_RATE] * wn) - W[R_DACTION] * da
    outside = False
    for i in range(3):
        if not (box[i] < st[1 + i] < box[3 + i]):
            outside = True
    if not math.isfinite(rew):
        outside = True
    return rew, outside


@njit
def action_from_wrench(mode: int, nu: int, w: np.ndarray, P: np.ndarray, I: np.ndarray, Jinv: np.ndarray,
                       p: float, q: float, r: float, mix: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """The action (clipped to [-1, 1]) that asks for wrench w (4,) (an expert's output) into out.

    ROTORS: the mixer's commands for w (mix: its buffer, :func:`quad_mj.vehicle.mixer.fill_mixer`;
    u (nu,) scratch), normalized by the hover-centred map. THRUST_TORQUE: thrust and torques
    normalized. THRUST_RATES: the rate setpoint for which :func:`action_wrench` gives w's
    torque at this tick with the loop's integrator I (3,) and rates p, q, r (rad/s):
    ``w_sp = w + (J^-1 (tau - w x J w) - I) / K_p`` (Jinv (9,) row major).
    """
    if mode == ROTORS:
        mix_kernel(mix, 0, nu, w[0], w[1], w[2], w[3], u, 0)
        ah, al, ahi = P_A + 4 * nu, P_A + 5 * nu, P_A + 6 * nu
        for i in range(nu):
            h = P[ah + i]
            d = u[i] - h
            span = (P[ahi + i] - h) if d >= 0.0 else (h - P[al + i])
            out[i] = _clip1(d / span) if span > 0.0 else 0.0
        return
    out[0] = action_from_thrust(w[0], P[P_W], P[P_TMAX])
    if mode == THRUST_TORQUE:
        for k in range(3):
            out[1 + k] = _clip1(w[1 + k] / P[P_TAU + k])
        return
    J = P_J
    jw0 = P[J] * p + P[J + 1] * q + P[J + 2] * r
    jw1 = P[J + 3] * p + P[J + 4] * q + P[J + 5] * r
    jw2 = P[J + 6] * p + P[J + 7] * q + P[J + 8] * r
    t0 = w[1] - (q * jw2 - r * jw1)
    t1 = w[2] - (r * jw0 - p * jw2)
    t2 = w[3] - (p * jw1 - q * jw0)
    for k in range(3):
        alk = Jinv[3 * k] * t0 + Jinv[3 * k + 1] * t1 + Jinv[3 * k + 2] * t2
        wk = p if k == 0 else (q if k == 1 else r)
        out[1 + k] = _clip1((wk + (alk - I[k]) / P[P_KP + k]) / P[P_WMAX + k])


def _modes_of(kind: str) -> int:
    """The kernel mode of an action space name."""
    return {"rotors": ROTORS, "thrust_torque": THRUST_TORQUE, "thrust_rates": THRUST_RATES}[kind]
