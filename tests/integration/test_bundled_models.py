"""Every bundled airframe (``quad_mj.paths.bundled_models()``) compiles, is read back as the
vehicle its README describes, hovers from its keyframe, survives random commands and flies
the paper's scenario; and one vehicle written in both actuation styles is the same vehicle.

The expected mass, inertia and allocation are computed here from the numbers and the
geometry in each model's README (parts tables, rotor positions, gears), independently of
MuJoCo's inertia computation and of ``quad_mj.vehicle.airframe``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import PAPER_ARM, PAPER_INERTIA, PAPER_MASS, PAPER_YAW_PER_N, G, quad_mjcf

from quad_mj.analysis.metrics import compute_metrics
from quad_mj.config import load_config
from quad_mj.errors import ModelError
from quad_mj.paths import bundled_models
from quad_mj.sim.simulation import Simulation
from quad_mj.vehicle.airframe import Airframe, airframe_from_model
from quad_mj.vehicle.mixer import Mixer
from quad_mj.vehicle.mjcf import load_model

MODELS = bundled_models()
NAMES = sorted(MODELS)


# ------------------------------------------------------------------ rigid-body helpers (README -> numbers)
def _box(m: float, a: float, b: float, c: float) -> np.ndarray:
    """Inertia of a solid box of full sizes a x b x c about its centre, axes along its edges."""
    return m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def _cylinder(m: float, r: float, h: float) -> np.ndarray:
    """Solid cylinder of radius r and height h, axis z, about its centre."""
    t = m * (3 * r * r + h * h) / 12
    return np.diag([t, t, m * r * r / 2])


def _bar(m: float, side: float, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, inertia) of a square-section bar (side x side) from start to end."""
    d = np.asarray(end, float) - np.asarray(start, float)
    length = np.linalg.norm(d)
    u = d / length
    transverse = m * (length**2 + side**2) / 12
    axial = m * side**2 / 6
    return (np.asarray(start) + d / 2), transverse * (np.eye(3) - np.outer(u, u)) + axial * np.outer(u, u)


def _combine(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, CoM, inertia about the CoM) of (mass, centre, inertia about its centre) parts."""
    mass = sum(m for m, _, _ in parts)
    com = sum(m * np.asarray(c, float) for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        r = np.asarray(c, float) - com
        inertia += i + m * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def _rotor_alloc(sites: list[tuple[float, float, float]], yaw: list[float], com: np.ndarray) -> np.ndarray:
    """Allocation of vertical site motors: column (1, y, -x, k) with (x, y) from the CoM."""
    cols = [[1.0, y - com[1], -(x - com[0]), k] for (x, y, _), k in zip(sites, yaw)]
    return np.array(cols).T


# ------------------------------------------------------------------ what each README says
def _paper_quad() -> dict:
    l, k = PAPER_ARM, PAPER_YAW_PER_N
    sites = [(-l, 0, 0), (0, -l, 0), (l, 0, 0), (0, l, 0)]  # README: "+" layout, rotors 1, 3 on -x, +x
    return dict(mass=PAPER_MASS, com=np.zeros(3), inertia=np.diag(PAPER_INERTIA),
                alloc=_rotor_alloc(sites, [-k, k, -k, k], np.zeros(3)), lo=[0.0] * 4, hi=[2.5] * 4, style="rotors")


def _x250() -> dict:
    a = 0.125 / math.sqrt(2)  # README: 250 mm wheelbase, X at 45 deg -> 0.0883883 m
    a = round(a, 7)
    motors = [(a, -a), (-a, a), (a, a), (-a, -a)]  # 1 front-right, 2 back-left, 3 front-left, 4 back-right
    parts = [(0.035, (0, 0, 0), _box(0.035, 0.100, 0.050, 0.004)),
             (0.070, (0, 0, 0.018), _box(0.070, 0.036, 0.036, 0.020)),
             (0.160, (0, 0, 0.046), _box(0.160, 0.075, 0.035, 0.030)),
             (0.075, (0.06, 0, 0.025), _box(0.075, 0.040, 0.060, 0.040))]
    for x, y in motors:
        c, i = _bar(0.012, 0.012, np.zeros(3), np.array([x, y, 0.0]))
        parts.append((0.012, c, i))
        parts.append((0.030, (x, y, 0.015), _cylinder(0.030, 0.014, 0.018)))
    mass, com, inertia = _combine(parts)
    k = 0.05 * 0.127 / (2 * math.pi * 0.11)  # README: C_P D / (2 pi C_T) = 0.0092 m (rounded in the file)
    sites = [(x, y, 0.027) for x, y in motors]
    return dict(mass=mass, com=com, inertia=inertia, alloc=_rotor_alloc(sites, [-k, -k, k, k], com),
                lo=[0.0] * 4, hi=[4.5] * 4, style="rotors", yaw_rtol=3e-3)


def _cf2() -> dict:
    m = 0.027
    f_h = m * G / 4  # hover share of one rotor
    k_rp = 4 * 0.028 * f_h  # README: largest roll/pitch moment about hover thrust
    k_y = 4 * (7.94e-12 / 3.16e-10) * f_h  # km / kf of cf2x.urdf
    return dict(mass=m, com=np.zeros(3), inertia=np.diag([2.3951e-5, 2.3951e-5, 3.2347e-5]),
                alloc=np.diag([1.0, -k_rp, -k_rp, -k_y]), lo=[0.0, -1, -1, -1], hi=[2.25 * m * G, 1, 1, 1],
                style="wrench", hi_rtol=1e-3)


def _cf2_rotors() -> dict:
    a = 0.0325269  # the firmware's ARM_LENGTH 0.046 m / sqrt(2), X layout; M1 front-right, M2 back-right, ...
    sites = [(a, -a, 0.0), (-a, -a, 0.0), (-a, a, 0.0), (a, a, 0.0)]
    k = 0.005964552  # Forster 2015's thrust-to-torque; M1, M3 clockwise on the body
    top = 2.130295e-11 * 65535**2 + 1.032633e-6 * 65535 + 5.484560e-4  # Forster 2015's PWM map at full PWM
    return dict(mass=0.027, com=np.zeros(3), inertia=np.diag([1.4e-5, 1.4e-5, 2.17e-5]),
                alloc=_rotor_alloc(sites, [-k, k, -k, k], np.zeros(3)), lo=[0.0] * 4, hi=[top] * 4, style="rotors",
                hi_rtol=1e-7)


def _hex_x() -> dict:
    l, c30 = 0.215, 0.866025403784  # RotorS arm_length and its cos30
    angles = [(c30, 0.5), (0, 1), (-c30, 0.5), (-c30, -0.5), (0, -1), (c30, -0.5)]  # 30, 90, ..., 330 deg
    arms = [(l * cx, l * sy) for cx, sy in angles]
    parts = [(0.65, (0, 0, 0), _box(0.65, 0.16, 0.16, 0.04)),
             (0.40, (0, 0, -0.035), _box(0.40, 0.14, 0.05, 0.03))]
    rotor_i = np.diag([0.005 / 12 * (0.015**2 + 0.003**2), 0.005 / 12 * (0.1**2 + 0.003**2),
                       0.005 / 12 * (0.1**2 + 0.015**2)])  # RotorS box_inertia, true rotor mass
    for x, y in arms:
        c, i = _bar(0.02, 0.012, np.zeros(3), np.array([x, y, 0.0]))
        parts.append((0.02, c, i))
        parts.append((0.055, (x, y, 0.0185), _cylinder(0.055, 0.014, 0.025)))
        parts.append((0.005, (x, y, 0.037), rotor_i))
    mass, com, inertia = _combine(parts)
    sites = [(x, y, 0.037) for x, y in arms]
    yaw = [-0.016, 0.016] * 3  # ccw, cw, ... (RotorS directions)
    return dict(mass=mass, com=com, inertia=inertia, alloc=_rotor_alloc(sites, yaw, com),
                lo=[0.0] * 6, hi=[8.54858e-06 * 838**2] * 6, style="rotors", hi_rtol=1e-6)


def _ellipsoid(m: float, a: float, b: float, c: float) -> np.ndarray:
    """Solid ellipsoid of semi-axes a, b, c about its centre."""
    return m / 5 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def _x2() -> dict:
    sites = [(-0.14, -0.18, 0.05), (-0.14, 0.18, 0.05), (0.14, 0.18, 0.08), (0.14, -0.18, 0.08)]  # README
    parts = [(0.325, (0, 0, 0.02), _ellipsoid(0.325, 0.16, 0.04, 0.02))]
    parts += [(0.25, s, _ellipsoid(0.25, 0.13, 0.13, 0.01)) for s in sites]
    mass, com, inertia = _combine(parts)
    k = 0.0201  # diagonal pairs share a spin: 1, 3 ccw (-k), 2, 4 cw (+k)
    return dict(mass=mass, com=com, inertia=inertia, alloc=_rotor_alloc(sites, [-k, k, -k, k], com),
                lo=[0.0] * 4, hi=[13.0] * 4, style="rotors")


EXPECTED = {"paper_quad": _paper_quad, "x250": _x250, "cf2": _cf2, "cf2_rotors": _cf2_rotors, "hex_x": _hex_x,
            "x2": _x2}


def _airframe(name: str) -> tuple[mujoco.MjModel, Airframe]:
    m = load_model(MODELS[name])
    return m, airframe_from_model(m, str(MODELS[name]))


# ------------------------------------------------------------------ every bundled model
def test_the_bundled_set():
    """The three airframes of the issue are bundled next to the paper's, each with a README;
    every bundled model has its numbers written down in this file."""
    assert {"paper_quad", "x250", "cf2", "hex_x", "x2"} <= set(NAMES)
    assert set(NAMES) == set(EXPECTED), "a new bundled model needs its expected numbers in EXPECTED"
    for name, scene in MODELS.items():
        assert scene.name == "scene.xml"
        assert (scene.parent / "README.md").is_file(), name


@pytest.mark.parametrize("name", NAMES)
def test_compiles_with_a_non_colliding_vehicle(name):
    m, af = _airframe(name)
    assert m.nkey >= 1 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover") >= 0
    for g in range(m.ngeom):  # the floor and the airframe's geoms never make contacts
        assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0, mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
    assert af.nu == m.nu


@pytest.mark.parametrize("name", NAMES)
def test_introspection_recovers_the_readme_numbers(name):
    _, af = _airframe(name)
    exp = EXPECTED[name]()
    assert af.style == exp["style"]
    assert af.mass == pytest.approx(exp["mass"], rel=1e-12)
    np.testing.assert_allclose(af.com_offset, exp["com"], atol=1e-12)
    np.testing.assert_allclose(af.inertia, exp["inertia"], rtol=1e-9, atol=1e-12)
    # the allocation: thrust, roll and pitch rows exactly; the yaw row to the rounding of the file's gears
    A, B = af.alloc, exp["alloc"]
    np.testing.assert_allclose(A[:3], B[:3], atol=1e-9)
    np.testing.assert_allclose(A[3], B[3], rtol=exp.get("yaw_rtol", 1e-6), atol=1e-12)
    np.testing.assert_allclose(af.lo, exp["lo"], atol=0)
    np.testing.assert_allclose(af.hi, exp["hi"], rtol=exp.get("hi_rtol", 0))
    # the least-norm hover command gives exactly (m g, 0, 0, 0) within the limits
    np.testing.assert_allclose(af.alloc @ af.hover_command, [af.weight, 0, 0, 0], atol=1e-12)
    assert np.all(af.hover_command >= af.lo) and np.all(af.hover_command <= af.hi)
    assert af.thrust_to_weight >= 1.8


@pytest.mark.parametrize("name", NAMES)
def test_spins_alternate_and_cancel_in_yaw(name):
    """Per-rotor models: half the rotors spin each way, so equal thrusts give no yaw torque."""
    _, af = _airframe(name)
    if af.style != "rotors":
        pytest.skip("net-wrench model: no rotors")
    spins = [r.spin for r in af.rotors]
    assert sum(spins) == 0 and set(spins) == {-1, 1}
    assert af.alloc[3].sum() == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("name", NAMES)
def test_holds_hover_from_its_keyframe(name):
    """Raw MuJoCo, the keyframe's ctrl held for 1 s: the vehicle does not move."""
    m = load_model(MODELS[name])
    af = airframe_from_model(m, str(MODELS[name]))
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover")
    np.testing.assert_allclose(m.key_qpos[key][af.qpos_adr: af.qpos_adr + 7], [0, 0, 1, 1, 0, 0, 0])
    np.testing.assert_allclose(m.key_ctrl[key], af.hover_command, rtol=1e-9, atol=1e-12)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key)
    p0 = d.qpos[af.qpos_adr: af.qpos_adr + 7].copy()
    n = int(round(1.0 / m.opt.timestep))
    for _ in range(n):
        mujoco.mj_step(m, d)
    p = d.qpos[af.qpos_adr: af.qpos_adr + 7]
    assert np.abs(p[:3] - p0[:3]).max() < 1e-6
    assert np.abs(p[3:] - p0[3:]).max() < 1e-6
    assert d.time == pytest.approx(1.0)


@pytest.mark.parametrize("name", NAMES)
def test_survives_random_commands(name):
    """1 s of commands drawn uniformly within ctrlrange every step: no MuJoCo warning, finite state."""
    m = load_model(MODELS[name])
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover"))
    rng = np.random.default_rng(20240611)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(int(round(1.0 / m.opt.timestep))):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning), [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning)
                                                   if w.number]
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)) and np.all(np.isfinite(d.qacc))
    assert np.abs(d.qvel[:3]).max() > 0  # it did move


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_tracks_the_paper_helix(name):
    """configs/paper.yaml with model.path=<name>: helix, the paper's disturbances and 30 % mass
    drop, GFTSM-RBF with the paper's gains; no per-airframe tuning."""
    cfg = load_config(None, [f"model.path={name}"])
    assert cfg.controller.name == "gftsm_rbf" and cfg.disturbance.enabled and cfg.events.mass_drop.enabled
    log = Simulation(cfg).run()
    assert log["status"] == "completed"
    met = compute_metrics(log, mass_drop_time=cfg.events.mass_drop.time)
    for axis in "xyz":
        assert met[f"rmse_{axis}"] < 0.10, (name, axis, met[f"rmse_{axis}"])
    # the verdict docs/airframes.md gives each: all track but the X2, whose start saturates its rotors
    if name == "x2":
        assert (met["verdict"], met["lost_at"]) == ("lost", 0.0) and "actuators at a limit" in met["verdict_text"]
    else:
        assert met["verdict"] == "tracked", (name, met["verdict_text"])


@pytest.mark.parametrize(("change", "verdict"), [
    ([], "lost"),
    (["controller.limits.hold_collective=never"], "tracked"),
    (["controller.limits.max_tilt_deg=20"], "tracked"),
], ids=["as bundled", "collective not held", "20 deg tilt"])
def test_the_x2_start_saturates_its_rotors_unless_one_cascade_rule_is_changed(change, verdict):
    """docs/airframes.md: GFTSM-RBF's pitch step at the helix's start asks more than the X2's authority, and
    with the collective held some rotor sits at 0 N in nearly every sample until t = 1.75 s (lost by the
    saturation rule, though |e| stays under 10 cm); either rule changed alone tracks (4 s flights)."""
    cfg = load_config(None, ["model.path=x2", "sim.duration=4", *change])
    log = Simulation(cfg).run()
    met = compute_metrics(log, cfg)
    assert met["verdict"] == verdict, met["verdict_text"]
    assert np.linalg.norm(log["pos"] - log["pos_ref"], axis=1).max() < 0.10  # (7.5-9.3 cm: tracked, in every case)
    u, rng = log["thrust"][:1750], log["ctrl_range"]
    at_zero = np.mean((u <= rng[:, 0] + 1e-6).any(axis=1))
    assert (at_zero > 0.97) == (verdict == "lost"), at_zero


@pytest.mark.parametrize("controller", ["pid", "se3"])
@pytest.mark.parametrize("name", NAMES)
def test_the_standard_baselines_fly_the_paper_scenario(name, controller):
    """configs/paper.yaml up to 3 s after the drop (10 s: helix, disturbances, the 30 % drop at
    7 s) with the PID and SE(3) baselines and their default gains (acceleration units) on every
    airframe: no divergence, the helix tracked to centimetres in x, y, and in z what each design
    predicts over the last second: pid's integrator has removed the drop's offset, se3 (no
    integrator) holds f g / k_x,z = 0.2 m. (tests/unit/test_pid.py, test_se3.py fly the full 20 s.)"""
    cfg = load_config(None, [f"model.path={name}", f"controller.name={controller}", "sim.duration=10"])
    log = Simulation(cfg).run()
    assert log["status"] == "completed", (name, controller, log["status"])
    met = compute_metrics(log, mass_drop_time=cfg.events.mass_drop.time, steady_window=1.0)
    assert met["rmse_x"] < 0.02 and met["rmse_y"] < 0.02, (name, controller, met["rmse_x"], met["rmse_y"])
    if controller == "pid":
        assert met["steady_err_z"] < 0.02, (name, met["steady_err_z"])
    else:
        from quad_mj.controllers.se3 import SE3Params

        expected = cfg.events.mass_drop.fraction * G / SE3Params().k_x[2]
        assert met["steady_err_z"] == pytest.approx(expected, rel=0.05), (name, met["steady_err_z"])


# ------------------------------------------------------------------ one vehicle, two actuation styles
def _paper_as_net_wrench(paper: Airframe) -> str:
    """The paper's quad (Table 1) written like Menagerie's cf2: one thrust actuator and three
    moment actuators at the CoM, all with gear 1, limits wide enough never to bind."""
    ix, iy, iz = PAPER_INERTIA
    return f"""<mujoco model="paper_quad_wrench">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -{G}" integrator="Euler"/>
  <custom>
    <numeric name="quad_mj/rotor_inertia" data="{paper.rotor_inertia!r}"/>
    <numeric name="quad_mj/rotor_speed" data="{paper.rotor_speed!r}"/>
  </custom>
  <worldbody>
    <body name="quad">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{PAPER_MASS}" diaginertia="{ix} {iy} {iz}"/>
      <site name="actuation"/>
    </body>
  </worldbody>
  <actuator>
    <general name="thrust" site="actuation" gear="0 0 1 0 0 0" ctrlrange="0 {paper.max_thrust!r}"/>
    <general name="tau_x" site="actuation" gear="0 0 0 1 0 0" ctrlrange="-5 5"/>
    <general name="tau_y" site="actuation" gear="0 0 0 0 1 0" ctrlrange="-5 5"/>
    <general name="tau_z" site="actuation" gear="0 0 0 0 0 1" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
"""


@pytest.fixture
def two_styles(tmp_path: Path) -> tuple[Path, Path, Airframe, Airframe]:
    rotor_path = MODELS["paper_quad"]
    rotors = airframe_from_model(load_model(rotor_path), str(rotor_path))
    wrench_path = tmp_path / "paper_wrench.xml"
    wrench_path.write_text(_paper_as_net_wrench(rotors))
    wrench = airframe_from_model(load_model(wrench_path), str(wrench_path))
    return rotor_path, wrench_path, rotors, wrench


def test_both_styles_derive_the_same_vehicle_and_wrench_map(two_styles):
    _, _, rot, wr = two_styles
    assert (rot.style, wr.style) == ("rotors", "wrench")
    assert wr.mass == rot.mass
    np.testing.assert_array_equal(wr.inertia, rot.inertia)
    assert wr.max_thrust == pytest.approx(rot.max_thrust, rel=1e-15)  # the controller's thrust cap
    assert (wr.rotor_inertia, wr.rotor_speed) == (rot.rotor_inertia, rot.rotor_speed)
    np.testing.assert_allclose(wr.alloc, np.eye(4), atol=0)
    mr, mw = Mixer(rot), Mixer(wr)
    wrenches = [(rot.weight, 0, 0, 0), (1.1 * rot.weight, 0.05, -0.03, 0.01), (0.9 * rot.weight, -0.1, 0.08, -0.02),
                (rot.weight, 0.2, 0.2, 0.0), (0.7 * rot.weight, 0.0, -0.15, 0.03)]
    for w in wrenches:
        ur, uw = np.zeros(rot.nu), np.zeros(wr.nu)
        assert not mr.mix(*w, ur) and not mw.mix(*w, uw), w  # typical commands: inside both sets of limits
        np.testing.assert_allclose(rot.alloc @ ur, wr.alloc @ uw, atol=1e-12)
        np.testing.assert_allclose(wr.alloc @ uw, w, atol=1e-12)
    np.testing.assert_allclose(wr.alloc @ wr.hover_command, rot.alloc @ rot.hover_command, atol=1e-12)


def test_both_styles_fly_the_same_trajectory(two_styles):
    """3 s of a slow helix with the paper's controller, disturbances and mass drop off, no
    saturation: the per-rotor and the net-wrench model give the same flight."""
    rotor_path, wrench_path, _, _ = two_styles
    common = ["sim.duration=3", "disturbance.enabled=false", "events.mass_drop.enabled=false",
              "trajectory.kind=helix", "trajectory.helix.radius=0.2", "trajectory.helix.center=[0, 0.2, 0]",
              "trajectory.helix.climb_rate=0.05", "trajectory.helix.yaw_amplitude=0.2"]
    logs = []
    for p in (rotor_path, wrench_path):
        log = Simulation(load_config(None, [f"model.path={p}", *common])).run()
        assert log["status"] == "completed"
        assert compute_metrics(log, mass_drop_time=None)["saturation_fraction"] == 0.0
        logs.append(log)
    a, b = logs
    assert a["pos"].shape == b["pos"].shape and a["t"][-1] > 2.99
    np.testing.assert_array_equal(a["t"], b["t"])
    assert np.abs(a["pos"] - b["pos"]).max() < 1e-6
    assert np.abs(a["att"] - b["att"]).max() < 1e-6
    # (the commanded wrenches are not compared sample by sample: the sliding-mode terms sig(s)^(q/r)
    # have an infinite slope at s = 0 and turn 1e-12 m of rounding into 1e-3 N m blips of command)
    np.testing.assert_allclose(a["wrench"].mean(axis=0), b["wrench"].mean(axis=0), atol=1e-5)
    assert np.abs(a["pos"] - a["pos_ref"]).max() < 0.05  # and it is a real flight, tracking the reference


# ------------------------------------------------------------------ introspection checks added for this issue
def test_refsite_actuator_is_neither_kind(write_mjcf):
    """A site actuator with a refsite acts in the refsite's frame: not a rotor, not a body moment."""
    text = quad_mjcf(extra_body='<site name="ref"/>').replace('site="s0"', 'site="s0" refsite="ref"')
    p = write_mjcf(text, "refsite.xml")
    with pytest.raises(ModelError, match=re.escape(f"{p}: actuator 'rotor0': has a refsite")):
        airframe_from_model(load_model(p), str(p))


def test_forcerange_narrows_the_command_limits(write_mjcf):
    """MuJoCo clamps gain * ctrl to forcerange: the mixer must see the tighter of the two."""
    p = write_mjcf(quad_mjcf(actuator_attr='forcerange="0 2"'), "forcerange.xml")
    af = airframe_from_model(load_model(p), str(p))
    np.testing.assert_array_equal(af.hi, [2.0] * 4)
    np.testing.assert_array_equal(af.lo, [0.0] * 4)
    p = write_mjcf(quad_mjcf(actuator_attr='forcerange="3 4"'), "disjoint.xml")
    with pytest.raises(ModelError, match=re.escape(f"{p}: actuator 'rotor0': ctrlrange and forcerange do not overlap")):
        airframe_from_model(load_model(p), str(p))


def test_a_lagged_rotors_actrange_narrows_the_command_limits(write_mjcf):
    """With a motor lag the force is gain * act, and MuJoCo keeps act in actrange: held at ctrl 2.5 the rotor
    gives 2 N, so the mixer must see 2 (it saw 2.5 and believed in thrust that never came)."""
    import mujoco

    lag = 'dyntype="filterexact" dynprm="0.03" actlimited="true"'
    p = write_mjcf(quad_mjcf(actuator_attr=f'{lag} actrange="0 2"'), "actrange.xml")
    m = load_model(p)
    d = mujoco.MjData(m)
    m.opt.gravity[:] = 0.0
    d.ctrl[:] = 2.5
    for _ in range(2000):  # 2 s: 67 time constants
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.actuator_force, [2.0] * 4, rtol=1e-12)
    af = airframe_from_model(load_model(p), str(p))
    np.testing.assert_array_equal(af.hi, [2.0] * 4)
    np.testing.assert_array_equal(af.lo, [0.0] * 4)
    p = write_mjcf(quad_mjcf(actuator_attr=f'{lag} actrange="3 4"'), "disjoint_act.xml")
    with pytest.raises(ModelError, match=re.escape(f"{p}: actuator 'rotor0': ctrlrange and actrange do not overlap")):
        airframe_from_model(load_model(p), str(p))


def test_the_bundled_airframes_are_listed_once_per_version_of_their_folder(tmp_path) -> None:
    """Every runner resolves its model name: the folder is listed once, and again when a folder
    is added to it (its mtime changes); the dict handed out is the caller's own."""
    import os

    from quad_mj import paths

    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "scene.xml").write_text("<mujoco/>")
    first = paths._bundled(tmp_path, tmp_path.stat().st_mtime_ns)
    assert [n for n, _ in first] == ["a"]
    assert paths._bundled(tmp_path, tmp_path.stat().st_mtime_ns) is first  # (not listed again)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "scene.xml").write_text("<mujoco/>")
    st = tmp_path.stat()
    os.utime(tmp_path, ns=(st.st_atime_ns, st.st_mtime_ns + 1))  # (a coarse clock: a new version surely)
    assert [n for n, _ in paths._bundled(tmp_path, tmp_path.stat().st_mtime_ns)] == ["a", "b"]
    mine = paths.bundled_models()
    mine.clear()
    assert "paper_quad" in paths.bundled_models()
