"""The airframe is read from the MJCF file: the paper's Table 1 and Section 2.1 must come
back out of the bundled model, and models that cannot fly are rejected by name."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from conftest import PAPER_ARM, PAPER_INERTIA, PAPER_MASS, PAPER_YAW_PER_N, G, quad_mjcf

from quad_mj.errors import ModelError
from quad_mj.paths import resolve_model
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model


# ---------------------------------------------------------------------------- the paper's model
def test_mass_and_inertia_are_table_1(paper_airframe):
    af = paper_airframe
    assert af.mass == pytest.approx(PAPER_MASS, abs=1e-12)
    np.testing.assert_allclose(af.inertia, np.diag(PAPER_INERTIA), atol=1e-12)
    np.testing.assert_allclose(af.inertia_diag, PAPER_INERTIA, atol=1e-12)
    np.testing.assert_allclose(af.com_offset, 0.0, atol=1e-12)
    assert af.gravity == pytest.approx(G)


def test_allocation_is_section_2_1_matrix(paper_airframe):
    """U_t = sum F; U_phi = l (F4 - F2); U_theta = l (F1 - F3); U_psi = (c/b)(-F1 + F2 - F3 + F4)."""
    l, k = PAPER_ARM, PAPER_YAW_PER_N
    expected = np.array([[1, 1, 1, 1], [0, -l, 0, l], [l, 0, -l, 0], [-k, k, -k, k]], dtype=float)
    np.testing.assert_allclose(paper_airframe.alloc, expected, atol=1e-12)
    assert paper_airframe.style == "rotors"
    assert paper_airframe.nu == 4


def test_hover_command_is_mg_over_4_each(paper_airframe):
    np.testing.assert_allclose(paper_airframe.hover_command, [PAPER_MASS * G / 4] * 4, rtol=1e-12)
    np.testing.assert_allclose(paper_airframe.alloc @ paper_airframe.hover_command,
                               [PAPER_MASS * G, 0, 0, 0], atol=1e-12)


def test_thrust_limits_and_thrust_to_weight(paper_airframe):
    af = paper_airframe
    np.testing.assert_array_equal(af.lo, [0.0] * 4)
    np.testing.assert_array_equal(af.hi, [2.5] * 4)
    assert af.max_thrust == pytest.approx(10.0)
    assert af.thrust_to_weight == pytest.approx(4 * 2.5 / (PAPER_MASS * G), rel=1e-12)
    assert round(af.thrust_to_weight, 2) == 2.18


def test_rotor_spins_alternate(paper_airframe):
    """Rotors (1, 3) and (2, 4) form the two counter-rotating groups of Section 2.1."""
    spins = [r.spin for r in paper_airframe.rotors]
    assert spins == [1, -1, 1, -1]  # 1 and 3 counter-clockwise (react with -c/b), 2 and 4 clockwise
    assert sum(spins) == 0
    for r in paper_airframe.rotors:
        assert abs(r.yaw_per_newton) == pytest.approx(PAPER_YAW_PER_N)
        assert np.linalg.norm(r.position) == pytest.approx(PAPER_ARM)
        np.testing.assert_allclose(r.axis, [0, 0, 1], atol=1e-12)


def test_rotor_inertia_and_speed_from_custom_numerics(paper_airframe, write_mjcf):
    assert paper_airframe.rotor_inertia == pytest.approx(0.0028)  # Table 1 I_r
    assert paper_airframe.rotor_speed == pytest.approx(1.0)  # Table 1 Omega_r
    # other numbers in the MJCF are read, not hard-coded
    xml = quad_mjcf().replace(
        "<worldbody>",
        '<custom><numeric name="quad_mj/rotor_inertia" data="0.005"/>'
        '<numeric name="quad_mj/rotor_speed" data="3"/></custom>\n  <worldbody>',
    )
    p = write_mjcf(xml)
    af = airframe_from_model(load_model(p), str(p))
    assert (af.rotor_inertia, af.rotor_speed) == (pytest.approx(0.005), pytest.approx(3.0))
    # absent numerics: no gyroscopic term
    p = write_mjcf(quad_mjcf(), "plain.xml")
    af = airframe_from_model(load_model(p), str(p))
    assert (af.rotor_inertia, af.rotor_speed) == (0.0, 0.0)


@pytest.mark.parametrize(("numeric", "data", "why"), [
    ("rotor_inertia", "-0.0028", "must be a finite number >= 0, got -0.0028"),
    ("rotor_speed", "1 2 3", "must be one number, got 3"),
])
def test_a_gyroscopic_numeric_that_is_not_one_physical_number_is_refused_by_name(write_mjcf, numeric, data, why):
    """A negative rotor inertia flew (the flight lost at t = 0 with every rotor at a limit) and a
    vector's first number was taken without a word: the file and the numeric are named instead."""
    p = write_mjcf(quad_mjcf().replace(
        "<worldbody>", f'<custom><numeric name="quad_mj/{numeric}" data="{data}"/></custom>\n  <worldbody>'))
    with pytest.raises(ModelError, match="^" + re.escape(f"{p}: custom numeric 'quad_mj/{numeric}': {why}") + "$"):
        airframe_from_model(load_model(p), str(p))


def test_bundled_scene_gives_the_same_airframe(paper_airframe):
    """The simulation loads scene.xml (quad + floor); the floor must not change the vehicle."""
    p = resolve_model("paper_quad")
    af = airframe_from_model(load_model(p), str(p))
    assert af.mass == paper_airframe.mass
    np.testing.assert_array_equal(af.alloc, paper_airframe.alloc)


def test_airframe_does_not_depend_on_pose(write_mjcf):
    """The allocation is about the CoM in the body frame, whatever the initial pose in the MJCF."""
    p = write_mjcf(quad_mjcf().replace('<body name="quad" pos="0 0 0">',
                                       '<body name="quad" pos="1 2 3" euler="0.3 0.2 0.1">'))
    af = airframe_from_model(load_model(p), str(p))
    l, k = PAPER_ARM, PAPER_YAW_PER_N
    np.testing.assert_allclose(af.alloc, [[1, 1, 1, 1], [0, -l, 0, l], [l, 0, -l, 0], [-k, k, -k, k]], atol=1e-12)


def test_offset_com_shifts_the_moment_arms(write_mjcf):
    """A CoM 5 cm ahead of the frame origin: the rotor arms are measured from the CoM."""
    p = write_mjcf(quad_mjcf().replace('<inertial pos="0 0 0"', '<inertial pos="0.05 0 0"'))
    af = airframe_from_model(load_model(p), str(p))
    np.testing.assert_allclose(af.com_offset, [0.05, 0, 0], atol=1e-12)
    # pitch torque l_x F: rotor 1 now at x = -0.30, rotor 3 at x = +0.20 from the CoM
    np.testing.assert_allclose(af.alloc[2], [0.30, 0.05, -0.20, 0.05], atol=1e-12)


# ---------------------------------------------------------------------------- bad models
def _load(path):
    return airframe_from_model(load_model(path), str(path))


def test_missing_file_is_a_model_error(tmp_path):
    p = tmp_path / "nope.xml"
    with pytest.raises(ModelError, match=re.escape(str(p)) + ".*no such MJCF file"):
        load_model(p)


def test_unloadable_file_names_path_and_mujoco_reason(write_mjcf):
    p = write_mjcf('<mujoco><worldbody><body name="b"><geom type="sphere" size="0.1"/></body>'
                   '<nonsense_element/></worldbody></mujoco>', "broken.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": MuJoCo cannot load it: .*nonsense_element"):
        load_model(p)
    # the message is one line (the CLI prints it as such)
    with pytest.raises(ModelError) as ei:
        load_model(p)
    assert "\n" not in str(ei.value)


def test_not_xml_at_all(write_mjcf):
    p = write_mjcf("this is not xml <<", "garbage.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + ": MuJoCo cannot load it"):
        load_model(p)


def test_no_free_joint(write_mjcf):
    p = write_mjcf(quad_mjcf(freejoint=False), "nofree.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": no free joint.*freejoint"):
        _load(p)


def test_two_free_bodies_are_ambiguous_unless_named(write_mjcf):
    xml = quad_mjcf().replace(
        "  </worldbody>",
        '    <body name="other" pos="3 0 0"><freejoint/><geom type="sphere" size="0.1" mass="1"/></body>\n'
        "  </worldbody>",
    )
    p = write_mjcf(xml, "two.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": 2 free bodies \(quad, other\); set model.body"):
        _load(p)
    af = airframe_from_model(load_model(p), str(p), body="quad")
    assert af.mass == pytest.approx(PAPER_MASS)
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": no body named 'nobody'"):
        airframe_from_model(load_model(p), str(p), body="nobody")


def test_actuator_on_a_joint_is_rejected(write_mjcf):
    xml = quad_mjcf(
        extra_body='      <body name="gimbal"><joint name="tilt" type="hinge" axis="1 0 0"/>'
                   '<geom type="sphere" size="0.01" mass="0.001"/></body>',
        extra_actuator='    <motor name="gimbal_motor" joint="tilt" ctrlrange="-1 1"/>',
    )
    p = write_mjcf(xml, "joint_act.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuator 'gimbal_motor': is neither a site motor"):
        _load(p)


def test_missing_ctrlrange(write_mjcf):
    p = write_mjcf(quad_mjcf(ctrlrange=None), "noctrl.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuator 'rotor0': has no ctrlrange"):
        _load(p)


def test_a_ctrlrange_mujoco_does_not_apply_is_named_as_such(write_mjcf):
    """MuJoCo leaves a control unlimited when its range is empty or switched off; the error says which (it
    said 'has no ctrlrange' of a file that has one)."""
    p = write_mjcf(quad_mjcf(ctrlrange="2.5 0"), "inverted.xml")
    with pytest.raises(ModelError, match=re.escape(f"{p}: actuator 'rotor0': ctrlrange [2.5, 0] is empty (its first "
                                                   "number must be the smaller)")):
        _load(p)
    p = write_mjcf(quad_mjcf(actuator_attr='ctrllimited="false"'), "off.xml")
    with pytest.raises(ModelError, match=re.escape(f"{p}: actuator 'rotor0': its ctrlrange [0, 2.5] is not applied "
                                                   '(ctrllimited="false", or <compiler autolimits="false">')):
        _load(p)


def test_actuator_with_other_dynamics_is_rejected(write_mjcf):
    # a first-order motor lag (dyntype filter / filterexact) is accepted: tests/integration/test_motors.py
    p = write_mjcf(quad_mjcf(actuator_attr='dyntype="integrator"'), "dyn.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuator 'rotor0': has a bias or dynamics other"):
        _load(p)


def test_all_rotors_at_the_centre_have_no_attitude_authority(write_mjcf):
    p = write_mjcf(quad_mjcf(rotor_pos=[(0.0, 0.0)] * 4), "centre.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuators: no roll authority"):
        _load(p)


def test_rank_deficient_allocation(write_mjcf):
    """Every row non-zero, but all rotors spin the same way: yaw is a multiple of thrust (rank 3)."""
    k = PAPER_YAW_PER_N
    p = write_mjcf(quad_mjcf(yaw_gear=[k, k, k, k]), "samespin.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuators: allocation matrix is rank-deficient"):
        _load(p)


def test_thrust_range_that_cannot_hover(write_mjcf):
    # 4 x 1.0 N = 4 N < m g = 4.59 N
    p = write_mjcf(quad_mjcf(ctrlrange="0 1.0"), "weak.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuators: thrust range cannot hover"):
        _load(p)
    # enough in total but the hover command m g / 4 = 1.148 N is below the minimum of 1.5 N
    p = write_mjcf(quad_mjcf(ctrlrange="1.5 2.5"), "floor.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": actuators: thrust range cannot hover"):
        _load(p)


def test_non_physical_inertia_in_the_file(write_mjcf):
    """Ix + Iy < Iz violates the triangle inequality: MuJoCo's compiler already refuses it."""
    p = write_mjcf(quad_mjcf(inertia=(0.001, 0.001, 0.01)), "inertia.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": MuJoCo cannot load it: .*inertia"):
        load_model(p)


def test_non_physical_inertia_in_a_compiled_model(paper_xml):
    """The airframe's own check (a model edited after compilation), naming the body."""
    m = load_model(paper_xml)
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "quad")
    m.body_inertia[bid] = (0.001, 0.001, 0.01)
    with pytest.raises(ModelError, match=re.escape(str(paper_xml)) + r": body 'quad': non-physical inertia"):
        airframe_from_model(m, str(paper_xml))
    m.body_inertia[bid] = (0.0075, -0.0075, 0.0013)
    with pytest.raises(ModelError, match=r"body 'quad': non-physical inertia"):
        airframe_from_model(m, str(paper_xml))


def test_massless_vehicle(paper_xml):
    m = load_model(paper_xml)
    m.body_mass[1] = 0.0
    with pytest.raises(ModelError, match=r"body 'quad': total mass 0.0 kg is not positive"):
        airframe_from_model(m, str(paper_xml))


@pytest.mark.parametrize("gravity", ["0 0 0", "9.81 0 0", "0 0 9.81"], ids=["zero", "sideways", "up"])
def test_gravity_that_is_not_down_is_refused(write_mjcf, gravity):
    """The controllers and references are written for z up: a model whose gravity is zero or
    points elsewhere is refused (it was flown as if it pointed down, or divided by zero)."""
    p = write_mjcf(quad_mjcf().replace('gravity="0 0 -9.81"', f'gravity="{gravity}"'), "g.xml")
    with pytest.raises(ModelError, match=re.escape(str(p)) + r": option gravity \[.*\]: must point along -z"):
        _load(p)


def test_an_infinite_gear_is_refused(write_mjcf):
    p = write_mjcf(quad_mjcf().replace('gear="0 0 1 0 0', 'gear="0 0 inf 0 0', 1), "inf.xml")
    finite = r": actuator 'rotor0': gear, gain and ranges must be finite"
    with pytest.raises(ModelError, match=re.escape(str(p)) + finite):
        _load(p)


def test_a_motor_that_never_responds_is_refused(write_mjcf):
    p = write_mjcf(quad_mjcf(actuator_attr='dyntype="filterexact" dynprm="1e300"'), "slow.xml")
    with pytest.raises(ModelError, match=r"dynprm\[0\] \(the motor time constant\) must be in \(0, 10\] s, got 1e"):
        _load(p)


@pytest.mark.parametrize("where", ["mesh", "include", "cube texture"])
def test_a_fifo_the_model_names_is_refused_not_read(tmp_path, where):
    # a FIFO as a mesh, an included file or a cube texture's face blocked MuJoCo's read for ever:
    # inspect and run hung
    os.mkfifo(tmp_path / "fifo.stl")
    if where == "mesh":
        asset = '<asset><mesh name="m" file="fifo.stl"/></asset>\n  <worldbody>'
        text = quad_mjcf().replace("<worldbody>", asset, 1)
    elif where == "cube texture":
        asset = ('<asset><texture name="sky" type="skybox" fileright="fifo.stl" fileleft="fifo.stl" '
                 'fileup="fifo.stl" filedown="fifo.stl" filefront="fifo.stl" fileback="fifo.stl"/></asset>\n'
                 '  <worldbody>')
        text = quad_mjcf().replace("<worldbody>", asset, 1)
    else:
        text = quad_mjcf().replace("<worldbody>", '<include file="fifo.stl"/>\n  <worldbody>', 1)
    (tmp_path / "model.xml").write_text(text)
    out = subprocess.run([sys.executable, "-m", "quad_mj.apps.cli", "inspect", str(tmp_path / "model.xml")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        f"quad-mj: error: {tmp_path / 'model.xml'}: {'included' if where == 'include' else 'asset'} file "
        f"{tmp_path / 'fifo.stl'} is a FIFO; MJCF files and the assets they name must be regular files"]


# ---------------------------------------------------------------------------- derived once
def test_the_authority_and_the_pseudo_inverse_are_computed_once_and_cannot_be_changed(paper_airframe):
    """Every lane asks for them (the cascade's tilt limit, the mixer, the flyability checks): one
    computation per Airframe, the same object each time, its arrays read-only."""
    a, b = paper_airframe.authority(), paper_airframe.authority()
    assert a is b
    np.testing.assert_array_equal(paper_airframe.alloc_pinv, np.linalg.pinv(paper_airframe.alloc))
    for arr in (a.torque, a.accel, paper_airframe.alloc_pinv):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0


def test_hover_command_is_a_new_array_each_time(paper_airframe):
    """A caller may change the commands it gets (d.ctrl[:] = hover; hover *= 2) without changing the airframe's."""
    h = paper_airframe.hover_command
    h *= 2.0
    np.testing.assert_array_equal(paper_airframe.hover_command, np.linalg.pinv(paper_airframe.alloc)
                                  @ np.array([paper_airframe.weight, 0.0, 0.0, 0.0]))


def test_a_nominal_airframe_has_its_own_authority(paper_airframe):
    """nominal() with a wrong mass and inertia makes a new Airframe: its authority is computed from its
    own inertia, not the cached one of the true airframe."""
    nom = paper_airframe.nominal(1.0, 2.0)
    np.testing.assert_allclose(nom.authority().accel, paper_airframe.authority().accel / 2.0, rtol=1e-12)


def test_mass_properties_on_a_used_scratch_mjdata_are_those_of_a_fresh_one(paper_xml):
    """A runner's scratch MjData, left anywhere by an earlier call or a flight, gives the same bits."""
    from quad_mj.vehicle.airframe import mass_properties

    m = load_model(paper_xml)
    scratch = mujoco.MjData(m)
    scratch.qpos[:] = np.arange(m.nq) * 0.37
    scratch.qvel[:] = 1.5
    mujoco.mj_forward(m, scratch)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "quad")
    fresh = mass_properties(m, body)
    reused = mass_properties(m, body, scratch)
    assert reused[3] is scratch
    assert fresh[0] == reused[0]
    np.testing.assert_array_equal(fresh[1], reused[1])
    np.testing.assert_array_equal(fresh[2], reused[2])
