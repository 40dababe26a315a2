"""The cascaded PID (controllers/pid.py, PX4's multicopter cascade) as a specification: hover
equilibrium, the designed step responses of the position and attitude loops, anti-windup on
both integrators, yaw across +-pi, the shared limits, bad params, and the paper scenario."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from quad_mj.analysis.metrics import compute_metrics
from quad_mj.config import load_config
from quad_mj.controllers.pid import I_FACTOR_RATE, PID
from quad_mj.errors import ConfigError
from quad_mj.sim.simulation import Simulation


def _ctrl(af, *over: str, dt: float = 1e-3) -> PID:
    cfg = load_config(None, ["controller.name=pid", *over])
    c = PID(af, cfg.controller, dt)
    c.reset()
    return c


def _quat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * a)])


def _state(pos=(0, 0, 0), vel=(0, 0, 0), q=(1, 0, 0, 0), w=(0, 0, 0)) -> np.ndarray:
    st = np.zeros(20)
    st[1:4], st[4:7], st[13:16], st[16:20] = pos, vel, w, q
    return st


def _ref(pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0) -> np.ndarray:
    return np.array([*pos, *vel, *acc, yaw, yaw_rate, 0.0], dtype=float)


def _second_order(omega: float, zeta: float) -> tuple[float, float]:
    """(overshoot fraction, first-peak time) of a second-order step response."""
    wd = omega * math.sqrt(1 - zeta * zeta)
    return math.exp(-zeta * omega * math.pi / wd), math.pi / wd


# ------------------------------------------------------------------ equilibrium
@pytest.mark.parametrize("yaw", [0.0, 1.0, -3.0])
def test_hover_at_the_reference_gives_weight_and_no_torque_and_no_windup(paper_airframe, yaw):
    af = paper_airframe
    c = _ctrl(af)
    st, rf = _state(pos=(1, 2, 3), q=_quat([0, 0, 1], yaw)), _ref(pos=(1, 2, 3), yaw=yaw)
    for _ in range(100):
        c.tick(st, rf)
    assert c.ut == pytest.approx(af.mass * af.gravity, rel=1e-12)
    assert max(abs(c.tx), abs(c.ty), abs(c.tz)) < 1e-12
    assert np.abs(c.vel_int).max() == 0.0 and np.abs(c.rate_int).max() < 1e-14


# ------------------------------------------------------------------ designed closed-loop dynamics
def test_vertical_step_has_the_designed_frequency_and_damping(paper_airframe):
    """P on position, P on velocity (I, D off), attitude level: z'' = K_v (K_p e - z'), so
    omega_n = sqrt(K_p K_v) and zeta = K_v / (2 omega_n)."""
    af = paper_airframe
    c = _ctrl(af, "controller.params.pos_p=[4, 4, 4]", "controller.params.vel_p=[4, 4, 4]",
              "controller.params.vel_i=[0, 0, 0]", "controller.params.vel_d=[0, 0, 0]", dt=1e-4)
    dt, z, vz, ys = 1e-4, 0.01, 0.0, []
    for _ in range(int(3.0 / dt)):
        c.tick(_state(pos=(0, 0, z), vel=(0, 0, vz)), _ref())
        vz += (c.ut / af.mass - af.gravity) * dt
        z += vz * dt
        ys.append(z / 0.01)
    k = int(np.argmin(ys))
    os_exp, tp_exp = _second_order(4.0, 0.5)
    assert -ys[k] == pytest.approx(os_exp, rel=0.02) and k * dt == pytest.approx(tp_exp, rel=0.02)


def test_roll_step_has_the_designed_frequency_and_damping(paper_airframe):
    """Attitude P then rate P (I, D off) about body x: phi'' = K_w (K_att (-phi) - phi'), so
    omega_n = sqrt(K_att K_w) and zeta = K_w / (2 omega_n)."""
    af = paper_airframe
    c = _ctrl(af, "controller.params.att_p=[16, 16, 2.8]", "controller.params.rate_p=[16, 16, 11]",
              "controller.params.rate_i=[0, 0, 0]", "controller.params.rate_d=[0, 0, 0]", dt=1e-4)
    dt, phi, p, ys = 1e-4, 0.01, 0.0, []
    for _ in range(int(1.0 / dt)):
        c.tick(_state(q=_quat([1, 0, 0], phi), w=(p, 0, 0)), _ref())
        p += c.tx / af.inertia[0, 0] * dt
        phi += p * dt
        ys.append(phi / 0.01)
    k = int(np.argmin(ys))
    os_exp, tp_exp = _second_order(16.0, 0.5)
    assert -ys[k] == pytest.approx(os_exp, rel=0.02) and k * dt == pytest.approx(tp_exp, rel=0.02)


# ------------------------------------------------------------------ anti-windup
def test_vertical_integrator_stops_while_the_thrust_is_at_a_limit(paper_airframe):
    c = _ctrl(paper_airframe)
    for target in (20.0, -20.0):  # climb: thrust at its cap; dive: at the no-free-fall floor
        c.reset()
        for _ in range(2000):
            c.tick(_state(), _ref(pos=(0, 0, target)))
        assert c.saturated and c.vel_int[2] == 0.0
    c.reset()
    for _ in range(2000):  # within the limits it integrates (0.1 m low: K_i e_v dt per tick)
        c.tick(_state(), _ref(pos=(0, 0, 0.1)))
    p = c.params
    assert not c.saturated and c.vel_int[2] == pytest.approx(2000 * 1e-3 * p.vel_i[2] * p.pos_p[2] * 0.1, rel=1e-9)


def test_horizontal_tracking_anti_windup_holds_the_integrator_at_its_fixed_point(paper_airframe):
    """Held 0.8 m behind in x, the tilt limit caps T_x at tan(35 deg) g; tracking anti-windup
    e_aw = e_v - (2 / K_v)(a_x - T_x) stops the integrator where e_aw = 0: I = T_x - K_v e_v / 2
    (2.87 m/s^2), far below what plain integration would reach (K_i e_v t = 96 after 60 s)."""
    af = paper_airframe
    c = _ctrl(af)
    p = c.params
    for _ in range(60000):
        c.tick(_state(), _ref(pos=(0.8, 0, 0)))
    assert c.saturated
    ev = p.pos_p[0] * 0.8
    t_x = math.tan(math.radians(c.cfg.limits.max_tilt_deg)) * af.gravity
    assert c.vel_int[0] == pytest.approx(t_x - p.vel_p[0] * ev / 2, rel=1e-6)
    assert abs(c.vel_int[0]) < p.vel_i_limit


def test_rate_integrator_is_bounded_and_fades_for_large_rate_errors(paper_airframe):
    c = _ctrl(paper_airframe)
    lim = c.params.rate_i_limit[0]
    for _ in range(5000):  # 1 rad/s of roll-rate error held for 5 s: I reaches its bound and stays
        c.tick(_state(w=(-1.0, 0, 0)), _ref())
    assert c.rate_int[0] == pytest.approx(lim, rel=1e-12)
    c.reset()
    for _ in range(1000):  # beyond 400 deg/s of error PX4's i_factor is 0: no integration at all
        c.tick(_state(w=(-1.2 * I_FACTOR_RATE, 0, 0)), _ref())
    assert c.rate_int[0] == 0.0


# ------------------------------------------------------------------ yaw and limits
def test_yaw_error_takes_the_short_way_across_pi(paper_airframe):
    """0.1 rad short of the reference through +-pi: the yaw-rate setpoint is the small positive
    one, K_yaw / w 2 sin(w 0.1 / 2) with PX4's yaw weight w (~ K_yaw 0.1), not a turn the long way."""
    c = _ctrl(paper_airframe)
    c.tick(_state(q=_quat([0, 0, 1], math.pi - 0.05)), _ref(yaw=-math.pi + 0.05))
    w, k = c.params.yaw_weight, c.params.att_p[2]
    assert c.rate_sp[2] == pytest.approx(k / w * 2 * math.sin(w * 0.1 / 2), rel=1e-9)
    assert c.tz > 0


def test_limits_of_the_cascade_bound_tilt_and_thrust(paper_airframe):
    af = paper_airframe
    c = _ctrl(af)
    lim = c.cfg.limits
    for err in ((5.0, 0.0, 0.0), (-3.0, 4.0, 0.0), (0.0, 0.0, 20.0), (2.0, 2.0, 20.0)):
        c.reset()
        c.tick(_state(), _ref(pos=err))
        tilt = math.degrees(math.acos(math.cos(c.roll_d) * math.cos(c.pitch_d)))
        assert tilt <= lim.max_tilt_deg + 1e-9
        assert c.ut <= lim.max_thrust_frac * af.max_thrust * (1 + 1e-12)
        assert c.saturated
    c.reset()
    c.tick(_state(), _ref(pos=(0.0, 0.0, -50.0)))  # a dive: U_t stays at the no-free-fall floor
    assert c.ut == pytest.approx(af.mass * lim.min_vertical_accel * af.gravity)
    c.reset()
    c.tick(_state(), _ref(pos=(50.0, 0.0, 50.0)))  # both: vertical first, nothing left for x
    assert c.ut == pytest.approx(lim.max_thrust_frac * af.max_thrust) and abs(c.pitch_d) < 1e-12


@pytest.mark.parametrize("key, value, msg", [
    ("pos_p", "[1, 2]", "controller.params.pos_p: needs 3 values"),
    ("rate_p", "[26, 0, 11]", "controller.params.rate_p: every value must be > 0"),
    ("vel_i", "[1, -1, 1]", "controller.params.vel_i: every value must be >= 0"),
    ("yaw_weight", "1.5", "controller.params.yaw_weight: must be in (0, 1]"),
    ("rate_d_cutoff_hz", "0", "controller.params.rate_d_cutoff_hz: must be > 0"),
    ("vel_pp", "[1, 1, 1]", "controller.params.vel_pp: unknown key (did you mean 'controller.params.vel_p'?)"),
])
def test_bad_params_name_the_key(key, value, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        load_config(None, ["controller.name=pid", f"controller.params.{key}={value}"])


# ------------------------------------------------------------------ flight
def test_paper_scenario_integral_action_removes_the_drop_offset():
    """The velocity integrator learns the drop (unlike se3, which keeps f g / k_x): the helix is
    tracked and the mean z error over the last 5 s is below 1 cm."""
    cfg = load_config(None, ["controller.name=pid"])
    log = Simulation(cfg).run()
    assert log["status"] == "completed"
    met = compute_metrics(log, mass_drop_time=cfg.events.mass_drop.time)
    assert met["steady_err_z"] < 0.01
    assert max(met["rmse_x"], met["rmse_y"]) < 0.02
    assert met["z_recovery_time"] is not None


@pytest.mark.parametrize("module", ["pid", "se3"])
def test_params_are_parsed_once_not_per_tick(module, monkeypatch):
    """controller.params become the controller's Params dataclass once, when the controller is
    built (phase two of the config: quad_mj.controllers.base.make_controller); the ticks only
    read the workspace (a run of 200 ticks parses them exactly once)."""
    import importlib

    import quad_mj.cfgbase as cfgbase

    mod = importlib.import_module(f"quad_mj.controllers.{module}")
    params_cls = {"pid": "PIDParams", "se3": "SE3Params"}[module]
    cfg = load_config(None, [f"controller.name={module}", "sim.duration=0.2"])
    calls = []
    real = cfgbase.from_dict

    def counting(*a, **kw):
        if a[0] is getattr(mod, params_cls):
            calls.append(a[0])
        return real(*a, **kw)

    monkeypatch.setattr(cfgbase, "from_dict", counting)
    sim = Simulation(cfg)
    log = sim.run()
    assert log["status"] == "completed" and len(log["t"]) >= 200
    assert len(calls) == 1
    assert isinstance(sim.controller.params, getattr(mod, params_cls))
