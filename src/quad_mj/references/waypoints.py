"""Minimum-jerk and minimum-snap polynomial splines through given waypoints (:class:`Waypoints`)."""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from quad_mj.references.analytic import Circle, Figure8, Helix, Hover, Reference, Step
from quad_mj.references.configs import _AX, _AY, _AZ, _VX, _VY, _VZ, _X, _Y, _YAW, _YAW_ACC, _YAW_RATE, _Z, WaypointsCfg
from quad_mj.types import RefSample

# Waypoint splines are stored per segment as one flat tuple of 4 axes x 21 coefficients in
# local time tau = t - t_k: 8 for position (degree 7, zero-padded for min_jerk), then 7 for
# velocity and 6 for acceleration, lowest power first.
_NP, _NV, _NA = 8, 7, 6
_AXIS_STRIDE = _NP + _NV + _NA


def _h8(c: tuple[float, ...], o: int, t: float) -> float:
    return c[o] + t * (c[o + 1] + t * (c[o + 2] + t * (c[o + 3] + t * (
        c[o + 4] + t * (c[o + 5] + t * (c[o + 6] + t * c[o + 7]))))))


def _h7(c: tuple[float, ...], o: int, t: float) -> float:
    return c[o] + t * (c[o + 1] + t * (c[o + 2] + t * (c[o + 3] + t * (
        c[o + 4] + t * (c[o + 5] + t * c[o + 6])))))


def _h6(c: tuple[float, ...], o: int, t: float) -> float:
    return c[o] + t * (c[o + 1] + t * (c[o + 2] + t * (c[o + 3] + t * (c[o + 4] + t * c[o + 5]))))


def _horner_np(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Evaluate rows of coefficients c (N, n), lowest power first, at t (N,) like _h*."""
    r = c[:, -1]
    for i in range(c.shape[1] - 2, -1, -1):
        r = c[:, i] + t * r
    return r


_DENSE_MAX = 1600
"""Spline systems up to this many unknowns (200 min_snap segments) are solved densely, as they
always were (the same bits); larger ones by :func:`_solve_banded`, in time linear in the size."""


_SPLINES: dict[tuple[bytes, bytes, tuple[int, ...], int], np.ndarray] = {}
"""The last few splines solved, by their knots: a run builds its reference a few times (the config's
checks, the flight's lanes), and a 2,500-point min_snap solve takes seconds."""


def _spline_coefficients(durations: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """:func:`_solve_spline`, once per knots and values in a process (a copy of the stored result)."""
    d, v = np.ascontiguousarray(durations, float), np.ascontiguousarray(values, float)
    key = (d.tobytes(), v.tobytes(), v.shape, n)
    if key not in _SPLINES:
        if len(_SPLINES) >= 8:
            _SPLINES.pop(next(iter(_SPLINES)))
        _SPLINES[key] = _solve_spline(d, v, n)
    return _SPLINES[key].copy()


def _solve_spline(durations: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Coefficients (M, n, D) in normalized time s in [0, 1] of the piecewise polynomial of
    n coefficients through values (M + 1, D): continuous through derivative n - 2 at
    interior knots, derivatives 1 .. (n - 2) / 2 zero at both ends.

    The rows are ordered segment by segment (its start conditions, its two values, its
    continuity with the next), so the (n M, n M) system is banded: lower bandwidth < 2 n."""
    m = len(durations)
    r = n - 2
    e = r // 2

    def row(k: int, s: float) -> np.ndarray:  # d^k/ds^k of [1, s, ..., s^(n-1)] at s
        return np.array([math.factorial(i) / math.factorial(i - k) * s ** (i - k) if i >= k else 0.0
                         for i in range(n)])

    d0 = [row(k, 0.0) for k in range(r + 1)]
    d1 = [row(k, 1.0) for k in range(r + 1)]
    rows: list[tuple[int, int, np.ndarray]] = []  # (first column, row block)
    b = np.zeros((n * m, values.shape[1]))

    def add(col: int, coeffs: np.ndarray, rhs: np.ndarray | None = None) -> None:
        if rhs is not None:
            b[len(rows)] = rhs
        rows.append((col, coeffs))

    for j in range(m):
        if j == 0:
            for k in range(1, e + 1):
                add(0, d0[k])
        add(j * n, d0[0], values[j])
        add(j * n, d1[0], values[j + 1])
        if j < m - 1:
            ratio = durations[j] / durations[j + 1]
            for k in range(1, r + 1):  # p_j^(k)(T_j) = p_{j+1}^(k)(0), scaled by T_j^k
                add(j * n, np.concatenate([d1[k], -(ratio ** k) * d0[k]]))
        else:
            for k in range(1, e + 1):
                add(j * n, d1[k])
    if n * m <= _DENSE_MAX:
        a = np.zeros((n * m, n * m))
        for i, (c, v) in enumerate(rows):
            a[i, c:c + len(v)] = v
        return np.linalg.solve(a, b).reshape(m, n, values.shape[1])
    return _solve_banded(rows, b).reshape(m, n, values.shape[1])


def _solve_banded(rows: list[tuple[int, np.ndarray]], b: np.ndarray) -> np.ndarray:
    """x (N, D) with A x = b for a banded A given as rows (first column, values) (N rows), b (N, D).

    Gaussian elimination with partial pivoting (LAPACK's gbsv scheme) on the band only:
    O(N l (l + u)) time and O(N (2 l + u)) memory, l and u the lower and upper bandwidths.

    Raises:
      numpy.linalg.LinAlgError: A is singular.
    """
    nr = len(rows)
    lo = max(i - c for i, (c, _) in enumerate(rows))
    up = max(c + len(v) - 1 - i for i, (c, v) in enumerate(rows))
    w = lo + up + 1  # the columns k .. k + lo + up a row can hold at step k (fill from pivoting)
    band = np.zeros((nr + lo + 1, 2 * lo + up + 1))  # row i holds columns i - lo .. i + lo + up
    for i, (c, v) in enumerate(rows):
        band[i, c - i + lo:c - i + lo + len(v)] = v
    rhs = np.zeros((nr + lo + 1, b.shape[1]))
    rhs[:nr] = b
    ut = np.zeros((nr, w))  # row k of U: columns k .. k + lo + up
    span = np.arange(w)
    off = np.arange(lo + 1)
    for k in range(nr):
        idx = (lo - off)[:, None] + span  # rows k .. k + lo, columns k .. k + lo + up
        blk = band[k + off[:, None], idx]
        bb = rhs[k:k + lo + 1].copy()
        p = int(np.argmax(np.abs(blk[:, 0])))
        if blk[p, 0] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        if p:
            blk[[0, p]] = blk[[p, 0]]
            bb[[0, p]] = bb[[p, 0]]
        f = blk[1:, 0] / blk[0, 0]
        blk[1:] -= f[:, None] * blk[0]
        bb[1:] -= f[:, None] * bb[0]
        ut[k] = blk[0]
        band[k + off[:, None], idx] = blk
        rhs[k:k + lo + 1] = bb
    x = np.zeros((nr + w, b.shape[1]))
    for k in range(nr - 1, -1, -1):
        x[k] = (rhs[k] - ut[k, 1:] @ x[k + 1:k + w]) / ut[k, 0]
    return x[:nr]


class Waypoints(Reference):
    """Minimum-jerk (piecewise quintic) or minimum-snap (piecewise 7th-order) spline through
    the waypoints at fixed times, per axis x, y, z and yaw; see :class:`WaypointsCfg`."""

    kind = "waypoints"

    def __init__(self, cfg: WaypointsCfg) -> None:
        cfg.validate("trajectory.waypoints")
        self.cfg = cfg
        pts = [[float(v) for v in p] for p in cfg.points]
        m = len(pts) - 1
        values = np.array([p[:3] + [p[3] if len(p) == 4 else 0.0] for p in pts])  # (M + 1, 4)
        if cfg.times is not None:
            knots = [float(v) for v in cfg.times]
        else:
            knots = [i * float(cfg.segment_time) for i in range(m + 1)]
        durations = np.diff(np.array(knots))
        n = 6 if cfg.method == "min_jerk" else 8
        cs = _spline_coefficients(durations, values, n)  # (M, n, 4), normalized time
        pos = np.zeros((m, 4, _NP))
        pos[:, :, :n] = np.transpose(cs, (0, 2, 1)) / durations[:, None, None] ** np.arange(n)
        powers = np.arange(_NP, dtype=np.float64)
        vel = pos[:, :, 1:] * powers[1:]
        acc = pos[:, :, 2:] * (powers[2:] * powers[1:-1])
        coef = np.concatenate([pos, vel, acc], axis=2).reshape(m, 4 * _AXIS_STRIDE)

        self.knots: tuple[float, ...] = tuple(knots)
        """Arrival time at each waypoint, s."""
        self.end_time = knots[-1]
        self._coef: list[tuple[float, ...]] = [tuple(float(v) for v in row) for row in coef]
        self._coef_np = np.array(self._coef)
        self._knots_np = np.array(knots)
        self._last_seg = m - 1
        self._first = tuple(float(v) for v in values[0])
        self._last = tuple(float(v) for v in values[-1])

    def sample(self, t: float, out: RefSample) -> RefSample:
        if t <= 0.0 or t >= self.end_time:
            p = self._first if t <= 0.0 else self._last
            out.x = p[0]
            out.y = p[1]
            out.z = p[2]
            out.yaw = p[3]
            out.vx = out.vy = out.vz = out.ax = out.ay = out.az = 0.0
            out.yaw_rate = out.yaw_acc = 0.0
            return out
        j = bisect_right(self.knots, t) - 1  # 0 <= j <= M - 1 since 0 < t < end_time
        c = self._coef[j]
        tau = t - self.knots[j]
        out.x = _h8(c, 0, tau)
        out.vx = _h7(c, 8, tau)
        out.ax = _h6(c, 15, tau)
        out.y = _h8(c, 21, tau)
        out.vy = _h7(c, 29, tau)
        out.ay = _h6(c, 36, tau)
        out.z = _h8(c, 42, tau)
        out.vz = _h7(c, 50, tau)
        out.az = _h6(c, 57, tau)
        out.yaw = _h8(c, 63, tau)
        out.yaw_rate = _h7(c, 71, tau)
        out.yaw_acc = _h6(c, 78, tau)
        return out

    def _fill(self, t: np.ndarray, out: np.ndarray) -> None:
        j = np.clip(np.searchsorted(self._knots_np, t, side="right") - 1, 0, self._last_seg)
        tau = t - self._knots_np[j]
        c = self._coef_np[j]
        for axis, (pcol, vcol, acol) in enumerate(((_X, _VX, _AX), (_Y, _VY, _AY), (_Z, _VZ, _AZ),
                                                   (_YAW, _YAW_RATE, _YAW_ACC))):
            o = axis * _AXIS_STRIDE
            out[:, pcol] = _horner_np(c[:, o:o + _NP], tau)
            out[:, vcol] = _horner_np(c[:, o + _NP:o + _NP + _NV], tau)
            out[:, acol] = _horner_np(c[:, o + _NP + _NV:o + _AXIS_STRIDE], tau)
        for mask, p in ((t <= 0.0, self._first), (t >= self.end_time, self._last)):
            out[mask] = 0.0
            out[mask, _X] = p[0]
            out[mask, _Y] = p[1]
            out[mask, _Z] = p[2]
            out[mask, _YAW] = p[3]


_CLASSES: dict[str, type[Reference]] = {
    cls.kind: cls for cls in (Helix, Hover, Step, Circle, Figure8, Waypoints)
}
