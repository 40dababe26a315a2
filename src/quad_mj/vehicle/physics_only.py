"""A physics-only copy of a model: the geoms that neither collide nor carry mass removed.

The bundled airframes draw their hubs, arms, motors and rotor discs with geoms that
never collide (``contype = conaffinity = 0``) and whose mass is not used (the body has
an explicit ``<inertial>``, or the geom has ``mass="0"`` / ``density="0"``, or its group is
outside ``compiler/inertiagrouprange``, or ``inertiafromgeom="false"``, or it belongs to
the world body, like the scenes' floor). MuJoCo still
poses every one of them each step (``mj_kinematics``) and passes them through the
broad phase, so a batch that draws nothing runs faster without them. Sites, joints,
actuators, bodies and inertials are kept, so the compiled physics is the same bit for
bit (``tests/unit/test_physics_only.py`` flies every bundled airframe both ways).

Kept regardless: geoms a contact pair, a tendon wrap or a sensor names (and every geom
of a body a geom-distance sensor names), geoms with ``fluidshape="ellipsoid"`` (they
carry fluid forces), and every geom of a model with a rangefinder, camera-projection,
plugin or user sensor (these may see any geom).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from quad_mj.errors import ModelError

__all__ = ["strip_copies", "strip_visual_geoms", "removable_geoms", "INERTIAL_FIELDS"]

_S = mujoco.mjtSensor
_SEES_ALL = {int(_S.mjSENS_RANGEFINDER), int(_S.mjSENS_CAMPROJECTION), int(_S.mjSENS_PLUGIN), int(_S.mjSENS_USER)}
_GEOM_SENSORS = {int(_S.mjSENS_GEOMDIST), int(_S.mjSENS_GEOMNORMAL), int(_S.mjSENS_GEOMFROMTO)}
#: the compiled arrays that must not change when visual geoms go
INERTIAL_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass")


def _mass_unused(spec: mujoco.MjSpec, geom: mujoco.MjsGeom) -> bool:
    """Whether the compiler ignores this geom's mass and inertia."""
    c = spec.compiler
    lo, hi = (int(x) for x in c.inertiagrouprange)
    if not lo <= geom.group <= hi:
        return True
    body = geom.parent
    if body.id == 0:  # the world: static, its mass never enters the dynamics
        return True
    ifg = c.inertiafromgeom
    if ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE:
        return True
    if ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and body.explicitinertial:
        return True
    mass = geom.mass
    return mass == 0.0 or (math.isnan(mass) and geom.density == 0.0)


def _referenced(m: mujoco.MjModel) -> set[int] | None:
    """Compiled geom ids that other elements name (None: every geom may matter)."""
    keep: set[int] = set()
    geom, body = int(mujoco.mjtObj.mjOBJ_GEOM), int(mujoco.mjtObj.mjOBJ_BODY)
    for s in range(m.nsensor):
        kind = int(m.sensor_type[s])
        if kind in _SEES_ALL:
            return None
        for typ, oid in ((m.sensor_objtype[s], m.sensor_objid[s]), (m.sensor_reftype[s], m.sensor_refid[s])):
            if int(typ) == geom and oid >= 0:
                keep.add(int(oid))
            elif int(typ) == body and oid >= 0 and kind in _GEOM_SENSORS:
                keep.update(range(m.body_geomadr[oid], m.body_geomadr[oid] + m.body_geomnum[oid]))
    keep.update(int(g) for g in m.pair_geom1)
    keep.update(int(g) for g in m.pair_geom2)
    for w in range(m.nwrap):
        if int(m.wrap_type[w]) in (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER)):
            keep.add(int(m.wrap_objid[w]))
    return keep


def removable_geoms(spec: mujoco.MjSpec) -> list[mujoco.MjsGeom]:
    """The spec's geoms that neither collide nor carry mass (see the module docstring).

    Raises:
      ModelError: the spec does not compile.
    """
    try:
        m = spec.compile()
    except ValueError as e:
        raise ModelError(f"physics-only model: the model does not compile: {e}") from None
    keep = _referenced(m)
    if keep is None:
        return []
    out = []
    for g in spec.geoms:
        if g.contype != 0 or g.conaffinity != 0 or g.id in keep or g.fluid_ellipsoid != 0:
            continue
        if _mass_unused(spec, g):
            out.append(g)
    return out


def strip_visual_geoms(spec: mujoco.MjSpec, verify: bool = True) -> int:
    """Delete from ``spec`` (before compiling) every geom that neither collides nor
    carries mass; return how many went.

    verify: compile before and after and compare the bodies' mass, inertia, inertial
    frames and subtree masses bit for bit (a few ms); the spec is left untouched if they
    differ.

    Raises:
      ModelError: the spec does not compile, or (verify) removing the geoms would change a
        body's inertial properties (naming the body and the field).
    """
    return len(_strip(spec, verify))


def _strip(spec: mujoco.MjSpec, verify: bool) -> list[str]:
    """:func:`strip_visual_geoms`, returning the names of the geoms deleted."""
    geoms = removable_geoms(spec)
    if not geoms:
        return []
    if verify:
        before = spec.compile()
        trial = spec.copy()
        ids = {g.id for g in geoms}
        for g in [g for g in trial.geoms if g.id in ids]:
            trial.delete(g)
        after = trial.compile()
        for f in INERTIAL_FIELDS:
            a, b = getattr(before, f), getattr(after, f)
            if a.tobytes() != b.tobytes():
                i = int(np.nonzero(np.any((a != b).reshape(a.shape[0], -1), axis=1))[0][0])
                name = mujoco.mj_id2name(before, mujoco.mjtObj.mjOBJ_BODY, i) or f"#{i}"
                raise ModelError(f"physics-only model: removing the visual geoms would change {f} of body "
                                 f"'{name}'; the model is kept as it is")
    names = [g.name for g in geoms]
    for g in geoms:
        spec.delete(g)
    return names


def strip_copies(spec: mujoco.MjSpec, copies: list[mujoco.MjSpec]) -> int:
    """:func:`strip_visual_geoms` of ``spec`` (verified), and the geoms of the same names deleted from
    each of ``copies`` (specs of the same file, named alike: :func:`quad_mj.vehicle.mjcf.name_unnamed`)
    without compiling them: a group model's lanes, stripped before they are attached (three compiles
    of one vehicle instead of four of the group). Returns how many geoms went from each."""
    names = _strip(spec, True)
    for c in copies:
        for name in names:
            c.delete(c.geom(name))
    return len(names)
