"""Aerodynamic drag as a specification: the compiled kernel IS MuJoCo's fluid model (checked against
MuJoCo's own qfrc_passive with opt.wind, in still air and in wind), the drag force follows the
documented formulas at several air-relative speeds and directions, the rotor drag is -k_r T times
the in-plane airspeed at each hub, and the kernel adds to xfrc_applied without touching the rest."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

from quad_mj.errors import ModelError
from quad_mj.paths import models_dir, resolve_model
from quad_mj.plant.drag import (
    AIR_DENSITY,
    AIR_VISCOSITY,
    DragCfg,
    drag_loads,
    drag_params,
    fluid_elements,
    geom_semiaxes,
)
from quad_mj.vehicle.airframe import airframe_from_model
from quad_mj.vehicle.mjcf import load_model

BUNDLED = ("paper_quad", "x2", "cf2", "x250", "hex_x")

_ONE_BODY = """<mujoco><option timestep="0.001"/>
<asset><mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1" scale="0.06 0.05 0.04"/></asset>
<worldbody><body name="b" pos="0 0 1"><freejoint/>
<inertial pos="0.01 -0.02 0.005" mass="0.5" diaginertia="0.01 0.012 0.02"/>
<geom type="box" size="0.05 0.04 0.02" pos="0.02 0 0.01" euler="0.1 0.2 0.3" fluidshape="ellipsoid" mass="0"/>
<geom type="capsule" fromto="-0.2 0 0 0.2 0 0" size="0.01" fluidshape="ellipsoid" fluidcoef="0.4 0.2 1.2 0.8 0.9"
      mass="0"/>
<geom type="cylinder" size="0.1 0.003" pos="0 0.2 0.03" fluidshape="ellipsoid" mass="0"/>
<geom type="ellipsoid" size="0.03 0.02 0.01" pos="0 -0.1 0" fluidshape="ellipsoid" mass="0"/>
<geom type="mesh" mesh="tet" pos="0 0 -0.03" fluidshape="ellipsoid" mass="0"/>
<geom type="sphere" size="0.03" pos="0 0 -0.05" mass="0"/>
<body pos="0.1 0 0" euler="0 0.3 0"><inertial pos="0.01 0 0" mass="0.1" diaginertia="0.001 0.002 0.0025"/></body>
</body></worldbody></mujoco>"""
"""Every geom type the ellipsoid model sizes, one geom left to the body's default (no fluidshape),
and a welded child body without fluid geoms (MuJoCo gives it the inertia-box model)."""


def _kernel_qfrc(m: mujoco.MjModel, d: mujoco.MjData, bid: int, wind: np.ndarray, cfg: DragCfg) -> np.ndarray:
    """Our drag as generalized forces: drag_loads' xfrc of the free body, through mj_applyFT."""
    va = int(m.jnt_dofadr[m.body_jntadr[bid]])
    P = drag_params(m, bid, cfg)
    xf, tmp = np.zeros(6), np.zeros(6)
    drag_loads(d.qvel, va, d.xmat.reshape(-1), 9 * bid, np.asarray(wind, float), 0, d.actuator_force, 0, P, 0, tmp, 0,
               xf, 0)
    out = np.zeros(m.nv)
    mujoco.mj_applyFT(m, d, xf[:3], xf[3:], d.xipos[bid], bid, out)
    return out


def _random_state(m: mujoco.MjModel, d: mujoco.MjData, bid: int, rng: np.random.Generator) -> None:
    qa, va = int(m.jnt_qposadr[m.body_jntadr[bid]]), int(m.jnt_dofadr[m.body_jntadr[bid]])
    q = rng.normal(size=4)
    d.qpos[qa + 3 : qa + 7] = q / np.linalg.norm(q)
    d.qvel[va : va + 3] = rng.normal(0.0, 5.0, 3)
    d.qvel[va + 3 : va + 6] = rng.normal(0.0, 3.0, 3)


MUJOCO_4 = int(mujoco.__version__.split(".")[0]) >= 4


@pytest.mark.skipif(not MUJOCO_4, reason="the kernel is MuJoCo 4's ellipsoid model (its normalized Kutta lift); "
                                          "MuJoCo 3.x's lift differs on small geoms, e.g. 17 % of cf2's force")
@pytest.mark.parametrize("name", ["one_body", *BUNDLED])
@pytest.mark.parametrize("windy", [False, True])
def test_kernel_equals_mujocos_fluid_force(name, windy):
    """MuJoCo computes its fluid force (qfrc_passive) with opt.density, opt.viscosity and opt.wind set;
    drag_loads, fed the same wind as a lane's row, gives the same generalized force to rounding."""
    rng = np.random.default_rng(11 if windy else 12)
    if name == "one_body":
        m, bid = mujoco.MjModel.from_xml_string(_ONE_BODY), 1
    else:
        m = load_model(resolve_model(name))
        bid = airframe_from_model(m).body_id
    m.opt.density, m.opt.viscosity = AIR_DENSITY, AIR_VISCOSITY
    for _ in range(12):
        wind = rng.normal(0.0, 4.0, 3) if windy else np.zeros(3)
        m.opt.wind[:] = wind
        d = mujoco.MjData(m)
        _random_state(m, d, bid, rng)
        mujoco.mj_forward(m, d)
        ref = d.qfrc_passive.copy()
        ours = _kernel_qfrc(m, d, bid, wind, DragCfg(body=True))
        assert np.abs(ref).max() > 1e-6
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_one_body_uses_both_of_mujocos_models():
    m = mujoco.MjModel.from_xml_string(_ONE_BODY)
    kinds = [k for k, _ in fluid_elements(m, 1)]
    assert kinds == [0, 0, 0, 0, 0, 1]  # five fluidshape geoms, then the welded child's inertia box


def _sphere(r: float = 0.05, coef: str = "") -> mujoco.MjModel:
    fc = f' fluidcoef="{coef}"' if coef else ""
    return mujoco.MjModel.from_xml_string(f"""<mujoco><worldbody><body><freejoint/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>
        <geom type="sphere" size="{r}" fluidshape="ellipsoid"{fc} mass="0"/></body></worldbody></mujoco>""")


def _force(m: mujoco.MjModel, vel: np.ndarray, wind: np.ndarray, quat: np.ndarray | None = None,
           omega: np.ndarray | None = None, cfg: DragCfg | None = None, afrc: np.ndarray | None = None) -> np.ndarray:
    """drag_loads' world (force, torque) on body 1 moving at vel in air moving at wind."""
    d = mujoco.MjData(m)
    d.qpos[3:7] = (1, 0, 0, 0) if quat is None else quat / np.linalg.norm(quat)
    d.qvel[:3] = vel
    d.qvel[3:6] = 0.0 if omega is None else omega
    mujoco.mj_forward(m, d)
    xf, tmp = np.zeros(6), np.zeros(6)
    a = d.actuator_force if afrc is None else afrc
    drag_loads(d.qvel, 0, d.xmat.reshape(-1), 9, np.asarray(wind, float), 0, a, 0,
               drag_params(m, 1, cfg or DragCfg(body=True)), 0, tmp, 0, xf, 0)
    return xf


SPEEDS = (0.5, 2.0, 5.0, 10.0)
DIRECTIONS = ((1.0, 0.0, 0.0), (0.0, 0.6, -0.8), (-1.0, 2.0, 0.5))


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("direction", DIRECTIONS)
def test_sphere_drag_is_the_documented_formula_in_still_air_and_in_wind(speed, direction):
    """A sphere of radius r: f = -(3 pi D mu + rho |u| pi r^2 C_blunt) u, D = 2 r, u the air-relative
    velocity; the same whether the vehicle moves through still air or the wind blows past it."""
    r, c_blunt = 0.05, 0.5
    m = _sphere(r)
    u = speed * np.asarray(direction) / np.linalg.norm(direction)
    expect = -(3 * math.pi * 2 * r * AIR_VISCOSITY + AIR_DENSITY * speed * math.pi * r * r * c_blunt) * u
    quat = np.array([0.3, -0.2, 0.9, 0.1])
    for vel, wind in ((u, np.zeros(3)), (np.zeros(3), -u), (u + [1.0, -2.0, 0.5], [1.0, -2.0, 0.5])):
        f = _force(m, np.asarray(vel, float), np.asarray(wind, float), quat)
        np.testing.assert_allclose(f[:3], expect, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(f[3:], 0.0, atol=1e-15)


def test_sphere_drag_grows_as_the_square_of_the_speed():
    m = _sphere(0.05)
    f = [np.linalg.norm(_force(m, np.array([v, 0.0, 0.0]), np.zeros(3))[:3]) for v in (5.0, 10.0, 20.0)]
    visc = 3 * math.pi * 0.1 * AIR_VISCOSITY
    quad = [(fi - visc * v) / v**2 for fi, v in zip(f, (5.0, 10.0, 20.0))]
    np.testing.assert_allclose(quad, AIR_DENSITY * math.pi * 0.05**2 * 0.5, rtol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("speed", SPEEDS)
def test_ellipsoid_drag_along_its_axes(axis, speed):
    """Along principal axis i: A_proj = pi s_j s_k, f = -(3 pi D mu + rho |u| (C_blunt A_proj + C_slender
    (A_max - A_proj))) u, no lift (the normal of the projected area is parallel to u)."""
    s = np.array([0.12, 0.04, 0.02])
    m = mujoco.MjModel.from_xml_string(f"""<mujoco><worldbody><body><freejoint/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>
        <geom type="ellipsoid" size="{s[0]} {s[1]} {s[2]}" fluidshape="ellipsoid" mass="0"/></body></worldbody>
        </mujoco>""")
    u = np.zeros(3)
    u[axis] = speed
    a_proj = math.pi * np.prod(np.delete(s, axis))
    a_max = math.pi * s[0] * s[1]
    D = 2.0 / 3.0 * s.sum()
    expect = -(3 * math.pi * D * AIR_VISCOSITY + AIR_DENSITY * speed * (0.5 * a_proj + 0.25 * (a_max - a_proj))) * u
    np.testing.assert_allclose(_force(m, np.zeros(3), -u)[:3], expect, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("speed", SPEEDS)
def test_inertia_box_drag_is_mujocos_box_formula(speed):
    """A body without fluidshape geoms: its inertia box, f_x = -3 pi d mu u - rho/2 b_y b_z |u| u."""
    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><body><freejoint/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.002 0.003 0.004"/></body></worldbody></mujoco>""")
    I, mass = np.array([0.002, 0.003, 0.004]), 0.5
    b = np.sqrt(6.0 * (I.sum() - 2 * I) / mass)
    f = _force(m, np.array([speed, 0.0, 0.0]), np.zeros(3))
    fx = -3 * math.pi * b.mean() * AIR_VISCOSITY * speed - 0.5 * AIR_DENSITY * b[1] * b[2] * speed * speed
    np.testing.assert_allclose(f[:3], [fx, 0.0, 0.0], rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------------- rotor drag
def _paper() -> tuple[mujoco.MjModel, float]:
    m = load_model(models_dir() / "paper_quad" / "quad.xml")
    return m, float(m.numeric("quad_mj/rotor_drag").data[0])


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 135.0])
def test_rotor_drag_is_minus_k_thrust_in_plane_airspeed(speed, heading_deg):
    """Level paper quad, thrusts T_i: F = -k_r (sum T_i) u_horizontal; a vertical airspeed gives none;
    the same force when the vehicle hovers in a wind -u."""
    m, k = _paper()
    T = np.array([1.0, 1.2, 0.9, 1.1])
    h = math.radians(heading_deg)
    u = speed * np.array([math.cos(h), math.sin(h), 0.0])
    cfg = DragCfg(rotor=True)
    for vel, wind in ((u, np.zeros(3)), (np.zeros(3), -u), (u + [0.0, 0.0, 3.0], [0.0, 0.0, 3.0])):
        f = _force(m, vel, np.asarray(wind, float), cfg=cfg, afrc=T)
        np.testing.assert_allclose(f[:3], -k * T.sum() * u, rtol=1e-12, atol=1e-15)
        # hubs in the CoM plane on the arms: F_i = -k T_i u at (p_i), torque sum p_i x F_i = (0, 0, 0)
        np.testing.assert_allclose(f[3:], np.sum([np.cross(p, -k * t * u) for p, t in zip(
            [(-0.25, 0, 0), (0, -0.25, 0), (0.25, 0, 0), (0, 0.25, 0)], T)], axis=0), atol=1e-15)
    np.testing.assert_allclose(_force(m, np.array([0.0, 0.0, speed]), np.zeros(3), cfg=cfg, afrc=T), 0.0,
                               atol=1e-15)


def test_rotor_drag_of_a_tilted_spinning_vehicle_matches_per_rotor_sums():
    """x250 (hubs 27 mm above the frame, CoM off the origin), tilted and rotating: each hub's force
    -k_r T_i (v_i - (a.v_i) a) with v_i its own air-relative velocity, the torque about the CoM,
    computed here from MuJoCo's world site positions and velocities."""
    m = load_model(resolve_model("x250"))
    af = airframe_from_model(m)
    k = float(m.numeric("quad_mj/rotor_drag").data[0])
    d = mujoco.MjData(m)
    d.qpos[3:7] = np.array([0.95, 0.1, -0.2, 0.15]) / np.linalg.norm([0.95, 0.1, -0.2, 0.15])
    d.qvel[:6] = (2.0, -1.0, 0.5, 0.7, -0.4, 1.5)
    mujoco.mj_forward(m, d)
    wind = np.array([3.0, 1.0, -0.5])
    T = np.array([1.3, 1.1, 1.4, 1.0])
    F, tau = np.zeros(3), np.zeros(3)
    for i, r in enumerate(af.rotors):
        sid = int(m.actuator_trnid[r.actuator_id, 0])
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sid, vel, 0)  # world frame
        v = vel[3:] - wind
        a = d.site_xmat[sid].reshape(3, 3)[:, 2]
        Fi = -k * T[i] * (v - (a @ v) * a)
        F += Fi
        tau += np.cross(d.site_xpos[sid] - d.xipos[af.body_id], Fi)
    P = drag_params(m, af.body_id, DragCfg(rotor=True))
    xf, tmp = np.zeros(6), np.zeros(6)
    drag_loads(d.qvel, 0, d.xmat.reshape(-1), 9 * af.body_id, wind, 0, T, 0, P, 0, tmp, 0, xf, 0)
    np.testing.assert_allclose(xf[:3], F, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(xf[3:], tau, rtol=1e-12, atol=1e-15)


def test_rotor_coef_overrides_the_airframes_and_scales_the_force():
    m, k = _paper()
    T = np.full(4, 1.15)
    u = np.array([4.0, 0.0, 0.0])
    f1 = _force(m, u, np.zeros(3), cfg=DragCfg(rotor=True), afrc=T)
    f2 = _force(m, u, np.zeros(3), cfg=DragCfg(rotor=True, rotor_coef=2 * k), afrc=T)
    np.testing.assert_allclose(f2, 2 * f1, rtol=1e-14)


def test_kernel_adds_to_xfrc_and_touches_nothing_else():
    m = _sphere(0.05)
    d = mujoco.MjData(m)
    d.qpos[3] = 1.0
    d.qvel[:3] = (3.0, 0.0, 0.0)
    mujoco.mj_forward(m, d)
    P = drag_params(m, 1, DragCfg(body=True))
    xfrc = np.arange(1.0, 13.0)  # two bodies' rows: the drag goes into the second
    tmp = np.zeros(6)
    drag_loads(d.qvel, 0, d.xmat.reshape(-1), 9, np.zeros(3), 0, d.actuator_force, 0, P, 0, tmp, 0, xfrc, 6)
    once = xfrc.copy()
    drag_loads(d.qvel, 0, d.xmat.reshape(-1), 9, np.zeros(3), 0, d.actuator_force, 0, P, 0, tmp, 0, xfrc, 6)
    np.testing.assert_array_equal(xfrc[:6], np.arange(1.0, 7.0))
    np.testing.assert_allclose(xfrc[6:] - once[6:], once[6:] - np.arange(7.0, 13.0), rtol=1e-14)
    assert once[6] < 7.0  # the force opposes the motion


def test_no_drag_when_off_and_no_wind_relative_motion():
    m = _sphere(0.05)
    assert np.array_equal(_force(m, np.array([3.0, 1.0, 0.0]), np.zeros(3), cfg=DragCfg()), np.zeros(6))
    np.testing.assert_allclose(_force(m, np.array([3.0, 1.0, 0.0]), np.array([3.0, 1.0, 0.0])), 0.0, atol=1e-18)


def test_rotor_drag_without_a_coefficient_is_a_model_error(tmp_path):
    from conftest import quad_mjcf

    p = tmp_path / "q.xml"
    p.write_text(quad_mjcf())
    m = load_model(p)
    with pytest.raises(ModelError, match=r"q\.xml: drag\.rotor: the model has no custom numeric "
                                         r"'quad_mj/rotor_drag' \(set drag\.rotor_coef, s/m\)"):
        drag_params(m, 1, DragCfg(rotor=True), str(p))
    assert drag_params(m, 1, DragCfg(rotor=True, rotor_coef=0.05), str(p))[6] == 0.05


def test_capsule_and_cylinder_semiaxes_are_mujocos():
    m = mujoco.MjModel.from_xml_string(_ONE_BODY)
    np.testing.assert_allclose(geom_semiaxes(m, 1), [0.01, 0.01, 0.21])
    np.testing.assert_allclose(geom_semiaxes(m, 2), [0.1, 0.1, 0.003])


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_airframes_carry_their_drag_coefficients_and_the_readme_states_them(name):
    xml = {"paper_quad": "quad.xml"}.get(name, f"{name}.xml")
    m = load_model(models_dir() / name / xml)
    k = float(m.numeric("quad_mj/rotor_drag").data[0])
    readme = (models_dir() / name / "README.md").read_text()
    assert re.search(rf"rotor drag k_r \| {k:g} s/m", readme), f"{name}: README does not state k_r = {k:g} s/m"
    bid = airframe_from_model(m).body_id
    kinds = {kk for kk, _ in fluid_elements(m, bid)}
    # x2 keeps Menagerie's MJCF (MuJoCo's inertia-box model for its body); the others mark their fuselage
    # (hex_x's welded rotor links, with mass and no fluid geom, get their inertia boxes, MuJoCo's rule)
    assert kinds == {"x2": {1}, "hex_x": {0, 1}}.get(name, {0})


@pytest.mark.parametrize(("name", "pieces"), [
    ("paper_quad", ["rotor k_r 0.05445 s/m (quad_mj/rotor_drag)", "ellipsoids hub, arm_x, arm_y",
                    "(off unless drag.body / drag.rotor)"]),
    ("x2", ["rotor k_r 0.01744 s/m", "inertia boxes of x2", "the body drag is on already, in still air (the MJCF's "
            "density 1.225, viscosity 1.8e-05)"]),
])
def test_inspect_prints_the_drag_coefficients(name, pieces, capsys):
    from quad_mj.apps.cli import main

    assert main(["inspect", name]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("drag "))
    for p in pieces:
        assert p in line


def test_inspect_of_a_rotor_drag_numeric_that_is_not_one_number_prints_its_error_alone(tmp_path, capsys):
    """Exit 2 and the one line naming the file and the numeric, before any of the report (it took the first
    of the numbers)."""
    from conftest import quad_mjcf

    from quad_mj.apps.cli import main

    p = tmp_path / "q.xml"
    p.write_text(quad_mjcf().replace("<worldbody>", '<custom><numeric name="quad_mj/rotor_drag" data="0.05 0.06"/>'
                                     "</custom><worldbody>", 1))
    assert main(["inspect", str(p)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == f"quad-mj: error: {p}: custom numeric 'quad_mj/rotor_drag': must be one number, got 2\n"


@pytest.mark.parametrize(("k", "why"), [("-5", r"must be in \[0, 10\] s/m"), ("1e300", r"must be in \[0, 10\] s/m"),
                                      ("0.05 0.06", "must be one number, got 2")])
def test_a_rotor_drag_coefficient_out_of_range_is_a_model_error(tmp_path, k, why):
    """The MJCF's coefficient gets the range drag.rotor_coef has ([0, 10] s/m), and is one number."""
    from conftest import quad_mjcf

    p = tmp_path / "q.xml"
    p.write_text(quad_mjcf().replace("<worldbody>", f'<custom><numeric name="quad_mj/rotor_drag" data="{k}"/></custom>'
                                     "<worldbody>", 1))
    with pytest.raises(ModelError, match=r"q\.xml: custom numeric 'quad_mj/rotor_drag': " + why):
        drag_params(load_model(p), 1, DragCfg(rotor=True), str(p))
