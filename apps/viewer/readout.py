"""The viewer's read-out (:class:`Readout`): sim time, speed, RTF and a metrics table per vehicle.

The metrics are those of ``quad-mj run`` (:func:`quad_mj.analysis.metrics.compute_metrics`) over the log
so far; they cost O(log length), so they are recomputed at most once a second and rarer as
the log grows (kept under ~1 % of the loop). The markdown is re-sent only when it changes.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.analysis.metrics import compute_metrics
from quad_mj.sim.simulation import Simulation

from .track import Track, log_rows

if TYPE_CHECKING:
    from .actions import Actions

__all__ = ["Readout", "READOUT_HZ", "saturated", "update_metrics", "air_line"]

READOUT_HZ = 4.0
"""Read-out refresh rate, Hz of wall time (the metrics: at most once a second, rarer for long logs)."""


def update_metrics(tracks: list[Track]) -> None:
    """Each track's ``metrics``: those of ``quad-mj run`` over its log so far ({} below 2 rows)."""
    for tr in tracks:
        sim = tr.sim
        if sim.n_logged < 2:
            tr.metrics = {}
            continue
        log: dict[str, Any] = log_rows(sim, slice(0, sim.n_logged))  # views: the shown metrics need only these
        log["ctrl_range"] = np.stack([sim.airframe.lo, sim.airframe.hi], axis=1)
        log["status"] = sim.status if sim.status != "running" else "incomplete"
        tr.metrics = compute_metrics(log, sim.cfg)  # the run's mass drop and verdict thresholds


def saturated(sim: Simulation, tol: float = 1e-6) -> bool:
    """Any actuator command at its limit now (the metrics' saturation test)."""
    u, af = sim.data.ctrl, sim.airframe
    return bool(np.any(u <= af.lo + tol) or np.any(u >= af.hi - tol))


def air_line(sim: Simulation) -> str:
    """The air at the vehicle now (speed, heading) and the added gusts, '' in calm air."""
    v = sim.air_velocity()
    w = sim.cfg.wind
    speed = float(np.linalg.norm(v))
    if speed < 1e-6 and not w.enabled:
        return ""
    heading = math.degrees(math.atan2(v[1], v[0]))
    text = f"air at the vehicle {speed:.2f} m/s toward {heading:.0f}° (vertical {v[2]:+.2f})"
    if w.gusts:
        text += f" · {len(w.gusts)} gust{'s' if len(w.gusts) != 1 else ''}"
    return text


def markdown(app: Actions, rtf: float) -> str:
    """Markdown: sim time, RTF, and per vehicle RMSE so far, saturation, mass, status, verdict."""
    sims, tracks = app.sims, app.tracks
    dur = sims[0].cfg.sim.duration if sims else 0.0
    spd = "max" if app.speed == math.inf else f"{app.speed:g}x"
    state = app.state
    if state == "done":  # the end stays on screen to be read (trail, errors); say how to fly again
        state = "done: Reset flies it again (or tick Loop at end)"
    lines = [f"**t = {app.sim_time:.2f} s** / {dur:g} s · {state} · speed {spd} · RTF {rtf:.2f}", ""]
    air = air_line(sims[0]) if sims else ""
    if air:
        lines += [air, ""]

    def mm(v: Any) -> str:
        return "–" if v is None else f"{1000.0 * v:.1f}"

    lines += ["| | " + " | ".join(tr.label for tr in tracks) + " |",
              "|---|" + "---|" * len(tracks)]
    rows = [
        ("RMSE x/y/z (mm)", lambda tr: "/".join(mm(tr.metrics.get(f"rmse_{a}")) for a in "xyz")),
        ("att. within 1° after r/p/y (s)", lambda tr: "/".join(
            "–" if tr.metrics.get(f"att_settle_1deg_{a}") is None else f"{tr.metrics[f'att_settle_1deg_{a}']:.2f}"
            for a in ("roll", "pitch", "yaw"))),
        ("saturated (%)", lambda tr: "–" if tr.metrics.get("saturation_fraction") is None
         else f"{100.0 * tr.metrics['saturation_fraction']:.1f}"),
        ("at a limit now", lambda tr: "yes" if saturated(tr.sim) else "no"),
        ("mass (kg)", lambda tr: f"{tr.sim.mass:.3f}"),
        ("status", lambda tr: tr.sim.status),
        ("verdict" + (" so far" if any(tr.sim.status == "running" for tr in tracks) else ""),
         lambda tr: str(tr.metrics.get("verdict_text") or "–")),
    ]
    for name, fn in rows:
        lines.append(f"| {name} | " + " | ".join(fn(tr) for tr in tracks) + " |")
    if app.message:
        lines += ["", f"⚠ {app.message}"]
    lines += ["", "RMSE over t ≥ 2 s, settling before the drop, as `quad-mj run`."]
    return "\n".join(lines)


class Readout:
    """When the read-out is refreshed and its metrics recomputed."""

    def __init__(self) -> None:
        self._t_text = 0.0
        self._t_metrics = 0.0
        self._metrics_every = 1.0  # wall s between metric updates (grows with their cost)
        self._sent = ""

    def reset(self) -> None:
        """Recompute the metrics at the next refresh (after a reset)."""
        self._t_metrics = 0.0

    def due_now(self) -> None:
        """Refresh the text at the next poll, whenever the last one was (a message changed)."""
        self._t_text = 0.0

    def poll(self, now: float, app: Actions, rtf: float) -> str | None:
        """The new read-out text if one is due at wall time ``now`` (s) and differs from the last."""
        if now - self._t_text < 1.0 / READOUT_HZ:
            return None
        self._t_text = now
        if now - self._t_metrics >= self._metrics_every:
            self._t_metrics = now
            update_metrics(app.tracks)
            # O(log length) each: keep them under ~1 % of the loop
            self._metrics_every = max(1.0, 100.0 * (time.perf_counter() - now))
        text = markdown(app, rtf)
        if text == self._sent:
            return None
        self._sent = text
        return text
