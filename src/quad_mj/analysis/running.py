"""The running pieces of :class:`quad_mj.analysis.metrics.MetricsReducer`: time windows of a chunk,
a field as rows contiguous in time, sums of squares, band crossings (settling times and peaks) and
total variations, each fed chunk by chunk in time order."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from quad_mj.analysis.results import samples_2d

__all__ = ["Recovery", "Variation", "Windows", "finite", "sum_sq", "time_rows"]


def finite(x: Any) -> float | None:
    """A finite Python float, or None."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


class Windows:
    """Index sets ``lo <= t < hi`` of a log's time column: slices when t is non-decreasing
    (a log always is), boolean masks otherwise. Either selects the same samples in order."""

    def __init__(self, t: np.ndarray) -> None:
        self.t = t
        self.sorted = bool(np.all(t[1:] >= t[:-1]))

    def __call__(self, lo: float = -math.inf, hi: float = math.inf) -> slice | np.ndarray:
        t = self.t
        if self.sorted:
            return slice(int(np.searchsorted(t, lo, "left")), int(np.searchsorted(t, hi, "left")))
        return (t >= lo) & (t < hi)


def time_rows(log: Mapping[str, Any], key: str, n: int) -> np.ndarray | None:
    """The field ``key`` of ``log`` as C-contiguous float rows (k, n), one per component (a copy):
    every reduction below runs along a row, contiguous in time (the runner's rows interleave the
    fields, so a column of them is a strided read of the whole buffer). None if missing or not n long."""
    a = log.get(key)
    if not (isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[0] == n and a.dtype == np.float64):
        a = samples_2d(log, key, n)
        if a is None:
            return None
    return np.ascontiguousarray(a.T)


def sum_sq(rows: np.ndarray) -> np.ndarray:
    """(k,) the sum of squares along each row of ``rows`` (k, m), pairwise as numpy sums a 1-D array
    (the squares laid out row by row: a sum along a row of a column-major array is a plain loop)."""
    return np.sum(np.square(rows, order="C"), axis=1)


class Recovery:
    """Streaming settling times and peaks of ``|e|`` rows (k, n) over ``lo <= t < hi``, per
    component and per band of ``bands``, fed in time order.

    A settling time (from ``lo``) is 0 if |e| never leaves the band, None if it is outside at
    the window's last sample (or the window is empty); the band crossing is interpolated
    between the last sample out of band and the one after it. Only those two samples are kept
    (per component and band)."""

    def __init__(self, lo: float, hi: float, bands: tuple[float, ...], k: int) -> None:
        self.lo, self.hi, self.bands, self.k = lo, hi, bands, k
        self.n = 0
        self.peak: Any = None  # (k,) max |e| so far
        # per band, per component: the last sample out of band (|e|, t) and the one after it (None: not seen yet)
        self.before: list[list[Any]] = [[None] * k for _ in bands]
        self.after: list[list[Any]] = [[None] * k for _ in bands]

    def feed(self, win: Windows, e_abs: np.ndarray) -> None:
        """The samples of one chunk: ``win`` over its times, ``e_abs`` (k, n) their |e|."""
        t = win.t
        if win.sorted and (t[-1] < self.lo or t[0] >= self.hi):  # (a chunk outside the window)
            return
        sel = win(self.lo, self.hi)
        ta, ea = t[sel], e_abs[:, sel]
        m = len(ta)
        if not m:
            return
        self.n += m
        top = ea.max(axis=1)
        self.peak = top if self.peak is None else np.maximum(self.peak, top)  # (NaN stays NaN)
        rows = range(self.k)
        for band, before, after in zip(self.bands, self.before, self.after):
            out = ~(ea < band)  # NaN counts as out of band
            last = m - 1 - np.argmax(out[:, ::-1], axis=1)  # per component, the last sample out of band
            any_out = out[rows, last]
            for j in rows:
                if any_out[j]:
                    i = int(last[j])
                    before[j] = (ea[j, i], ta[i])
                    after[j] = (ea[j, i + 1], ta[i + 1]) if i + 1 < m else None
                elif before[j] is not None and after[j] is None:
                    after[j] = (ea[j, 0], ta[0])

    def load(self, n: int, peak: Any, before: list[list[Any]], after: list[list[Any]]) -> None:
        """The state a compiled reduction reached (:func:`quad_mj.sim.reduce.block_sums`): samples, peaks
        (k,), and per band and component the last sample out of band and the one after it (or None)."""
        self.n, self.peak, self.before, self.after = n, (peak if n else None), before, after

    def result(self, band: int, j: int) -> tuple[float | None, float | None]:
        """(settling time s from ``lo``, peak |e|) of component ``j`` for band number ``band``."""
        if not self.n:
            return None, None
        peak = finite(self.peak[j])
        if self.before[band][j] is None:
            return 0.0, peak
        if self.after[band][j] is None:
            return None, peak
        # linear interpolation of the band crossing between the sample out (e0) and the next (e1)
        (e0, t0), (e1, t1) = self.before[band][j], self.after[band][j]
        b = self.bands[band]
        frac = (e0 - b) / (e0 - e1) if math.isfinite(e0) and e0 > e1 else 1.0
        t_in = t0 + min(max(frac, 0.0), 1.0) * (t1 - t0)
        return finite(max(t_in - self.lo, 0.0)), peak


class Variation:
    """Streaming total variation sum_k |u[k+1] - u[k]| of rows (c, n) fed in time order, summed in
    sample-major order (u[1, 0] - u[0, 0], u[1, 1] - u[0, 1], ...: the sum of np.diff of an (n, c) log field)."""

    __slots__ = ("total", "last")

    def __init__(self) -> None:
        self.total: Any = 0.0
        self.last: np.ndarray | None = None

    def feed(self, u: np.ndarray) -> None:
        if not u.shape[1]:
            return
        if self.last is not None:  # the step across the chunk boundary
            self.total = self.total + np.abs(u[:, 0] - self.last).sum()
        if u.shape[1] >= 2:
            d = np.abs(np.subtract(u[:, 1:], u[:, :-1]))
            self.total = self.total + (d if d.shape[0] == 1 else np.ascontiguousarray(d.T)).sum()
        self.last = u[:, -1].copy()

    def result(self, n: int, duration: float) -> float | None:
        """Divided by ``duration`` (s); None for fewer than 2 samples or no duration."""
        if self.last is None or n < 2 or duration <= 0.0:
            return None
        return finite(self.total / duration)
