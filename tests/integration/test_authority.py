"""Airframes from the wild: the authority-aware cascade, and the truth before the flight.

* a rank-deficient allocation names its dependent rows and, for the wrong-spin case (the
  Skydio X2 as Menagerie shipped it before PR #220), the rotors and the gear signs;
* ``quad-mj run`` stops before simulating an airframe ``inspect`` judges unable to fly
  (Menagerie's Crazyflie 2 with 1e-5 N m moment actuators), unless ``--force``;
* ``inspect`` prints the model's ``<option>`` values quad-mj overrides and keeps;
* the cascade's tilt limit follows the airframe's roll/pitch authority and leaves the
  ample-authority airframes at the configured limit;
* the bundled X2 flies the paper's scenario with the default config.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import paper_quad_variant

from quad_mj.analysis.metrics import compute_metrics
from quad_mj.apps.cli import main
from quad_mj.config import load_config
from quad_mj.controllers.cascade import authority_tilt_limit, surface_decel
from quad_mj.errors import ConfigError, ModelError
from quad_mj.paths import bundled_models, models_dir
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.flyability import judge
from quad_mj.vehicle.mixer import HOLD_LIFT, Mixer, holds_collective
from quad_mj.vehicle.mjcf import load_model

MODELS = bundled_models()


def _x2_prefix(tmp_path):
    """The bundled X2 with Menagerie's pre-fix gears: rotors 1 and 4 (both at y < 0) share a spin."""
    text = (models_dir() / "x2" / "x2.xml").read_text()
    text = text.replace('site="thrust3" gear="0 0 1 0 0 -0.0201"', 'site="thrust3" gear="0 0 1 0 0 0.0201"')
    text = text.replace('site="thrust4" gear="0 0 1 0 0 0.0201"', 'site="thrust4" gear="0 0 1 0 0 -0.0201"')
    p = tmp_path / "x2_prefix.xml"
    p.write_text(text)
    return p


MENAGERIE_CF2 = """<mujoco model="cf2_menagerie_limits">
  <option timestep="0.004" density="1.225" viscosity="1.8e-5"/>
  <worldbody>
    <body name="cf2" pos="0 0 0.1">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.027" diaginertia="2.3951e-5 2.3951e-5 3.2347e-5"/>
      <geom type="box" size="0.04 0.04 0.01" mass="0" contype="0" conaffinity="0"/>
      <site name="actuation"/>
    </body>
  </worldbody>
  <actuator>
    <motor class="main" name="body_thrust" ctrlrange="0 0.35" gear="0 0 1 0 0 0" site="actuation"/>
    <motor name="x_moment" ctrlrange="-1 1" gear="0 0 0 -0.00001 0 0" site="actuation"/>
    <motor name="y_moment" ctrlrange="-1 1" gear="0 0 0 0 -0.00001 0" site="actuation"/>
    <motor name="z_moment" ctrlrange="-1 1" gear="0 0 0 0 0 -0.00001" site="actuation"/>
  </actuator>
</mujoco>
""".replace(' class="main"', "")


# ------------------------------------------------------------------ rank deficiency, named
def test_wrong_spin_x2_is_refused_naming_the_rotors_and_the_fix(tmp_path):
    p = _x2_prefix(tmp_path)
    with pytest.raises(ModelError) as e:
        airframe_from_model(load_model(p), str(p))
    msg = str(e.value)
    assert msg.startswith(f"{p}: actuators: allocation matrix is rank-deficient (rank 3 < 4): ")
    assert "the yaw row = 0.1117 x roll" in msg  # 0.0201 / 0.18
    assert "rotors thrust1, thrust4 spin the same way (ccw) on the same side of the frame (y < 0)" in msg
    assert "gear[5] = -0.0201 for thrust1, thrust3 and +0.0201 for thrust2, thrust4" in msg
    assert "\n" not in msg


def test_the_suggested_gears_give_a_full_rank_allocation(tmp_path):
    """Applying the message's fix to the pre-fix file gives the bundled X2's allocation."""
    p = _x2_prefix(tmp_path)
    with pytest.raises(ModelError) as e:
        airframe_from_model(load_model(p), str(p))
    m = re.search(r"gear\[5\] = (-[\d.]+) for (.+) and \+([\d.]+) for (.+)$", str(e.value))
    text = p.read_text()
    for sign, names in ((m.group(1), m.group(2)), (m.group(3), m.group(4))):
        for n in names.split(", "):
            text = re.sub(rf'(site="{n}" gear="0 0 1 0 0 )[-\d.]+"', rf'\g<1>{sign}"', text)
    p.write_text(text)
    fixed = airframe_from_model(load_model(p), str(p))
    bundled = airframe_from_model(load_model(MODELS["x2"]), str(MODELS["x2"]))
    np.testing.assert_allclose(fixed.alloc, bundled.alloc, atol=1e-15)


def test_any_dependence_names_its_rows(write_mjcf):
    """Every rotor spinning the same way: yaw follows thrust."""
    from conftest import quad_mjcf

    p = write_mjcf(quad_mjcf(yaw_gear=[-0.03826] * 4), "same_spin.xml")
    with pytest.raises(ModelError, match=re.escape(f"{p}: actuators: allocation matrix is rank-deficient (rank 3 < 4): "
                                                   "the yaw row = -0.03826 x thrust, so the actuators")):
        airframe_from_model(load_model(p), str(p))


# ------------------------------------------------------------------ the verdict before the flight
def test_menagerie_crazyflie_is_judged_unable(write_mjcf):
    p = write_mjcf(MENAGERIE_CF2, "cf2_menagerie.xml")
    v = judge(airframe_from_model(load_model(p), str(p)))
    assert v.level == "unable"
    assert "roll/pitch authority 0.418 rad/s^2" in v.summary()
    assert "yaw authority 0.309 rad/s^2" in v.summary()
    assert "thrust-to-weight 1.32" in v.summary()


def test_run_refuses_an_unable_airframe_before_flying(write_mjcf, tmp_path, capsys):
    p = write_mjcf(MENAGERIE_CF2, "cf2_menagerie.xml")
    out = tmp_path / "out"
    rc = main(["run", "--model", str(p), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith(f"quad-mj: error: {p}: unable to fly the default scenario (")
    assert "roll/pitch authority 0.418 rad/s^2" in err and "--force" in err and "\n" not in err
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


@pytest.mark.parametrize("how", [["--force"], ["--set", "model.force=true"]])
def test_force_flies_it_anyway(write_mjcf, tmp_path, how):
    p = write_mjcf(MENAGERIE_CF2, "cf2_menagerie.xml")
    out = tmp_path / "out"
    rc = main(["run", "--model", str(p), "--out", str(out), "--quiet", "--set", "sim.duration=0.2", *how])
    assert rc in (0, 1)  # 0.2 s: too short to judge it lost (verdict.hold = 1 s)
    assert (out / "log.npz").is_file()


def test_the_forced_crazyflie_is_lost_and_run_exits_1(write_mjcf, tmp_path, capsys):
    p = write_mjcf(MENAGERIE_CF2, "cf2_menagerie.xml")
    rc = main(["run", "--model", str(p), "--out", str(tmp_path / "o"), "--quiet", "--force", "--set", "sim.duration=3"])
    status = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("status: ")]
    assert rc == 1 and status[0].startswith("status: lost at t = "), status


def test_inspect_exits_1_when_its_verdict_is_unable_to_fly(write_mjcf, capsys):
    p = write_mjcf(MENAGERIE_CF2, "cf2_menagerie.xml")
    assert main(["inspect", str(p)]) == 1
    assert "verdict: unable to fly the default scenario" in capsys.readouterr().out


def test_run_does_not_refuse_the_bundled_airframes():
    for name, path in MODELS.items():
        assert judge(airframe_from_model(load_model(path), str(path))).level != "unable", name


def test_inspect_prints_the_options_it_overrides_and_keeps(capsys):
    assert main(["inspect", "x2"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"timestep +0\.001 s +-> replaced by 1 / sim\.physics_hz", out)
    assert re.search(r"integrator euler +-> replaced by sim\.integrator", out)
    assert "gravity    0 0 -9.81 m/s^2 (kept)" in out
    assert "density    1.225 kg/m^3, viscosity 1.8e-05 Pa s (kept: MuJoCo's fluid drag acts on this vehicle)" in out
    assert "wind       0 0 0 m/s (kept)" in out
    assert "tilt limit the cascade will use: 32.2 deg" in out
    assert "mixer: holds the collective (mid-range lift 2 >= 1.5 weights)" in out
    assert "verdict: can fly the default scenario" in out


def test_inspect_of_the_wrong_spin_model_exits_2_with_the_rotors(tmp_path, capsys):
    p = _x2_prefix(tmp_path)
    assert main(["inspect", str(p)]) == 2
    err = capsys.readouterr().err
    assert "rotors thrust1, thrust4 spin the same way" in err


# ------------------------------------------------------------------ the authority and the tilt rule
def test_x2_authority_from_its_allocation_and_limits():
    af = airframe_from_model(load_model(MODELS["x2"]), str(MODELS["x2"]))
    au = af.authority()
    hover = 1.325 * 9.81 / 4
    assert au.headroom_down == pytest.approx(hover) and au.headroom_up == pytest.approx(13 - hover)
    # roll: the two rotors of each side move by their hover share: 4 x 0.18 x hover
    assert au.torque[0] == pytest.approx(4 * 0.18 * hover)
    assert au.torque[1] == pytest.approx(4 * 0.14 * hover)
    assert au.accel[0] == pytest.approx(au.torque[0] / af.inertia[0, 0])
    assert au.midrange_lift == pytest.approx(4 * 6.5 / af.weight)
    assert au.thrust_to_weight == pytest.approx(52 / af.weight)


def test_surface_decel_is_the_acceleration_along_the_surface():
    """On s = 0, e' = -c(e); integrating e'' = -c'(e) e' by finite differences gives c c'."""
    a, b, qr = 8.2, 2.5, 3.5 / 7.5
    for e in (0.05, 0.3, 0.6):
        h = 1e-6
        c = lambda x: a * x + b * x**qr  # noqa: E731
        num = c(e) * (c(e + h) - c(e - h)) / (2 * h)
        assert surface_decel(e, a, b, qr) == pytest.approx(num, rel=1e-6)


def test_the_tilt_rule_keeps_ample_airframes_and_limits_the_x2():
    gains = load_config().controller.attitude
    for name in ("paper_quad", "x250", "cf2", "hex_x"):
        af = airframe_from_model(load_model(MODELS[name]), str(MODELS[name]))
        assert authority_tilt_limit(af, gains, 35.0) == 35.0, name
    af = airframe_from_model(load_model(MODELS["x2"]), str(MODELS["x2"]))
    au = af.authority()
    lim = authority_tilt_limit(af, gains, 35.0)
    assert 5 < lim < 35
    assert holds_collective(af)  # so the budget is the authority itself
    budget = au.roll_pitch
    assert surface_decel(math.radians(lim), gains.alpha, gains.beta, gains.qr) == pytest.approx(budget, rel=1e-9)
    assert authority_tilt_limit(af, gains, 10.0) == 10.0  # never raises a lower configured limit


def test_the_controller_uses_the_rule_unless_switched_off():
    from quad_mj.controllers.base import get_controller

    af = airframe_from_model(load_model(MODELS["x2"]), str(MODELS["x2"]))
    on = load_config(None, ["model.path=x2"]).controller
    off = load_config(None, ["model.path=x2", "controller.limits.authority_tilt=false"]).controller
    c_on, c_off = (get_controller("gftsm_rbf")(af, c, 0.001) for c in (on, off))
    assert c_on.max_tilt_deg == pytest.approx(authority_tilt_limit(af, on.attitude, 35.0)) and c_on.max_tilt_deg < 35
    assert c_off.max_tilt_deg == 35.0


def test_the_mixer_holds_the_collective_only_where_saturation_would_lift_the_vehicle():
    held = {n for n, p in MODELS.items() if holds_collective(airframe_from_model(load_model(p), str(p)))}
    assert held == {"x2", "x250"}  # mid-range lift 2.0 and 1.8; paper_quad 1.09, hex_x 1.2, cf2 0 stay free
    for n, p in MODELS.items():
        af = airframe_from_model(load_model(p), str(p))
        assert (af.authority().midrange_lift >= HOLD_LIFT) == (n in held)


def test_a_held_collective_is_never_raised_to_make_room_for_torque():
    """The X2 asked for more pitch torque than its hover authority: free, the mixer raises the
    collective (both rear rotors high, both front at 0); held, it scales the torque instead."""
    af = airframe_from_model(load_model(MODELS["x2"]), str(MODELS["x2"]))
    held = Mixer(af)
    free = Mixer(af)
    free.hold = False
    from quad_mj.vehicle.mixer import fill_mixer

    fill_mixer(free.buf, 0, free.P, free.lo, free.hi, False)
    ut, ty = af.weight, 3.0  # 3 N m of pitch; the hover authority is 1.82 N m
    uh, uf = np.zeros(4), np.zeros(4)
    assert held.mix(ut, 0.0, ty, 0.0, uh) and free.mix(ut, 0.0, ty, 0.0, uf)
    wh, wf = af.alloc @ uh, af.alloc @ uf
    assert wf[0] > 1.5 * ut and wf[2] == pytest.approx(ty)  # free: full torque, lifted by 0.6 weights
    assert wh[0] == pytest.approx(ut) and 0 < wh[2] < ty  # held: the commanded collective, less torque
    assert wh[2] == pytest.approx(af.authority().torque[1])
    assert np.all(uh >= af.lo - 1e-12) and np.all(uh <= af.hi + 1e-12)


# ------------------------------------------------------------------ the scaling keys
def test_scale_keys_scale_the_airframe():
    base = Simulation(load_config(None, ["model.path=x2", "sim.duration=0.01"])).airframe
    sc = Simulation(load_config(None, ["model.path=x2", "sim.duration=0.01", "model.thrust_scale=0.5",
                                       "model.inertia_scale=2"])).airframe
    np.testing.assert_allclose(sc.hi, 0.5 * base.hi)
    np.testing.assert_allclose(sc.inertia, 2 * base.inertia, rtol=1e-12)
    assert sc.mass == base.mass
    assert sc.authority().accel[0] == pytest.approx(base.authority().accel[0] / 2)


@pytest.mark.parametrize("key", ["model.thrust_scale", "model.inertia_scale"])
@pytest.mark.parametrize("value", [0, -1, 1000, 1e-300, 0.001])
def test_scale_keys_are_validated(key, value):
    with pytest.raises(ConfigError, match=re.escape(f"--set: {key}: must be in [0.01, 100], got {value}")):
        load_config(None, [f"{key}={value}"])


@pytest.mark.parametrize("value, shown", [("off", "False"), ("sometimes", "'sometimes'")])
def test_hold_collective_takes_only_its_three_words(value, shown):
    """YAML reads a bare off/on as a boolean: the error says what it read."""
    with pytest.raises(ConfigError, match=re.escape(f"--set: controller.limits.hold_collective: {shown} is not one of "
                                                    "auto, always, never")):
        load_config(None, [f"controller.limits.hold_collective={value}"])


# ------------------------------------------------------------------ the X2 flies
@pytest.mark.slow
def test_x2_flies_the_paper_scenario_with_the_default_config():
    """Targets of the issue: GFTSM-RBF RMSE < 5 cm per axis after 2 s, z back within 2 s of the
    30 % drop; GFTSM completes without divergence."""
    cfg = load_config(None, ["model.path=x2"])
    log = Simulation(cfg).run()
    met = compute_metrics(log, mass_drop_time=cfg.events.mass_drop.time)
    assert log["status"] == "completed"
    for axis in "xyz":
        assert met[f"rmse_{axis}"] < 0.05, (axis, met[f"rmse_{axis}"])
    assert met["z_recovery_time"] is not None and met["z_recovery_time"] <= 2.0
    log = Simulation(load_config(None, ["model.path=x2", "controller.name=gftsm"])).run()
    assert log["status"] == "completed"


@pytest.mark.slow
def test_an_x2_with_half_its_authority_flies_too():
    """model.inertia_scale=2: 31.9 rad/s^2 of roll authority, the same thrust: the same targets."""
    cfg = load_config(None, ["model.path=x2", "model.inertia_scale=2"])
    sim = Simulation(cfg)
    assert sim.airframe.authority().roll_pitch == pytest.approx(63.84 / 2, rel=1e-3)
    log = sim.run()
    met = compute_metrics(log, mass_drop_time=cfg.events.mass_drop.time)
    assert log["status"] == "completed"
    assert max(met[f"rmse_{a}"] for a in "xyz") < 0.05
    assert met["z_recovery_time"] is not None and met["z_recovery_time"] <= 2.0
    log = Simulation(load_config(None, ["model.path=x2", "model.inertia_scale=2", "controller.name=gftsm"])).run()
    assert log["status"] == "completed"


@pytest.mark.slow
def test_holding_the_collective_leaves_an_ample_airframe_bit_identical():
    """x250 (mid-range lift 1.81) holds its collective but never needs to: its flight is the
    same, bit for bit, as with the old policy."""
    a = Simulation(load_config(None, ["model.path=x250"])).run()
    b = Simulation(load_config(None, ["model.path=x250", "controller.limits.hold_collective=never"])).run()
    assert Simulation(load_config(None, ["model.path=x250", "sim.duration=0.01"])).mixer.hold
    for k in ("pos", "att", "thrust", "wrench"):
        np.testing.assert_array_equal(a[k], b[k])


def test_another_trajectory_is_flown_with_the_verdict_as_a_warning(write_mjcf, tmp_path, capsys):
    """The thresholds were measured on the default helix: a hover of the same airframe flies, and
    the verdict is one warning line (the Crazyflie holds it)."""
    p = write_mjcf(MENAGERIE_CF2, "cf2_menagerie.xml")
    out = tmp_path / "out"
    rc = main(["run", "--model", str(p), "--out", str(out), "--quiet", "--set", "sim.duration=0.2",
               "--set", "trajectory.kind=hover", "--set", "sim.initial_position=[0,0,1]"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0 and (out / "log.npz").is_file()
    assert len(err) == 1 and err[0].startswith(f"quad-mj: warning: {p}: unable to fly the default scenario ("), err
    assert "flying trajectory 'hover' anyway" in err[0]


# ------------------------------------------------------------------ a vehicle held by an equality constraint
def _held_quad(tmp_path, equality: str, extra_body: str = ""):
    """The paper quad with ``extra_body`` in its world and ``equality`` (the body of an <equality>); with
    an extra joint the file's keyframe is dropped (its qpos would be too short: MuJoCo 3.3 refuses it,
    4.x pads it)."""
    edits = [("  </worldbody>", f"{extra_body}\n  </worldbody>\n  <equality>{equality}</equality>")]
    if "joint" in extra_body:
        edits.append(('<key name="hover" qpos="0 0 1 1 0 0 0" ctrl="1.14777 1.14777 1.14777 1.14777"/>', ""))
    return paper_quad_variant(tmp_path / "held.xml", *edits)


POST = '<body name="post" pos="0 0 -1"><geom type="box" size=".05 .05 .5" contype="0" conaffinity="0"/></body>'
PAYLOAD = ('<body name="payload" pos="0 0 -0.5"><freejoint/><geom type="sphere" size=".03" mass="0.05" '
           'contype="0" conaffinity="0"/></body>')


@pytest.mark.parametrize(("equality", "extra", "held"), [
    ('<weld name="stand" body1="quad"/>', "", "equality 'stand' (weld) holds the vehicle to the world"),
    ('<connect body1="post" body2="quad" anchor="0 0 0.5"/>', POST,
     "equality 'equality0' (connect) holds the vehicle to body 'post' (fixed to the world)"),
    ('<weld body1="quad" body2="arm"/>', '<body name="arm" pos="0 0 -1"><joint type="hinge"/><geom size=".01"/></body>',
     "equality 'equality0' (weld) holds the vehicle to body 'arm' (on joints to the world)"),
    ('<weld body1="target" body2="quad"/>', '<body name="target" mocap="true"/>',
     "equality 'equality0' (weld) holds the vehicle to mocap body 'target' (moved by the user, not by the physics)"),
    ('<connect site1="rotor1" site2="hook" />', '<site name="hook" pos="0.2 0 1"/>',  # site to site: the world's
     "equality 'equality0' (connect) holds the vehicle to the world"),
    ('<connect name="sling" body1="quad" body2="payload" anchor="0 0 0"/>', PAYLOAD, None),  # a slung load: free
    ('<weld name="off" body1="quad" active="false"/>', "", None),  # inactive at the start
])
def test_an_equality_that_holds_the_vehicle_to_the_world_makes_it_unable(tmp_path, equality, extra, held):
    p = _held_quad(tmp_path, equality, extra)
    v = judge(airframe_from_model(load_model(p), str(p), "quad"))
    if held is None:
        assert all("equality" not in c.label for c in v.checks) and v.level == "can fly"
    else:
        assert v.level == "unable" and f"{held}: a free-flying vehicle" in v.summary()


def test_inspect_and_run_name_the_weld_and_force_flies_it_held(tmp_path, capsys):
    p = _held_quad(tmp_path, '<weld name="stand" body1="quad"/>')
    assert main(["inspect", str(p)]) == 1
    assert "equality 'stand' (weld) holds the vehicle to the world" in capsys.readouterr().out
    out = tmp_path / "out"
    assert main(["run", "--model", str(p), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"quad-mj: error: {p}: unable to fly the default scenario (equality 'stand' (weld)")
    assert "\n" not in err and not out.exists()
    rc = main(["run", "--model", str(p), "--out", str(out), "--quiet", "--force", "--set", "sim.duration=3"])
    status = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("status: ")]
    assert rc == 1 and status[0].startswith("status: lost at t = "), status  # held on its stand: off the helix


def test_the_viewer_says_what_run_says_before_it_serves(tmp_path, monkeypatch, capsys):
    """`quad-mj view` of an airframe judged unable: the same one-line refusal as run, no server
    (--force serves it), and the start-contact warning of run."""
    started = []
    monkeypatch.setattr("quad_mj.apps.viewer.serve", lambda cfg, **kw: started.append(cfg))
    p = _held_quad(tmp_path, '<weld name="stand" body1="quad"/>')
    assert main(["view", "--model", str(p), "--port", "0"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and started == [] and "\n" not in err.strip()
    assert err.startswith(f"quad-mj: error: {p}: unable to fly the default scenario (equality 'stand' (weld)")
    assert main(["view", "--model", str(p), "--port", "0", "--force"]) == 0 and len(started) == 1
    assert started[0].model.force is True
    capsys.readouterr()
    floor = '<geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.01"/>'
    bumper = '<geom name="bumper" type="sphere" size="0.05" mass="0"/>'
    on_floor = paper_quad_variant(tmp_path / "floor.xml", ("<worldbody>", f"<worldbody>{floor}"),
                                  ('<site name="rotor1"', bumper + '<site name="rotor1"'))
    assert main(["view", "--model", str(on_floor), "--port", "0"]) == 0 and len(started) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"quad-mj: warning: {on_floor}: at t = 0 the vehicle would touch: geom 'floor'"), err
