"""A lane's metrics reduced in the compiled step: a sweep keeps no log and reduces in no Python.

A sweep's runner (``stream=N``) gives each lane a :data:`METRICS` block in its arena. When its log
buffer is full, at the stretch's last physics step and when every lane has stopped
(:func:`fold_due`), the compiled step folds the rows written since (:func:`fold_lanes`,
:func:`metrics_rows`) into the block: the counts, sums of squares, extremes, band crossings and
total variations of :class:`quad_mj.analysis.metrics.MetricsReducer`, plus, per sample, the time,
the position error and the saturation flag (what the verdict and the steady-state error read: 5
float64 a sample). :func:`block_sums` reads the block back, and ``MetricsReducer.from_sums`` turns
it into the metrics of :data:`quad_mj.analysis.metrics.METRIC_DOCS`. So the reduction runs inside
``mj_step``, in one loop over a stretch's rows with its sums in registers.

The same definitions as the reducer's, sample by sample: windows by ``lo <= t < hi``, a NaN
counts as out of band and makes a peak NaN, angle errors wrapped as
:func:`quad_mj.analysis.metrics.wrap_angle` wraps them (bit for bit). Every value but a sum is
the reducer's bit for bit; the sums (of squares, of total variation: all of non-negative terms)
are compensated (Kahan's), so they differ from numpy's pairwise sums in the last bits only
(``tests/integration/test_reduce.py`` bounds the difference).
"""

from __future__ import annotations

import math

import numpy as np

from quad_mj.jit import njit
from quad_mj.logspec import L_ATT, L_ATT_REF, L_POS, L_POS_REF, L_T, L_THRUST, L_WRENCH_NU
from quad_mj.sim.kernels import CK, LN
from quad_mj.workspace import Field, Workspace

__all__ = ["METRICS", "MT", "metrics_size", "init_metrics", "metrics_rows", "fold_lanes", "fold_due", "block_sums",
           "SETTLE_BANDS"]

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
    Field("lo", ("nu",), "command units", "actuator lower limits + sat_tol (a command at or below: saturated)"),
    Field("hi", ("nu",), "command units", "actuator upper limits - sat_tol (a command at or above: saturated)"),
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
    v.lo[:] = np.asarray(lo, dtype=float) + sat_tol  # (the sums saturated_samples compares with)
    v.hi[:] = np.asarray(hi, dtype=float) - sat_tol


@njit(inline=True)
def _nsum(s: float, c: float, x: float) -> tuple[float, float]:
    """Kahan's compensated sum of non-negative terms: (s + x, the compensation c, the excess the sums
    so far hold over the terms' exact sum; the best estimate of the sum is s - c)."""
    y = x - c
    t = s + y
    return t, (t - s) - y


@njit(inline=True)
def _max(p: float, x: float, first: bool) -> float:
    """max(p, x), a NaN sticking (numpy's max and maximum); ``first``: x."""
    return x if first or (not math.isnan(p) and (math.isnan(x) or x > p)) else p


@njit(inline=True)
def _peak(W: np.ndarray, o: int, x: float, first: bool) -> None:
    """W[o] = :func:`_max` (W[o], x, first)."""
    W[o] = _max(W[o], x, first)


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
def _axis(a: float, warm: bool, start: bool, in_drop: bool, first: bool, s: float, c: float, ss: float, sc: float,
          pk: float, ds: float, dc: float) -> tuple[float, float, float, float, float, float, float]:
    """One attitude axis's error ``a`` into its sums of squares over t >= warmup (s, c), the start window
    (ss, sc; its peak pk, ``first``: its first sample) and the drop window (ds, dc)."""
    a2 = a * a
    if warm:
        s, c = _nsum(s, c, a2)
    if start:
        ss, sc = _nsum(ss, sc, a2)
        pk = _max(pk, abs(a), first)
    if in_drop:
        ds, dc = _nsum(ds, dc, a2)
    return s, c, ss, sc, pk, ds, dc


@njit
def metrics_rows(W: np.ndarray, mo: int, lo0: int, ncol: int, k0: int, k1: int, nu: int) -> None:
    """Fold the log rows k0..k1-1 of a lane's buffer (row k at ``W[lo0 + k * ncol]``,
    :data:`quad_mj.logspec.LOG` with nu actuators), in order, into its metrics block at ``W[mo:]``.
    The running sums, counts and extremes are held in registers over the rows and stored once."""
    if k1 <= k0:
        return
    cap = int(W[mo + MT.cap])
    h = mo + _HEAD
    o_lo, o_hi, o_u, o_ua = h, h + nu, h + 2 * nu, h + 3 * nu
    o_t = h + 4 * nu
    o_e = o_t + cap
    o_s = o_e + 3 * cap
    td = W[mo + MT.td]
    drop = not math.isnan(td)
    warmup, tr, band = W[mo + MT.warmup], W[mo + MT.transient], W[mo + MT.band]
    n = int(W[mo + MT.n])
    t_first, t_last = W[mo + MT.t_first], W[mo + MT.t_last]
    n_w, n_start, n_drop, n_sat = W[mo + MT.n_w], W[mo + MT.n_start], W[mo + MT.n_drop], W[mo + MT.n_sat]
    q = mo + MT.sq
    x0, xc0, x1, xc1, x2, xc2 = W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5]
    xp, xcp = W[mo + MT.sq_pos], W[mo + MT.sq_pos + 1]
    m0, m1, m2 = W[mo + MT.max_e], W[mo + MT.max_e + 1], W[mo + MT.max_e + 2]
    q = mo + MT.att_sq
    r0, rc0, r1, rc1, r2, rc2 = W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5]
    q = mo + MT.start_sq
    s0, sc0, s1, sc1, s2, sc2 = W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5]
    p0, p1, p2 = W[mo + MT.start_peak], W[mo + MT.start_peak + 1], W[mo + MT.start_peak + 2]
    q = mo + MT.drop_sq
    d0, dc0, d1, dc1, d2, dc2 = W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5]
    q = mo + MT.var
    vu, vcu, va, vca = W[q], W[q + 1], W[q + 2], W[q + 3]
    w0, wc0, w1, wc1 = W[q + 4], W[q + 5], W[q + 6], W[q + 7]
    w2, wc2, w3, wc3 = W[q + 8], W[q + 9], W[q + 10], W[q + 11]
    band0, band1 = SETTLE_BANDS[0], SETTLE_BANDS[1]
    for k in range(k0, k1):
        lo = lo0 + k * ncol
        t = W[lo + L_T]
        first = n == 0
        if first:
            t_first = t
        t_last = t
        # the position error: sums over t >= warmup, every sample (the verdict, the steady state), z from the drop
        e0 = W[lo + L_POS] - W[lo + L_POS_REF]
        e1 = W[lo + L_POS + 1] - W[lo + L_POS_REF + 1]
        e2 = W[lo + L_POS + 2] - W[lo + L_POS_REF + 2]
        if n < cap:
            W[o_t + n] = t
            W[o_e + n], W[o_e + cap + n], W[o_e + 2 * cap + n] = e0, e1, e2
        warm = t >= warmup
        if warm:
            wfirst = n_w == 0.0
            n_w += 1.0
            f0, f1, f2 = e0 * e0, e1 * e1, e2 * e2
            x0, xc0 = _nsum(x0, xc0, f0)
            x1, xc1 = _nsum(x1, xc1, f1)
            x2, xc2 = _nsum(x2, xc2, f2)
            xp, xcp = _nsum(xp, xcp, (f0 + f1) + f2)
            m0, m1, m2 = _max(m0, abs(e0), wfirst), _max(m1, abs(e1), wfirst), _max(m2, abs(e2), wfirst)
        if drop and t >= td:
            _recover(W, mo + MT.z_rec, 1, 0, abs(e2), t, band, 0.0, 1)
        # the attitude error
        start = t < t_first + tr
        sfirst = n_start == 0.0
        if start:
            n_start += 1.0
        in_drop = drop and t >= td and t < td + tr
        if in_drop:
            n_drop += 1.0
        a0 = _wrap(W[lo + L_ATT] - W[lo + L_ATT_REF])
        a1 = _wrap(W[lo + L_ATT + 1] - W[lo + L_ATT_REF + 1])
        a2 = _wrap(W[lo + L_ATT + 2] - W[lo + L_ATT_REF + 2])
        r0, rc0, s0, sc0, p0, d0, dc0 = _axis(a0, warm, start, in_drop, sfirst, r0, rc0, s0, sc0, p0, d0, dc0)
        r1, rc1, s1, sc1, p1, d1, dc1 = _axis(a1, warm, start, in_drop, sfirst, r1, rc1, s1, sc1, p1, d1, dc1)
        r2, rc2, s2, sc2, p2, d2, dc2 = _axis(a2, warm, start, in_drop, sfirst, r2, rc2, s2, sc2, p2, d2, dc2)
        rec = mo + MT.settle if not drop or t < td else mo + MT.settle_drop
        _recover(W, rec, 3, 0, abs(a0), t, band0, band1, 2)
        _recover(W, rec, 3, 1, abs(a1), t, band0, band1, 2)
        _recover(W, rec, 3, 2, abs(a2), t, band0, band1, 2)
        # the actuators: total variations (from the second sample; the previous row, or the last one
        # stored for a stretch's first), saturation
        pu = lo - ncol + L_THRUST if k > k0 else o_u
        pa = lo - ncol + L_THRUST + nu if k > k0 else o_ua
        sat = False
        du, dua = 0.0, 0.0  # this sample's variation, summed over the actuators, then added compensated
        for j in range(nu):
            u = W[lo + L_THRUST + j]
            du += abs(u - W[pu + j])
            dua += abs(W[lo + L_THRUST + nu + j] - W[pa + j])
            sat = sat | (u <= W[o_lo + j]) | (u >= W[o_hi + j])
        if not first:
            vu, vcu = _nsum(vu, vcu, du)
            va, vca = _nsum(va, vca, dua)
        lw = lo + L_THRUST + L_WRENCH_NU * nu
        if not first:
            pw = lw - ncol if k > k0 else mo + MT.last_w
            w0, wc0 = _nsum(w0, wc0, abs(W[lw] - W[pw]))
            w1, wc1 = _nsum(w1, wc1, abs(W[lw + 1] - W[pw + 1]))
            w2, wc2 = _nsum(w2, wc2, abs(W[lw + 2] - W[pw + 2]))
            w3, wc3 = _nsum(w3, wc3, abs(W[lw + 3] - W[pw + 3]))
        if sat:
            n_sat += 1.0
        if n < cap:
            W[o_s + n] = 1.0 if sat else 0.0
        n += 1
    # the last row's actuators, for the next stretch's first variation
    lo = lo0 + (k1 - 1) * ncol
    for j in range(nu):
        W[o_u + j], W[o_ua + j] = W[lo + L_THRUST + j], W[lo + L_THRUST + nu + j]
    lw = lo + L_THRUST + L_WRENCH_NU * nu
    for i in range(4):
        W[mo + MT.last_w + i] = W[lw + i]
    W[mo + MT.n], W[mo + MT.t_first], W[mo + MT.t_last] = n, t_first, t_last
    W[mo + MT.n_w], W[mo + MT.n_start], W[mo + MT.n_drop], W[mo + MT.n_sat] = n_w, n_start, n_drop, n_sat
    q = mo + MT.sq
    W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5] = x0, xc0, x1, xc1, x2, xc2
    W[mo + MT.sq_pos], W[mo + MT.sq_pos + 1] = xp, xcp
    W[mo + MT.max_e], W[mo + MT.max_e + 1], W[mo + MT.max_e + 2] = m0, m1, m2
    q = mo + MT.att_sq
    W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5] = r0, rc0, r1, rc1, r2, rc2
    q = mo + MT.start_sq
    W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5] = s0, sc0, s1, sc1, s2, sc2
    W[mo + MT.start_peak], W[mo + MT.start_peak + 1], W[mo + MT.start_peak + 2] = p0, p1, p2
    q = mo + MT.drop_sq
    W[q], W[q + 1], W[q + 2], W[q + 3], W[q + 4], W[q + 5] = d0, dc0, d1, dc1, d2, dc2
    q = mo + MT.var
    W[q], W[q + 1], W[q + 2], W[q + 3] = vu, vcu, va, vca
    W[q + 4], W[q + 5], W[q + 6], W[q + 7] = w0, wc0, w1, wc1
    W[q + 8], W[q + 9], W[q + 10], W[q + 11] = w2, wc2, w3, wc3


@njit(inline=True)
def fold_lanes(lanes: np.ndarray, W: np.ndarray, clock: np.ndarray) -> None:
    """Fold every lane's log rows not folded yet (``LN.folded`` of the buffer's rows are; -1: the lane
    stopped and all its rows are folded) into its metrics block: the rows it keeps, the clock's
    ``n_logged`` while it flies, its ``div_row`` once it stopped."""
    for v in range(lanes.shape[0]):
        mo, done = lanes[v, LN.metrics], lanes[v, LN.folded]
        if mo < 0 or done < 0:
            continue
        stopped = lanes[v, LN.code] != 0
        kept = lanes[v, LN.div_row] if stopped else clock[CK.n_logged]
        if kept > done:
            metrics_rows(W, mo, lanes[v, LN.log], lanes[v, LN.ncol], done, kept, lanes[v, LN.nu])
        lanes[v, LN.folded] = -1 if stopped else kept


@njit(inline=True)
def fold_due(clock: np.ndarray) -> bool:
    """Fold now (a streaming runner: ``CK.fold_at`` >= 0)? The log buffer is full, every lane has
    stopped, or this is the stretch's last physics step."""
    f = clock[CK.fold_at]
    return f >= 0 and (clock[CK.n_logged] >= clock[CK.n_log] or clock[CK.code] != 0 or clock[CK.step] - 1 == f)


def fold_rest(lanes: np.ndarray, W: np.ndarray, clock: np.ndarray) -> None:
    """:func:`fold_lanes` run as Python, after a stretch: the rows the step did not fold (a MuJoCo warning
    ends a run from its handler, after which the step holds). It calls the compiled :func:`metrics_rows`
    only for a lane with rows left, so otherwise nothing compiles."""
    getattr(fold_lanes, "py_func", fold_lanes)(lanes, W, clock)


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

    def total(a: np.ndarray) -> np.ndarray:  # a compensated sum's value (:func:`_nsum`)
        return a[..., 0] - a[..., 1]

    td = float(v.td[0])
    return {
        "td": None if math.isnan(td) else td, "warmup": float(v.warmup[0]), "transient": float(v.transient[0]),
        "band": float(v.band[0]), "sat_tol": float(v.sat_tol[0]),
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
