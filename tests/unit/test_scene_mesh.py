"""Mesh geoms of a user's MJCF are drawn where the MJCF puts them (quad_mj.vehicle.scene_mesh, which
the viewer draws the airframe with): MuJoCo re-centres a mesh on its centroid at compile
time and moves the geom's pose to match; the drawn mesh must undo nothing and add nothing."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from quad_mj.vehicle.scene_mesh import geom_mesh, vehicle_meshes

# an off-centre box 0.2 x 0.1 x 0.05 m with one corner at the file's origin, as an .obj file
_OBJ_V = [(x, y, z) for x in (0.0, 0.2) for y in (0.0, 0.1) for z in (0.0, 0.05)]
_OBJ_F = [(1, 3, 4), (1, 4, 2), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5),
          (3, 7, 8), (3, 8, 4), (1, 5, 7), (1, 7, 3), (2, 4, 8), (2, 8, 6)]


def _write(tmp_path, geom_attr: str) -> mujoco.MjModel:
    obj = tmp_path / "part.obj"
    obj.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in _OBJ_V)
                   + "".join(f"f {a} {b} {c}\n" for a, b, c in _OBJ_F))
    xml = tmp_path / "m.xml"
    xml.write_text(f"""<mujoco>
  <asset><mesh name="part" file="{obj.name}"/></asset>
  <worldbody>
    <body name="v" pos="2 1 3" quat="0.9238795 0 0 0.3826834">
      <freejoint/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom type="mesh" mesh="part" rgba="0.2 0.4 0.6 1" {geom_attr}/>
    </body>
  </worldbody>
</mujoco>""")
    return mujoco.MjModel.from_xml_path(str(xml))


def test_obj_mesh_geom_is_drawn_in_place_in_the_body_frame(tmp_path):
    m = _write(tmp_path, 'pos="0.3 0 0" mass="0"')
    assert m.geom_type[0] == mujoco.mjtGeom.mjGEOM_MESH
    assert np.abs(m.mesh_vert.mean(axis=0)).max() < 1e-6 < np.abs(np.array(_OBJ_V).mean(axis=0)).max()  # re-centred
    (mesh,) = vehicle_meshes(m, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "v"))
    assert len(mesh.faces) == 12 and len(mesh.vertices) == 8
    expected = np.array(_OBJ_V) + [0.3, 0.0, 0.0]  # the file's vertices at the geom's pos, body frame
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(expected, axis=0), atol=1e-6)
    assert tuple(mesh.visual.material.baseColorFactor) == (51, 102, 153, 255)


def test_a_rotated_mesh_geom_keeps_its_rotation(tmp_path):
    m = _write(tmp_path, 'pos="0 0 0.1" euler="0 0 90" mass="0"')
    (mesh,) = vehicle_meshes(m, 1)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    expected = np.array(_OBJ_V) @ R.T + [0.0, 0.0, 0.1]
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(expected, axis=0), atol=1e-6)


def test_a_mesh_without_data_is_skipped():
    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><body><freejoint/>
      <geom type="box" size="0.1 0.1 0.1"/></body></worldbody></mujoco>""")
    m.geom_type[0] = mujoco.mjtGeom.mjGEOM_MESH  # a mesh geom whose mesh id is -1
    assert geom_mesh(m, 0) is None
    assert vehicle_meshes(m, 1) == []


@pytest.mark.parametrize("name", ["x2", "paper_quad"])
def test_bundled_airframes_are_drawable(name):
    from quad_mj.paths import bundled_models
    from quad_mj.vehicle.airframe import airframe_from_model
    from quad_mj.vehicle.mjcf import load_model

    p = bundled_models()[name]
    m = load_model(p)
    af = airframe_from_model(m, str(p))
    meshes = vehicle_meshes(m, af.body_id)
    assert meshes and all(len(x.faces) > 0 for x in meshes)
