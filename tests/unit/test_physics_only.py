"""The physics-only model (quad_mj.vehicle.physics_only): the visual geoms go, the flight stays
bit-identical, and everything that may matter to the physics is kept."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from quad_mj.errors import ModelError
from quad_mj.paths import models_dir
from quad_mj.vehicle import physics_only

# what each bundled airframe's MJCF declares as pure visuals (contype = conaffinity = 0 and a
# mass the compiler does not use): its README and comments name them
AIRFRAMES = {
    "paper_quad/quad.xml": None,  # every geom but the fluid ellipsoid: an explicit inertial, mass="0" visuals
    "cf2/cf2.xml": None,  # every geom but the fluid ellipsoid: inertiafromgeom="false"
    "x250/x250.xml": {"prop1", "prop2", "prop3", "prop4"},  # the parts carry the mass
    "x2/x2.xml": {"hull_front_low", "hull_front_high", "hull_back", "tail"},  # mass="0" fuselage
    "hex_x/hex_x.xml": {"nose", ""},  # the nose and the six unnamed rotor discs (explicit inertials)
}


def _fly(m: mujoco.MjModel, n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """n steps of open-loop commands around hover (a slow sinusoid per actuator, 2 % of its
    range), from the hover keyframe; every step's qpos and qvel."""
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    hover = m.key_ctrl[0].copy()
    span = m.actuator_ctrlrange[:, 1] - m.actuator_ctrlrange[:, 0]
    qpos, qvel = np.zeros((n, m.nq)), np.zeros((n, m.nv))
    for k in range(n):
        d.ctrl[:] = hover + 0.02 * span * np.sin(2 * math.pi * 0.7 * k * m.opt.timestep + np.arange(m.nu))
        mujoco.mj_step(m, d)
        qpos[k], qvel[k] = d.qpos, d.qvel
    return qpos, qvel


@pytest.mark.parametrize("scene", [False, True], ids=["airframe", "scene"])
@pytest.mark.parametrize("path", sorted(AIRFRAMES))
def test_bundled_airframes_fly_bit_identically_without_their_visuals(path: str, scene: bool) -> None:
    """Each airframe file, and its scene.xml (which adds a visual floor to the world body)."""
    file = models_dir() / path
    spec = mujoco.MjSpec.from_file(str(file.parent / "scene.xml" if scene else file))
    full = spec.compile()
    visuals = AIRFRAMES[path]
    visuals = visuals if visuals is None else visuals | ({"floor"} if scene else set())
    fluid = {g for g in range(full.ngeom) if full.geom_fluid[g, 0] != 0}  # carry fluid forces: kept
    expected = full.ngeom - len(fluid) if visuals is None else sum(
        1 for g in range(full.ngeom) if (mujoco.mj_id2name(full, mujoco.mjtObj.mjOBJ_GEOM, g) or "") in visuals)
    n = physics_only.strip_visual_geoms(spec)
    lean = spec.compile()
    assert n == expected > 0 and lean.ngeom == full.ngeom - n
    assert (lean.nsite, lean.njnt, lean.nu, lean.nbody) == (full.nsite, full.njnt, full.nu, full.nbody)
    for f in physics_only.INERTIAL_FIELDS:
        assert getattr(lean, f).tobytes() == getattr(full, f).tobytes(), f
    (qa, va), (qb, vb) = _fly(full), _fly(lean)
    assert np.abs(qa[-1, :3] - qa[0, :3]).max() > 1e-3  # the commands moved it
    assert qa.tobytes() == qb.tobytes() and va.tobytes() == vb.tobytes()


def test_a_group_of_attached_copies_loses_every_copy_s_visuals() -> None:
    path = str(models_dir() / "paper_quad" / "quad.xml")
    spec = mujoco.MjSpec.from_file(path)
    for key in list(spec.keys):
        spec.delete(key)
    for i in range(1, 3):
        child = mujoco.MjSpec.from_file(path)
        spec.worldbody.add_frame().attach_body(child.body("quad"), f"v{i}/", "")
    full = spec.compile()
    fluid = int(np.count_nonzero(full.geom_fluid[:, 0]))  # each copy's fluid ellipsoids stay
    assert fluid > 0 and fluid % 3 == 0 and full.ngeom == 36
    assert physics_only.strip_visual_geoms(spec) == full.ngeom - fluid
    assert spec.compile().ngeom == fluid


@pytest.mark.parametrize("path", sorted(AIRFRAMES))
def test_a_group_model_is_its_lanes_stripped_as_one_model_would_be(path: str) -> None:
    """The group model strips lane 0 (verified) and deletes the same geoms from the other lanes before
    attaching them: the same compiled model, every array and name, as stripping the whole group."""
    from quad_mj.vehicle.groups import group_spec

    file = str(models_dir() / path)
    body = mujoco.MjSpec.from_file(file).worldbody.bodies[0].name
    for n in (2, 5):
        lean = group_spec(file, body, n, 0.0, "filterexact").compile()
        whole = group_spec(file, body, n, 0.0, "filterexact", strip=False)
        assert physics_only.strip_visual_geoms(whole) > 0
        ref = whole.compile()
        arrays = [k for k in dir(ref) if not k.startswith("_") and isinstance(getattr(ref, k, None), np.ndarray)]
        assert len(arrays) > 100
        for k in arrays:
            assert getattr(lean, k).tobytes() == getattr(ref, k).tobytes(), (path, n, k)
        for obj, count in ((mujoco.mjtObj.mjOBJ_GEOM, ref.ngeom), (mujoco.mjtObj.mjOBJ_BODY, ref.nbody),
                           (mujoco.mjtObj.mjOBJ_ACTUATOR, ref.nu)):
            assert [mujoco.mj_id2name(lean, obj, i) for i in range(count)] == \
                   [mujoco.mj_id2name(ref, obj, i) for i in range(count)]


BASE = """<mujoco><compiler {compiler}/><worldbody><site name="anchor"/>
<body name="b" pos="0 0 1"><freejoint/>{inertial}{geoms}<site name="s"/></body></worldbody>{extra}</mujoco>"""
INERTIAL = '<inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'
VIS = 'contype="0" conaffinity="0"'


def _removed(geoms: str, *, inertial: str = INERTIAL, compiler: str = "", extra: str = "") -> list[str]:
    spec = mujoco.MjSpec.from_string(BASE.format(compiler=compiler, inertial=inertial, geoms=geoms, extra=extra))
    return sorted(g.name for g in physics_only.removable_geoms(spec))


def test_what_is_kept_and_what_goes() -> None:
    # collides: kept; visual under an explicit inertial: goes
    assert _removed(f'<geom name="c" size=".1"/><geom name="v" size=".1" {VIS}/>') == ["v"]
    # the world's visual geoms go, its colliding ones stay
    assert _removed("", extra="") == [] and sorted(g.name for g in physics_only.removable_geoms(
        mujoco.MjSpec.from_string(f'<mujoco><worldbody><geom name="f" type="plane" size="1 1 1" {VIS}/>'
                                  '<geom name="k" type="plane" size="1 1 1"/></worldbody></mujoco>'))) == ["f"]
    # half a collision mask still collides with other geoms
    assert _removed('<geom name="a" size=".1" contype="0" conaffinity="1"/>') == []
    # no explicit inertial: a geom with mass carries it, a massless one goes
    assert _removed(f'<geom name="m" size=".1" {VIS}/><geom name="z" size=".1" mass="0" {VIS}/>'
                    f'<geom name="d" size=".1" density="0" {VIS}/>', inertial="") == ["d", "z"]
    # inertiafromgeom="true" uses the geoms' mass even beside an explicit inertial
    assert _removed(f'<geom name="m" size=".1" {VIS}/>', compiler='inertiafromgeom="true"') == []
    # outside inertiagrouprange a geom carries no mass
    assert _removed(f'<geom name="g" size=".1" group="4" {VIS}/><geom name="m" size=".1" {VIS}/>', inertial="",
                    compiler='inertiagrouprange="0 3"') == ["g"]
    # fluid ellipsoids carry forces
    assert _removed(f'<geom name="f" size=".1" fluidshape="ellipsoid" {VIS}/>') == []
    # named by a contact pair, a tendon wrap, a sensor: kept
    assert _removed(f'<geom name="p" size=".1" {VIS}/>', extra='<contact><pair geom1="p" geom2="p"/></contact>') == []
    assert _removed(f'<geom name="w" size=".1" {VIS}/>', extra='<tendon><spatial><site site="anchor"/>'
                    '<geom geom="w"/><site site="s"/></spatial></tendon>') == []
    assert _removed(f'<geom name="q" size=".1" {VIS}/>', extra='<sensor><framepos objtype="geom" objname="q"/>'
                    '</sensor>') == []
    # a rangefinder sees every geom
    assert _removed(f'<geom name="v" size=".1" {VIS}/>', extra='<sensor><rangefinder site="s"/></sensor>') == []


def test_a_change_of_inertia_is_refused_and_the_spec_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = mujoco.MjSpec.from_string(BASE.format(compiler="", inertial="", extra="",
                                                 geoms=f'<geom name="m" size=".1" {VIS}/><geom size=".2"/>'))
    monkeypatch.setattr(physics_only, "_mass_unused", lambda s, g: True)
    with pytest.raises(ModelError, match="would change body_mass of body 'b'"):
        physics_only.strip_visual_geoms(spec)
    assert len(spec.geoms) == 2


def test_a_spec_that_does_not_compile_is_refused() -> None:
    spec = mujoco.MjSpec.from_string('<mujoco><worldbody><body><freejoint/><geom size=".1" mass="0" '
                                     'contype="0" conaffinity="0"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="physics-only model: the model does not compile"):
        physics_only.strip_visual_geoms(spec)
