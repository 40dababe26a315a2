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
    CK,
    LN,
    NO_TICK,
    NONFINITE_OUTPUT,
    NOT_PENDING,
    OK,
    OU,
    PL,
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
from quad_mj.sim.reduce import fold_due, fold_lanes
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
    so, b, va = lanes[v, LN.plant], lanes[v, LN.body], lanes[v, LN.qvel_adr]
    fa = 6 * b
    apply_loads(t, qvel, va, xmat, 9 * b, W, so, xfrc, fa)
    eo = lanes[v, LN.effects]
    if eo >= 0:
        if W[so + PL.dist_on] == 0.0:  # apply_loads leaves the force alone then: the drag adds to zero
            xfrc[fa], xfrc[fa + 1], xfrc[fa + 2] = 0.0, 0.0, 0.0
        k = clock[CK.step] - 1 - clock[CK.chunk0]  # this physics step's row in the chunk
        effects_loads(qvel, va, xmat, 9 * b, X, lanes[v, LN.wind] + 3 * k, afrc, lanes[v, LN.act_adr], W, eo, xfrc, fa)
    if not tick:
        return OK
    read_state(t, qpos, lanes[v, LN.qpos_adr], qvel, va, xmat, 9 * b, W, so)
    code = check_state(W, so, X, lanes[v, LN.ref] + clock[CK.ri] * REF_W)
    if code == OK and eo >= 0:
        effects_sense(W, so + PL.state, W, eo, X, lanes[v, LN.noise] + NOISE_PER_TICK * clock[CK.ri],
                      clock[CK.ticks] - 1)
    return code


@njit(inline=True)
def lane_act(v: int, li: int, ri: int, ctrl: np.ndarray, afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray,
             X: np.ndarray) -> int:
    """The second half of lane v's control tick, after its controller: check the wrench, mix it
    into ctrl, log row li (< 0: none) with the chunk's reference row ri. OK or a divergence code."""
    out, so, ca, nu = lanes[v, LN.out], lanes[v, LN.plant], lanes[v, LN.act_adr], lanes[v, LN.nu]
    if lanes[v, LN.effects] >= 0:  # the log and the checks see the true state again
        effects_unsense(W, so + PL.state, W, lanes[v, LN.effects])
    ut, tx, ty, tz = W[out + OU.wrench], W[out + OU.wrench + 1], W[out + OU.wrench + 2], W[out + OU.wrench + 3]
    if not math.isfinite(ut + tx + ty + tz):
        return NONFINITE_OUTPUT
    W[so + PL.clipped] = 1.0 if mix_kernel(W, so + PL.mixer, nu, ut, tx, ty, tz, ctrl, ca) else 0.0
    if li >= 0:
        log_row(W, lanes[v, LN.log] + li * lanes[v, LN.ncol], so, X, lanes[v, LN.ref] + ri * REF_W, out, ctrl, afrc,
                ca, nu)
    return OK


@njit
def step_begin(qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray, ctrl: np.ndarray,
               afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray, X: np.ndarray, clock: np.ndarray, dt: float) -> int:
    """Claim the call (:func:`quad_mj.sim.kernels.claim_tick`), then for every flying lane: loads; on
    a control tick the state and, for compiled controllers (kind >= 0), the controller's tick; a
    streaming runner's last step of a stretch without a tick folds the metrics. Returns the claim
    (NOT_PENDING, NO_TICK or the tick's log row)."""
    t = step_time(clock, dt)
    li = claim_tick(clock)
    if li == NOT_PENDING:
        return li
    tick = li != NO_TICK
    ri = clock[CK.ri]
    for v in range(lanes.shape[0]):
        if lanes[v, LN.code] != 0:
            continue
        code = lane_sense(tick, t, v, qpos, qvel, xmat, xfrc, afrc, lanes, W, X, clock)
        if code != OK:
            lane_diverge(v, code, t, li if tick else -1, qpos, qvel, ctrl, lanes, W, clock)
        elif tick and lanes[v, LN.kind] >= 0:
            controller_tick(lanes[v, LN.kind], W, lanes[v, LN.plant] + PL.state, X, lanes[v, LN.ref] + ri * REF_W, W,
                            lanes[v, LN.ctrl])
    if not tick and fold_due(clock):  # (a tick's rows are folded by step_end)
        fold_lanes(lanes, W, clock)
    return li


@njit
def step_end(li: int, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, afrc: np.ndarray, lanes: np.ndarray,
             W: np.ndarray, X: np.ndarray, clock: np.ndarray, dt: float) -> None:
    """After a control tick's controllers: every flying lane's output check, mix and log row li;
    then the clock (:func:`quad_mj.sim.kernels.end_tick`) and, when due, the metrics folded
    (:func:`quad_mj.sim.reduce.fold_due`)."""
    if li == NOT_PENDING or li == NO_TICK:
        return
    t = (clock[CK.step] - 1) * dt
    ri = clock[CK.ri]
    alive = 0
    last = OK
    for v in range(lanes.shape[0]):
        if lanes[v, LN.code] != 0:
            last = lanes[v, LN.code]
            continue
        code = lane_act(v, li, ri, ctrl, afrc, lanes, W, X)
        if code != OK:
            lane_diverge(v, code, t, li, qpos, qvel, ctrl, lanes, W, clock)
            last = code
        else:
            alive += 1
    end_tick(clock, li, alive, last)
    if fold_due(clock):  # a sweep's runner: the rows into each lane's metrics (quad_mj.sim.reduce)
        fold_lanes(lanes, W, clock)


@njit
def runner_step(qpos: np.ndarray, qvel: np.ndarray, xmat: np.ndarray, xfrc: np.ndarray, ctrl: np.ndarray,
                afrc: np.ndarray, lanes: np.ndarray, W: np.ndarray, X: np.ndarray, clock: np.ndarray,
                dt: float) -> None:
    """One control-callback call for every lane, all compiled (MjData's qpos, qvel, xmat and
    xfrc_applied flat, ctrl, actuator_force; the lane table, arena, chunk inputs, clock; the
    timestep)."""
    li = step_begin(qpos, qvel, xmat, xfrc, ctrl, afrc, lanes, W, X, clock, dt)
    step_end(li, qpos, qvel, ctrl, afrc, lanes, W, X, clock, dt)
