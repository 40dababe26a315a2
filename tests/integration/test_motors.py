"""Motor dynamics: MuJoCo's first-order actuator lag (dyntype filter / filterexact), from an MJCF
or from ``plant.motor_tau``, checked through MuJoCo itself (MjData.actuator_force)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from quad_mj.analysis.metrics import compute_metrics
from quad_mj.config import load_config
from quad_mj.errors import ConfigError, ModelError
from quad_mj.paths import resolve_model
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model

TAU = 0.02  # s
PAPER = resolve_model("paper_quad")


def _mjcf_with(tmp_path: Path, attrs: str) -> Path:
    """The paper's quadrotor with ``attrs`` added to every rotor actuator (a copy in tmp_path)."""
    folder = tmp_path / "quad"
    shutil.copytree(PAPER.parent, folder)
    xml = folder / "quad.xml"
    text = xml.read_text()
    assert text.count('<general name="rotor') == 4
    xml.write_text(text.replace('<general name="rotor', f'<general {attrs} name="rotor'))
    return folder / "scene.xml"


def _step_response(m: mujoco.MjModel, u: float, n: int) -> np.ndarray:
    """(n + 1, nu) actuator_force after k = 0..n Euler steps from rest with ctrl = u from t = 0."""
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    d = mujoco.MjData(m)
    d.ctrl[:] = u
    out = np.empty((n + 1, m.nu))
    for k in range(n + 1):
        mujoco.mj_forward(m, d)
        out[k] = d.actuator_force
        mujoco.mj_step(m, d)
    return out


@pytest.mark.parametrize("source", ["mjcf", "config"])
@pytest.mark.parametrize("dyntype", ["filterexact", "filter"])
def test_thrust_step_response_is_mujocos_first_order_lag(tmp_path, source, dyntype):
    if source == "mjcf":
        m = load_model(_mjcf_with(tmp_path, f'dyntype="{dyntype}" dynprm="{TAU}"'))
    else:
        m = load_model(PAPER, TAU, dyntype)
    assert m.na == 4
    dt, u, n = m.opt.timestep, 2.0, 200  # 10 time constants
    force = _step_response(m, u, n)
    k = np.arange(n + 1)[:, None]
    # filterexact: the exact solution at t = k dt; filter: explicit Euler of act' = (u - act) / tau
    expect = 1 - np.exp(-k * dt / TAU) if dyntype == "filterexact" else 1 - (1 - dt / TAU) ** k
    np.testing.assert_allclose(force / u, np.broadcast_to(expect, force.shape), rtol=0, atol=1e-6)
    if dyntype == "filter":  # and it is not the exponential: the two differ by more than the tolerance
        assert np.max(np.abs(expect - (1 - np.exp(-k * dt / TAU)))) > 1e-3


def test_ideal_actuators_have_no_activation_and_report_zero_tau():
    m = load_model(PAPER)
    af = airframe_from_model(m, str(PAPER))
    assert m.na == 0
    np.testing.assert_array_equal(af.motor_tau, np.zeros(4))
    assert all(r.dyntype == "none" and r.act_adr == -1 for r in af.rotors)


@pytest.mark.parametrize("dyntype", ["filterexact", "filter"])
def test_the_airframe_reports_the_time_constant_of_each_actuator(tmp_path, dyntype):
    path = _mjcf_with(tmp_path, f'dyntype="{dyntype}" dynprm="{TAU}"')
    af = airframe_from_model(load_model(path), str(path))
    np.testing.assert_array_equal(af.motor_tau, np.full(4, TAU))
    assert {r.dyntype for r in af.rotors} == {dyntype}
    cfg = load_config(None, [("plant.motor_tau", 0.05), ("plant.motor_dyntype", dyntype)])
    sim = Simulation(cfg)
    np.testing.assert_array_equal(sim.airframe.motor_tau, np.full(4, 0.05))
    assert sim.model.na == 4  # one activation per motor, from the config key on an ideal airframe


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> SimpleNamespace:
    """``quad-mj ARGS`` through the CLI's main in this process: its exit code and output."""
    from quad_mj.apps.cli import main

    rc = main(list(args))
    out, err = capsys.readouterr()
    return SimpleNamespace(returncode=rc, stdout=out, stderr=err)


@pytest.mark.slow
def test_inspect_prints_the_time_constants(tmp_path, capsys):
    path = _mjcf_with(tmp_path, f'dyntype="filterexact" dynprm="{TAU}"')
    r = _cli(capsys, "inspect", str(path))
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("motor tau"))
    assert line.count("0.02") == 4 and "filterexact" in line
    r = _cli(capsys, "inspect", "paper_quad", "--motor-tau", "0.035", "--motor-dyntype", "filter")
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("motor tau"))
    assert line.count("0.035") == 4 and "filter" in line
    r = _cli(capsys, "inspect", "paper_quad")
    assert "motor tau  0 s: ideal" in r.stdout
    r = _cli(capsys, "inspect", "paper_quad", "--motor-tau", "-1")
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "--motor-tau" in r.stderr


@pytest.mark.parametrize(("overrides", "needle"), [
    ([("plant.motor_tau", -0.01)], "plant.motor_tau: must be a time constant in [0, 10] s"),
    ([("plant.motor_tau", float("nan"))], "plant.motor_tau"),
    ([("plant.motor_tau", float("inf"))], "plant.motor_tau"),
    ([("plant.motor_tau", 5e-4), ("plant.motor_dyntype", "filter")], "plant.motor_tau: 0.0005 s is below"),
    ([("plant.motor_dyntype", "integrator")], "plant.motor_dyntype"),
])
def test_bad_config_values_are_refused_naming_the_key(overrides, needle):
    with pytest.raises(ConfigError) as e:
        load_config(None, overrides)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_filter_at_the_timestep_and_filterexact_below_it_are_accepted():
    load_config(None, [("plant.motor_tau", 1e-3), ("plant.motor_dyntype", "filter")])
    assert Simulation(load_config(None, [("plant.motor_tau", 1e-4)])).model.na == 4


def test_a_bad_key_on_the_command_line_exits_2_with_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # a run that wrongly went ahead writes there
    r = _cli(capsys, "run", "--quiet", "--set", "plant.motor_tau=-1")
    assert r.returncode == 2 and "plant.motor_tau" in r.stderr and r.stderr.strip().count("\n") == 0
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(("attrs", "needle"), [
    ('dyntype="filterexact" dynprm="0"', "dynprm[0] (the motor time constant) must be in (0, 10] s"),
    ('dyntype="filter" dynprm="-0.02"', "dynprm[0] (the motor time constant) must be in (0, 10] s"),
    ('dyntype="filter" dynprm="0.0005"', "below the timestep"),
    ('dyntype="integrator"', "dynamics other than dyntype filter / filterexact"),
])
def test_bad_mjcf_motor_dynamics_are_refused_naming_the_actuator(tmp_path, attrs, needle):
    path = _mjcf_with(tmp_path, attrs)
    with pytest.raises(ModelError) as e:
        airframe_from_model(load_model(path), str(path))
    assert needle in str(e.value) and "actuator 'rotor1'" in str(e.value) and "\n" not in str(e.value)


def test_the_log_keeps_commanded_and_applied_thrust_through_mujocos_lag():
    """thrust_applied is MjData.actuator_force at each tick: the force of the step that just ended,
    act_k = e act_{k-1} + (1 - e) u_{k-1} (e = exp(-dt/tau)); tau = 0: the previous command."""
    for tau in (0.0, TAU):
        log = Simulation(load_config(None, [("plant.motor_tau", tau), ("sim.duration", 2.0)])).run()
        u, a = log["thrust"], log["thrust_applied"]
        assert log["status"] == "completed" and a.shape == u.shape and u.shape[0] >= 1999 and u.shape[1] == 4
        np.testing.assert_allclose(a[0], np.full(4, 1.14777), atol=1e-12)  # the start: hover (reset's mj_forward)
        if tau == 0:
            np.testing.assert_array_equal(a[1:], u[:-1])
        else:
            np.testing.assert_allclose(a[1], np.full(4, 1.14777), atol=1e-12)  # motors start spun up at hover
            e = math.exp(-1e-3 / tau)
            np.testing.assert_allclose(a[2:], e * a[1:-1] + (1 - e) * u[:-2], rtol=0, atol=1e-12)
            assert np.max(np.abs(a[1:] - u[:-1])) > 0.1  # the lag is visible


def test_a_paper_flight_with_a_20_ms_motor_completes_and_the_metrics_name_their_signal():
    # the printed gains (actuator rule off): their chattering command is what the lag visibly smooths
    log = Simulation(load_config(None, [("plant.motor_tau", TAU), ("controller.actuators.rule", False)])).run()
    assert log["status"] == "completed"
    m = compute_metrics(log)
    assert m["chattering_index_applied"] is not None and m["chattering_index"] is not None
    assert m["chattering_index_applied"] < m["chattering_index"]  # the lag smooths what it applies
    assert np.all(np.isfinite(log["pos"])) and np.all(np.isfinite(log["thrust_applied"]))
    # (it completes, but the printed gains do not track through a 20 ms lag: tests/unit/test_lag_rule.py has the rule)


def test_batched_runs_get_the_same_motors_as_solo_runs():
    cfgs = [load_config(None, [("plant.motor_tau", TAU), ("sim.duration", 3.0), ("disturbance.scale", s)])
            for s in (0.5, 1.0)]
    batch = BatchSimulation(cfgs)
    assert batch.model.na == 8
    for cfg, lg in zip(cfgs, batch.run(), strict=True):
        solo = Simulation(cfg).run()
        for k in ("pos", "thrust", "thrust_applied"):
            np.testing.assert_array_equal(lg[k], solo[k])
    with pytest.raises(ConfigError, match="plant.motor_tau"):
        BatchSimulation([cfgs[0], load_config(None, [("sim.duration", 3.0)])])


def test_results_keep_thrust_applied_in_npz_and_csv(tmp_path):
    from quad_mj.analysis.results import csv_columns, load_log, save_log

    log = Simulation(load_config(None, [("plant.motor_tau", TAU), ("sim.duration", 0.5)])).run()
    cols = csv_columns(log)
    assert "thrust_rotor1" in cols and "thrust_applied_rotor1" in cols
    save_log(log, tmp_path, csv=True)
    for f in ("log.npz", "log.csv"):
        back = load_log(tmp_path / f)
        np.testing.assert_allclose(back["thrust_applied"], log["thrust_applied"], rtol=1e-12)
        np.testing.assert_allclose(back["thrust"], log["thrust"], rtol=1e-12)
