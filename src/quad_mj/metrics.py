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
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.results import samples_2d
from quad_mj.verdict import judge_log, saturated_samples

if TYPE_CHECKING:
    from quad_mj.config import Config

__all__ = ["METRIC_DOCS", "compute_metrics", "format_summary", "metrics_table", "wrap_angle"]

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
                     "(quad_mj.verdict; docs/verdicts.md)."),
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


def _num(x: Any) -> float | None:
    """A finite Python float, or None."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _rms(e: np.ndarray) -> float | None:
    return _num(np.sqrt(np.mean(np.square(e)))) if e.size else None


class _Windows:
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


def _recovery(win: _Windows, ez_abs: np.ndarray, t_drop: float, band: float,
              t_end: float = math.inf) -> tuple[float | None, float | None]:
    """(time s from ``t_drop`` until |ez| < band for good, peak |ez|) over t_drop <= t < t_end;
    ``ez_abs``: |ez| per sample of ``win.t``.

    The settling time is 0 if |ez| never leaves the band, None if it is outside at the
    window's last sample (or the window is empty); the band crossing is interpolated.
    """
    after = win(t_drop, t_end)
    ta, ea = win.t[after], ez_abs[after]
    if not ta.size:
        return None, None
    peak = _num(ea.max())
    out = ~(ea < band)  # NaN counts as out of band
    if not out.any():
        return 0.0, peak
    k = len(out) - 1 - int(np.argmax(out[::-1]))  # the last sample out of band
    if k == len(ea) - 1:
        return None, peak
    # linear interpolation of the band crossing between samples k (out) and k + 1 (in)
    e0, e1 = ea[k], ea[k + 1]
    frac = (e0 - band) / (e0 - e1) if math.isfinite(e0) and e0 > e1 else 1.0
    t_in = ta[k] + min(max(frac, 0.0), 1.0) * (ta[k + 1] - ta[k])
    return _num(max(t_in - t_drop, 0.0)), peak


def _total_variation(u: np.ndarray | None, duration: float) -> float | None:
    """sum over columns of sum_k |u[k+1] - u[k]|, divided by ``duration``."""
    if u is None or u.shape[0] < 2 or duration <= 0.0:
        return None
    d = np.subtract(u[1:], u[:-1])  # np.diff, as one (n-1, k) block: the same sum
    return _num(np.abs(d, out=d).sum() / duration)


def compute_metrics(
    log: Mapping[str, Any],
    config: Config | None = None,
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
    section (without a config: :class:`~quad_mj.verdict.VerdictCfg`'s defaults).
    """
    vcfg = None
    if config is not None:
        if mass_drop_time is not None:
            raise TypeError("compute_metrics: give config or mass_drop_time, not both")
        mass_drop_time = config.events.mass_drop.drop_time
        vcfg = config.verdict
    t = np.asarray(log.get("t", np.empty(0)), dtype=float).reshape(-1)
    n = t.shape[0]
    status = str(log.get("status", ""))
    out: dict[str, Any] = dict.fromkeys(METRIC_DOCS)
    out["samples"] = n
    out["diverged"] = status.startswith("diverged")
    out["duration"] = _num(t[-1] - t[0]) if n >= 2 else 0.0
    duration = out["duration"] or 0.0

    win = _Windows(t)
    pos, pos_ref = samples_2d(log, "pos", n), samples_2d(log, "pos_ref", n)
    if pos is not None and pos_ref is not None and n:
        e = pos - pos_ref
        ew = e[win(warmup)]
        for i, a in enumerate(_AXES):
            out[f"rmse_{a}"] = _rms(ew[:, i])
            out[f"max_err_{a}"] = _num(np.abs(ew[:, i]).max()) if ew.size else None
        out["rmse_pos"] = _num(np.sqrt(np.mean(np.sum(ew**2, axis=1)))) if ew.size else None
        tail = e[win(t[-1] - steady_window)]
        for i, a in enumerate(_AXES):
            out[f"steady_err_{a}"] = _num(np.abs(tail[:, i]).mean())
        if mass_drop_time is not None:
            out["z_recovery_time"], out["z_peak_after_drop"] = _recovery(
                win, np.abs(e[:, 2]), float(mass_drop_time), recovery_band
            )

    att, att_ref = samples_2d(log, "att", n), samples_2d(log, "att_ref", n)
    if att is not None and att_ref is not None and n:
        err = wrap_angle(att - att_ref)
        ea = err[win(warmup)]
        t_first = float(mass_drop_time) if mass_drop_time is not None else math.inf
        start = win(hi=t[0] + transient_window)
        for i, a in enumerate(_ANGLES):
            abs_i = np.abs(err[:, i])
            out[f"att_rmse_{a}"] = _rms(ea[:, i])
            out[f"att_rms_start_{a}"] = _rms(err[start, i])
            out[f"att_peak_start_{a}"] = _num(abs_i[start].max())
            for b, deg, _ in _ATT_BANDS:
                out[f"att_settle_{b}_{a}"] = _recovery(win, abs_i, float(t[0]), math.radians(deg), t_first)[0]
            if mass_drop_time is not None:
                td = float(mass_drop_time)
                for b, deg, _ in _ATT_BANDS:
                    out[f"att_settle_{b}_drop_{a}"], peak = _recovery(win, abs_i, td, math.radians(deg))
                out[f"att_peak_drop_{a}"] = peak
                out[f"att_rms_drop_{a}"] = _rms(err[win(td, td + transient_window), i])

    u = samples_2d(log, "thrust", n)
    out["chattering_index"] = _total_variation(u, duration)
    out["chattering_index_applied"] = _total_variation(samples_2d(log, "thrust_applied", n), duration)
    wrench = samples_2d(log, "wrench", n)
    for i, w in enumerate(_WRENCH):
        col = wrench[:, i : i + 1] if wrench is not None and wrench.shape[1] > i else None
        out[f"chattering_index_wrench_{w}"] = _total_variation(col, duration)

    if u is not None and n and "ctrl_range" in log:
        rng = np.asarray(log["ctrl_range"], dtype=float).reshape(-1, 2)
        if rng.shape[0] == u.shape[1]:
            at_limit = saturated_samples(u, rng, sat_tol)
            out["saturation_fraction"] = _num(np.count_nonzero(at_limit) / n)
    v = judge_log(log, vcfg, sat_tol)
    out["verdict"], out["lost_at"], out["verdict_text"] = v.level, v.since, v.text
    return out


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
