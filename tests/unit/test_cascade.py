"""The cascade both controllers share: position GFTSM -> Eq (2.5) (corrected) -> attitude
GFTSM -> torques tau_i = I_i u_i, with tilt and thrust limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PAPER_MASS, G

from quad_mj.config import load_config
from quad_mj.controllers.cascade import invert_position
from quad_mj.controllers.gftsm import GFTSM
from quad_mj.controllers.gftsm_rbf import GFTSMRBF
from quad_mj.types import RefSample, State


def eq_2_4(ut: float, phi: float, theta: float, psi: float, m: float, g: float) -> tuple[float, float, float]:
    """Eq (2.4) in MuJoCo's z-up world (errata): (x'', y'', z'') of thrust U_t at attitude (phi, theta, psi)."""
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return ((sf * sp + cf * st * cp) * ut / m, (-sf * cp + cf * st * sp) * ut / m, cf * ct * ut / m - g)


# ---------------------------------------------------------------------------- Eq (2.5)
def test_position_inversion_round_trips_through_eq_2_4():
    rng = np.random.default_rng(8)
    m, g = PAPER_MASS, G
    for _ in range(2000):
        u4, u5 = rng.uniform(-20, 20, 2)
        u6 = rng.uniform(-g + 0.05, 20)  # U6 + g > 0
        psi = rng.uniform(-math.pi, math.pi)
        ut, phi, theta = invert_position(u4, u5, u6, psi, m, g)
        assert ut > 0 and abs(phi) < math.pi / 2 and abs(theta) < math.pi / 2
        np.testing.assert_allclose(eq_2_4(ut, phi, theta, psi, m, g), (u4, u5, u6), atol=1e-9, rtol=0)


def test_inversion_of_pure_gravity_compensation_is_level_hover():
    ut, phi, theta = invert_position(0.0, 0.0, 0.0, 1.234, PAPER_MASS, G)
    assert ut == pytest.approx(PAPER_MASS * G) and phi == 0.0 and theta == 0.0


def test_forward_acceleration_pitches_nose_down_in_z_up_frame():
    """x'' > 0 at yaw 0 needs a positive pitch (thrust tilted towards +x); y'' > 0 a negative roll."""
    _, phi, theta = invert_position(1.0, 0.0, 0.0, 0.0, PAPER_MASS, G)
    assert theta > 0 and phi == pytest.approx(0.0, abs=1e-15)
    _, phi, theta = invert_position(0.0, 1.0, 0.0, 0.0, PAPER_MASS, G)
    assert phi < 0 and theta == pytest.approx(0.0, abs=1e-15)


# ---------------------------------------------------------------------------- the controllers
@pytest.fixture
def ccfg():
    return load_config().controller


def _state(**kw) -> State:
    st = State()
    for k, v in kw.items():
        setattr(st, k, v)
    return st


def _ref(**kw) -> RefSample:
    r = RefSample()
    for k, v in kw.items():
        setattr(r, k, v)
    return r


@pytest.mark.parametrize("cls", [GFTSM, GFTSMRBF])
def test_at_rest_on_the_reference_the_command_is_hover(cls, paper_airframe, ccfg):
    c = cls(paper_airframe, ccfg, 0.001)
    c.reset()
    c.update(0.0, _state(z=1.0), _ref(z=1.0))
    assert c.ut == pytest.approx(paper_airframe.weight, rel=1e-12)
    assert (c.tx, c.ty, c.tz) == (0.0, 0.0, 0.0)
    assert (c.roll_d, c.pitch_d, c.yaw_d) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("cls", [GFTSM, GFTSMRBF])
@pytest.mark.parametrize("ex, ey, yaw", [(100.0, 0.0, 0.0), (-30.0, 70.0, 0.7), (3.0, -3.0, -2.5)])
def test_tilt_limit_is_respected(cls, paper_airframe, ccfg, ex, ey, yaw):
    c = cls(paper_airframe, ccfg, 0.001)
    c.reset()
    c.update(0.0, _state(yaw=yaw), _ref(x=ex, y=ey, yaw=yaw))
    tilt = math.degrees(math.acos(math.cos(c.roll_d) * math.cos(c.pitch_d)))
    assert tilt <= ccfg.limits.max_tilt_deg + 1e-9, f"commanded tilt {tilt:.3f} deg"
    assert c.saturated
    if abs(ex) > 10:  # far away: the limit is reached, not just respected
        assert tilt == pytest.approx(ccfg.limits.max_tilt_deg, abs=1e-6)
    # the thrust direction points at the reference (horizontally)
    R_z = (math.cos(yaw) * math.sin(c.pitch_d) * math.cos(c.roll_d) + math.sin(yaw) * math.sin(c.roll_d),
           math.sin(yaw) * math.sin(c.pitch_d) * math.cos(c.roll_d) - math.cos(yaw) * math.sin(c.roll_d))
    cosang = (R_z[0] * ex + R_z[1] * ey) / math.hypot(*R_z) / math.hypot(ex, ey)
    assert cosang == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("cls", [GFTSM, GFTSMRBF])
def test_thrust_cap_is_respected(cls, paper_airframe, ccfg):
    cap = ccfg.limits.max_thrust_frac * paper_airframe.max_thrust
    c = cls(paper_airframe, ccfg, 0.001)
    c.reset()
    c.update(0.0, _state(), _ref(z=100.0))  # far below the reference: climb as hard as allowed
    assert c.ut == pytest.approx(cap, rel=1e-12) and c.saturated
    c.update(0.001, _state(), _ref(x=50.0, z=100.0))
    assert c.ut <= cap * (1 + 1e-12)


@pytest.mark.parametrize("cls", [GFTSM, GFTSMRBF])
def test_no_free_fall_command(cls, paper_airframe, ccfg):
    """Far above the reference U6 + g is held at min_vertical_accel g: U_t = 0.2 m g, level."""
    c = cls(paper_airframe, ccfg, 0.001)
    c.reset()
    c.update(0.0, _state(z=100.0), _ref())
    assert c.ut == pytest.approx(ccfg.limits.min_vertical_accel * PAPER_MASS * G, rel=1e-12)
    assert c.saturated and c.roll_d == 0.0 and c.pitch_d == 0.0


@pytest.mark.parametrize("cls", [GFTSM, GFTSMRBF])
def test_attitude_errors_give_restoring_torques_in_torque_units(cls, paper_airframe, ccfg):
    ix, iy, iz = paper_airframe.inertia_diag
    c = cls(paper_airframe, ccfg, 0.001)
    c.reset()
    c.update(0.0, _state(roll=0.1, pitch=-0.05, yaw=0.2), _ref())
    assert c.tx < 0 and c.ty > 0 and c.tz < 0
    assert c.tx == pytest.approx(ix * c.u[3]) and c.ty == pytest.approx(iy * c.u[4])
    assert c.tz == pytest.approx(iz * c.u[5])


def test_gftsm_equivalent_control_stays_finite_as_the_error_crosses_zero(paper_airframe, ccfg):
    """Errata (Eq 2.10): the singular term is bounded, so z errors of 0, +-1e-300 give finite commands."""
    c = GFTSM(paper_airframe, ccfg, 0.001)
    uts = []
    for ez in (1e-3, 1e-9, 1e-300, 0.0, -0.0, -1e-300, -1e-9, -1e-3):
        c.reset()
        c.update(0.0, _state(z=ez, vz=0.5, roll=ez, droll=0.5), _ref())
        assert all(math.isfinite(v) for v in (c.ut, c.tx, c.ty, c.tz)), ez
        uts.append(c.ut)
    # and bounded: nothing like the 1e170 that |e|^{q/r - 1} would give at e = 1e-300
    assert max(uts) < paper_airframe.max_thrust


def test_yaw_error_is_wrapped(paper_airframe, ccfg):
    """yaw = pi - 0.1, yaw_d = -pi + 0.1 is an error of -0.2 rad, not 2 pi - 0.2."""
    a = GFTSM(paper_airframe, ccfg, 0.001)
    a.reset()
    a.update(0.0, _state(yaw=math.pi - 0.1), _ref(yaw=-math.pi + 0.1))
    b = GFTSM(paper_airframe, ccfg, 0.001)
    b.reset()
    b.update(0.0, _state(yaw=0.0), _ref(yaw=0.2))
    assert a.tz > 0
    assert a.tz == pytest.approx(b.tz, rel=1e-9)
    assert a.s[5] == pytest.approx(b.s[5], rel=1e-9)


def test_yaw_error_of_exactly_pi_wraps_to_plus_pi(paper_airframe, ccfg):
    c = GFTSM(paper_airframe, ccfg, 0.001)
    c.reset()
    c.update(0.0, _state(yaw=math.pi / 2), _ref(yaw=-math.pi / 2))
    assert c.s[5] > 0  # e = +pi, e' = 0: s = alpha pi + beta pi^{q/r} > 0


@pytest.mark.parametrize("cls", [GFTSM, GFTSMRBF])
def test_reset_restores_the_initial_state(cls, paper_airframe, ccfg):
    c = cls(paper_airframe, ccfg, 0.001)
    c.reset()
    st, ref = _state(x=0.3, z=-0.2, roll=0.05, droll=0.1), _ref(x=1.0, y=0.5, yaw=0.3)
    c.update(0.0, st, ref)
    first = (c.ut, c.tx, c.ty, c.tz, c.roll_d, c.pitch_d)
    for k in range(1, 50):
        c.update(k * 0.001, st, ref)
    assert (c.ut, c.tx, c.ty, c.tz) != first[:4]
    c.reset()
    if cls is GFTSMRBF:
        assert not c.net.weights.any()
    c.update(0.0, st, ref)
    assert (c.ut, c.tx, c.ty, c.tz, c.roll_d, c.pitch_d) == first


def test_rbf_controller_uses_no_model_knowledge(paper_airframe, ccfg):
    """The roll channel's drift f_1 = theta' psi' a_1 - theta' a_2 Omega_r (Eq 2.3): the baseline
    cancels it with the nominal model, GFTSM-RBF does not know it (its u_eq is W^T h, zero at start)."""
    ix, iy, iz = paper_airframe.inertia_diag
    a1 = (iy - iz) / ix
    a2_omega = paper_airframe.rotor_inertia * paper_airframe.rotor_speed / ix
    dth, dpsi = 2.0, 3.0
    f1 = dth * dpsi * a1 - dth * a2_omega
    for cls in (GFTSM, GFTSMRBF):
        u_roll = []
        for rates in ({}, {"dpitch": dth, "dyaw": dpsi}):
            c = cls(paper_airframe, ccfg, 0.001)
            c.reset()
            c.update(0.0, _state(roll=0.1, **rates), _ref())
            u_roll.append(c.u[3])
        if cls is GFTSM:
            assert u_roll[1] - u_roll[0] == pytest.approx(-f1, rel=1e-12)
        else:
            assert u_roll[1] == u_roll[0]
