"""A lane's metrics reduced in the compiled step, one log row at a time: a sweep keeps no log.

A sweep's runner (``stream=N``) gives each lane a :data:`METRICS` block in its arena. Each time
the step writes a log row (:func:`quad_mj.sim.kernels.log_row`), :func:`metrics_row` folds it
into the block: the counts, sums of squares, extremes, band crossings and total variations of
:class:`quad_mj.analysis.metrics.MetricsReducer`, plus, per sample, the time, the position error
and the saturation flag (what the verdict and the steady-state error read: 5 float64 a sample).
:func:`block_sums` reads the block back, and ``MetricsReducer.from_sums`` turns it into the
metrics of :data:`quad_mj.analysis.metrics.METRIC_DOCS`. So the reduction runs inside
``mj_step`` with the controllers, with no Python per stretch.

The same definitions as the reducer's, sample by sample: windows by ``lo <= t < hi``, a NaN
counts as out of band and makes a peak NaN, angle errors wrapped as
:func:`quad_mj.analysis.metrics.wrap_angle` wraps them (bit for bit). Every value but a sum is
the reducer's bit for bit; the sums (of squares, of total variation) are compensated
(Neumaier's), so they differ from numpy's pairwise sums in the last bits only
(``tests/integration/test_reduce.py`` bounds the difference).
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.jit import njit
from quad_mj.logspec import L_ATT, L_ATT_REF, L_POS, L_POS_REF, L_T, L_THRUST, L_WRENCH_NU
from quad_mj.workspace import Field, Workspace

__all__ = ["METRICS", "MT", "metrics_size", "init_metrics", "metrics_row", "block_sums", "SETTLE_BANDS"]

SETTLE_BANDS = (math.radians(1.0), math.radians(0.1))
"""rad: the attitude settling bands (the reducer's ``_ATT_BANDS``: 1 deg and 0.1 deg)."""

_REC_PAIR = 6  # per band and component: the last sample out of band (|e|, t, seen) and the one after it


def _rec(k: int, nb: int) -> int:
    """Size of a band-crossing record of k components and nb bands: [n, peak (k), pairs (nb, k, 6)]."""
    return 1 + k + nb * k * _REC_PAIR


METRICS = Workspace("metrics", [
    Field("cap", (1,), "-", "samples the per-sample arrays hold (the run's log rows)"),
    Field("td", (1,), "s", "the mass drop time (NaN: none)"),
    Field("warmup", (1,), "s", "errors are measured over t >= warmup"),
    Field("transient", (1,), "s", "the transient windows' length"),
    Field("band", (1,), "m", "the z recovery band"),
    Field("sat_tol", (1,), "command units", "distance to a limit counted as saturated"),
    Field("n", (1,), "-", "samples so far"),
    Field("t_first", (1,), "s", "the first sample's time"),
    Field("t_last", (1,), "s", "the last sample's time"),
    Field("n_w", (1,), "-", "samples with t >= warmup"),
    Field("sq", (3, 2), "m^2", "sum of e_x^2, e_y^2, e_z^2 over t >= warmup (sum, compensation)"),
    Field("sq_pos", (2,), "m^2", "sum of |e|^2 over t >= warmup"),
    Field("max_e", (3,), "m", "max |e| per axis over t >= warmup"),
    Field("att_sq", (3, 2), "rad^2", "sum of the squared attitude errors over t >= warmup"),
    Field("n_start", (1,), "-", "samples with t < t_first + transient"),
    Field("start_sq", (3, 2), "rad^2", "sum of the squared attitude errors over the start window"),
    Field("start_peak", (3,), "rad", "max |attitude error| over the start window"),
    Field("n_drop", (1,), "-", "samples with td <= t < td + transient"),
    Field("drop_sq", (3, 2), "rad^2", "sum of the squared attitude errors over the drop window"),
    Field("z_rec", (_rec(1, 1),), "-", "|e_z| from the drop: band crossing record"),
    Field("settle", (_rec(3, 2),), "-", "|attitude error| before the drop: band crossing record"),
    Field("settle_drop", (_rec(3, 2),), "-", "|attitude error| from the drop: band crossing record"),
    Field("var", (6, 2), "N, N m", "total variation of thrust, thrust_applied, Ut, tau_x, tau_y, tau_z"),
    Field("n_sat", (1,), "-", "saturated samples"),
    Field("last_w", (4,), "N, N m", "the last sample's wrench"),
    Field("lo", ("nu",), "command units", "actuator lower limits"),
    Field("hi", ("nu",), "command units", "actuator upper limits"),
    Field("last_u", ("nu",), "N", "the last sample's thrust commands"),
    Field("last_ua", ("nu",), "N", "the last sample's applied thrusts"),
    Field("t", ("cap",), "s", "every sample's time"),
    Field("e", (3, "cap"), "m", "every sample's position error pos - pos_ref, by axis"),
    Field("sat", ("cap",), "-", "every sample's saturation flag (1: an actuator at a limit)"),
])
"""A lane's metrics block (float64, in the runner's arena) for ``nu`` actuators and ``cap`` samples."""
MT = METRICS.index()
"""METRICS's fixed offsets by field name."""
_HEAD = METRICS.offset("lo")


def metrics_size(nu: int, cap: int) -> int:
    """Size of the block for nu actuators and cap samples (float64)."""
    return METRICS.layout(nu=nu, cap=cap).size


def init_metrics(W: np.ndarray, mo: int, nu: int, cap: int, td: float | None, lo: np.ndarray, hi: np.ndarray, *,
                 warmup: float = 2.0, transient: float = 2.0, band: float = 0.02, sat_tol: float = 1e-6) -> None:
    """Clear the block at ``W[mo:]`` and set its constants (the reducer's arguments; ``lo``, ``hi``
    (nu,) the actuator limits). The per-sample arrays are written before they are read."""
    W[mo : mo + _HEAD] = 0.0
    v = METRICS.layout(nu=nu, cap=cap).views(W, mo)
    v.cap[0], v.td[0] = cap, math.nan if td is None else td
    v.warmup[0], v.transient[0], v.band[0], v.sat_tol[0] = warmup, transient, band, sat_tol
    v.lo[:], v.hi[:] = lo, hi


@njit(inline=True)
def _add(W: np.ndarray, o: int, x: float) -> None:
    """Neumaier's compensated sum: W[o] += x, the rounding error kept in W[o + 1]."""
    s = W[o]
    t = s + x
    if abs(s) >= abs(x):
        W[o + 1] += (s - t) + x
    else:
        W[o + 1] += (x - t) + s
    W[o] = t


@njit(inline=True)
def _peak(W: np.ndarray, o: int, x: float, first: bool) -> None:
    """W[o] = max(W[o], x), a NaN sticking (numpy's max and maximum); ``first``: W[o] = x."""
    p = W[o]
    if first or (not math.isnan(p) and (math.isnan(x) or x > p)):
        W[o] = x


@njit(inline=True)
def _cross(W: np.ndarray, o: int, x: float, t: float, band: float) -> None:
    """One sample (|e| = x at t) of a band: out of band (NaN too), it is the last one out and the one
    after it is not seen yet; in band, it is the one after the last out unless that is seen."""
    if not x < band:
        W[o], W[o + 1], W[o + 2], W[o + 5] = x, t, 1.0, 0.0
    elif W[o + 2] != 0.0 and W[o + 5] == 0.0:
        W[o + 3], W[o + 4], W[o + 5] = x, t, 1.0


@njit(inline=True)
def _recover(W: np.ndarray, r: int, k: int, j: int, x: float, t: float, b0: float, b1: float, nb: int) -> None:
    """Component j (of k) of a band-crossing record at W[r:] takes the sample x at t (in its window);
    the last component counts it."""
    first = W[r] == 0.0
    _peak(W, r + 1 + j, x, first)
    if j == k - 1:
        W[r] += 1.0
    p = r + 1 + k + _REC_PAIR * j
    _cross(W, p, x, t, b0)
    if nb > 1:
        _cross(W, p + _REC_PAIR * k, x, t, b1)


@njit(inline=True)
def _wrap(a: float) -> float:
    """``a`` (rad) wrapped to (-pi, pi] as :func:`quad_mj.analysis.metrics.wrap_angle` wraps it
    (``pi - mod(pi - a, 2 pi)``, numpy's mod), bit for bit."""
    two_pi = 2.0 * math.pi
    x = math.pi - a
    if not (x >= 0.0 and x < two_pi):
        m = np.fmod(x, two_pi)
        if m != 0.0:
            if m < 0.0:
                m += two_pi
        else:
            m = 0.0
        x = m
    return math.pi - x


@njit(inline=True)
def metrics_row(W: np.ndarray, mo: int, lo: int, nu: int) -> None:
    """Fold the log row at ``W[lo:]`` (:data:`quad_mj.logspec.LOG`, nu actuators) into the lane's
    metrics block at ``W[mo:]``."""
    t = W[lo + L_T]
    n = W[mo + MT.n]
    first = n == 0.0
    if first:
        W[mo + MT.t_first] = t
    W[mo + MT.t_last] = t
    W[mo + MT.n] = n + 1.0
    k = int(n)
    cap = int(W[mo + MT.cap])
    h = mo + _HEAD
    o_lo, o_hi, o_u, o_ua = h, h + nu, h + 2 * nu, h + 3 * nu
    o_t = h + 4 * nu
    o_e = o_t + cap
    o_s = o_e + 3 * cap
    td = W[mo + MT.td]
    drop = not math.isnan(td)
    warm = t >= W[mo + MT.warmup]
    tr = W[mo + MT.transient]
    # the position error: sums over t >= warmup, every sample (the verdict, the steady state), z from the drop
    e0 = W[lo + L_POS] - W[lo + L_POS_REF]
    e1 = W[lo + L_POS + 1] - W[lo + L_POS_REF + 1]
    e2 = W[lo + L_POS + 2] - W[lo + L_POS_REF + 2]
    if k < cap:
        W[o_t + k] = t
        W[o_e + k], W[o_e + cap + k], W[o_e + 2 * cap + k] = e0, e1, e2
    if warm:
        wfirst = W[mo + MT.n_w] == 0.0
        W[mo + MT.n_w] += 1.0
        s0, s1, s2 = e0 * e0, e1 * e1, e2 * e2
        _add(W, mo + MT.sq, s0)
        _add(W, mo + MT.sq + 2, s1)
        _add(W, mo + MT.sq + 4, s2)
        _add(W, mo + MT.sq_pos, (s0 + s1) + s2)
        _peak(W, mo + MT.max_e, abs(e0), wfirst)
        _peak(W, mo + MT.max_e + 1, abs(e1), wfirst)
        _peak(W, mo + MT.max_e + 2, abs(e2), wfirst)
    if drop and t >= td:
        _recover(W, mo + MT.z_rec, 1, 0, abs(e2), t, W[mo + MT.band], 0.0, 1)
    # the attitude error
    start = t < W[mo + MT.t_first] + tr
    sfirst = False
    in_drop = drop and t >= td and t < td + tr
    if start:
        sfirst = W[mo + MT.n_start] == 0.0
        W[mo + MT.n_start] += 1.0
    if in_drop:
        W[mo + MT.n_drop] += 1.0
    for i in range(3):
        a = _wrap(W[lo + L_ATT + i] - W[lo + L_ATT_REF + i])
        a2 = a * a
        x = abs(a)
        if warm:
            _add(W, mo + MT.att_sq + 2 * i, a2)
        if start:
            _add(W, mo + MT.start_sq + 2 * i, a2)
            _peak(W, mo + MT.start_peak + i, x, sfirst)
        if in_drop:
            _add(W, mo + MT.drop_sq + 2 * i, a2)
        if not drop or t < td:
            _recover(W, mo + MT.settle, 3, i, x, t, SETTLE_BANDS[0], SETTLE_BANDS[1], 2)
        else:
            _recover(W, mo + MT.settle_drop, 3, i, x, t, SETTLE_BANDS[0], SETTLE_BANDS[1], 2)
    # the actuators: total variations (from the second sample), saturation
    tol = W[mo + MT.sat_tol]
    sat = False
    for j in range(nu):
        u = W[lo + L_THRUST + j]
        ua = W[lo + L_THRUST + nu + j]
        if not first:
            _add(W, mo + MT.var, abs(u - W[o_u + j]))
            _add(W, mo + MT.var + 2, abs(ua - W[o_ua + j]))
        W[o_u + j], W[o_ua + j] = u, ua
        if u <= W[o_lo + j] + tol or u >= W[o_hi + j] - tol:
            sat = True
    lw = lo + L_THRUST + L_WRENCH_NU * nu
    for i in range(4):
        w = W[lw + i]
        if not first:
            _add(W, mo + MT.var + 4 + 2 * i, abs(w - W[mo + MT.last_w + i]))
        W[mo + MT.last_w + i] = w
    if sat:
        W[mo + MT.n_sat] += 1.0
    if k < cap:
        W[o_s + k] = 1.0 if sat else 0.0


_Pairs = list[list[tuple | None]]


def _record(v: np.ndarray, k: int, nb: int) -> tuple[int, np.ndarray, _Pairs, _Pairs]:
    """(n, peak (k,), before, after) of a band-crossing record (per band, per component: (|e|, t) or None)."""
    pairs = v[1 + k : _rec(k, nb)].reshape(nb, k, _REC_PAIR).tolist()
    before: _Pairs = [[(p[0], p[1]) if p[2] else None for p in band] for band in pairs]
    after: _Pairs = [[(p[3], p[4]) if p[5] else None for p in band] for band in pairs]
    return int(v[0]), v[1 : 1 + k].copy(), before, after


def block_sums(W: np.ndarray, mo: int, nu: int) -> dict:
    """What the block at ``W[mo:]`` (nu actuators) accumulated, as the keys of
    :meth:`quad_mj.analysis.metrics.MetricsReducer.from_sums` (arrays are copies)."""
    cap = int(W[mo + MT.cap])
    v = METRICS.layout(nu=nu, cap=cap).views(W, mo)
    n = int(v.n[0])
    m = min(n, cap)

    def total(a: np.ndarray) -> np.ndarray:  # a compensated sum's value
        return a[..., 0] + a[..., 1]

    return {
        "n": n, "t_first": float(v.t_first[0]), "t_last": float(v.t_last[0]), "n_w": int(v.n_w[0]),
        "sq": total(v.sq), "sq_pos": total(v.sq_pos), "max_e": v.max_e.copy() if v.n_w[0] else None,
        "att_sq": total(v.att_sq), "n_start": int(v.n_start[0]), "start_sq": total(v.start_sq),
        "start_peak": v.start_peak.copy() if v.n_start[0] else None,
        "n_drop": int(v.n_drop[0]), "drop_sq": total(v.drop_sq),
        "z_rec": _record(v.z_rec, 1, 1), "settle": _record(v.settle, 3, 2),
        "settle_drop": _record(v.settle_drop, 3, 2),
        "var": dict(zip(("thrust", "thrust_applied", "wrench0", "wrench1", "wrench2", "wrench3"),
                        total(v.var).tolist(), strict=True)),
        "n_sat": int(v.n_sat[0]),
        "t": v.t[:m].copy(), "e": v.e[:, :m].copy(), "sat": v.sat[:m] != 0.0,
    }
