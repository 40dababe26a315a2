"""Physics of the plant as MuJoCo integrates it: hover, the 30 % mass drop (errata: it
needs mj_setConst and must not move the vehicle), the paper's disturbances d1..d6 as
physical loads, and the rotor gyroscopic torque."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from conftest import PAPER_MASS, G, HoldController, quad_mjcf, quat_zyx, rot_zyx

from quad_mj.config import load_config
from quad_mj.errors import ConfigError
from quad_mj.sim.simulation import Simulation

DT = 0.001


def _sim(*overrides: str, wrench=None) -> Simulation:
    cfg = load_config(overrides=["sim.duration=5", "events.mass_drop.enabled=false", *overrides])
    sim = Simulation(cfg, controller=None)
    ctrl = HoldController(sim.airframe, cfg.controller, sim.dt_control, wrench=wrench)
    return Simulation(cfg, controller=ctrl)


def _set_pose(sim: Simulation, pos=(0.0, 0.0, 1.0), rpy=(0.0, 0.0, 0.0), vel=(0.0,) * 6) -> None:
    af = sim.airframe
    sim.data.qpos[af.qpos_adr : af.qpos_adr + 7] = (*pos, *quat_zyx(*rpy))
    sim.data.qvel[af.qvel_adr : af.qvel_adr + 6] = vel


# ---------------------------------------------------------------------------- hover
@pytest.mark.parametrize("integrator", [mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_RK4])
def test_hover_keyframe_holds_position(paper_xml, integrator):
    """The model's `hover` keyframe, its ctrl held, no controller: the vehicle stays put for 1 s."""
    m = mujoco.MjModel.from_xml_path(str(paper_xml))
    m.opt.integrator = integrator
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    np.testing.assert_allclose(d.ctrl, [PAPER_MASS * G / 4] * 4)
    p0 = d.qpos[:3].copy()
    for _ in range(1000):
        mujoco.mj_step(m, d)
    assert d.time == pytest.approx(1.0)
    drift = np.abs(d.qpos[:3] - p0).max()
    assert drift < 1e-6, f"hover drift {drift:.3g} m in 1 s"
    assert np.abs(d.qpos[3:7] - [1, 0, 0, 0]).max() < 1e-9


# ---------------------------------------------------------------------------- mass drop
def test_mass_drop_does_not_move_the_vehicle():
    """mj_setConst resets qpos to qpos0; drop_mass must restore the integration state."""
    sim = _sim("disturbance.enabled=false", "plant.gyroscopic=false")
    sim.step(300)
    _set_pose(sim, pos=(0.3, -0.2, 1.5), rpy=(0.1, -0.05, 0.7), vel=(0.4, -0.1, 0.2, 0.05, -0.02, 0.3))
    qpos, qvel, t = sim.data.qpos.copy(), sim.data.qvel.copy(), sim.data.time
    sim.drop_mass(0.3)
    np.testing.assert_array_equal(sim.data.qpos, qpos)
    np.testing.assert_array_equal(sim.data.qvel, qvel)
    assert sim.data.time == t
    assert sim.mass == pytest.approx(0.7 * PAPER_MASS, rel=1e-12)
    assert sim.model.body_mass[sim.airframe.body_id] == pytest.approx(0.7 * PAPER_MASS, rel=1e-12)


def test_mass_drop_gives_the_physically_right_acceleration():
    """At the original hover thrust after a 30 % drop: z'' = m0 g / (0.7 m0) - g = 0.3/0.7 g = 4.204 m/s^2."""
    sim = _sim("disturbance.enabled=false", "plant.gyroscopic=false")
    m, d = sim.model, sim.data
    hover = sim.airframe.hover_command.copy()
    sim.drop_mass(0.3)
    _set_pose(sim)
    d.ctrl[:] = hover
    expected = 0.3 / 0.7 * G
    assert expected == pytest.approx(4.204, abs=1e-3)
    mujoco.mj_forward(m, d)
    assert d.qacc[2] == pytest.approx(expected, abs=1e-6), f"qacc_z {d.qacc[2]:.6f} (2.94 means mj_setConst is missing)"
    np.testing.assert_allclose(d.qacc[[0, 1, 3, 4, 5]], 0.0, atol=1e-9)
    # and by finite differences of the velocity over a few steps (no controller: ctrl held)
    vz0 = d.qvel[2]
    for _ in range(5):
        mujoco.mj_step(m, d)
    assert (d.qvel[2] - vz0) / (5 * DT) == pytest.approx(expected, abs=1e-6)


def test_mass_drop_with_inertia_scaling_speeds_up_rotation():
    """events.mass_drop.scale_inertia: a uniformly lighter airframe turns 1/0.7 faster for the same torque."""
    accs = []
    for scale in ("false", "true"):
        sim = _sim("disturbance.enabled=false", "plant.gyroscopic=false",
                   f"events.mass_drop.scale_inertia={scale}")
        sim.drop_mass(0.3)
        _set_pose(sim)
        sim.data.ctrl[:] = sim.mixer.P @ [sim.mass * G, 0.01, 0.0, 0.0]
        mujoco.mj_forward(sim.model, sim.data)
        accs.append(sim.data.qacc[3])
    assert accs[0] == pytest.approx(0.01 / 0.0075, rel=1e-9)
    assert accs[1] == pytest.approx(accs[0] / 0.7, rel=1e-9)


@pytest.mark.parametrize("fraction", [1.0, -0.1, 1.5])
def test_drop_mass_rejects_impossible_fractions(fraction):
    sim = _sim("disturbance.enabled=false")
    with pytest.raises(ConfigError, match=r"events\.mass_drop\.fraction: must be in \[0, 1\)"):
        sim.drop_mass(fraction)
    assert sim.mass == PAPER_MASS


def test_configured_mass_drop_fires_at_its_time():
    cfg = load_config(overrides=["sim.duration=0.3", "events.mass_drop.time=0.1", "controller.name=gftsm_rbf"])
    sim = Simulation(cfg)
    sim.step(100)
    assert sim.mass == PAPER_MASS
    sim.step(1)
    assert sim.mass == pytest.approx(0.7 * PAPER_MASS)
    log = sim.run()
    t, mass = log["t"], log["mass"]
    assert np.all(mass[t < 0.1 - 1e-9] == PAPER_MASS)
    np.testing.assert_allclose(mass[t >= 0.1 - 1e-9], 0.7 * PAPER_MASS)
    sim.reset()  # back to the original mass
    assert sim.mass == PAPER_MASS and sim.model.body_mass[sim.airframe.body_id] == PAPER_MASS


# ---------------------------------------------------------------------------- disturbances
DIST = ["disturbance.amplitude=[0.2, -0.15, 0.3, 0.06, -0.04, 0.05]",
        "disturbance.omega=[4.0, 3.0, 5.0, 4.0, 2.0, 6.0]",
        "disturbance.phase=[0.0, 0.5, 1.0, 1.5707963267948966, 0.3, 2.0]"]


def _check_loads(sim: Simulation, k_target: int, rpy=(0.1, -0.05, 0.7)) -> None:
    """Step to k_target, put the vehicle at rest at attitude rpy, step once and compare qacc with d(t)."""
    sim.step(k_target - sim.step_index)
    _set_pose(sim, rpy=rpy)
    t = sim.data.time
    sim.step(1)
    d = np.array(sim.disturbance.evaluate(t))
    R = rot_zyx(*rpy)
    thrust = R[:, 2] * sim.data.ctrl.sum() / sim.mass
    # the CoM's acceleration (at rest: a_com = a_origin + alpha x r, r the CoM offset in the world frame)
    a_com = sim.data.qacc[0:3] + np.cross(R @ sim.data.qacc[3:6], R @ sim.airframe.com_offset)
    lin = a_com - thrust + [0.0, 0.0, G]  # what is left after thrust and gravity
    np.testing.assert_allclose(lin, d[3:6], atol=1e-9, err_msg=f"linear acceleration at t={t}")
    np.testing.assert_allclose(sim.data.qacc[3:6], d[0:3], atol=1e-9, err_msg=f"angular acceleration at t={t}")


def test_disturbances_produce_the_accelerations_d():
    """d4..d6 as world linear accelerations, d1..d3 as angular accelerations about the body axes."""
    sim = _sim("plant.gyroscopic=false", *DIST)
    assert sim.disturbance.enabled
    for k in (0, 137, 512, 1999):
        _check_loads(sim, k)
    # the check is not vacuous: d was far from zero at those instants
    assert np.abs(sim.disturbance.sample_array(np.array([0.137, 0.512, 1.999]))).max() > 0.1


def test_disturbance_at_hover_thrust_and_level_attitude():
    """Gravity compensated by the hover thrust, level: qacc is exactly (d4, d5, d6, d1, d2, d3)."""
    sim = _sim("plant.gyroscopic=false", *DIST)
    for k in (250, 1234):
        sim.step(k - sim.step_index)
        _set_pose(sim)
        t = sim.data.time
        sim.step(1)
        np.testing.assert_allclose(sim.data.ctrl, sim.airframe.hover_command, atol=1e-12)
        d = np.array(sim.disturbance.evaluate(t))
        np.testing.assert_allclose(sim.data.qacc, [*d[3:6], *d[0:3]], atol=1e-9)


def test_paper_disturbances_are_section_3():
    sim = _sim()
    for t in (0.0, 0.3, 1.7):
        d = sim.disturbance.evaluate(t)
        np.testing.assert_allclose(d[:3], [0.2 * math.sin(4 * t)] * 3, atol=1e-15)
        np.testing.assert_allclose(d[3:], [0.06 * math.cos(4 * t)] * 3, atol=1e-15)


def test_disturbance_force_scales_with_the_true_mass():
    """After the mass drop the disturbance is still the acceleration d (force m_true d)."""
    sim = _sim("plant.gyroscopic=false", *DIST)
    sim.step(700)
    sim.drop_mass(0.3)
    sim.controller.wrench = (sim.mass * G, 0.0, 0.0, 0.0)
    for k in (701, 900, 1500):
        _check_loads(sim, k)


def test_disturbances_off_means_no_load():
    sim = _sim("plant.gyroscopic=false", "disturbance.enabled=false")
    sim.step(100)
    _set_pose(sim)
    sim.step(1)
    np.testing.assert_array_equal(sim.data.xfrc_applied, 0.0)
    np.testing.assert_allclose(sim.data.qacc, 0.0, atol=1e-9)


# ---------------------------------------------------------------------------- gyroscopic torque
@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.2, 0.1, -0.4)])
def test_gyroscopic_torque_is_minus_omega_cross_rotor_momentum(rpy):
    """tau_gyro = -omega x (0, 0, I_r Omega_r) (body frame); plant.gyroscopic=false removes it."""
    omega = np.array([0.5, -0.3, 0.2])
    I = np.diag([0.0075, 0.0075, 0.0013])
    qacc = {}
    for on in ("true", "false"):
        sim = _sim("disturbance.enabled=false", f"plant.gyroscopic={on}")
        _set_pose(sim, rpy=rpy, vel=(0.0, 0.0, 0.0, *omega))
        sim.step(1)
        qacc[on] = sim.data.qacc[3:6].copy()
    h = 0.0028 * 1.0  # Table 1: I_r Omega_r
    tau = -np.cross(omega, [0.0, 0.0, h])
    assert np.abs(tau).max() > 5e-4
    np.testing.assert_allclose(I @ (qacc["true"] - qacc["false"]), tau, atol=1e-12)
    # without it only the rigid body's own -omega x I omega remains
    np.testing.assert_allclose(I @ qacc["false"], -np.cross(omega, I @ omega), atol=1e-12)


def test_disturbance_torque_scales_with_the_true_inertia():
    """With events.mass_drop.scale_inertia the inertia drops too; d1..d3 must stay angular accelerations."""
    sim = _sim("plant.gyroscopic=false", "events.mass_drop.scale_inertia=true", *DIST)
    sim.step(300)
    sim.drop_mass(0.3)
    sim.controller.wrench = (sim.mass * G, 0.0, 0.0, 0.0)
    for k in (301, 800):
        _check_loads(sim, k)


def _multibody_quad(tmp_path) -> str:
    """The paper's quad with its 0.468 kg split into a 0.388 kg frame and four 0.02 kg rotor bodies."""
    xml = quad_mjcf(mass=0.388)
    rotors = "\n".join(
        f'      <body name="rotor_body{i}" pos="{x} {y} 0.02"><inertial pos="0 0 0" mass="0.02" '
        f'diaginertia="1e-6 1e-6 2e-6"/></body>'
        for i, (x, y) in enumerate([(-0.25, 0), (0, -0.25), (0.25, 0), (0, 0.25)]))
    xml = xml.replace("    </body>\n  </worldbody>", rotors + "\n    </body>\n  </worldbody>")
    p = tmp_path / "multibody.xml"
    p.write_text(xml)
    return str(p)


def _multibody_sim(tmp_path, *overrides: str) -> Simulation:
    path = _multibody_quad(tmp_path)
    cfg = load_config(overrides=["sim.duration=1", "events.mass_drop.enabled=false", f"model.path={path}",
                                 *overrides])
    af = Simulation(cfg).airframe
    return Simulation(cfg, controller=HoldController(af, cfg.controller, 0.001))


def test_plant_mass_is_the_whole_vehicle(tmp_path):
    sim = _multibody_sim(tmp_path, "plant.gyroscopic=false", *DIST)
    assert sim.airframe.mass == pytest.approx(PAPER_MASS)
    assert sim.mass == pytest.approx(PAPER_MASS), f"Simulation.mass {sim.mass} kg"
    _check_loads(sim, 200)


def test_mass_drop_removes_the_fraction_of_the_whole_vehicle(tmp_path):
    """'The weight was suddenly reduced by 30 %': of the vehicle, also when it has child bodies."""
    sim = _multibody_sim(tmp_path, "disturbance.enabled=false", "plant.gyroscopic=false")
    hover = sim.airframe.hover_command.copy()
    sim.drop_mass(0.3)
    assert sim.mass == pytest.approx(0.7 * PAPER_MASS, rel=1e-9), f"mass after a 30 % drop: {sim.mass:.5f} kg"
    _set_pose(sim)
    sim.data.ctrl[:] = hover
    mujoco.mj_forward(sim.model, sim.data)
    assert sim.data.qacc[2] == pytest.approx(0.3 / 0.7 * G, abs=1e-6)
