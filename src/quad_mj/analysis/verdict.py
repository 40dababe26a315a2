"""The verdict on one flight: ``tracked``, ``lost`` (how, and from when) or ``diverged``.

A run that reaches its configured duration has *completed* as a simulation; whether the
vehicle flew its task is the verdict, judged from the log alone (:func:`judge_log`):

* ``diverged``: the run stopped early (:mod:`quad_mj.sim.runner`: a non-finite state or
  output, the position farther than ``verdict.diverge_error`` from the reference, leaving
  ``sim.box_min``/``sim.box_max``, a MuJoCo warning);
* ``lost``: from ``verdict.start_after`` on, the position error ``|pos - pos_ref|``
  (Euclidean, m, world) stayed above ``verdict.max_error`` for ``verdict.hold`` seconds
  without a break, or an actuator command sat at a limit in more than
  ``verdict.max_saturation`` of the samples of some ``verdict.hold``-long window
  (sustained saturation: the controller asks for more than the vehicle has). The time
  given is the start of the first such stretch;
* ``tracked``: neither.

The defaults are for a tracking task at the paper's scale (a helix of 1 m radius): an
error of 0.5 m held for 1 s, or a second with the actuators at a limit 90 % of the time,
is a flight a user would call failed. Every built-in controller tracks the paper scenario
(``docs/verdicts.md`` gives the margins); they are set in the config's ``verdict`` section.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from quad_mj.analysis.results import samples_2d
from quad_mj.cfgbase import check

__all__ = ["VerdictCfg", "Verdict", "judge", "judge_log", "judge_norm", "VERDICTS", "saturated_samples"]

VERDICTS = ("tracked", "lost", "diverged")
"""The verdicts, best first."""


@dataclasses.dataclass
class VerdictCfg:
    """When a flight counts as lost or diverged (the ``verdict`` section)."""

    max_error: float = 0.5
    """m: a position error |pos - pos_ref| (Euclidean, world) above this, held for ``hold`` seconds, is lost."""
    hold: float = 1.0
    """s: how long the error (or the saturation) must last before the flight counts as lost (0: at once)."""
    max_saturation: float = 0.9
    """Fraction (0, 1]: actuators at a limit in more than this share of a ``hold``-long window is lost
    (1: saturation alone never loses a flight)."""
    start_after: float = 0.0
    """s: the verdict judges the flight from this time on (a take-off or a far start before it is not judged)."""
    diverge_error: float = 50.0
    """m: a position farther than this from the reference stops the run as diverged (checked every control
    tick; the world box ``sim.box_min``/``sim.box_max`` is checked as well)."""

    def validate(self, path: str) -> None:
        check(self.max_error > 0, f"{path}.max_error", f"must be > 0 m, got {self.max_error:g}")
        check(self.hold >= 0, f"{path}.hold", f"must be >= 0 s, got {self.hold:g}")
        check(0 < self.max_saturation <= 1, f"{path}.max_saturation",
              f"must be a fraction in (0, 1], got {self.max_saturation:g}")
        check(self.start_after >= 0, f"{path}.start_after", f"must be >= 0 s, got {self.start_after:g}")
        check(self.diverge_error > self.max_error, f"{path}.diverge_error",
              f"must exceed verdict.max_error ({self.max_error:g} m), got {self.diverge_error:g}")


@dataclasses.dataclass(frozen=True)
class Verdict:
    """The verdict on one flight.

    Attributes:
      level: ``'tracked'``, ``'lost'`` or ``'diverged'``.
      since: s, when the flight was lost or diverged (None when tracked, or unknown).
      text: one line, e.g. ``'lost at t = 8.20 s: |e| > 0.5 m for 1 s; 95 % saturated'``.
    """

    level: Literal["tracked", "lost", "diverged"]
    since: float | None
    text: str

    @property
    def ok(self) -> bool:
        """True when tracked."""
        return self.level == "tracked"


def saturated_samples(u: np.ndarray, ctrl_range: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """(N,) bool: any actuator command ``u`` (N, nu) within ``tol`` of its ``ctrl_range`` (nu, 2) limit."""
    at = np.zeros(u.shape[0], dtype=bool)
    for j in range(u.shape[1]):  # column by column: faster than one (N, nu) comparison
        at |= (u[:, j] <= ctrl_range[j, 0] + tol) | (u[:, j] >= ctrl_range[j, 1] - tol)
    return at


def _end(t: np.ndarray) -> float:
    """The end of the log's last sample interval: the last sample stands for one more sample period
    (a 1 s log at 1 kHz covers 1 s, not 0.999 s)."""
    return t[-1] + (t[-1] - t[-2] if t.shape[0] > 1 else 0.0)


def _ends(t: np.ndarray) -> np.ndarray:
    """(N + 1,) the start of each sample's interval and the end of the last (:func:`_end`): a sample
    stands for [t_k, t_k+1)."""
    return np.append(t, _end(t))


def _first_held(t: np.ndarray, bad: np.ndarray, hold: float) -> int | None:
    """Index of the first sample that starts a stretch of ``bad`` samples lasting >= ``hold`` s
    (from its first sample to the next good one, or to the log's end); None if there is none."""
    if not bad.any():
        return None
    b = bad.astype(np.int8)
    d = np.diff(b, prepend=0, append=0)
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)  # ends: first good sample after
    ok = np.flatnonzero(_ends(t)[ends] - t[starts] >= hold - 1e-9)
    return int(starts[ok[0]]) if ok.size else None


def _first_saturated(t: np.ndarray, sat: np.ndarray, hold: float, bound: float) -> tuple[int, float] | None:
    """(index, fraction) of the first window [t_k, t_k + hold) whose saturated share exceeds ``bound``;
    windows lie inside the log (as for the error, a log shorter than ``hold`` is too short to lose)."""
    n = t.shape[0]
    if bound >= 1.0 or not sat.any():
        return None
    if hold <= 0:
        return int(np.argmax(sat)), 1.0
    if n > 2:  # no window can exceed the bound: each holds more than bound x its samples of the S saturated
        gap = float(np.max(np.diff(t)))  # a whole window holds >= floor((hold - 1e-9) / gap) - 1 samples;
        least = math.floor((hold - 1e-9) / gap) - 3 if gap > 0 else 0  # two fewer: spares for rounding
        if least >= 1 and np.count_nonzero(sat) <= bound * least:
            return None
    c = np.concatenate([[0], np.cumsum(sat, dtype=np.int64)])
    t_end = _end(t)
    u = t + hold - 1e-9  # window k is samples [k, j_k), j_k = searchsorted(t, u[k])
    # only a window holding a saturated sample can exceed the bound (> 0): sample s is in windows
    # k <= s with u[k] > t[s], an interval of k; the windows searched are the union of those intervals
    s = np.flatnonzero(sat)
    first = np.searchsorted(u, t[s], "right")
    s, first = s[first <= s], first[first <= s]  # (a window shorter than a sample holds none)
    edges = np.bincount(first, minlength=n + 1) - np.bincount(s + 1, minlength=n + 1)
    k = np.flatnonzero(np.cumsum(edges[:n]) > 0)
    j = np.searchsorted(t, u[k], "left")
    whole = t[k] + hold <= t_end + 1e-9
    k, j = k[whole], j[whole]
    frac = (c[j] - c[k]) / np.maximum(j - k, 1)
    hit = np.flatnonzero(frac > bound)
    return (int(k[hit[0]]), float(frac[hit[0]])) if hit.size else None


def _pct(f: float) -> str:
    return f"{100 * f:.0f} %" if f >= 0.01 or f == 0 else f"{100 * f:.1g} %"


def _len(m: float) -> str:
    return f"{100 * m:.3g} cm" if m < 1 else f"{m:.3g} m"


def judge_log(log: Mapping[str, Any], cfg: VerdictCfg | None = None, sat_tol: float = 1e-6) -> Verdict:
    """The verdict on the flight of ``log`` (the documented log dict: ``t`` (N,) s, ``pos``,
    ``pos_ref`` (N, 3) m world, ``thrust`` (N, nu), ``ctrl_range`` (nu, 2), ``status``) under the
    thresholds ``cfg`` (None: the defaults). A log still flying (status ``'running'`` or
    ``'incomplete'``) is judged so far."""
    status = str(log.get("status", ""))
    t = np.asarray(log.get("t", np.empty(0)), dtype=float).reshape(-1)
    n = t.shape[0]
    if status.startswith(("diverged", "failed")):
        return judge(t, None, None, status, cfg)
    pos, ref = samples_2d(log, "pos", n), samples_2d(log, "pos_ref", n)
    e = None if pos is None or ref is None else judge_norm((pos - ref).T)
    u = samples_2d(log, "thrust", n)
    sat: np.ndarray | None = None
    if u is not None and "ctrl_range" in log:
        rng = np.asarray(log["ctrl_range"], dtype=float).reshape(-1, 2)
        if rng.shape[0] == u.shape[1]:
            sat = saturated_samples(u, rng, sat_tol)
    return judge(t, e, sat, status, cfg)


def judge_norm(d: np.ndarray) -> np.ndarray:
    """(N,) Euclidean norms of position errors given as rows ``d`` (k, N) (m): the square root of
    the squares summed in component order, ``(dx^2 + dy^2) + dz^2``, as ``np.sum(axis=1)`` sums an
    (N, 3) array's rows, bit for bit: the one norm of :func:`judge_log` and of the sweeps' reducer."""
    s = np.square(d)
    if s.shape[0] == 1:
        return np.sqrt(s[0])
    acc = np.add(s[0], s[1])
    for r in s[2:]:
        np.add(acc, r, out=acc)
    return np.sqrt(acc, out=acc)


def judge(t: np.ndarray, e: np.ndarray | None, sat: np.ndarray | None, status: str,
          cfg: VerdictCfg | None = None) -> Verdict:
    """The verdict from a flight's samples: times ``t`` (N,) s, position error norms ``e`` (N,) m
    (:func:`judge_norm`; None: no position samples), saturated samples ``sat`` (N,) bool
    (:func:`saturated_samples`; None: not known) and the run's ``status``, under ``cfg``
    (None: the defaults). :func:`judge_log` of a log; a sweep's reducer keeps only these."""
    cfg = cfg or VerdictCfg()
    status = str(status)
    if status.startswith(("diverged", "failed")):
        return Verdict("diverged", _status_time(status), status)
    judged = t >= cfg.start_after
    if e is None or not judged.any():
        return Verdict("tracked", None, "tracked: nothing to judge (no position samples after verdict.start_after)")
    if not judged.all():  # (the default start_after = 0 judges every sample: no copies)
        t, e = t[judged], e[judged]
        sat = sat[judged] if sat is not None else None
    e = np.where(np.isfinite(e), e, np.inf)
    k_err = _first_held(t, e > cfg.max_error, cfg.hold)
    k_sat = _first_saturated(t, sat, cfg.hold, cfg.max_saturation) if sat is not None else None
    hold = f"{cfg.hold:g} s"
    if k_err is None and k_sat is None:
        share = f"; {_pct(float(sat.mean()))} saturated" if sat is not None else ""
        return Verdict("tracked", None, f"tracked: |e| <= {cfg.max_error:g} m (max {_len(float(e.max()))}){share}")
    k = min(x for x in (k_err, k_sat[0] if k_sat else None) if x is not None)
    since = float(t[k])
    parts = []
    if k_err is not None and k_err == k:
        parts.append(f"|e| > {cfg.max_error:g} m for {hold}")
    if k_sat is not None and k_sat[0] == k:
        parts.append(f"actuators at a limit {_pct(k_sat[1])} of {hold} (> {_pct(cfg.max_saturation)})")
    after = slice(k, None)
    tail = [f"max |e| {_len(float(e[after].max()))}" if math.isfinite(e[after].max()) else "|e| not finite"]
    if sat is not None:
        tail.append(f"{_pct(float(sat[after].mean()))} saturated")
    return Verdict("lost", since, f"lost at t = {since:.2f} s: {' and '.join(parts)}; {'; '.join(tail)} from then")


def _status_time(status: str) -> float | None:
    """The time of a runner status 'diverged at t=12.4410 s: ...' (None if it names none)."""
    head = status.split(":", 1)[0]
    if "t=" not in head:
        return None
    try:
        return float(head.split("t=", 1)[1].split()[0])
    except (ValueError, IndexError):
        return None
