"""The viewer's live plots (:class:`Plots`): three uPlot charts over a sliding window of sim time.

Position error, attitude against its reference, and the actuator commands, one line per
axis (or per vehicle and axis side by side). Samples arrive one every ``SAMPLE_DT`` of sim
time into a ring buffer of ``PLOT_WINDOW`` seconds, so the pictures do not depend on the
speed; the charts are re-sent at ``PLOT_HZ`` of wall time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser
from viser import uplot

from quad_mj.analysis.figures import CONTROLLER_COLORS

from .track import SAMPLE_DT, Track

__all__ = ["Plots", "PLOT_WINDOW", "PLOT_HZ"]

PLOT_WINDOW = 10.0
"""Sliding window of the live plots, s of sim time."""
PLOT_HZ = 8.0
"""Plot refresh rate, Hz of wall time."""

_AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z (single-vehicle plots)
_REF_COLORS = ("#ff9896", "#98df8a", "#9edae5")  # roll_d, pitch_d, yaw_d: the axis's light tint, dashed
_DASHES: tuple[tuple[float, ...], ...] = ((), (6.0, 3.0), (2.0, 2.0), (8.0, 2.0, 2.0, 2.0))
_ROTOR_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _wrap_array(a: np.ndarray) -> np.ndarray:
    """Angles, rad, wrapped to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class Plots:
    """The charts in the GUI folder ``folder`` and their ring buffer.

    Buffer layout: column 0 is t (s); then per vehicle, from its ``Track.col0``: e_x, e_y, e_z
    (m); roll, pitch, yaw, roll_d, pitch_d, yaw_d (deg); its actuator commands (actuator units).
    """

    def __init__(self, server: viser.ViserServer, folder: Any) -> None:
        self.server = server
        self.folder = folder
        self.handles: list[tuple[Any, list[int]]] = []
        """(uPlot handle, its buffer columns after t) of each chart."""
        self.buf = np.zeros((1, 1))
        self.n = 0
        """Samples written to :attr:`buf` since the last :meth:`clear` (the ring holds the newest)."""
        self._n_sent = -1
        self._t_sent = 0.0

    @property
    def window(self) -> int:
        """Samples the ring buffer holds."""
        return self.buf.shape[0]

    def build(self, tracks: list[Track]) -> None:
        """The three charts for ``tracks`` (replacing any old ones); sets each ``Track.col0``."""
        for h, _ in self.handles:
            h.remove()
        self.handles = []
        multi = len(tracks) > 1
        col = 1
        err: list[tuple[int, uplot.Series]] = []
        att: list[tuple[int, uplot.Series]] = []
        thr: list[tuple[int, uplot.Series]] = []
        for tr in tracks:
            tr.col0 = col
            pre = f"{tr.label} " if multi else ""
            for j, a in enumerate("xyz"):
                stroke, dash = (tr.color, _DASHES[j]) if multi else (_AXIS_COLORS[j], ())
                err.append((col + j, uplot.Series(label=f"{pre}e_{a}", stroke=stroke, dash=dash, width=1.5)))
            for j, a in enumerate(("roll", "pitch", "yaw")):
                stroke, dash = (tr.color, _DASHES[j]) if multi else (_AXIS_COLORS[j], ())
                att.append((col + 3 + j, uplot.Series(label=f"{pre}{a}", stroke=stroke, dash=dash, width=1.5)))
                if not multi or tr.index == 0:
                    ref_stroke = CONTROLLER_COLORS["reference"] if multi else _REF_COLORS[j]
                    att.append((col + 6 + j, uplot.Series(label=f"{a}_d", stroke=ref_stroke,
                                                          dash=(5.0, 3.0) if not multi else _DASHES[j], width=1.0)))
            nu = tr.sim.airframe.nu
            for k, ro in enumerate(tr.sim.airframe.rotors):
                stroke, dash = (tr.color, _DASHES[k % 4]) if multi else (_ROTOR_COLORS[k % 8], ())
                thr.append((col + 9 + k, uplot.Series(label=f"{pre}{ro.name}", stroke=stroke, dash=dash, width=1.5)))
            col += 9 + nu
        w = max(1, int(round(PLOT_WINDOW / SAMPLE_DT)))
        self.buf = np.zeros((w, col))
        self.n = 0
        with self.folder:
            wrench = any(t.sim.airframe.style == "wrench" for t in tracks)
            thrust_title = "Actuator commands (N; moments N m)" if wrench else "Actuator commands (N)"
            for title, items in (("Position error (m)", err), ("Attitude vs reference (deg)", att),
                                 (thrust_title, thr)):
                cols = [c for c, _ in items]
                series = (uplot.Series(label="t (s)"), *(s for _, s in items))
                h = self.server.gui.add_uplot(
                    data=tuple(np.zeros(1) for _ in range(len(cols) + 1)), series=series, title=title,
                    scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                    legend=uplot.Legend(show=True, live=False), aspect=1.6)
                self.handles.append((h, cols))

    def clear(self) -> None:
        """Forget the samples (after a reset)."""
        self.n = 0

    # ---- samples -----------------------------------------------------------------------
    def new_block(self, n_rows: int) -> np.ndarray:
        """A zero (n_rows, columns) block of samples to :meth:`fill` and :meth:`append`."""
        return np.zeros((n_rows, self.buf.shape[1]))

    @staticmethod
    def fill(block: np.ndarray, tr: Track, r: dict[str, np.ndarray], *, with_time: bool) -> None:
        """Write the vehicle's columns of ``block`` from its log rows ``r`` (``track.LOG_KEYS``,
        one row per block row); ``with_time``: also column 0 (a vehicle whose log is the longest)."""
        if with_time:
            block[:, 0] = r["t"]
        c0, nu = tr.col0, tr.sim.airframe.nu
        block[:, c0 : c0 + 3] = r["pos"] - r["pos_ref"]
        att, att_ref = r["att"].copy(), r["att_ref"].copy()
        att[:, 2] = _wrap_array(att[:, 2])
        att_ref[:, 2] = _wrap_array(att_ref[:, 2])
        block[:, c0 + 3 : c0 + 6] = np.degrees(att)
        block[:, c0 + 6 : c0 + 9] = np.degrees(att_ref)
        block[:, c0 + 9 : c0 + 9 + nu] = r["thrust"]

    def append(self, block: np.ndarray) -> None:
        """Add a filled block to the ring buffer (non-finite values drawn as 0)."""
        np.nan_to_num(block, copy=False, posinf=0.0, neginf=0.0)
        w = self.window
        self.buf[(self.n + np.arange(len(block))) % w] = block
        self.n += len(block)

    # ---- sending -----------------------------------------------------------------------
    def due(self, now: float, active: bool) -> bool:
        """Time to re-send the charts (wall time ``now``, s): at PLOT_HZ while anything changes."""
        return now - self._t_sent >= 1.0 / PLOT_HZ and (active or self._n_sent != self.n)

    def send(self, now: float) -> None:
        """Send the window's samples, oldest first, to every chart (inside the frame's atomic block)."""
        self._t_sent = now
        self._n_sent = self.n
        n, w = self.n, self.window
        if n == 0:
            data = np.zeros((1, self.buf.shape[1]))
        elif n <= w:
            data = self.buf[:n]
        else:
            i = n % w
            data = np.concatenate([self.buf[i:], self.buf[:i]])
        t = np.ascontiguousarray(data[:, 0])
        for h, cols in self.handles:
            h.data = (t, *(np.ascontiguousarray(data[:, c]) for c in cols))
