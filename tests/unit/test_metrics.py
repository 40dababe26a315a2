"""Metrics of synthetic logs with known errors, against their analytic values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quad_mj.analysis.metrics import METRIC_DOCS, compute_metrics, format_summary, metrics_table, wrap_angle

DT = 0.001


def make_log(
    duration: float = 12.0,
    dt: float = DT,
    e_pos: np.ndarray | None = None,
    att: np.ndarray | None = None,
    att_ref: np.ndarray | None = None,
    thrust: np.ndarray | None = None,
    ctrl_range: tuple[float, float] = (0.0, 10.0),
    status: str = "completed",
) -> dict:
    """A log on t = 0, dt, ..., duration with pos = pos_ref + e_pos (e_pos (N, 3), default 0)."""
    t = np.arange(round(duration / dt) + 1) * dt
    n = t.size
    pos_ref = np.column_stack([np.sin(0.5 * t), 1.0 - np.cos(0.5 * t), 0.1 * t])
    e = np.zeros((n, 3)) if e_pos is None else e_pos
    thrust = np.full((n, 4), 5.0) if thrust is None else thrust
    return {
        "t": t,
        "pos": pos_ref + e,
        "vel": np.zeros((n, 3)),
        "pos_ref": pos_ref,
        "vel_ref": np.zeros((n, 3)),
        "att": np.zeros((n, 3)) if att is None else att,
        "att_ref": np.zeros((n, 3)) if att_ref is None else att_ref,
        "omega": np.zeros((n, 3)),
        "thrust": thrust,
        "wrench": np.column_stack([thrust.sum(axis=1), np.zeros((n, 3))]),
        "mass": np.where(t < 7.0, 0.468, 0.7 * 0.468),
        "ctrl_range": np.tile(np.asarray(ctrl_range, dtype=float), (thrust.shape[1], 1)),
        "actuator_names": np.array([f"rotor{i}" for i in range(thrust.shape[1])]),
        "status": status,
        "controller": "gftsm_rbf",
    }


def times(duration: float = 12.0) -> np.ndarray:
    return np.arange(round(duration / DT) + 1) * DT


def test_rmse_of_constant_error() -> None:
    n = times().size
    e = np.tile([0.1, -0.2, 0.05], (n, 1))
    m = compute_metrics(make_log(e_pos=e), mass_drop_time=None)
    assert m["rmse_x"] == pytest.approx(0.1, rel=1e-12)
    assert m["rmse_y"] == pytest.approx(0.2, rel=1e-12)
    assert m["rmse_z"] == pytest.approx(0.05, rel=1e-12)
    assert m["rmse_pos"] == pytest.approx(math.sqrt(0.1**2 + 0.2**2 + 0.05**2), rel=1e-12)
    assert m["max_err_y"] == pytest.approx(0.2, rel=1e-12)
    assert m["steady_err_x"] == pytest.approx(0.1, rel=1e-12)


def test_rmse_of_sinusoid_is_amplitude_over_sqrt2_after_warmup() -> None:
    t = times()
    amp = 0.3
    e = np.zeros((t.size, 3))
    e[:, 0] = amp * np.sin(2 * np.pi * 1.0 * t)  # 10 whole periods on [2, 12]
    e[t < 2.0, 0] = 100.0  # inside the warm-up: must be ignored
    m = compute_metrics(make_log(e_pos=e), mass_drop_time=None, warmup=2.0)
    assert m["rmse_x"] == pytest.approx(amp / math.sqrt(2), rel=1e-3)
    assert m["max_err_x"] == pytest.approx(amp, rel=1e-5)
    assert m["rmse_y"] == 0.0
    # mean |A sin| over the last 5 s (5 whole periods) is 2A/pi
    assert m["steady_err_x"] == pytest.approx(2 * amp / math.pi, rel=1e-3)


def test_recovery_time_of_exponential_decay() -> None:
    t = times()
    e = np.zeros((t.size, 3))
    after = t >= 7.0
    e[after, 2] = 0.1 * np.exp(-(t[after] - 7.0) / 0.5)
    m = compute_metrics(make_log(e_pos=e), mass_drop_time=7.0, recovery_band=0.02)
    assert m["z_recovery_time"] == pytest.approx(0.5 * math.log(5.0), abs=DT)
    assert m["z_peak_after_drop"] == pytest.approx(0.1, rel=1e-12)


def test_recovery_time_none_when_never_recovering_and_zero_when_never_leaving() -> None:
    t = times()
    e = np.zeros((t.size, 3))
    e[t >= 7.0, 2] = 0.05
    m = compute_metrics(make_log(e_pos=e), mass_drop_time=7.0)
    assert m["z_recovery_time"] is None
    assert m["z_peak_after_drop"] == pytest.approx(0.05)
    e[:, 2] = 0.01
    assert compute_metrics(make_log(e_pos=e), mass_drop_time=7.0)["z_recovery_time"] == 0.0
    no_drop = compute_metrics(make_log(e_pos=e), mass_drop_time=None)
    assert no_drop["z_recovery_time"] is None and no_drop["z_peak_after_drop"] is None


def test_chattering_index_of_square_wave() -> None:
    t = times(2.0)
    n, a = t.size, 0.7
    u = np.full((n, 4), 5.0)
    u[:, 1] += a * (-1.0) ** np.arange(n)  # toggles between 5 + a and 5 - a every sample
    m = compute_metrics(make_log(duration=2.0, thrust=u), mass_drop_time=None)
    assert m["duration"] == pytest.approx(2.0)
    assert m["chattering_index"] == pytest.approx(2 * a * (n - 1) / 2.0, rel=1e-12)
    # the wrench U_t is the sum of the rotors: the same variation
    assert m["chattering_index_wrench_Ut"] == pytest.approx(2 * a * (n - 1) / 2.0, rel=1e-12)
    assert m["chattering_index_wrench_tau_x"] == 0.0


def test_saturation_fraction_counts_samples_at_a_limit() -> None:
    t = times(1.0)
    u = np.full((t.size, 4), 5.0)
    u[:100, 0] = 10.0  # at the upper limit
    u[100:150, 3] = 0.0 + 5e-7  # within sat_tol of the lower limit
    u[120:130, 2] = 10.0  # overlaps samples already counted
    u[200:210, 1] = 10.0 - 1e-3  # near but not within sat_tol
    m = compute_metrics(make_log(duration=1.0, thrust=u), mass_drop_time=None)
    assert m["saturation_fraction"] == pytest.approx(150 / t.size)


def test_yaw_error_is_wrapped() -> None:
    n = times().size
    att_ref = np.zeros((n, 3))
    att = np.zeros((n, 3))
    att_ref[:, 2], att[:, 2] = 3.1, -3.1
    m = compute_metrics(make_log(att=att, att_ref=att_ref), mass_drop_time=None)
    assert m["att_rmse_yaw"] == pytest.approx(2 * math.pi - 6.2, rel=1e-9)
    assert wrap_angle(np.array([math.pi]))[0] == pytest.approx(math.pi)
    assert wrap_angle(np.array([-math.pi]))[0] == pytest.approx(math.pi)


def _empty_log() -> dict:
    log = make_log(duration=1.0)
    for k, v in log.items():
        if isinstance(v, np.ndarray) and k not in ("ctrl_range", "actuator_names"):
            log[k] = v[:0]
    log["status"] = "diverged at t=0 s: non-finite state"
    return log


def test_empty_log_gives_json_clean_output() -> None:
    m = compute_metrics(_empty_log(), mass_drop_time=7.0)
    assert set(m) == set(METRIC_DOCS)
    assert m["samples"] == 0 and m["duration"] == 0.0 and m["diverged"] is True
    assert m["rmse_x"] is None and m["chattering_index"] is None and m["z_recovery_time"] is None
    json.dumps(m, allow_nan=False)
    assert "—" in metrics_table({"gftsm": m})


def test_nonfinite_data_gives_none_not_nan() -> None:
    n = times().size
    e = np.zeros((n, 3))
    e[-1] = np.nan
    m = compute_metrics(make_log(e_pos=e), mass_drop_time=7.0)
    assert m["rmse_x"] is None and m["z_recovery_time"] is None
    json.dumps(m, allow_nan=False)


def test_every_metric_is_documented_and_tables_render() -> None:
    m = compute_metrics(make_log(), mass_drop_time=7.0)
    assert set(m) == set(METRIC_DOCS)
    assert all(len(doc) == 2 and doc[1] for doc in METRIC_DOCS.values())
    md = metrics_table({"gftsm_rbf": m, "gftsm": {**m, "rmse_x": 0.0123456}}, keys=["rmse_x", "diverged"])
    lines = md.strip().splitlines()
    assert lines[0] == "| metric | unit | gftsm_rbf | gftsm |"
    assert lines[2] == "| rmse_x | m | 0 | 0.01235 |"
    assert lines[3] == "| diverged | - | no | no |"
    text = format_summary({"gftsm_rbf": m, "gftsm": m})
    assert len(text.splitlines()) == len(METRIC_DOCS) + 2 - 1  # header, rule; verdict_text is the status line


def _att_log(roll: np.ndarray, pitch: np.ndarray, yaw_ref: np.ndarray) -> dict:
    n = times().size
    att = np.column_stack([roll, pitch, np.zeros(n)])
    att_ref = np.column_stack([np.zeros(n), np.zeros(n), yaw_ref])
    return make_log(att=att, att_ref=att_ref)


def test_attitude_settling_times_of_exponential_decays_against_their_analytic_values() -> None:
    """roll error 5 deg e^{-t/0.5}: within 1 deg after 0.5 ln 5 s, within 0.1 deg after 0.5 ln 50 s."""
    t = times()
    d5 = math.radians(5.0)
    roll = d5 * np.exp(-t / 0.5)
    # pitch: the same decay restarted at the drop (7 s) on top of a settled error
    pitch = np.where(t < 7.0, 0.0, d5 * np.exp(-(t - 7.0) / 0.25))
    m = compute_metrics(_att_log(roll, pitch, np.zeros(t.size)), mass_drop_time=7.0)
    assert m["att_settle_1deg_roll"] == pytest.approx(0.5 * math.log(5.0), abs=DT)
    assert m["att_settle_01deg_roll"] == pytest.approx(0.5 * math.log(50.0), abs=DT)
    assert m["att_settle_1deg_pitch"] == 0.0 and m["att_settle_01deg_pitch"] == 0.0
    assert m["att_settle_1deg_drop_pitch"] == pytest.approx(0.25 * math.log(5.0), abs=DT)
    assert m["att_settle_01deg_drop_pitch"] == pytest.approx(0.25 * math.log(50.0), abs=DT)
    assert m["att_peak_drop_pitch"] == pytest.approx(d5, rel=1e-12)
    assert m["att_settle_1deg_drop_roll"] == 0.0  # roll already inside at the drop
    # RMS of a e^{-t/tau} over [0, T): a sqrt(tau (1 - e^{-2T/tau}) / (2 T))
    assert m["att_rms_start_roll"] == pytest.approx(d5 * math.sqrt(0.5 * (1 - math.exp(-8.0)) / 4.0), rel=2e-3)
    assert m["att_peak_start_roll"] == pytest.approx(d5, rel=1e-12)
    assert m["att_rms_drop_pitch"] == pytest.approx(d5 * math.sqrt(0.25 * (1 - math.exp(-16.0)) / 4.0), rel=5e-3)


def test_attitude_settling_is_none_when_the_error_is_outside_at_the_drop_or_the_end() -> None:
    """A yaw error oscillating at 2 deg never settles to 1 deg, before the drop or after it."""
    t = times()
    yaw_ref = math.radians(2.0) * np.sin(3.0 * t)  # att yaw = 0: the error is -yaw_ref
    m = compute_metrics(_att_log(np.zeros(t.size), np.zeros(t.size), yaw_ref), mass_drop_time=7.0)
    assert m["att_settle_1deg_yaw"] is None and m["att_settle_1deg_drop_yaw"] is None
    assert m["att_peak_start_yaw"] == pytest.approx(math.radians(2.0), rel=1e-5)
    assert m["att_settle_1deg_roll"] == 0.0
    no_drop = compute_metrics(_att_log(np.zeros(t.size), np.zeros(t.size), yaw_ref), mass_drop_time=None)
    assert no_drop["att_settle_1deg_drop_roll"] is None and no_drop["att_rms_drop_roll"] is None
    assert no_drop["att_settle_1deg_roll"] == 0.0  # without a drop: the whole run


def test_wrap_angle_is_pi_minus_mod_2pi_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    a = np.concatenate([rng.uniform(-20.0, 20.0, 5000), [0.0, -0.0, 1e-20, -1e-20, math.pi, -math.pi,
                                                           2 * math.pi, 3 * math.pi, -3 * math.pi]])
    ref = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    assert wrap_angle(a).tobytes() == ref.tobytes()
    assert wrap_angle(a[:5007].reshape(-1, 3)).tobytes() == ref[:5007].tobytes()
    assert wrap_angle(3.5) == np.pi - np.mod(np.pi - 3.5, 2.0 * np.pi)


def test_time_windows_as_slices_give_the_same_metrics_as_masks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Windows of a sorted time column are slices (fast); the general masks select the same samples."""
    import quad_mj.analysis.metrics as qm

    t = times()
    e = np.column_stack([0.01 * np.sin(3 * t), 0.02 * np.cos(2 * t), np.where(t < 7.0, 0.0, 0.05 * np.exp(-(t - 7.0)))])
    att = np.column_stack([0.03 * np.exp(-t), 0.02 * np.sin(5 * t) * np.exp(-t), 3.0 + 0.5 * np.exp(-t)])
    att_ref = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.full_like(t, -3.0)])
    thrust = 5.0 + np.column_stack([np.sin(40 * t + k) for k in range(4)])
    log = make_log(e_pos=e, att=att, att_ref=att_ref, thrust=thrust, ctrl_range=(3.5, 5.98))
    fast = compute_metrics(log, mass_drop_time=7.0)

    def masks_only(self: qm.Windows, t: np.ndarray) -> None:
        self.t, self.sorted = t, False

    monkeypatch.setattr(qm.Windows, "__init__", masks_only)
    general = compute_metrics(log, mass_drop_time=7.0)
    assert repr(fast) == repr(general)
    assert fast["z_recovery_time"] is not None and fast["att_settle_1deg_roll"] is not None
    assert 0.0 < fast["saturation_fraction"] < 1.0
