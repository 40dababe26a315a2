"""An MJCF vehicle's geoms as triangle meshes (trimesh), for drawing it: the live viewer's
airframe comes from here.

Every geom type a vehicle uses is converted in its own frame with MuJoCo's size
conventions (box, sphere, ellipsoid, capsule, cylinder) and ``mjGEOM_MESH`` from the
compiled model's ``mesh_vert`` / ``mesh_face`` (MuJoCo has already re-centred a mesh on
its centroid and moved the geom's pose to match, so the compiled pose places it where the
MJCF put it); then every geom is placed in the vehicle's body frame by forward kinematics
at ``qpos0``.
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np
import trimesh

__all__ = ["geom_mesh", "vehicle_meshes"]


def geom_mesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """Geom ``g`` as a mesh in its own frame (MuJoCo's size conventions), None if not drawable."""
    t = int(model.geom_type[g])
    s = model.geom_size[g]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * s)
    if t == G.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=float(s[0]))
    if t == G.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(s[:3])
        return m
    if t == G.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * float(s[1]), radius=float(s[0]), count=[16, 16])
    if t == G.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=float(s[0]), height=2.0 * float(s[1]), sections=24)
    if t == G.mjGEOM_MESH:
        k = int(model.geom_dataid[g])
        if k < 0:
            return None
        va, vn = int(model.mesh_vertadr[k]), int(model.mesh_vertnum[k])
        fa, fn = int(model.mesh_faceadr[k]), int(model.mesh_facenum[k])
        return trimesh.Trimesh(model.mesh_vert[va : va + vn].copy(), model.mesh_face[fa : fa + fn].copy(),
                               process=False)
    return None  # plane, hfield, sdf: not part of a vehicle


def _subtree(model: mujoco.MjModel, root: int) -> set[int]:
    out = set()
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = int(model.body_parentid[a])
        if a == root:
            out.add(b)
    return out


def vehicle_meshes(model: mujoco.MjModel, body_id: int) -> list[trimesh.Trimesh]:
    """The vehicle's visible geoms as meshes in the body frame, one mesh per RGBA colour.

    Every geom of the subtree of ``body_id`` is drawn (box, sphere, ellipsoid, capsule,
    cylinder, mesh) with its material's colour (``mat_rgba``) or its own ``geom_rgba``;
    geoms in group >= 3 (collision geoms by convention) only if nothing else is visible,
    fully transparent geoms never. Translucent colours get an alpha-blended material.
    Poses come from forward kinematics at ``qpos0`` relative to the body frame.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    Rb = data.xmat[body_id].reshape(3, 3)
    pb = data.xpos[body_id]
    bodies = _subtree(model, body_id)
    visual: dict[tuple[float, ...], list[trimesh.Trimesh]] = collections.defaultdict(list)
    hidden: dict[tuple[float, ...], list[trimesh.Trimesh]] = collections.defaultdict(list)
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) not in bodies:
            continue
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        if rgba[3] <= 0.0:
            continue
        mesh = geom_mesh(model, g)
        if mesh is None:
            continue
        T = np.eye(4)
        T[:3, :3] = Rb.T @ data.geom_xmat[g].reshape(3, 3)
        T[:3, 3] = Rb.T @ (data.geom_xpos[g] - pb)
        mesh.apply_transform(T)
        key = tuple(round(float(c), 4) for c in rgba)
        (visual if model.geom_group[g] < 3 else hidden)[key].append(mesh)
    groups = visual or hidden
    out = []
    for rgba, meshes in groups.items():
        m = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
        translucent = rgba[3] < 1.0
        m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=[int(round(255 * c)) for c in rgba], metallicFactor=0.1, roughnessFactor=0.6,
            alphaMode="BLEND" if translucent else "OPAQUE", doubleSided=translucent,
        ))
        out.append(m)
    return out
