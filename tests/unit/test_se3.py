"""The geometric SE(3) controller (controllers/se3.py, Lee, Leok & McClamroch 2010) as a
specification: hover equilibrium, the SO(3) attitude error, the designed closed-loop dynamics,
the shared limits, yaw across +-pi, the paper scenario's steady z error after the drop, and
RotorPy's SE3Control (an implementation no one here wrote) state by state."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from quad_mj.analysis.metrics import compute_metrics
from quad_mj.config import load_config
from quad_mj.controllers.base import get_controller, load_module
from quad_mj.controllers.se3 import SE3, attitude_error, desired_rotation
from quad_mj.errors import ConfigError
from quad_mj.sim.simulation import Simulation
from quad_mj.types import RefSample, State

ROOT = Path(__file__).resolve().parents[2]


def _ctrl(af, *over: str) -> SE3:
    cfg = load_config(None, ["controller.name=se3", *over])
    c = SE3(af, cfg.controller, 1e-3)
    c.reset()
    return c


def _quat(axis, angle: float) -> np.ndarray:
    """wxyz of a rotation by ``angle`` (rad) about ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * a)])


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _state(pos=(0, 0, 0), vel=(0, 0, 0), q=(1, 0, 0, 0), w=(0, 0, 0)) -> np.ndarray:
    st = np.zeros(20)
    st[1:4], st[4:7], st[13:16], st[16:20] = pos, vel, w, q
    return st


def _ref(pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0, yaw_acc=0.0) -> np.ndarray:
    return np.array([*pos, *vel, *acc, yaw, yaw_rate, yaw_acc], dtype=float)


def _vee(s: np.ndarray) -> np.ndarray:
    return np.array([s[2, 1], s[0, 2], s[1, 0]])


# ------------------------------------------------------------------ equilibrium and the maths
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_hover_at_the_reference_gives_weight_and_no_torque(paper_airframe, yaw):
    c = _ctrl(paper_airframe)
    c.tick(_state(pos=(1, 2, 3), q=_quat([0, 0, 1], yaw)), _ref(pos=(1, 2, 3), yaw=yaw))
    assert c.ut == pytest.approx(paper_airframe.mass * paper_airframe.gravity, rel=1e-12)
    assert max(abs(c.tx), abs(c.ty), abs(c.tz)) < 1e-12
    assert np.abs(c.e_R).max() < 1e-12


def test_attitude_error_is_lees_formula_and_zero_at_the_desired_attitude():
    rng = np.random.default_rng(1)
    for _ in range(20):
        r = _rot(_quat(rng.normal(size=3), rng.uniform(-3, 3)))
        rd = _rot(_quat(rng.normal(size=3), rng.uniform(-3, 3)))
        expected = 0.5 * _vee(rd.T @ r - r.T @ rd)  # Lee Eq 10
        got = attitude_error(*r.ravel(), *rd.ravel())
        np.testing.assert_allclose(got, expected, atol=1e-14)
        np.testing.assert_allclose(attitude_error(*rd.ravel(), *rd.ravel()), 0.0, atol=1e-15)
    # a small rotation theta away from R_d: e_R = theta (to first order)
    rd = _rot(_quat([1, 2, 3], 0.4))
    theta = np.array([0.01, -0.02, 0.015])
    r = rd @ _rot(_quat(theta, np.linalg.norm(theta)))
    np.testing.assert_allclose(attitude_error(*r.ravel(), *rd.ravel()), theta, rtol=1e-3)


def test_desired_rotation_puts_thrust_along_the_force_and_the_nose_towards_the_yaw():
    for a, psi in (((0.0, 0.0, 9.81), 0.3), ((2.0, -1.0, 8.0), -1.2), ((-3.0, 4.0, 12.0), 3.0)):
        rd = np.array(desired_rotation(*a, psi)).reshape(3, 3)
        np.testing.assert_allclose(rd.T @ rd, np.eye(3), atol=1e-14)
        assert np.linalg.det(rd) == pytest.approx(1.0)
        np.testing.assert_allclose(rd[:, 2], np.array(a) / np.linalg.norm(a), atol=1e-14)
        # b1c = (cos psi, sin psi, 0) lies in the plane of b1d and b3d, on b1d's side (Lee: b2d _|_ b1c)
        b1c = np.array([math.cos(psi), math.sin(psi), 0.0])
        assert abs(rd[:, 1] @ b1c) < 1e-14 and rd[:, 0] @ b1c > 0


def test_yaw_error_takes_the_short_way_across_pi(paper_airframe):
    c = _ctrl(paper_airframe)
    c.tick(_state(q=_quat([0, 0, 1], math.pi - 0.05)), _ref(yaw=-math.pi + 0.05))
    # the vehicle is 0.1 rad short of the reference (through pi): e_R_z = -sin(0.1), torque positive
    assert c.e_R[2] == pytest.approx(-math.sin(0.1), rel=1e-9)
    assert c.tz > 0


# ------------------------------------------------------------------ designed closed-loop dynamics
def _overshoot_and_peak(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(overshoot as a fraction of the step, time of the first peak) of a response from 1 to 0."""
    k = int(np.argmin(y))
    return -float(y[k]), float(t[k])


def _second_order(omega: float, zeta: float) -> tuple[float, float]:
    wd = omega * math.sqrt(1 - zeta * zeta)
    return math.exp(-zeta * omega * math.pi / wd), math.pi / wd


def test_vertical_step_has_the_designed_frequency_and_damping(paper_airframe):
    """z'' = U_t/m - g with the attitude held level: omega_n = sqrt(k_x), zeta = k_v / (2 sqrt(k_x))."""
    c = _ctrl(paper_airframe, "controller.params.k_x=[16, 16, 16]", "controller.params.k_v=[4, 4, 4]")
    m, g, dt = paper_airframe.mass, paper_airframe.gravity, 1e-4
    z, vz, ts, zs = 0.01, 0.0, [], []
    ref = _ref()
    for k in range(int(3.0 / dt)):
        c.tick(_state(pos=(0, 0, z), vel=(0, 0, vz)), ref)
        vz += (c.ut / m - g) * dt
        z += vz * dt
        ts.append(k * dt)
        zs.append(z / 0.01)
    os_, tp = _overshoot_and_peak(np.array(ts), np.array(zs))
    os_exp, tp_exp = _second_order(4.0, 0.5)
    assert os_ == pytest.approx(os_exp, rel=0.02) and tp == pytest.approx(tp_exp, rel=0.02)


def test_roll_step_has_the_designed_frequency_and_damping(paper_airframe):
    """J w' = tau - w x J w about body x: omega_n = sqrt(k_R), zeta = k_Omega / (2 sqrt(k_R))."""
    c = _ctrl(paper_airframe, "controller.params.k_R=[100, 100, 100]", "controller.params.k_Omega=[10, 10, 10]")
    ix, dt = paper_airframe.inertia[0, 0], 1e-4
    phi, p, ts, ys = 0.01, 0.0, [], []
    ref = _ref()
    for k in range(int(1.0 / dt)):
        c.tick(_state(q=_quat([1, 0, 0], phi), w=(p, 0, 0)), ref)
        p += c.tx / ix * dt
        phi += p * dt
        ts.append(k * dt)
        ys.append(phi / 0.01)
    os_, tp = _overshoot_and_peak(np.array(ts), np.array(ys))
    os_exp, tp_exp = _second_order(10.0, 0.5)
    assert os_ == pytest.approx(os_exp, rel=0.02) and tp == pytest.approx(tp_exp, rel=0.02)


# ------------------------------------------------------------------ limits
def test_limits_of_the_cascade_bound_tilt_and_thrust(paper_airframe):
    af = paper_airframe
    c = _ctrl(af)
    lim = c.cfg.limits
    for err in ((5.0, 0.0, 0.0), (-3.0, 4.0, 0.0), (0.0, 0.0, -20.0), (2.0, 2.0, -20.0)):
        c.tick(_state(), _ref(pos=err))
        tilt = math.degrees(math.acos(math.cos(c.roll_d) * math.cos(c.pitch_d)))
        assert tilt <= lim.max_tilt_deg + 1e-9
        assert c.ut <= lim.max_thrust_frac * af.max_thrust + 1e-12
        assert c.saturated
    c.tick(_state(), _ref(pos=(0.0, 0.0, -50.0)))  # a dive: U_t stays at the no-free-fall floor
    assert c.ut == pytest.approx(af.mass * lim.min_vertical_accel * af.gravity)


@pytest.mark.parametrize("key, value, msg", [
    ("k_x", "[1, 2]", "controller.params.k_x: needs 3 values"),
    ("k_R", "[310, 0, 310]", "controller.params.k_R: every gain must be > 0"),
    ("k_v", "fast", "controller.params.k_v: expected a list"),
    ("kx", "[1, 1, 1]", "controller.params.kx: unknown key (did you mean 'controller.params.k_x'?)"),
])
def test_bad_params_name_the_key(key, value, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        load_config(None, ["controller.name=se3", f"controller.params.{key}={value}"])


# ------------------------------------------------------------------ flights
def test_paper_scenario_keeps_the_steady_z_error_the_drop_predicts():
    """No integrator: after a drop of fraction f the nominal-mass thrust leaves e_z = f g / k_x,z
    ((1 - k_x e_z / g) / (1 - f) = 1), the 'steady-state error' the paper shows for its baseline."""
    cfg = load_config(None, ["controller.name=se3"])
    log = Simulation(cfg).run()
    assert log["status"] == "completed"
    md = cfg.events.mass_drop
    met = compute_metrics(log, mass_drop_time=md.time)
    expected = md.fraction * 9.81 / SE3.Params().k_x[2]
    assert met["steady_err_z"] == pytest.approx(expected, rel=0.03)
    assert met["rmse_x"] < 0.02 and met["rmse_y"] < 0.02


# ------------------------------------------------------------------ the oracle: RotorPy's SE3Control
def _rotorpy_controller(af, *over: str):
    pytest.importorskip("rotorpy")
    load_module(str(ROOT / "examples" / "rotorpy_se3.py"))
    cfg = load_config(None, ["controller.name=rotorpy_se3", f"controller.module={ROOT / 'examples' / 'rotorpy_se3.py'}",
                             *over])
    return get_controller("rotorpy_se3")(af, cfg.controller, 1e-3)


def _objects(st: np.ndarray, rf: np.ndarray) -> tuple[State, RefSample]:
    s, r = State(), RefSample()
    for i, k in enumerate(State.__slots__):
        setattr(s, k, float(st[i]))
    for i, k in enumerate(RefSample.__slots__):
        setattr(r, k, float(rf[i]))
    return s, r


def _random_case(rng: np.random.Generator, yaw_rate: bool) -> tuple[np.ndarray, np.ndarray]:
    q = _quat(rng.normal(size=3), rng.uniform(0, math.radians(30)))
    st = _state(pos=rng.uniform(-0.1, 0.1, 3), vel=rng.uniform(-0.2, 0.2, 3), q=q, w=rng.uniform(-2, 2, 3))
    rf = _ref(acc=rng.uniform(-1, 1, 3), yaw=rng.uniform(-math.pi, math.pi),
              yaw_rate=rng.uniform(-1, 1) if yaw_rate else 0.0, yaw_acc=rng.uniform(-1, 1) if yaw_rate else 0.0)
    return st, rf


# limits that never bind for the random cases (RotorPy has none)
_WIDE = ["controller.limits.max_tilt_deg=89", "controller.limits.min_vertical_accel=0.01",
         "controller.limits.max_thrust_frac=1.0"]


_OTHER_GAINS = ["controller.params.k_x=[3, 4, 5]", "controller.params.k_v=[2, 3, 4]",
                "controller.params.k_R=[200, 250, 100]", "controller.params.k_Omega=[30, 40, 20]"]


@pytest.mark.parametrize("model", ["paper_quad", "x250"])
@pytest.mark.parametrize("gains", [[], _OTHER_GAINS])
def test_wrench_equals_rotorpys_se3control(model, gains):
    """Same states, references and gains: quad-mj's se3 and RotorPy 3.0.0's SE3Control (through
    examples/rotorpy_se3.py) give the same thrust and torques, when the reference yaw rate is 0
    (RotorPy's w_des = (0, 0, psi_d') is then Lee's R^T R_d Omega_d too)."""
    from quad_mj.paths import resolve_model
    from quad_mj.vehicle.airframe import airframe_from_model
    from quad_mj.vehicle.mjcf import load_model

    path = resolve_model(model)
    af = airframe_from_model(load_model(path), str(path))
    oracle = _rotorpy_controller(af, *_WIDE, *gains)
    ours = _ctrl(af, *_WIDE, *gains)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        st, rf = _random_case(rng, yaw_rate=False)
        ours.tick(st, rf)
        assert not ours.saturated
        oracle.update(0.0, *_objects(st, rf))
        a = np.array([ours.ut, ours.tx, ours.ty, ours.tz])
        b = np.array([oracle.ut, oracle.tx, oracle.ty, oracle.tz])
        scale = np.array([af.weight, *(np.diag(af.inertia) * 310.0)])  # N and N m of a unit error
        worst = max(worst, float(np.max(np.abs(a - b) / scale)))
    assert worst < 1e-12, worst


def test_with_a_yaw_rate_the_only_difference_is_the_desired_angular_velocity(paper_airframe):
    """With psi_d' != 0 Lee's e_Omega = Omega - psi_d' R^T e3 and the feed-forward terms differ
    from RotorPy's Omega - (0, 0, psi_d'); adding exactly that difference recovers RotorPy's torque."""
    af = paper_airframe
    oracle = _rotorpy_controller(af, *_WIDE)
    ours = _ctrl(af, *_WIDE)
    p = ours.params
    jm = np.asarray(af.inertia)
    rng = np.random.default_rng(3)
    for _ in range(50):
        st, rf = _random_case(rng, yaw_rate=True)
        ours.tick(st, rf)
        oracle.update(0.0, *_objects(st, rf))
        r, w = _rot(st[16:20]), st[13:16]
        wd = rf[10] * r[2]  # psi_d' R^T e3
        ours_minus_rp = jm @ (np.array(p.k_Omega) * (wd - [0, 0, rf[10]]) - np.cross(w, wd) + rf[11] * r[2])
        np.testing.assert_allclose([ours.tx, ours.ty, ours.tz],
                                   np.array([oracle.tx, oracle.ty, oracle.tz]) + ours_minus_rp, atol=1e-14)
        assert ours.ut == pytest.approx(oracle.ut, rel=1e-13)
