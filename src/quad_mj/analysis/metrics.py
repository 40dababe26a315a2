"""Scalar performance metrics of one run log, and tables comparing runs.

Every metric is documented in :data:`METRIC_DOCS` (unit, definition). Position errors
are ``e = pos - pos_ref`` (world frame, m); attitude errors ``att - att_ref`` wrapped to
(-pi, pi] (rad); ``att_ref`` holds the commanded roll and pitch (the position loop's
Eq 2.5 output after the attitude filter) and the reference yaw. A metric that is
undefined for a log (too few samples, no mass drop, never recovering) is ``None``; no
metric is ever NaN or inf.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Protocol

import numpy as np

from quad_mj.analysis.running import Recovery, Variation, Windows, finite, sum_sq, time_rows
from quad_mj.analysis.verdict import VerdictCfg, judge, judge_norm, saturated_samples


class RunConfig(Protocol):
    """What the metrics read of a run's :class:`~quad_mj.config.Config` (which is one): the mass drop
    (``events.mass_drop.drop_time``) and the verdict thresholds (analysis reads configs, it does not
    import them)."""

    events: Any
    verdict: VerdictCfg

__all__ = ["METRIC_DOCS", "MetricsReducer", "compute_metrics", "format_summary", "metrics_table", "wrap_angle"]

_AXES = ("x", "y", "z")
_ANGLES = ("roll", "pitch", "yaw")
_ATT_BANDS = (("1deg", 1.0, "1 deg"), ("01deg", 0.1, "0.1 deg"))
_WRENCH = ("Ut", "tau_x", "tau_y", "tau_z")
_WRENCH_UNITS = ("N/s", "N m/s", "N m/s", "N m/s")

#: name -> (unit, one-sentence definition) for every key returned by compute_metrics.
METRIC_DOCS: dict[str, tuple[str, str]] = {
    **{
        f"rmse_{a}": ("m", f"RMS of the {a} position error pos_{a} - pos_ref_{a} over t >= warmup.")
        for a in _AXES
    },
    "rmse_pos": ("m", "RMS of the Euclidean norm of the 3-D position error over t >= warmup."),
    **{f"max_err_{a}": ("m", f"Maximum |pos_{a} - pos_ref_{a}| over t >= warmup.") for a in _AXES},
    **{
        f"att_rmse_{a}": (
            "rad",
            f"RMS of the {a} error att - att_ref, wrapped to (-pi, pi], over t >= warmup.",
        )
        for a in _ANGLES
    },
    **{
        f"att_settle_{b}_{a}": (
            "s",
            (
                f"Settling time of the {a} error: time from t = 0 until |att - att_ref| stays within {txt} "
                "for good, before the mass drop (over the whole run without one); undefined if still outside."
            ),
        )
        for b, _, txt in _ATT_BANDS
        for a in _ANGLES
    },
    **{
        f"att_rms_start_{a}": ("rad", f"RMS of the {a} error over the first transient_window seconds (0 <= t < 2 s).")
        for a in _ANGLES
    },
    **{
        f"att_peak_start_{a}": ("rad", f"Maximum |{a} error| over the first transient_window seconds.")
        for a in _ANGLES
    },
    **{
        f"att_settle_{b}_drop_{a}": (
            "s",
            (
                f"Time from the mass drop until the {a} error stays within {txt} for good (0 if it never "
                "leaves; undefined if still outside at the end or without a drop)."
            ),
        )
        for b, _, txt in _ATT_BANDS
        for a in _ANGLES
    },
    **{
        f"att_rms_drop_{a}": ("rad", f"RMS of the {a} error over transient_window seconds from the mass drop.")
        for a in _ANGLES
    },
    **{
        f"att_peak_drop_{a}": ("rad", f"Maximum |{a} error| from the mass drop to the end of the run.")
        for a in _ANGLES
    },
    "z_recovery_time": (
        "s",
        (
            "Time from the mass drop until |e_z| enters the recovery band for good (0 if it never "
            "leaves it; undefined if still outside at the end or without a drop)."
        ),
    ),
    "z_peak_after_drop": ("m", "Maximum |e_z| from the mass drop to the end of the run."),
    **{
        f"steady_err_{a}": ("m", f"Mean |pos_{a} - pos_ref_{a}| over the last steady_window seconds.")
        for a in _AXES
    },
    "chattering_index": (
        "N/s",
        (
            "Total variation of the commanded actuator thrusts (log 'thrust', N for rotors), summed over "
            "actuators, per second of run time: sum |u[k+1] - u[k]| / (t[-1] - t[0])."
        ),
    ),
    "chattering_index_applied": (
        "N/s",
        "The same total variation of the applied thrusts (log 'thrust_applied', after the motor lag).",
    ),
    **{
        f"chattering_index_wrench_{w}": (u, f"Total variation of the commanded {w} per second of run time.")
        for w, u in zip(_WRENCH, _WRENCH_UNITS, strict=True)
    },
    "saturation_fraction": (
        "-",
        "Fraction of samples in which any actuator command is within sat_tol of its lower or upper limit.",
    ),
    "duration": ("s", "Logged run time t[-1] - t[0] (0 for fewer than two samples)."),
    "samples": ("-", "Number of logged samples N."),
    "diverged": ("-", "True if the run's status reports a divergence."),
    "verdict": ("-", "tracked, lost or diverged, judged from the log under the config's verdict section "
                     "(quad_mj.analysis.verdict; docs/verdicts.md)."),
    "lost_at": ("s", "When the flight was lost or diverged (undefined when tracked)."),
    "verdict_text": ("-", "The verdict in one line: how and from when (e.g. 'lost at t = 8.20 s: |e| > 0.5 m "
                          "for 1 s; ...')."),
}

#: metrics left out of the default tables (long text: the CLI prints it as the status line)
_NOT_IN_TABLES = ("verdict_text",)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles ``a`` (rad, any shape) wrapped to (-pi, pi]: ``pi - mod(pi - a, 2 pi)``."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        return np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    x = np.subtract(np.pi, a)
    out = ~((x >= 0.0) & (x < 2.0 * np.pi))  # np.mod is the identity on [0, 2 pi), and slow
    if out.any():
        x[out] = np.mod(x[out], 2.0 * np.pi)
    return np.subtract(np.pi, x, out=x)


class MetricsReducer:
    """:func:`compute_metrics`, streamed: the one place that defines how a log reduces to metrics.

    Feed the log's rows in time order, in chunks of any size (:meth:`feed`: a dict of arrays
    as in a log), then :meth:`result`. Only running sums, extremes, counts, the two samples
    around a band crossing, the last ``steady_window`` seconds of the position error and, for
    the verdict, each sample's time, error norm and saturation flag are kept. A sweep's runner
    does the same sample by sample inside its compiled step (:mod:`quad_mj.sim.reduce`) and hands
    what it accumulated to :meth:`from_sums`, so :meth:`result` is the one place that turns
    either into metrics. One chunk gives exactly
    :func:`compute_metrics`'s numbers; more chunks change a sum's rounding only (the sums of
    squares and variations are added chunk by chunk), in the last bits.

    Each field is copied once per chunk into rows contiguous in time (:func:`time_rows`); the sums
    run along those rows in the order numpy sums a log's (n, k) columns, so the numbers are
    those of the column-wise reductions bit for bit.

    A new metric: its entry in :data:`METRIC_DOCS`, its accumulator in :meth:`feed` and its
    value in :meth:`result`.

    Args: as :func:`compute_metrics` (``ctrl_range``: (nu, 2) actuator limits, as the log's).
    """

    def __init__(self, *, mass_drop_time: float | None = None, ctrl_range: Any = None, warmup: float = 2.0,
                 transient_window: float = 2.0, recovery_band: float = 0.02, steady_window: float = 5.0,
                 sat_tol: float = 1e-6, verdict: VerdictCfg | None = None) -> None:
        self.td = None if mass_drop_time is None else float(mass_drop_time)
        self.vcfg = verdict
        # what the verdict reads, per chunk: times, |pos - pos_ref| (judge_norm), saturated samples
        self.judged: dict[str, list[np.ndarray]] = {"t": [], "e": [], "sat": []}
        self.ctrl_range = None if ctrl_range is None else np.asarray(ctrl_range, dtype=float).reshape(-1, 2)
        self.warmup, self.transient, self.band = warmup, transient_window, recovery_band
        self.steady, self.sat_tol = steady_window, sat_tol
        self.n = 0
        self.t_first: Any = None
        self.t_last: Any = None
        self.has: dict[str, bool] = {}
        # position error: sums of squares over t >= warmup (x, y, z; |e|^2), max |e|, the tail
        self.n_w = 0
        self.sq = np.zeros(3)
        self.sq_pos: Any = 0.0
        self.max_e: Any = None  # (3,)
        self.tail: list[tuple[np.ndarray, np.ndarray]] = []  # (times, error rows (3, m))
        self.z_rec = Recovery(self.td, math.inf, (recovery_band,), 1) if self.td is not None else None
        # attitude error
        self.att_sq = np.zeros(3)
        self.n_start = 0
        self.start_sq = np.zeros(3)
        self.start_peak: Any = None
        self.settle: Recovery | None = None  # per axis and band, from t[0] to the drop
        self.settle_drop: Recovery | None = None  # per axis and band, from the drop
        self.n_drop = 0
        self.drop_sq = np.zeros(3)
        # actuators
        self.var = {k: Variation() for k in ("thrust", "thrust_applied", *(f"wrench{i}" for i in range(4)))}
        self.n_sat = 0
        self.sat_counted = False

    def _settling(self, t_first: float) -> None:
        """The attitude's band crossings, per axis and band: from ``t_first`` to the drop (or the end),
        and from the drop."""
        bands = tuple(math.radians(deg) for _, deg, _ in _ATT_BANDS)
        self.settle = Recovery(t_first, self.td if self.td is not None else math.inf, bands, 3)
        if self.td is not None:
            self.settle_drop = Recovery(self.td, math.inf, bands, 3)

    @classmethod
    def from_sums(cls, sums: Mapping[str, Any], verdict: VerdictCfg | None = None) -> MetricsReducer:
        """A reducer holding what a compiled reduction accumulated over a whole run
        (:func:`quad_mj.sim.reduce.block_sums`: its keys, the reduction's windows and thresholds
        among them), ready for :meth:`result` under the verdict thresholds ``verdict``."""
        s = sums
        r = cls(mass_drop_time=s["td"], warmup=s["warmup"], transient_window=s["transient"],
                recovery_band=s["band"], sat_tol=s["sat_tol"], verdict=verdict)
        n = r.n = int(s["n"])
        if not n:
            return r
        r.t_first, r.t_last, r.n_w = s["t_first"], s["t_last"], int(s["n_w"])
        r.has = dict.fromkeys(("pos+pos_ref", "att+att_ref", "thrust", "thrust_applied", "wrench"), True)
        r.sq, r.sq_pos, r.max_e = s["sq"], s["sq_pos"], s["max_e"]
        t, e = s["t"], s["e"]
        r.tail = [(t, e)]
        r.judged = {"t": [t], "e": [judge_norm(e)], "sat": [s["sat"]]}  # (the block knows the limits)
        r.att_sq, r.n_start, r.start_sq, r.start_peak = s["att_sq"], int(s["n_start"]), s["start_sq"], s["start_peak"]
        r.n_drop, r.drop_sq = int(s["n_drop"]), s["drop_sq"]
        r._settling(float(r.t_first))
        assert r.settle is not None
        r.settle.load(*s["settle"])
        if r.td is not None:
            assert r.settle_drop is not None and r.z_rec is not None
            r.settle_drop.load(*s["settle_drop"])
            r.z_rec.load(*s["z_rec"])
        for k, total in s["var"].items():
            r.var[k].total, r.var[k].last = total, np.zeros(1)
        r.n_sat, r.sat_counted = int(s["n_sat"]), True
        return r

    def _present(self, field: Callable[[str], np.ndarray | None], *keys: str) -> list[np.ndarray] | None:
        """The fields ``keys`` as rows (k, n) (``field(key)``), or None if one is missing (decided by
        the first chunk: a field missing there is left out of every later one)."""
        name = "+".join(keys)
        if self.has.get(name) is False:
            return None
        arrs = [field(k) for k in keys]
        ok = all(a is not None for a in arrs)
        ok = self.has.setdefault(name, ok) and ok
        return arrs if ok else None  # type: ignore[return-value]

    def feed(self, chunk: Mapping[str, Any]) -> None:
        """The next rows of the log: ``chunk['t']`` (n,) and the per-sample fields, n rows each."""
        t = np.array(chunk.get("t", np.empty(0)), dtype=float).reshape(-1)  # (a copy: kept for the verdict)
        n = t.shape[0]
        if n:
            self._feed(t, lambda key: time_rows(chunk, key, n))

    def feed_rows(self, rows: np.ndarray, cols: Mapping[str, slice]) -> None:
        """The next rows of the log as a runner logs them: ``rows`` (n, n_cols) laid out by ``cols``
        (:func:`quad_mj.sim.kernels.log_columns`; the same numbers as :meth:`feed` of
        :func:`quad_mj.sim.logbuf.rows_dict`, with the rows transposed in one copy, not field by field)."""
        if not len(rows):
            return
        by_time = np.ascontiguousarray(rows.T)  # (n_cols, n)
        self._feed(by_time[cols["t"]][0].copy(), lambda key: by_time[cols[key]] if key in cols else None)

    def _feed(self, t: np.ndarray, field: Callable[[str], np.ndarray | None]) -> None:
        """One chunk: its times ``t`` (n,) (kept) and ``field(key)``, a field's rows (k, n) or None."""
        n = t.shape[0]
        first = self.n == 0
        if first:
            self.t_first = t[0]
            self._settling(float(t[0]))
        self.t_last = t[-1]
        self.n += n
        self.judged["t"].append(t)
        win = Windows(t)
        warm = win(self.warmup)
        n_w = len(t[warm])
        self.n_w += n_w

        pe = self._present(field, "pos", "pos_ref")
        if pe is not None:
            e = pe[0] - pe[1]  # (3, n)
            self.judged["e"].append(judge_norm(e))
            ew = e[:, warm]
            if ew.size:
                sq = np.square(ew, order="C")  # (rows contiguous: a mask's selection is not)
                self.sq = self.sq + np.sum(sq, axis=1)
                m = np.abs(ew).max(axis=1)
                self.max_e = m if self.max_e is None else np.maximum(self.max_e, m)
                self.sq_pos = self.sq_pos + np.sum((sq[0] + sq[1]) + sq[2])  # (the order of np.sum(axis=1))
            keep = win(t[-1] - self.steady)  # the tail that can be part of the last steady_window
            self.tail.append((t[keep], e[:, keep]))
            while len(self.tail) > 1 and self.tail[0][0][-1] < t[-1] - self.steady:
                self.tail.pop(0)
            if self.z_rec is not None:
                self.z_rec.feed(win, np.abs(e[2:3]))

        pa = self._present(field, "att", "att_ref")
        if pa is not None:
            err = wrap_angle(pa[0] - pa[1])  # (3, n)
            ea = err[:, warm]
            start = win(hi=self.t_first + self.transient)
            n_start = len(t[start])
            self.n_start += n_start
            drop = win(self.td, self.td + self.transient) if self.td is not None else None
            n_drop = len(t[drop]) if drop is not None else 0
            self.n_drop += n_drop
            abs_e = np.abs(err)
            assert self.settle is not None
            self.settle.feed(win, abs_e)
            if self.settle_drop is not None:
                self.settle_drop.feed(win, abs_e)
            if ea.size:
                self.att_sq = self.att_sq + sum_sq(ea)
            if n_start:
                self.start_sq = self.start_sq + sum_sq(err[:, start])
                top = abs_e[:, start].max(axis=1)
                self.start_peak = top if self.start_peak is None else np.maximum(self.start_peak, top)
            if n_drop:
                self.drop_sq = self.drop_sq + sum_sq(err[:, drop])

        u = self._present(field, "thrust")
        if u is not None:
            self.var["thrust"].feed(u[0])
            rng = self.ctrl_range
            if rng is not None and rng.shape[0] == u[0].shape[0]:
                sat = saturated_samples(u[0].T, rng, self.sat_tol)
                self.judged["sat"].append(sat)
                self.n_sat += np.count_nonzero(sat)
                self.sat_counted = True
        ua = self._present(field, "thrust_applied")
        if ua is not None:
            self.var["thrust_applied"].feed(ua[0])
        w = self._present(field, "wrench")
        if w is not None:
            for i in range(min(4, w[0].shape[0])):
                self.var[f"wrench{i}"].feed(w[0][i : i + 1])

    def result(self, status: str = "") -> dict[str, Any]:
        """Every metric of :data:`METRIC_DOCS` for the rows fed so far; ``status``: the run's."""
        n = self.n
        out: dict[str, Any] = dict.fromkeys(METRIC_DOCS)
        out["samples"] = n
        out["diverged"] = str(status).startswith("diverged")
        out["duration"] = finite(self.t_last - self.t_first) if n >= 2 else 0.0
        duration = out["duration"] or 0.0

        def rms(s: Any, count: int) -> float | None:
            return finite(np.sqrt(s / count)) if count else None

        if n and self.has.get("pos+pos_ref"):
            for i, a in enumerate(_AXES):
                out[f"rmse_{a}"] = rms(self.sq[i], self.n_w)
                out[f"max_err_{a}"] = finite(self.max_e[i]) if self.n_w and self.max_e is not None else None
            out["rmse_pos"] = rms(self.sq_pos, self.n_w)
            tt = _joined([t for t, _ in self.tail])
            te = _joined([e for _, e in self.tail], axis=1)
            tail = te[:, Windows(tt)(self.t_last - self.steady)]
            for i, a in enumerate(_AXES):
                out[f"steady_err_{a}"] = finite(np.abs(tail[i]).mean())
            if self.z_rec is not None:
                out["z_recovery_time"], out["z_peak_after_drop"] = self.z_rec.result(0, 0)

        if n and self.has.get("att+att_ref"):
            for i, a in enumerate(_ANGLES):
                out[f"att_rmse_{a}"] = rms(self.att_sq[i], self.n_w)
                out[f"att_rms_start_{a}"] = rms(self.start_sq[i], self.n_start)
                out[f"att_peak_start_{a}"] = finite(self.start_peak[i]) if self.start_peak is not None else None
                for j, (b, _, _) in enumerate(_ATT_BANDS):
                    out[f"att_settle_{b}_{a}"] = self.settle.result(j, i)[0] if self.settle else None
                if self.settle_drop is not None:
                    peak = None
                    for j, (b, _, _) in enumerate(_ATT_BANDS):
                        out[f"att_settle_{b}_drop_{a}"], peak = self.settle_drop.result(j, i)
                    out[f"att_peak_drop_{a}"] = peak
                    out[f"att_rms_drop_{a}"] = rms(self.drop_sq[i], self.n_drop)

        out["chattering_index"] = self.var["thrust"].result(n, duration)
        out["chattering_index_applied"] = self.var["thrust_applied"].result(n, duration)
        for i, w in enumerate(_WRENCH):
            out[f"chattering_index_wrench_{w}"] = self.var[f"wrench{i}"].result(n, duration)
        if n and self.sat_counted:
            out["saturation_fraction"] = finite(self.n_sat / n)
        j = self.judged
        t = _joined(j["t"]) if j["t"] else np.empty(0)
        e = _joined(j["e"]) if j["e"] and len(j["e"]) == len(j["t"]) else None
        sat = _joined(j["sat"]) if j["sat"] and len(j["sat"]) == len(j["t"]) else None
        v = judge(t, e, sat, status, self.vcfg)
        out["verdict"], out["lost_at"], out["verdict_text"] = v.level, v.since, v.text
        return out


def _joined(parts: list[np.ndarray], axis: int = 0) -> np.ndarray:
    """The parts one after the other along ``axis`` (the one part itself, uncopied: a whole run's
    arrays from a compiled reduction are one part each)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=axis)


def compute_metrics(
    log: Mapping[str, Any],
    config: RunConfig | None = None,
    *,
    mass_drop_time: float | None = None,
    warmup: float = 2.0,
    transient_window: float = 2.0,
    recovery_band: float = 0.02,
    steady_window: float = 5.0,
    sat_tol: float = 1e-6,
) -> dict[str, Any]:
    """Scalar metrics of one run ``log`` (see :data:`METRIC_DOCS` for each key).

    config: the run's :class:`~quad_mj.config.Config`; its mass drop gives ``mass_drop_time``
    (``compute_metrics(log, cfg)``). mass_drop_time: s, or None without a mass change (used
    when no config is given; passing both is a TypeError). warmup: s; errors are measured over
    ``t >= warmup``. transient_window: s, the windows of att_rms_start_*, att_peak_start_*
    (from t = 0) and att_rms_drop_* (from the drop). recovery_band: m, for z_recovery_time.
    steady_window: s, the tail
    used for steady_err_*. sat_tol: command units, distance to a limit counted as saturated.
    Values are floats or None (``samples`` an int, ``diverged`` a bool, ``verdict`` and
    ``verdict_text`` strings); never NaN. The verdict's thresholds are the config's ``verdict``
    section (without a config: :class:`~quad_mj.analysis.verdict.VerdictCfg`'s defaults).
    The log is reduced as one chunk of :class:`MetricsReducer`.
    """
    vcfg = None
    if config is not None:
        if mass_drop_time is not None:
            raise TypeError("compute_metrics: give config or mass_drop_time, not both")
        mass_drop_time = config.events.mass_drop.drop_time
        vcfg = config.verdict
    r = MetricsReducer(mass_drop_time=mass_drop_time, ctrl_range=log.get("ctrl_range"), warmup=warmup,
                       transient_window=transient_window, recovery_band=recovery_band,
                       steady_window=steady_window, sat_tol=sat_tol, verdict=vcfg)
    r.feed(log)
    return r.result(str(log.get("status", "")))


# --------------------------------------------------------------------------- tables


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f"{f:.4g}" if math.isfinite(f) else "—"


def _rows(metrics_by_name: Mapping[str, Mapping[str, Any]], keys: Iterable[str] | None) -> list[list[str]]:
    """[metric, unit, value per run] rows; default keys: METRIC_DOCS order, then any extras."""
    if keys is None:
        present = {k for m in metrics_by_name.values() for k in m}
        extra = [k for m in metrics_by_name.values() for k in m if k not in METRIC_DOCS]
        keys = [k for k in METRIC_DOCS if k in present and k not in _NOT_IN_TABLES] + list(dict.fromkeys(extra))
    return [
        [k, METRIC_DOCS.get(k, ("", ""))[0], *(_fmt(m.get(k)) for m in metrics_by_name.values())]
        for k in keys
    ]


def metrics_table(metrics_by_name: Mapping[str, Mapping[str, Any]], keys: Iterable[str] | None = None) -> str:
    """A Markdown table: one row per metric (with its unit), one column per run name."""
    header = ["metric", "unit", *metrics_by_name]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join(["---", "---"] + ["---:"] * len(metrics_by_name)) + "|",
    ]
    lines += ["| " + " | ".join(row) + " |" for row in _rows(metrics_by_name, keys)]
    return "\n".join(lines) + "\n"


def format_summary(
    metrics_by_name: Mapping[str, Mapping[str, Any]], keys: Iterable[str] | None = None
) -> str:
    """The same table as :func:`metrics_table`, as aligned plain text for a terminal."""
    table = [["metric", "unit", *metrics_by_name], *_rows(metrics_by_name, keys)]
    widths = [max(len(r[c]) for r in table) for c in range(len(table[0]))]

    def line(r: list[str]) -> str:
        cells = [r[0].ljust(widths[0]), r[1].ljust(widths[1])]
        cells += [c.rjust(w) for c, w in zip(r[2:], widths[2:], strict=True)]
        return "  ".join(cells).rstrip()

    return "\n".join([line(table[0]), "  ".join("-" * w for w in widths), *map(line, table[1:])]) + "\n"
