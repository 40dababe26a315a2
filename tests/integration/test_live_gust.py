"""A gust added to a flight in progress (``Simulation.add_gust``, the viewer's "Gust now") and the
air at the vehicle (``Simulation.air_velocity``).

A gust added at time t without a restart must fly bit for bit as a run configured with that
gust from the start (gusts draw no random numbers; the wind is sampled chunk by chunk), also
under turbulence; refusals name the key; the config the run started from is not touched.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_mj.config import load_config
from quad_mj.errors import ConfigError
from quad_mj.plant.wind import GustCfg, gust_profile
from quad_mj.sim.simulation import Simulation

BASE = ["sim.duration=3", "trajectory.kind=hover", "disturbance.enabled=false", "drag.rotor=true"]


@pytest.mark.parametrize("extra", [[], ["wind.speed=2", "wind.turbulence=light", "sim.seed=7"]],
                         ids=["calm", "turbulent"])
def test_a_gust_added_mid_run_flies_as_the_configured_gust(extra):
    cfg = load_config(overrides=BASE + extra)
    live = Simulation(cfg)
    live.step(1234)
    t0 = live.time
    live.add_gust(GustCfg(time=t0, duration=0.8, amplitude=4.0, direction_deg=-90.0, vertical=1.0))
    assert cfg.wind.gusts == [] and len(live.cfg.wind.gusts) == 1  # a copy: the start config is untouched
    log_live = live.run(chunk=333)
    planned = Simulation(load_config(overrides=BASE + extra + [
        f"wind.gusts[0].time={t0!r}", "wind.gusts[0].duration=0.8", "wind.gusts[0].amplitude=4",
        "wind.gusts[0].direction_deg=-90", "wind.gusts[0].vertical=1"])).run()
    for k in ("pos", "vel", "att", "thrust"):
        assert np.array_equal(log_live[k], planned[k]), k
    calm = Simulation(cfg).run()
    assert np.abs(log_live["pos"][:, 1] - calm["pos"][:, 1]).max() > 1e-3  # and it did push (-y)


def test_air_velocity_is_the_last_steps_air():
    sim = Simulation(load_config(overrides=BASE + ["wind.speed=3", "wind.direction_deg=90"]))
    np.testing.assert_allclose(sim.air_velocity(), [0.0, 3.0, 0.0], atol=1e-12)  # before a step: the mean
    sim.step(500)
    g = GustCfg(time=sim.time, duration=1.0, amplitude=2.0, direction_deg=0.0)
    sim.add_gust(g)
    sim.step(250)
    sim.step(7)  # the last chunk's last row is the last step's air
    t_last = sim.time - 1e-3
    want = [2.0 * gust_profile(np.array([t_last]), g)[0], 3.0, 0.0]
    np.testing.assert_allclose(sim.air_velocity(), want, atol=1e-12)
    sim.reset()
    np.testing.assert_allclose(sim.air_velocity(), [0.0, 3.0, 0.0], atol=1e-12)
    assert np.array_equal(Simulation(load_config(overrides=["sim.duration=1"])).air_velocity(), np.zeros(3))


def test_add_gust_refusals_name_the_key():
    no_drag = Simulation(load_config(overrides=["sim.duration=1"]))
    with pytest.raises(ConfigError, match=r"wind\.gusts\[0\]: the air acts on the vehicle only through drag"):
        no_drag.add_gust(GustCfg(time=0.0))
    sim = Simulation(load_config(overrides=BASE))
    sim.step(100)
    with pytest.raises(ConfigError, match=r"wind\.gusts\[0\]\.time: 0.05 s is before the run's time now \(0.1 s\)"):
        sim.add_gust(GustCfg(time=0.05))
    with pytest.raises(ConfigError, match=r"wind\.gusts\[0\]\.duration: must be > 0 s"):
        sim.add_gust(GustCfg(time=1.0, duration=0.0))
    with pytest.raises(ConfigError, match=r"wind\.gusts\[0\]\.shape"):
        sim.add_gust(GustCfg(time=1.0, shape="square"))
    assert sim.cfg.wind.gusts == []
