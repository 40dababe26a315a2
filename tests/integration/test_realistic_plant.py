"""The realistic plant through the closed loop (the runner's compiled step and its Python path):
a constant wind pushes the vehicle downwind, the controller gets the noisy measurement (exactly the
seeded noise) and the log the truth, the delay is exactly k ticks, a CoM offset the controller does
not know tips the vehicle, batched lanes fly their own winds as they fly alone, and with the X2's
own MuJoCo fluid force replaced by the drag kernel the flight is the same."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import HoldController

from quad_mj.config import load_config
from quad_mj.sim.batch import BatchSimulation
from quad_mj.sim.simulation import Simulation

HOVER = ["trajectory.kind=hover", "sim.initial_position=[0, 0, 1]", "disturbance.enabled=false",
         "events.mass_drop.enabled=false"]


def _run(overrides: list[str], duration: float = 3.0, controller=None) -> dict:  # noqa: ANN001
    cfg = load_config(overrides=[*HOVER, f"sim.duration={duration}", *overrides])
    sim = Simulation(cfg, controller(cfg) if controller else None)
    return sim.run(chunk=700)  # chunks that do not divide the run: the rows must still line up


@pytest.mark.parametrize("heading", [0.0, 90.0, 225.0])
def test_a_constant_wind_pushes_the_vehicle_downwind(heading):
    log = _run(["wind.speed=6", f"wind.direction_deg={heading}", "drag.rotor=true", "drag.body=true"])
    calm = _run(["drag.rotor=true", "drag.body=true"])
    assert log["status"] == "completed"
    d = log["pos"][:, :2] - log["pos_ref"][:, :2]
    u = np.array([math.cos(math.radians(heading)), math.sin(math.radians(heading))])
    along = d @ u
    k = int(np.argmax(np.linalg.norm(d, axis=1)))
    assert along[k] > 0.01 and along[k] > 0.9 * np.linalg.norm(d[k])  # the largest excursion is downwind
    assert along[: len(along) // 2].mean() > 0.003
    assert np.abs(calm["pos"][:, :2] - calm["pos_ref"][:, :2]).max() < 1e-6  # still air: no push
    # the wind is felt as drag: the controller tilts into it (the commanded torque changes)
    assert np.abs(log["wrench"][:, 1:3]).max() > 10 * np.abs(calm["wrench"][:, 1:3]).max()


class _Recorder(HoldController):
    """Holds the hover wrench and records every state it is given (the Python path)."""

    def __init__(self, airframe, cfg, dt):  # noqa: ANN001
        super().__init__(airframe, cfg, dt)
        self.seen: list[list[float]] = []

    def reset(self) -> None:
        super().reset()
        self.seen = []

    def update(self, t, state, ref) -> None:  # noqa: ANN001
        super().update(t, state, ref)
        self.seen.append([state.t, state.x, state.y, state.z, state.vx, state.vy, state.vz, state.roll, state.pitch,
                          state.yaw, state.p, state.q, state.r])


def _recorded(overrides: list[str], duration: float = 0.4) -> tuple[np.ndarray, dict, Simulation]:
    cfg = load_config(overrides=[*HOVER, f"sim.duration={duration}", "sim.control_hz=500", *overrides])
    sim = Simulation(cfg, _Recorder(Simulation(cfg).airframe, cfg.controller, 1.0 / 500))
    log = sim.run(chunk=333)
    return np.array(sim.controller.seen), log, sim


def _truth(log: dict) -> np.ndarray:
    return np.column_stack([log["t"], log["pos"], log["vel"], log["att"], log["omega"]])


def test_the_controller_sees_exactly_the_seeded_noise_and_the_log_the_truth():
    seen, log, sim = _recorded(["sensors.preset=custom", "sensors.pos_std=0.01", "sensors.vel_std=0.02",
                                "sim.seed=7"])
    true = _truth(log)
    n = len(seen)
    assert n == len(true) == 200
    # the sensors' stream of sim.seed: the turn-on bias (3 normals), then 15 per tick
    rng = np.random.default_rng(np.random.SeedSequence(7).spawn(2)[1])
    rng.standard_normal(3)
    z = rng.standard_normal(n * 15).reshape(n, 15)
    np.testing.assert_array_equal(seen[:, 0], true[:, 0])  # the clock is exact
    np.testing.assert_allclose(seen[:, 1:4] - true[:, 1:4], 0.01 * z[:, 0:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(seen[:, 4:7] - true[:, 4:7], 0.02 * z[:, 3:6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(seen[:, 7:], true[:, 7:], rtol=0, atol=1e-12)  # no attitude or gyro noise
    assert np.abs(np.diff(true[:, 3])).max() < 1e-4  # the logged (true) altitude is smooth


@pytest.mark.parametrize("k", [1, 2, 5])
def test_the_delay_is_exactly_k_ticks_through_the_closed_loop(k):
    seen, log, _ = _recorded([f"sensors.delay_ticks={k}", "trajectory.kind=step"], duration=0.6)
    true = _truth(log)
    np.testing.assert_array_equal(seen[:, 0], true[:, 0])
    np.testing.assert_array_equal(seen[k:, 1:], true[:-k, 1:])  # tick j sees the state of tick j - k
    np.testing.assert_array_equal(seen[:k, 1:], np.repeat(true[:1, 1:], k, axis=0))


def test_noise_reaches_the_compiled_controllers():
    for name in ("gftsm_rbf", "pid", "se3"):
        quiet = _run([f"controller.name={name}"], duration=1.0)
        noisy = _run([f"controller.name={name}", "sensors.preset=mocap"], duration=1.0)
        again = _run([f"controller.name={name}", "sensors.preset=mocap"], duration=1.0)
        assert noisy["status"] == "completed"
        assert not np.array_equal(quiet["wrench"][1], noisy["wrench"][1])  # from the first ticks on
        np.testing.assert_array_equal(noisy["wrench"], again["wrench"])  # seeded: the same bits
        assert np.abs(noisy["pos"] - quiet["pos"]).max() < 0.01  # mocap noise: still flies


def test_a_com_offset_the_controller_does_not_know_tips_the_vehicle():
    hold = _recorded(["plant.com_offset=[0.02, 0, 0]"], duration=0.3)[1]
    # equal thrusts about a CoM 2 cm ahead: the torque +c_x U about body y, a nose-down pitch (roll only
    # from the rotor gyroscopic coupling)
    assert hold["att"][-1, 1] > 0.05 and abs(hold["att"][-1, 0]) < 0.1 * hold["att"][-1, 1]
    flown = _run(["plant.com_offset=[0.02, 0, 0]", "controller.nominal.mass_scale=1.2"], duration=4.0)
    assert flown["status"] == "completed" and np.abs(flown["pos"] - flown["pos_ref"]).max() < 0.2


def test_batched_lanes_fly_their_own_wind_and_noise_as_alone():
    base = [*HOVER, "sim.duration=1.5", "drag.rotor=true", "drag.body=true", "wind.turbulence=moderate",
            "sensors.preset=onboard", "sensors.delay_ticks=1"]
    cfgs = [load_config(overrides=[*base, f"sim.seed={s}", f"wind.speed={w}"]) for s, w in ((1, 3.0), (2, 6.0))]
    solo = [Simulation(c).run() for c in cfgs]
    group = BatchSimulation(cfgs).run()
    for a, b in zip(solo, group):
        for key in ("pos", "vel", "att", "wrench", "thrust"):
            np.testing.assert_array_equal(a[key], b[key])
    assert not np.allclose(solo[0]["pos"], solo[1]["pos"])


def test_the_x2s_own_fluid_force_and_the_drag_kernel_fly_the_same():
    """Menagerie's X2 has MuJoCo's fluid force on (its opt.density); drag.body turns that off and the
    kernel applies the same model (with drag.viscosity set to the MJCF's): in still air, the same flight."""
    common = [*HOVER, "model.path=x2", "trajectory.kind=helix", "sim.duration=2"]
    native = Simulation(load_config(overrides=common)).run()
    kernel = Simulation(load_config(overrides=[*common, "drag.body=true", "drag.viscosity=1.8e-5"])).run()
    np.testing.assert_allclose(kernel["pos"], native["pos"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(kernel["wrench"], native["wrench"], rtol=0, atol=1e-7)


def test_a_com_offset_survives_the_mass_drop_and_keeps_the_true_com():
    """The paper scenario with the CoM 1 cm ahead: the mass drop (mj_setConst) accepts the moved
    CoM, MuJoCo keeps it there, and the disturbance force still acts at it (no lever arm)."""
    sim = Simulation(load_config(overrides=["plant.com_offset=[0.01, 0, 0]", "sim.duration=8"]))
    log = sim.run()
    assert log["status"] == "completed" and log["mass"][-1] == pytest.approx(0.7 * 0.468)
    R = sim.data.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(R.T @ (sim.data.xipos[1] - sim.data.xpos[1]), [0.01, 0.0, 0.0], atol=1e-12)
    assert not sim.lane.p.loff.any() and not sim.lane.p.com.any()  # controller: the MJCF's CoM


def test_the_chunking_does_not_change_a_single_bit():
    """Wind rows and sensor normals are drawn per chunk and indexed by the step's row in it: any
    chunk length gives the same flight (a gust, turbulence, noise, a delay, 500 Hz control)."""
    cfg = load_config(overrides=[*HOVER, "sim.duration=1.2", "sim.control_hz=500", "drag.rotor=true",
                                 "drag.body=true", "wind.turbulence=severe", "wind.gusts[0].time=0.3",
                                 "wind.gusts[0].duration=0.4", "wind.gusts[0].amplitude=5",
                                 "sensors.preset=onboard", "sensors.delay_ticks=3", "sim.seed=11"])
    logs = [Simulation(cfg).run(chunk=c) for c in (1200, 333, 97)]
    for other in logs[1:]:
        for key in ("pos", "vel", "att", "omega", "wrench", "thrust", "thrust_applied"):
            np.testing.assert_array_equal(logs[0][key], other[key])
