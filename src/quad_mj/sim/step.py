"""The runner's compiled physics step: every lane's work for one physics step, in one call.

:func:`runner_step` is MuJoCo's whole control callback when every lane's controller is
compiled; with Python controllers the runner calls its two halves, :func:`step_begin`
(loads, state read-out and check, the compiled controllers' ticks) and :func:`step_end`
(output check, mixer, log, clock), and runs the Python ``update``s in between. One
orchestration, two ways to enter it.

Code generation: this file is the template of the step a run compiles
(:mod:`quad_mj.sim.stepgen`): the line marked ``DISPATCH`` is replaced by a ``controller_tick``
that names only the run's controller kernels (quad-mj's and the user's), and the lines
marked ``DRAG`` and ``SENSORS`` by the effects' no-op stand-ins when no lane of the run has
them on; the result is compiled and cached as its own module. Keep the marked lines as
they are. Compiled as it is (``quad_mj.sim.step.runner_step``), the template runs every
built-in controller and every effect.
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.jit import njit
from quad_mj.sim.effects import NOISE_PER_TICK
from quad_mj.sim.kernels import (
    C_K0,
    C_RI,
    C_STEP,
    C_TICKS,
    L_BODY,
    L_CA,
    L_CO,
    L_CODE,
    L_EFF,
    L_KIND,
    L_LOG,
    L_NCOL,
    L_NOISE,
    L_NU,
    L_OUT,
    L_QA,
    L_REF,
    L_SO,
    L_VA,
    L_WIND,
    NO_TICK,
    NONFINITE_OUTPUT,
    NOT_PENDING,
    O_UT,
    OK,
    P_CLIPPED,
    P_DIST_ON,
    P_MIX,
    P_ST,
    REF_W,
    apply_loads,
    check_state,
    claim_tick,
    end_tick,
    lane_diverge,
    log_row,
    read_state,
    step_time,
)
from quad_mj.vehicle.mixer import mix_kernel

from quad_mj.sim.effects import effects_loads  # DRAG  # isort: skip
from quad_mj.sim.effects import effects_sense, effects_unsense  # SENSORS  # isort: skip

from quad_mj.controllers.ticks import controller_tick  # DISPATCH  # isort: skip

__all__ = ["runner_step", "step_begin", "step_end", "controller_tick", "lane_sense", "lane_act", "NOT_PENDING",
           "NO_TICK"]


@njit(inline=True)
def lane_sense(tick: bool, t: float, v: int, qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray,
               xfrc: np.ndarray, afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray, X: np.ndarray,
               clock: np.ndarray) -> int:
    """The first half of lane v's physics step: the loads (every step: the paper's disturbances,
    the gyroscopic torque, then the drag in the lane's wind, :func:`quad_mj.sim.effects.effects_loads`);
    on a control tick the state read-out, its check, then what the controller sees in its place
    (:func:`quad_mj.sim.effects.effects_sense`, the true state kept). Returns OK or a divergence code."""
    so, b, va = lanes[v, L_SO], lanes[v, L_BODY], lanes[v, L_VA]
    fa = 6 * b
    apply_loads(t, qvel, va, xmat, 9 * b, W, so, xfrc, fa)
    eo = lanes[v, L_EFF]
    if eo >= 0:
        if W[so + P_DIST_ON] == 0.0:  # apply_loads leaves the force alone then: the drag adds to zero
            xfrc[fa], xfrc[fa + 1], xfrc[fa + 2] = 0.0, 0.0, 0.0
        k = clock[C_STEP] - 1 - clock[C_K0]  # this physics step's row in the chunk
        effects_loads(qvel, va, xmat, 9 * b, X, lanes[v, L_WIND] + 3 * k, afrc, lanes[v, L_CA], W, eo, xfrc, fa)
    if not tick:
        return OK
    read_state(t, qpos, lanes[v, L_QA], qvel, va, xmat, 9 * b, W, so)
    code = check_state(W, so, X, lanes[v, L_REF] + clock[C_RI] * REF_W)
    if code == OK and eo >= 0:
        effects_sense(W, so + P_ST, W, eo, X, lanes[v, L_NOISE] + NOISE_PER_TICK * clock[C_RI], clock[C_TICKS] - 1)
    return code


@njit(inline=True)
def lane_act(v: int, li: int, ri: int, ctrl: np.ndarray, afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray,
             X: np.ndarray) -> int:
    """The second half of lane v's control tick, after its controller: check the wrench, mix it
    into ctrl, log row li (< 0: none) with the chunk's reference row ri. OK or a divergence code."""
    out, so, ca, nu = lanes[v, L_OUT], lanes[v, L_SO], lanes[v, L_CA], lanes[v, L_NU]
    if lanes[v, L_EFF] >= 0:  # the log and the checks see the true state again
        effects_unsense(W, so + P_ST, W, lanes[v, L_EFF])
    ut, tx, ty, tz = W[out + O_UT], W[out + O_UT + 1], W[out + O_UT + 2], W[out + O_UT + 3]
    if not math.isfinite(ut + tx + ty + tz):
        return NONFINITE_OUTPUT
    W[so + P_CLIPPED] = 1.0 if mix_kernel(W, so + P_MIX, nu, ut, tx, ty, tz, ctrl, ca) else 0.0
    if li >= 0:
        log_row(W, lanes[v, L_LOG] + li * lanes[v, L_NCOL], so, X, lanes[v, L_REF] + ri * REF_W, out, ctrl, afrc,
                ca, nu)
    return OK


@njit
def step_begin(qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray, ctrl: np.ndarray,
               afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray, X: np.ndarray, clock: np.ndarray, dt: float) -> int:
    """Claim the call (:func:`quad_mj.sim.kernels.claim_tick`), then for every flying lane: loads; on
    a control tick the state and, for compiled controllers (kind >= 0), the controller's tick.
    Returns the claim (NOT_PENDING, NO_TICK or the tick's log row)."""
    t = step_time(clock, dt)
    li = claim_tick(clock)
    if li == NOT_PENDING:
        return li
    tick = li != NO_TICK
    ri = clock[C_RI]
    for v in range(lanes.shape[0]):
        if lanes[v, L_CODE] != 0:
            continue
        code = lane_sense(tick, t, v, qpos, qvel, xmat, xfrc, afrc, lanes, W, X, clock)
        if code != OK:
            lane_diverge(v, code, t, li if tick else -1, qpos, qvel, ctrl, lanes, W, clock)
        elif tick and lanes[v, L_KIND] >= 0:
            controller_tick(lanes[v, L_KIND], W, lanes[v, L_SO] + P_ST, X, lanes[v, L_REF] + ri * REF_W, W,
                            lanes[v, L_CO])
    return li


@njit
def step_end(li: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, afrc: np.ndarray, lanes: np.ndarray,
             W: np.ndarray, X: np.ndarray, clock: np.ndarray, dt: float) -> None:
    """After a control tick's controllers: every flying lane's output check, mix and log row li;
    then the clock (:func:`quad_mj.sim.kernels.end_tick`)."""
    if li == NOT_PENDING or li == NO_TICK:
        return
    t = (clock[C_STEP] - 1) * dt
    ri = clock[C_RI]
    alive = 0
    last = OK
    for v in range(lanes.shape[0]):
        if lanes[v, L_CODE] != 0:
            last = lanes[v, L_CODE]
            continue
        code = lane_act(v, li, ri, ctrl, afrc, lanes, W, X)
        if code != OK:
            lane_diverge(v, code, t, li, qpos, qvel, ctrl, lanes, W, clock)
            last = code
        else:
            alive += 1
    end_tick(clock, li, alive, last)


@njit
def runner_step(qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray, ctrl: np.ndarray,
                afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray, X: np.ndarray, clock: np.ndarray,
                dt: float) -> None:
    """One control-callback call for every lane, all compiled (MjData's qpos, qvel, xmat and
    xfrc_applied flat, ctrl, actuator_force; the lane table, arena, chunk inputs, clock; the
    timestep)."""
    li = step_begin(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt)
    step_end(li, qpos, qvel, ctrl, afrc, lanes, W, X, clock, dt)
