"""The paper's claims (Ma, Han, Ding 2023, abstract and Section 3) on its scenario as quad-mj
runs it by default (configs/paper.yaml: 20 s helix, disturbances d1..d6, 30 % mass drop at 7 s):
GFTSM-RBF tracks accurately, recovers quickly from the mass drop, removes the
baseline's steady-state error and chatters far less than conventional GFTSM. The
attitude claim of Figs 8-9 ("faster tracking speed and smoother yaw") is tested as the
measurements split it: what holds and what does not, each test named for what it shows.
The claims table of docs/claims.md names the test of every row.

Each configuration runs once per session (module-scoped fixtures); every assertion
message carries the measured numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_mj.analysis.metrics import compute_metrics, format_summary
from quad_mj.config import load_config
from quad_mj.sim.simulation import Simulation

pytestmark = pytest.mark.slow

MASS_DROP_T = 7.0
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[dict, dict]]:
    """name -> (log, metrics) of the full paper scenario, for both controllers."""
    out = {}
    for name in ("gftsm_rbf", "gftsm"):
        log = Simulation(load_config(overrides=[f"controller.name={name}"])).run()
        out[name] = (log, compute_metrics(log, mass_drop_time=MASS_DROP_T, warmup=2.0))
    return out


@pytest.fixture(scope="module")
def margin() -> dict:
    """Metrics of the baseline with the robust gain k_position = 0.1 (configs/paper_baseline_margin.yaml)."""
    log = Simulation(load_config("paper_baseline_margin")).run()
    assert log["controller"] == "gftsm"
    return compute_metrics(log, mass_drop_time=MASS_DROP_T)


@pytest.fixture(scope="module")
def rbf(runs):
    return runs["gftsm_rbf"][1]


@pytest.fixture(scope="module")
def base(runs):
    return runs["gftsm"][1]


def _table(runs) -> str:
    keys = ["rmse_x", "rmse_y", "rmse_z", "z_recovery_time", "z_peak_after_drop", "steady_err_z",
            "chattering_index", "saturation_fraction"]
    return "\n" + format_summary({k: v[1] for k, v in runs.items()}, keys)


def test_the_scenario_is_the_papers(runs):
    for name, (log, m) in runs.items():
        assert log["controller"] == name
        assert log["t"][-1] == pytest.approx(20.0 - 0.001)
        assert m["samples"] == 20000
        assert log["mass"][0] == pytest.approx(0.468) and log["mass"][-1] == pytest.approx(0.7 * 0.468)


def test_neither_controller_diverges_and_both_track(runs):
    for name, (log, m) in runs.items():
        assert log["status"] == "completed", f"{name}: {log['status']}"
        assert m["diverged"] is False
        assert m["verdict"] == "tracked", f"{name}: {m['verdict_text']}"


def test_gftsm_rbf_tracks_the_helix_within_5_cm(rbf, runs):
    """After the first 2 s, the RMS error of every axis is below 0.05 m (mass drop included)."""
    for a in "xyz":
        v = rbf[f"rmse_{a}"]
        assert v is not None and v < 0.05, f"GFTSM-RBF rmse_{a} = {v!r} m{_table(runs)}"


def test_gftsm_rbf_recovers_from_the_mass_drop_within_2_s(rbf, base, runs):
    t = rbf["z_recovery_time"]
    assert t is not None and t <= 2.0, f"GFTSM-RBF z_recovery_time = {t!r} s{_table(runs)}"
    # faster than the baseline (None: the baseline never re-enters the 2 cm band)
    tb = base["z_recovery_time"]
    assert tb is None or tb > t, f"GFTSM {tb!r} s vs GFTSM-RBF {t:.3f} s"
    assert rbf["z_peak_after_drop"] < base["z_peak_after_drop"], _table(runs)


def test_gftsm_keeps_a_steady_state_error_the_rbf_removes(rbf, base, runs):
    """The nominal-model baseline cannot account for the lost mass; the network learns it."""
    e_rbf, e_base = rbf["steady_err_z"], base["steady_err_z"]
    assert e_base >= 3 * e_rbf, (
        f"steady_err_z: GFTSM {e_base:.4g} m, GFTSM-RBF {e_rbf:.4g} m (ratio {e_base / e_rbf:.3g}){_table(runs)}")


def test_gftsm_rbf_chatters_at_most_half_as_much(rbf, base, runs):
    c_rbf, c_base = rbf["chattering_index"], base["chattering_index"]
    assert c_rbf <= 0.5 * c_base, (
        f"chattering_index: GFTSM-RBF {c_rbf:.4g} N/s, GFTSM {c_base:.4g} N/s "
        f"(ratio {c_rbf / c_base:.3g}){_table(runs)}")


def test_saturation_fractions_are_reported(runs):
    for name, (_, m) in runs.items():
        f = m["saturation_fraction"]
        assert f is not None and math.isfinite(f) and 0.0 <= f <= 1.0, f"{name}: saturation_fraction {f!r}"


# --------------------------------------------------------------------------- Fig 7: position errors


def test_gftsm_rbf_tracks_z_better_but_gftsm_tracks_x_and_y_as_well(rbf, base, runs):
    """Fig 7's "better position tracking" holds on z (the drop); on x and y both are sub-millimetre
    and the baseline is not worse."""
    assert rbf["rmse_z"] < 0.5 * base["rmse_z"], _table(runs)
    for a in "xy":
        assert base[f"rmse_{a}"] < 0.002 and base[f"rmse_{a}"] <= 1.5 * rbf[f"rmse_{a}"], (
            f"rmse_{a}: GFTSM {base[f'rmse_{a}']:.4g} m, GFTSM-RBF {rbf[f'rmse_{a}']:.4g} m{_table(runs)}")


# --------------------------------------------------------------------------- Figs 8-9: attitude


def _att(m: dict, keys: list[str]) -> str:
    return ", ".join(f"{k} = {m[k]!r}" for k in keys)


def test_gftsm_rbf_settles_roll_and_pitch_to_0p1_deg_before_the_drop_and_gftsm_does_not(rbf, base):
    """Holds: GFTSM-RBF's roll and pitch stay within 0.1 deg of the command after ~1-1.6 s; the
    baseline's chattering keeps them outside it until the drop."""
    for a in ("roll", "pitch"):
        k = f"att_settle_01deg_{a}"
        assert rbf[k] is not None and rbf[k] < 2.0, f"GFTSM-RBF {k} = {rbf[k]!r} s"
        assert base[k] is None or base[k] > 2 * rbf[k], f"GFTSM {k} = {base[k]!r} s vs {rbf[k]:.3f} s"


def test_gftsm_rbf_yaw_is_smoother_in_total_variation_of_tau_z(rbf, base):
    """Holds: the commanded yaw torque varies at most a third as much (Fig 8 vs 9's "smoother yaw")."""
    a, b = rbf["chattering_index_wrench_tau_z"], base["chattering_index_wrench_tau_z"]
    assert a <= b / 3, f"TV of tau_z: GFTSM-RBF {a:.4g} N m/s, GFTSM {b:.4g} N m/s"


def test_gftsm_settles_every_attitude_axis_to_1_deg_faster_before_the_drop(rbf, base):
    """Does not hold (the paper: GFTSM-RBF has "a faster tracking speed"): to 1 deg, the
    model-based baseline settles roll, pitch and yaw sooner."""
    for a in ("roll", "pitch", "yaw"):
        k = f"att_settle_1deg_{a}"
        assert base[k] is not None and rbf[k] is not None and base[k] < rbf[k], (
            f"{k}: GFTSM {base[k]!r} s, GFTSM-RBF {rbf[k]!r} s")


def test_gftsm_yaw_error_over_the_first_2_s_is_smaller(rbf, base):
    """Does not hold for yaw: GFTSM's yaw error over the first 2 s is a fraction of GFTSM-RBF's,
    whose network starts from zero weights."""
    for k in ("att_rms_start_yaw", "att_peak_start_yaw"):
        assert base[k] < 0.5 * rbf[k], f"{k}: GFTSM {base[k] / DEG:.3g} deg, GFTSM-RBF {rbf[k] / DEG:.3g} deg"


def test_both_controllers_track_the_attitude_after_the_drop_gftsm_rbf_within_0p01_deg(rbf, base):
    """Holds ("both ... track the attitude references accurately"): after the drop GFTSM-RBF stays
    within 0.01 deg on every axis, the baseline within 2 deg."""
    for a in ("roll", "pitch", "yaw"):
        k = f"att_peak_drop_{a}"
        assert rbf[k] < 0.01 * DEG, f"GFTSM-RBF {k} = {rbf[k] / DEG:.3g} deg"
        assert base[k] < 2.0 * DEG, f"GFTSM {k} = {base[k] / DEG:.3g} deg"


def test_with_the_margin_robust_gain_the_baseline_limit_cycles_after_the_drop(rbf, margin):
    """The earlier baseline (k_position = 0.1): its roll never settles after the drop and swings
    past the 35 deg tilt limit, where GFTSM-RBF's stays within 0.01 deg."""
    assert margin["att_settle_1deg_drop_roll"] is None, margin["att_settle_1deg_drop_roll"]
    assert margin["att_peak_drop_roll"] > 30 * DEG, f"{margin['att_peak_drop_roll'] / DEG:.3g} deg"
    assert margin["z_recovery_time"] is None


def test_against_the_margin_baseline_gftsm_rbf_settles_roll_to_1_deg_faster(rbf, margin):
    """With k_position = 0.1 the baseline's roll chatters outside 1 deg for seconds (the paper's
    "faster tracking speed" holds against this baseline on roll)."""
    a, b = rbf["att_settle_1deg_roll"], margin["att_settle_1deg_roll"]
    assert b is not None and a < b / 3, f"att_settle_1deg_roll: GFTSM-RBF {a!r} s, margin GFTSM {b!r} s"


# --------------------------------------------------------------------------- finite time, robustness


def _hover(beta1: float) -> dict:
    """Hover at the origin, no disturbance, no drop, 5 s, the position loop's beta = beta1."""
    return Simulation(load_config(overrides=[
        "trajectory.kind=hover", "trajectory.hover.position=[0,0,0]", "disturbance.enabled=false",
        "events.mass_drop.enabled=false", "sim.duration=5", f"controller.position.beta={beta1}"])).run()


def test_the_printed_beta_1_is_unstable_in_hover_and_0p02_is_not():
    """beta_1 = 1.4 on the position loop grows from round-off to decimetres (a small-signal
    instability: the terminal term's gain is unbounded at e = 0); beta_1 = 0.02 stays below 0.1 mm."""
    peaks = {}
    for b in (1.4, 0.02):
        log = _hover(b)
        peaks[b] = float(np.abs(log["pos"] - log["pos_ref"]).max())
    assert peaks[1.4] > 0.1 and peaks[0.02] < 1e-4, f"peak |e| (m) by beta_1: {peaks}"


def test_the_terminal_position_loop_tracks_and_recovers():
    """configs/paper_terminal.yaml (beta_1 = 0.02: finite-time on the position surfaces too)
    keeps the claims: < 5 cm per axis and z back within 2 cm in <= 2 s after the drop."""
    log = Simulation(load_config("paper_terminal")).run()
    m = compute_metrics(log, mass_drop_time=MASS_DROP_T)
    assert all(m[f"rmse_{a}"] < 0.05 for a in "xyz"), format_summary({"paper_terminal": m})
    assert m["z_recovery_time"] is not None and m["z_recovery_time"] <= 2.0, m["z_recovery_time"]


def test_gftsm_rbf_keeps_the_claims_under_twice_the_disturbances():
    log = Simulation(load_config(overrides=["disturbance.scale=2"])).run()
    m = compute_metrics(log, mass_drop_time=MASS_DROP_T)
    assert all(m[f"rmse_{a}"] < 0.05 for a in "xyz"), format_summary({"2x": m})
    assert m["z_recovery_time"] is not None and m["z_recovery_time"] <= 2.0, m["z_recovery_time"]


def test_the_z_network_learns_the_lost_weight():
    """The abstract's "the external disturbances ... are estimated": 13 s after the 30 % drop the z
    network's equivalent control u_eq = u + lambda s (delta_1 = 0) is within 20 % of -0.3 g, the
    acceleration the nominal-mass thrust must give up to hold the lighter vehicle."""
    cfg = load_config()
    sim = Simulation(cfg)
    sim.run()
    c = sim.controller
    u_eq = c.u[2] + cfg.controller.position.lam * c.s[2]
    target = -0.3 * 9.81
    assert cfg.controller.position.delta == 0.0
    assert 0.8 < u_eq / target < 1.2, f"z network u_eq = {u_eq:.4g} m/s^2, -0.3 g = {target:.4g} m/s^2"


# --------------------------------------------------------------------------- under a realistic plant
# The three claims re-tested on the paper scenario with the realistic plant's effects
# (docs/robustness.md, configs/sweeps/robustness.yaml): each test names its condition; where a
# claim does not hold, the test says so in its name and pins the measured failure. Wind acts
# only through drag, so the windy conditions turn on body and rotor drag.

DRAG = ["drag.body=true", "drag.rotor=true"]
GUST_8MS = [*DRAG, "wind.gusts[0].time=10", "wind.gusts[0].duration=1", "wind.gusts[0].amplitude=8"]
WIND_3MS = [*DRAG, "wind.speed=3", "wind.turbulence=moderate"]
_realistic: dict[tuple[str, tuple[str, ...]], dict] = {}


def fly(controller: str, *overrides: str) -> dict:
    """Metrics of the paper scenario flown by ``controller`` with ``overrides`` (cached per session),
    with the printed gains: these tests state the paper's claims for the printed controller under a
    realistic plant (docs/robustness.md), so the actuator rule is off (no effect on ideal motors
    without delay; PID and SE(3) do not use it). tests/unit/test_lag_rule.py covers the rule."""
    key = (controller, overrides)
    if key not in _realistic:
        cfg = load_config(overrides=[f"controller.name={controller}", "controller.actuators.rule=false", *overrides])
        log = Simulation(cfg).run()
        _realistic[key] = compute_metrics(log, cfg) | {"status": log["status"]}
    return _realistic[key]


def _rec(m: dict) -> str:
    return (f"rmse_z {m['rmse_z']:.4g} m, z_recovery_time {m['z_recovery_time']!r} s, chattering_index_applied "
            f"{m['chattering_index_applied']:.4g} N/s, saturation {m['saturation_fraction']:.3g}, {m['status']}")


def _recovers(m: dict) -> bool:
    return m["status"] == "completed" and m["z_recovery_time"] is not None and m["z_recovery_time"] <= 2.0


@pytest.mark.parametrize("seed", [0, 3])
def test_gftsm_rbf_recovers_z_within_2s_with_mocap_noise_where_gftsm_does_not(seed):
    """Holds: motion-capture noise (sensors.preset mocap), two noise realizations."""
    rbf, base = fly("gftsm_rbf", "sensors.preset=mocap", f"sim.seed={seed}"), fly("gftsm", "sensors.preset=mocap",
                                                                                 f"sim.seed={seed}")
    assert _recovers(rbf) and rbf["rmse_z"] < 0.02, f"GFTSM-RBF: {_rec(rbf)}"
    assert base["z_recovery_time"] is None, f"GFTSM: {_rec(base)}"


def test_gftsm_rbf_recovers_z_within_2s_through_an_8ms_gust_where_gftsm_does_not():
    """Holds: one 1-cosine gust of 8 m/s peak along +x, 1 s long, at 10 s (body and rotor drag)."""
    rbf, base = fly("gftsm_rbf", *GUST_8MS), fly("gftsm", *GUST_8MS)
    assert _recovers(rbf) and all(rbf[f"rmse_{a}"] < 0.05 for a in "xyz"), f"GFTSM-RBF: {_rec(rbf)}"
    assert base["z_recovery_time"] is None, f"GFTSM: {_rec(base)}"


@pytest.mark.parametrize("tau", [0.004, 0.008, 0.009])
def test_gftsm_rbf_recovers_z_within_2s_with_motor_lag_up_to_9ms_where_gftsm_does_not(tau):
    """Holds for first-order motors with a time constant of at most 9 ms."""
    rbf, base = fly("gftsm_rbf", f"plant.motor_tau={tau}"), fly("gftsm", f"plant.motor_tau={tau}")
    assert _recovers(rbf) and rbf["rmse_z"] < 0.05, f"tau {tau} s, GFTSM-RBF: {_rec(rbf)}"
    assert base["z_recovery_time"] is None, f"tau {tau} s, GFTSM: {_rec(base)}"


@pytest.mark.parametrize("tau", [0.0095, 0.02, 0.05])
def test_gftsm_rbf_breaks_with_a_motor_lag_of_9p5ms_or_more_where_pid_recovers(tau):
    """Does not hold: from a 9.5 ms motor time constant GFTSM-RBF never gets z back into the 2 cm
    band (at 20 and 50 ms it loses the helix by metres, saturating most of the run), while PID
    recovers within 2 s on the same motors."""
    rbf, pid = fly("gftsm_rbf", f"plant.motor_tau={tau}"), fly("pid", f"plant.motor_tau={tau}")
    assert rbf["z_recovery_time"] is None, f"tau {tau} s, GFTSM-RBF: {_rec(rbf)}"
    if tau >= 0.02:
        assert rbf["rmse_z"] > 1.0 and rbf["saturation_fraction"] > 0.5, f"tau {tau} s, GFTSM-RBF: {_rec(rbf)}"
    assert _recovers(pid) and pid["rmse_z"] < 0.03, f"tau {tau} s, PID: {_rec(pid)}"


@pytest.mark.parametrize("tau", [0.004, 0.008])
def test_gftsm_rbf_applied_thrust_chatters_at_most_half_as_much_with_motor_lag_up_to_8ms(tau):
    """Holds, judged on the applied (motor-filtered) thrust, for time constants of at most 8 ms."""
    a = fly("gftsm_rbf", f"plant.motor_tau={tau}")["chattering_index_applied"]
    b = fly("gftsm", f"plant.motor_tau={tau}")["chattering_index_applied"]
    assert a <= 0.5 * b, f"tau {tau} s: applied chattering GFTSM-RBF {a:.4g} N/s, GFTSM {b:.4g} N/s"


def test_with_a_20ms_motor_lag_gftsm_rbf_applied_thrust_chatters_as_much_as_gftsm():
    """Does not hold: with 20 ms motors GFTSM-RBF's applied thrust varies at least 80 % as much as GFTSM's."""
    a = fly("gftsm_rbf", "plant.motor_tau=0.02")["chattering_index_applied"]
    b = fly("gftsm", "plant.motor_tau=0.02")["chattering_index_applied"]
    assert a >= 0.8 * b, f"applied chattering GFTSM-RBF {a:.4g} N/s, GFTSM {b:.4g} N/s"


def test_with_mocap_noise_gftsm_rbf_applied_thrust_chatters_more_than_half_as_much_as_gftsm():
    """Does not hold with motion-capture noise on ideal motors: the ratio is above one half
    (the noise, amplified by both controllers' gains, dominates the thrust's variation)."""
    a = fly("gftsm_rbf", "sensors.preset=mocap", "sim.seed=0")["chattering_index_applied"]
    b = fly("gftsm", "sensors.preset=mocap", "sim.seed=0")["chattering_index_applied"]
    assert 0.5 * b < a < b, f"applied chattering GFTSM-RBF {a:.4g} N/s, GFTSM {b:.4g} N/s"


@pytest.mark.parametrize("tau", [0.0, 0.004])
def test_gftsm_rbf_applied_thrust_chatters_over_10x_more_than_pid_with_ideal_or_4ms_motors(tau):
    """The claim is relative to GFTSM: against a PID cascade (no switching term) GFTSM-RBF's applied
    thrust varies more than ten times as much."""
    a = fly("gftsm_rbf", f"plant.motor_tau={tau}")["chattering_index_applied"]
    p = fly("pid", f"plant.motor_tau={tau}")["chattering_index_applied"]
    assert a > 10 * p, f"tau {tau} s: applied chattering GFTSM-RBF {a:.4g} N/s, PID {p:.4g} N/s"


@pytest.mark.parametrize(("mass", "inertia"), [(0.7, 0.7), (1.3, 1.3), (0.7, 1.3), (1.0, 1.3)])
def test_gftsm_rbf_tracks_within_5cm_and_recovers_z_within_2s_with_nominal_mass_and_inertia_off_by_30pct(
        mass, inertia):
    """Holds (parametric uncertainty): the controller's nominal mass and inertia scaled by
    (mass, inertia) against the plant's."""
    m = fly("gftsm_rbf", f"controller.nominal.mass_scale={mass}", f"controller.nominal.inertia_scale={inertia}")
    assert _recovers(m) and all(m[f"rmse_{a}"] < 0.05 for a in "xyz"), f"x{mass} mass, x{inertia} inertia: {_rec(m)}"


@pytest.mark.parametrize("mass", [1.0, 1.3])
def test_a_30pct_low_nominal_inertia_costs_gftsm_rbf_its_2s_z_recovery(mass):
    """Does not hold when the controller underestimates the inertia by 30 % (with the true or a 30 %
    high nominal mass): z takes more than 2 s to get back into the band."""
    m = fly("gftsm_rbf", f"controller.nominal.mass_scale={mass}", "controller.nominal.inertia_scale=0.7")
    assert m["z_recovery_time"] is None or m["z_recovery_time"] > 2.0, f"x{mass} mass, x0.7 inertia: {_rec(m)}"


def test_with_a_30pct_low_nominal_mass_gftsm_also_recovers_z_within_2s():
    """The claim's "where GFTSM does not" fails when the nominal mass and inertia are 30 % low:
    the baseline, commanding less thrust, recovers too."""
    ov = ("controller.nominal.mass_scale=0.7", "controller.nominal.inertia_scale=0.7")
    rbf, base = fly("gftsm_rbf", *ov), fly("gftsm", *ov)
    assert _recovers(rbf) and _recovers(base), f"GFTSM-RBF: {_rec(rbf)}; GFTSM: {_rec(base)}"


def test_gftsm_rbf_loses_z_recovery_in_3ms_wind_with_moderate_turbulence_where_pid_keeps_it():
    """Does not hold (sustained disturbance): in a 3 m/s wind with moderate Dryden turbulence
    GFTSM-RBF saturates its motors in over a quarter of the samples and never gets z back
    into the band; PID recovers within 2 s."""
    rbf, pid = fly("gftsm_rbf", *WIND_3MS), fly("pid", *WIND_3MS)
    assert rbf["z_recovery_time"] is None and rbf["saturation_fraction"] > 0.25, f"GFTSM-RBF: {_rec(rbf)}"
    assert _recovers(pid), f"PID: {_rec(pid)}"


def test_gftsm_rbf_recovers_z_within_2s_with_a_5ms_delay_but_not_with_2ms():
    """Partly: with a 5-tick (5 ms) measurement-to-actuation delay the claim holds, with 2 ticks
    the cascade limit-cycles (motors saturated most of the run) and z recovers only after 10 s."""
    five, two = fly("gftsm_rbf", "sensors.delay_ticks=5"), fly("gftsm_rbf", "sensors.delay_ticks=2")
    assert _recovers(five), f"5 ticks: {_rec(five)}"
    assert not _recovers(two) and two["saturation_fraction"] > 0.5, f"2 ticks: {_rec(two)}"


def test_gftsm_rbf_loses_z_tracking_with_onboard_estimator_noise_where_pid_stays_within_3cm():
    """Does not hold with an onboard estimator's noise (sensors.preset onboard): GFTSM-RBF's z RMSE
    is over 10 times PID's, which stays below 3 cm."""
    rbf, pid = fly("gftsm_rbf", "sensors.preset=onboard"), fly("pid", "sensors.preset=onboard")
    assert rbf["rmse_z"] > 10 * pid["rmse_z"] and pid["rmse_z"] < 0.03, f"GFTSM-RBF: {_rec(rbf)}; PID: {_rec(pid)}"
