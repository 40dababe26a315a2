"""The viewer's realistic-plant controls without a browser: wind, turbulence, gusts, drag, motor
time constant, sensor noise and delay, and the wind arrow.

Each control must change the flight's config exactly as ``quad-mj run --set`` would, the air
must act on the vehicle, "Gust now" must not restart the flight (and must fly as a run
configured with that gust), and a bad combination must be a one-line message in the GUI.
Every test builds its own :class:`ViewerApp` on a free port and stops it before it ends.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import quad_mjcf, wait_until

from quad_mj.apps.viewer import ViewerApp
from quad_mj.apps.viewer.scene import WIND_HEIGHT, WIND_SCALE
from quad_mj.config import load_config
from quad_mj.errors import ConfigError, ModelError
from quad_mj.plant.wind import gust_profile
from quad_mj.sim.simulation import Simulation

T = 30.0  # s, generous timeout of an action (applied within a frame; a first use may JIT-compile)
HOVER = ["trajectory.kind=hover", "disturbance.enabled=false", "events.mass_drop.enabled=false"]


ATOL = 1e-6  # m: viser keeps the arrow's points in float32


def arrow(app: ViewerApp) -> np.ndarray:
    """(3,) the wind arrow's vector, m (tip - tail)."""
    p = np.asarray(app.nodes["/wind"].points).reshape(-1, 2, 3)
    return p[0, 1] - p[0, 0]


def run_until(app: ViewerApp, t: float, speed: float | str = "max") -> None:
    """Fly (at ``speed``) until sim time ``t`` s, then pause."""
    app.set_speed(speed).result(T)
    app.resume().result(T)
    assert wait_until(lambda: app.sim_time >= t, T)
    app.pause().result(T)


def test_wind_sets_the_config_turns_drag_on_and_pushes_the_vehicle_downwind(make_app):
    app = make_app(load_config(overrides=HOVER), paused=True)
    app.start()
    assert not app.nodes["/wind"].visible  # calm: no arrow
    app.set_wind(6.0, 90.0).result(T)
    cfg = app.sims[0].cfg
    assert (cfg.wind.speed, cfg.wind.direction_deg) == (6.0, 90.0)
    assert cfg.drag.body and cfg.drag.rotor  # the air acts only through drag: the viewer turned it on
    assert "Body drag and Rotor drag turned on" in app.message
    assert app.gui["Rotor drag"].value and app.gui["Wind speed (m/s)"].value == 6.0
    # exactly what `quad-mj run --set ...` flies
    want = load_config(overrides=HOVER + ["wind.speed=6", "wind.direction_deg=90", "drag.body=true",
                                          "drag.rotor=true"])
    assert cfg.to_dict() == want.to_dict()
    # the arrow: along +y, WIND_SCALE m per m/s, WIND_HEIGHT above the vehicle
    assert wait_until(lambda: app.nodes["/wind"].visible, T)
    np.testing.assert_allclose(arrow(app), [0.0, 6.0 * WIND_SCALE, 0.0], rtol=0, atol=ATOL)
    tail = np.asarray(app.nodes["/wind"].points).reshape(-1, 2, 3)[0, 0]
    np.testing.assert_allclose(tail, app.sims[0].vehicle_pose()[0] + [0, 0, WIND_HEIGHT], rtol=0, atol=ATOL)
    # the vehicle feels a +y force and drifts downwind before the controller catches it
    run_until(app, 1.0)
    sim = app.sims[0]
    np.testing.assert_allclose(sim.air_velocity(), [0.0, 6.0, 0.0], atol=1e-12)
    assert sim.data.xfrc_applied[sim.airframe.body_id, 1] > 0.1  # N, the drag (no other load: d1..d6 off)
    pos = sim.log()["pos"]
    assert pos[:, 1].max() > 1e-3 and abs(pos[:, 0]).max() < 0.5 * pos[:, 1].max()
    assert wait_until(lambda: "air at the vehicle 6.00 m/s toward 90°" in app.gui["readout"].content, T)
    # the arrow follows a change, and hides in calm air (drag stays on)
    app.set_wind(speed=3.0, direction_deg=0.0).result(T)
    assert wait_until(lambda: np.allclose(arrow(app), [3.0 * WIND_SCALE, 0, 0], rtol=0, atol=ATOL), T)
    app.set_wind(speed=0.0).result(T)
    assert app.sims[0].cfg.wind.speed == 0.0 and app.sims[0].cfg.drag.rotor
    assert wait_until(lambda: not app.nodes["/wind"].visible, T)


def test_turbulence_level_and_the_instantaneous_wind(make_app):
    app = make_app(load_config(overrides=HOVER), paused=True)
    app.start()
    app.gui["Turbulence"].value = "moderate"  # through the GUI's own callback
    assert wait_until(lambda: app.sims[0].cfg.wind.turbulence == "moderate", T)
    assert app.sims[0].cfg.drag.rotor  # turbulence moves the air: drag on
    run_until(app, 0.5)
    a, t_a = app.sims[0].air_velocity(), app.sim_time
    run_until(app, t_a + 0.5)  # (from where it paused: at full speed a stretch can overshoot 1 s)
    b = app.sims[0].air_velocity()
    assert np.linalg.norm(a) > 0 and not np.allclose(a, b)  # the gusts, not a mean of zero
    assert wait_until(lambda: np.allclose(arrow(app), WIND_SCALE * app.sims[0].air_velocity(), rtol=0, atol=ATOL), T)
    with pytest.raises(ConfigError, match="wind.turbulence"):
        app.set_wind(turbulence="hurricane").result(T)
    assert "hurricane" in app.message and app.sims[0].cfg.wind.turbulence == "moderate"


@pytest.mark.slow
def test_gust_now_keeps_the_flight_and_flies_as_the_configured_gust(make_app):
    cfg = load_config(overrides=HOVER + ["sim.duration=5", "drag.rotor=true"])
    app = make_app(cfg, paused=True)
    app.start()
    run_until(app, 1.0, speed=2.0)  # (at max speed the whole run may fly before the pause)
    sim, t0 = app.sims[0], app.sims[0].time
    app.gust_now(amplitude=5.0, duration=1.0, direction_deg=90.0).result(T)
    assert app.sims[0] is sim and sim.time == t0  # no restart
    g = sim.cfg.wind.gusts[-1]
    assert (g.time, g.amplitude, g.duration, g.direction_deg, g.shape) == (t0, 5.0, 1.0, 90.0, "one_minus_cosine")
    assert app.settings.gusts == (g,) and not app.gui["Clear gusts"].disabled
    assert "gust of 5 m/s" in app.message
    assert cfg.wind.gusts == []  # the base config is not touched
    run_until(app, t0 + 0.3, speed=0.5)  # slowly: stop inside the gust
    assert sim.time < t0 + 1.0
    v = sim.air_velocity()  # the air over the last physics step: the gust's shape there
    t_last = sim.time - 1.0 / sim.cfg.sim.physics_hz
    assert v[1] == pytest.approx(5.0 * gust_profile(np.array([t_last]), g)[0], abs=1e-9) and v[1] > 1.0
    assert abs(v[0]) < 1e-12 and v[2] == 0.0
    assert wait_until(lambda: np.allclose(arrow(app), WIND_SCALE * v, rtol=0, atol=ATOL), T)
    app.set_speed("max").result(T)  # the rest of the flight at once (at 0.5x: 7 s of waiting)
    app.resume().result(T)
    assert wait_until(lambda: sim.done, T)
    app.stop()  # joins the loop thread before the headless run flies
    log_v = sim.log()
    log_h = Simulation(load_config(overrides=HOVER + [
        "sim.duration=5", "drag.rotor=true", f"wind.gusts[0].time={t0!r}", "wind.gusts[0].amplitude=5",
        "wind.gusts[0].duration=1", "wind.gusts[0].direction_deg=90"])).run()
    for k in ("pos", "att", "thrust"):
        assert np.array_equal(log_v[k], log_h[k]), k
    calm = Simulation(cfg).run()
    assert np.abs(log_h["pos"][:, 1] - calm["pos"][:, 1]).max() > 1e-3  # the gust pushed it


def test_gust_refusals_and_clear_gusts(make_app):
    app = make_app(load_config(overrides=HOVER + ["sim.duration=1"]), paused=True)
    app.start()
    sim = app.sims[0]
    with pytest.raises(ConfigError, match="only through drag: turn on Body drag or Rotor drag"):
        app.gust_now().result(T)
    assert "Gust now" in app.message and app.sims[0] is sim and sim.cfg.wind.gusts == []
    app.set_drag(rotor=True).result(T)
    with pytest.raises(ConfigError, match=r"Gust now\.duration: must be > 0"):
        app.gust_now(duration=0.0).result(T)
    app.gust_now(amplitude=2.0, direction_deg=45.0).result(T)  # at t = 0
    assert len(app.sims[0].cfg.wind.gusts) == 1
    app.reset().result(T)  # a reset flies the same gust again: it is part of the flight's config
    assert len(app.sims[0].cfg.wind.gusts) == 1
    app.set_wind(direction_deg=10.0).result(T)  # so does a rebuild
    assert [g.direction_deg for g in app.sims[0].cfg.wind.gusts] == [45.0]
    app.clear_gusts().result(T)
    assert app.sims[0].cfg.wind.gusts == [] and app.settings.gusts == () and app.gui["Clear gusts"].disabled
    run_until(app, 1.0)
    assert app.sims[0].done
    with pytest.raises(ConfigError, match="the run has ended"):
        app.gust_now().result(T)


def test_drag_off_under_wind_is_refused_with_the_configs_message(make_app):
    app = make_app(load_config(overrides=HOVER), paused=True)
    app.start()
    app.set_wind(4.0).result(T)
    sim = app.sims[0]
    with pytest.raises(ConfigError, match="only through drag"):
        app.set_drag(body=False, rotor=False).result(T)
    assert app.sims[0] is sim and app.settings.drag_rotor and app.gui["Rotor drag"].value
    assert app.message.startswith("wind: the air acts on the vehicle only through drag")  # one line, no "--set"
    app.set_drag(body=False).result(T)  # one part is enough
    assert not app.sims[0].cfg.drag.body and app.sims[0].cfg.drag.rotor


def test_motor_time_constant(make_app):
    app = make_app(load_config(overrides=HOVER), paused=True)
    app.start()
    app.set_motor_tau(30).result(T)
    sim = app.sims[0]
    assert sim.cfg.plant.motor_tau == 0.03 and app.gui["Motor tau (ms)"].value == 30.0
    assert np.all(sim.model.actuator_dynprm[:, 0] == 0.03)  # MuJoCo's own first-order dynamics
    run_until(app, 0.5)
    assert sim.status == "running"
    app.gui["Motor tau (ms)"].value = 0.0  # back to ideal motors, through the GUI
    assert wait_until(lambda: app.sims[0].cfg.plant.motor_tau == 0.0, T)
    # 'filter' (explicit Euler) below the physics step is refused with the config's reason
    app2 = make_app(load_config(overrides=HOVER + ["plant.motor_dyntype=filter"]), paused=True)
    app2.start()
    with pytest.raises(ConfigError, match="below the physics timestep"):
        app2.set_motor_tau(0.5).result(T)
    assert app2.sims[0].cfg.plant.motor_tau == 0.0 and "plant.motor_tau" in app2.message


def test_sensor_noise_preset_and_delay(make_app):
    app = make_app(load_config(overrides=HOVER), paused=True)
    app.start()
    app.set_sensors("mocap", 2).result(T)
    s = app.sims[0].cfg.sensors
    assert (s.preset, s.delay_ticks) == ("mocap", 2)
    assert app.gui["Sensor noise"].value == "mocap" and app.gui["Sensor delay (ticks)"].value == 2
    app.gui["Sensor noise"].value = "onboard"
    assert wait_until(lambda: app.sims[0].cfg.sensors.preset == "onboard", T)
    run_until(app, 0.5)
    assert app.sims[0].status == "running"
    with pytest.raises(ConfigError, match="sensors.delay_ticks"):
        app.set_sensors(delay_ticks=2.5).result(T)
    assert app.sims[0].cfg.sensors.delay_ticks == 2 and "delay_ticks" in app.message


def test_a_custom_sensor_config_can_switch_to_a_preset(make_app):
    app = make_app(load_config(overrides=HOVER + ["sensors.preset=custom", "sensors.pos_std=0.01"]), paused=True)
    app.start()
    assert "custom" in app.gui["Sensor noise"].options
    app.set_sensors("onboard").result(T)  # the custom levels go (a preset fixes them)
    s = app.sims[0].cfg.sensors
    assert s.preset == "onboard" and s.pos_std == 0.0
    app.set_sensors("custom").result(T)
    assert app.sims[0].cfg.sensors.pos_std == 0.01


def test_side_by_side_gets_the_same_wind_and_gust(make_app):
    app = make_app(load_config(overrides=HOVER), paused=True, speed=math.inf)
    app.start()
    app.set_side_by_side(True).result(T)
    app.set_wind(2.0, 180.0).result(T)
    run_until(app, 0.5)
    app.gust_now(3.0, 0.5).result(T)
    for sim in app.sims:
        assert sim.cfg.wind.speed == 2.0 and len(sim.cfg.wind.gusts) == 1
        assert sim.cfg.wind.gusts[0].direction_deg == 180.0  # the wind direction setting


def test_an_airframe_without_rotor_drag_gets_body_drag_and_a_clear_refusal(make_app, write_mjcf):
    xml = write_mjcf(quad_mjcf(), "no_kr.xml")  # no quad_mj/rotor_drag numeric
    app = make_app(load_config(overrides=HOVER + [f"model.path={xml}"]), paused=True)
    app.start()
    app.set_wind(3.0).result(T)
    cfg = app.sims[0].cfg
    assert cfg.drag.body and not cfg.drag.rotor and "no rotor-drag k_r" in app.message
    sim = app.sims[0]
    with pytest.raises(ModelError, match="drag.rotor: the model has no custom numeric 'quad_mj/rotor_drag'"):
        app.set_drag(rotor=True).result(T)
    assert app.sims[0] is sim and not app.gui["Rotor drag"].value and "rotor_drag" in app.message
    run_until(app, 0.5)
    assert app.sims[0].status == "running"
