"""The actuator rule (quad_mj.controllers.lag) and the robust option set of GFTSM-RBF, as specification.

docs/airframes.md ("The actuator rule") derives the rule; docs/robustness.md ("GFTSM-RBF for real
plants") documents the options.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from quad_mj.config import ControllerCfg, load_config
from quad_mj.controllers.cascade import ALPHA, BETA, DELTA, ETADT, LAM, LZ
from quad_mj.controllers.gftsm_rbf import GFTSMRBF, ROBUST_OPTIONS, GFTSMRBFRobust, robust_cfg
from quad_mj.controllers.lag import ActuatorsCfg, crossover, lag_plan, scaled_gains
from quad_mj.controllers.rbf import RBFCfg, RBFNetwork
from quad_mj.paths import resolve_model
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "x12_30ms.xml"


def _airframe(path: str | Path, tau: float = 0.0):
    p = resolve_model(str(path), "model")
    return airframe_from_model(load_model(p, tau), str(p))


def test_the_rule_changes_nothing_for_ideal_motors_without_delay():
    c = ControllerCfg()
    plan = lag_plan(0.0, 0.0, c.position, c.attitude, c.actuators)
    assert not plan.active
    assert plan.attitude.k == plan.xy.k == plan.z.k == 1.0
    assert scaled_gains(c.attitude, plan.attitude) is c.attitude
    assert scaled_gains(c.position, plan.z) is c.position
    ctrl = GFTSMRBF(_airframe("paper_quad"), c, 0.001)
    paper = [c.position] * 3 + [c.attitude] * 3
    for i, g in enumerate(paper):  # the workspace holds the paper's gains exactly (==, not approx)
        assert ctrl.CP[i, ALPHA] == g.alpha and ctrl.CP[i, BETA] == g.beta and ctrl.CP[i, LAM] == g.lam
        assert ctrl.CP[i, DELTA] == g.delta and ctrl.CP[i, ETADT] == g.eta * 0.001 and ctrl.CP[i, LZ] == 0.0
    assert ctrl.max_tilt_deg == 35.0


def test_the_rule_reads_the_mjcf_filter_actuators_and_plant_motor_tau():
    af = _airframe(FIXTURE)
    assert np.allclose(af.motor_tau, 0.03)
    ctrl = GFTSMRBF(af, ControllerCfg(), 0.001)
    assert ctrl.lag_plan.tau == pytest.approx(0.03) and ctrl.lag_plan.attitude.k < 1.0
    ctrl2 = GFTSMRBF(_airframe("paper_quad", 0.03), ControllerCfg(), 0.001)
    assert ctrl2.lag_plan.attitude.k == pytest.approx(ctrl.lag_plan.attitude.k)


@pytest.mark.parametrize("tau, delay", [(0.03, 0.0), (0.05, 0.0), (0.0, 0.005), (0.02, 0.003)])
def test_the_scaled_attitude_loop_keeps_the_phase_margin_against_the_lag(tau, delay):
    c = ControllerCfg()
    plan = lag_plan(tau, delay, c.position, c.attitude, c.actuators)
    a = plan.attitude
    g = scaled_gains(c.attitude, a)
    # the loop at the origin, layers included: slopes 2 alpha and 2 lambda (their width is chosen so)
    a_eff = g.alpha + g.beta * g.linear_zone ** (g.qr - 1)
    l_eff = g.lam + g.delta * g.boundary_layer ** (g.qr - 1)
    assert a_eff == pytest.approx(2 * g.alpha) and l_eff == pytest.approx(2 * g.lam)
    wc = crossover(l_eff, l_eff * a_eff)
    assert wc == pytest.approx(a.w_used, rel=1e-9)
    pm = math.degrees(math.atan(wc / a_eff) - math.atan(wc * tau) - wc * delay)
    assert pm >= c.actuators.phase_margin_deg - 1e-6
    if a.k < 1.0:  # slowed: exactly as far as the margin needs
        assert pm == pytest.approx(c.actuators.phase_margin_deg, abs=1e-6)
    assert plan.xy.k == a.k  # x, y keep the paper's separation below attitude


def test_more_lag_means_a_slower_attitude_loop_and_compensation_buys_bandwidth_back():
    c = ControllerCfg()
    ks = [lag_plan(t, 0.0, c.position, c.attitude, c.actuators).attitude.k for t in (0.01, 0.02, 0.04, 0.08)]
    assert all(a > b for a, b in zip(ks, ks[1:]))
    comp = ActuatorsCfg(lag_compensation=True)
    assert lag_plan(0.04, 0.0, c.position, c.attitude, comp).attitude.k > ks[2]


def test_rule_off_keeps_the_printed_gains_under_a_lag():
    c = ControllerCfg(actuators=ActuatorsCfg(rule=False))
    ctrl = GFTSMRBF(_airframe(FIXTURE), c, 0.001)
    assert ctrl.CP[3, LAM] == 20.0 and ctrl.CP[3, ALPHA] == 8.2


def test_the_unseen_30ms_quad_tracks_with_the_default_config():
    """The issue's target: 1.2 kg X quad, MuJoCo filter motors of 30 ms, default config, GFTSM-RBF
    (10 s: the drop at 7 s and its 2 s recovery fit; the full 20 s run is in docs/airframes.md)."""
    from quad_mj.api import run

    r = run(model=str(FIXTURE), overrides=["sim.duration=10"])
    m = r.metrics
    assert r.completed
    assert max(m["rmse_x"], m["rmse_y"], m["rmse_z"]) < 0.05
    assert m["z_recovery_time"] is not None and m["z_recovery_time"] <= 2.0
    off = run(model=str(FIXTURE), overrides=["sim.duration=10", "controller.actuators.rule=false"]).metrics
    assert off["saturation_fraction"] > 0.5 > m["saturation_fraction"]  # without the rule: saturated


# ---- the robust options, each alone -------------------------------------------------------


def test_e_modification_and_leakage_bound_the_weights_under_persistent_excitation():
    """A constant surface value (persistent excitation of one unit): without leakage or projection
    W grows without bound; with sigma- or e-modification it settles at a finite value."""
    def final_norm(**kw) -> float:
        net = RBFNetwork(RBFCfg(w_max=0.0, **kw), 1)
        for _ in range(20000):
            net.step(0, 0.5, 0.0, 0.01)
        return float(np.linalg.norm(net.W))

    free = final_norm()
    assert free > 50.0
    for kw in ({"leakage": 0.5}, {"e_modification": 1.0}):
        a = final_norm(**kw)
        assert a < 2.0, kw


def test_a_boundary_layer_makes_the_switching_term_linear_near_the_surface():
    """delta sig(s)^{q/r} has unbounded slope at 0; with boundary_layer phi its slope at 0 is
    delta phi^{q/r-1}: the command for a tiny s is proportional to s."""
    from quad_mj.controllers.cascade import _channel, oS, oU

    af = _airframe("paper_quad")

    def u_of_s(cfg: ControllerCfg, s: float) -> float:
        """The roll channel's command at e = 0, e' = s (so the surface is s), fresh weights (0)."""
        ctrl = GFTSMRBF(af, cfg, 0.001)
        return float(_channel(ctrl.ws, 0, ctrl.n_centres, 3, 0.0, s, 0.0, 0.0, 0.0, oS, oU))

    c0 = ControllerCfg()
    c1 = ControllerCfg(attitude=dataclasses.replace(c0.attitude, boundary_layer=0.05))
    r0 = u_of_s(c0, 1e-6) / u_of_s(c0, 1e-4)
    r1 = u_of_s(c1, 1e-6) / u_of_s(c1, 1e-4)
    assert r1 == pytest.approx(0.01, rel=1e-3)  # linear inside the layer
    assert r0 > 0.05  # the printed term: 100x less s gives only ~12x less command


def test_the_derivative_filter_smooths_a_noisy_rate():
    """White noise on the measured body rates: the attitude torque varies less with the filter."""
    af = _airframe("paper_quad")
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 0.05, 2000)

    def spread(cfg: ControllerCfg) -> float:
        ctrl = GFTSMRBF(af, cfg, 0.001)
        ctrl.reset()
        st, ref = np.zeros(20), np.zeros(12)
        from quad_mj.types import S_DROLL
        tx = []
        for n in noise:
            st[S_DROLL] = n
            ctrl.tick(st, ref)
            tx.append(ctrl.tx)
        return float(np.std(np.diff(tx)))

    c0 = ControllerCfg()
    c1 = ControllerCfg(attitude=dataclasses.replace(c0.attitude, derivative_filter=50.0))
    assert spread(c1) < 0.5 * spread(c0)


def test_lag_compensation_tightens_tracking_on_slow_motors():
    from quad_mj.api import run

    base = ["sim.duration=6", "plant.motor_tau=0.05"]
    off = run(overrides=base).metrics
    on = run(overrides=base + ["controller.actuators.lag_compensation=true"]).metrics
    assert on["rmse_x"] < off["rmse_x"] and on["rmse_y"] < off["rmse_y"]


def test_configs_robust_yaml_loads_and_is_the_robust_controller():
    cfg = load_config("robust")
    c = cfg.controller
    assert c.name == "gftsm_rbf"
    want = robust_cfg(load_config().controller)
    for key in ROBUST_OPTIONS:
        group, name = key.split(".")
        assert getattr(getattr(c, group), name) == getattr(getattr(want, group), name), key
    paper = load_config().controller  # the paper configs keep every option off
    assert paper.attitude.boundary_layer == 0 and paper.rbf.e_modification == 0 and paper.rbf.leakage == 0
    assert paper.attitude.derivative_filter == 0 and not paper.actuators.lag_compensation
    assert paper.limits.hold_collective == "auto" and paper.limits.authority_tilt
    from quad_mj.api import _controller_names
    from quad_mj.controllers.base import get_controller

    assert get_controller("gftsm_rbf_robust") is GFTSMRBFRobust  # quad-mj compare --controllers takes it
    assert _controller_names("gftsm_rbf,gftsm_rbf_robust") == ["gftsm_rbf", "gftsm_rbf_robust"]
    ctrl = GFTSMRBFRobust(_airframe("paper_quad"), load_config().controller, 0.001)
    for key, value in ROBUST_OPTIONS.items():
        group, name = key.split(".")
        assert getattr(getattr(ctrl.cfg, group), name) == value, key


def test_the_robust_set_holds_the_collective_in_the_mixer_it_flies():
    """The mixer follows the controller's own limits: gftsm_rbf_robust holds the collective on the
    paper's quad (mid-range lift 1.09 weights: 'auto' leaves it free), the printed controller does not."""
    from quad_mj.sim.simulation import Simulation

    def hold(name: str) -> bool:
        return Simulation(load_config(None, ["sim.duration=0.01", f"controller.name={name}"])).mixer.hold

    assert hold("gftsm_rbf_robust") and not hold("gftsm_rbf")
    assert Simulation(load_config("robust", ["sim.duration=0.01"])).mixer.hold  # configs/robust.yaml likewise


def test_the_robust_set_keeps_its_tilt_limit_under_a_mis_estimated_model():
    """A nominal model 25 % light and 27 % over-inertial (a draw of the realistic Monte Carlo) makes the
    authority rule lower the printed controller's tilt limit below 20 deg, too little to hold the drag
    of a 5 m/s wind; the robust set keeps max_tilt_deg."""
    af = _airframe("paper_quad").nominal(0.75, 1.27)
    c = load_config().controller
    assert GFTSMRBF(af, c, 0.001).max_tilt_deg < 20.0
    assert GFTSMRBFRobust(af, c, 0.001).max_tilt_deg == c.limits.max_tilt_deg == 35.0


@pytest.mark.parametrize("key, value, msg", [
    ("controller.attitude.boundary_layer", "-1", "controller.attitude.boundary_layer: must be in [0, 1000]"),
    ("controller.position.derivative_filter", "-5", "controller.position.derivative_filter: must be in [0, 1e+06]"),
    ("controller.rbf.e_modification", "-1", "controller.rbf.e_modification: must be in [0, 1e+06]"),
    ("controller.actuators.phase_margin_deg", "5", "controller.actuators.phase_margin_deg: must be in [10, 80]"),
    ("controller.actuators.delay", "-0.1", "controller.actuators.delay: must be null"),
    ("controller.actuators.lead_ratio", "1.5", "controller.actuators.lead_ratio: must be in [0.01, 1)"),
])
def test_bad_robust_keys_are_one_line_errors(key, value, msg):
    from quad_mj.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        load_config(None, [f"{key}={value}"])
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_inspect_reports_the_motor_time_constant_the_rule_and_its_check(capsys):
    from quad_mj.apps.cli import main
    from quad_mj.vehicle.flyability import TAU_FAIL, TAU_OK, judge

    assert main(["inspect", str(FIXTURE)]) == 0
    out = capsys.readouterr().out
    assert "actuator rule: motor tau 30.0 ms: attitude crossover 14.9 rad/s (gains x 0.347" in out
    assert "[ok  ] motor time constant 30 ms" in out
    assert main(["inspect", "paper_quad"]) == 0
    assert "actuator rule: ideal motors: the paper's gains (attitude crossover 21.4 rad/s" in capsys.readouterr().out
    levels = {t: {c.label.split(" ")[0]: c.level for c in judge(_airframe("paper_quad", t)).checks}["motor"]
              for t in (0.0, TAU_OK, 0.06, TAU_FAIL + 0.01)}
    assert levels == {0.0: "ok", TAU_OK: "ok", 0.06: "warn", TAU_FAIL + 0.01: "fail"}
