"""One load per vehicle: sim.load.load_vehicle keeps what it loaded (a sweep's worker flies many groups of
one airframe) and loads again when the config asks for another model, time base or motors, or the file changed."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from quad_mj.config import load_config
from quad_mj.errors import ModelError
from quad_mj.paths import resolve_model
from quad_mj.sim.load import load_vehicle
from quad_mj.vehicle.groups import group_model
from quad_mj.vehicle.mjcf import load_model


def test_the_same_vehicle_is_loaded_once_and_another_config_loads_its_own() -> None:
    cfg = load_config()
    v = load_vehicle(cfg)
    assert load_vehicle(load_config()) is v and v.fits(cfg)
    for over in ("sim.physics_hz=2000", "plant.motor_tau=0.02", "model.thrust_scale=1.5"):
        w = load_vehicle(load_config(overrides=[over]))
        assert w is not v and not v.fits(load_config(overrides=[over])), over
    assert load_vehicle(load_config(overrides=["sim.physics_hz=2000"])).model.opt.timestep == 1 / 2000


@pytest.fixture
def quad_xml(tmp_path: Path) -> Path:
    """The paper's airframe file in a copy of its folder (its includes beside it), free to edit."""
    src = resolve_model(load_config().model.path)
    shutil.copytree(src.parent, tmp_path / "quad")
    return tmp_path / "quad" / "quad.xml"


def _bump(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` with a later modification time (an edit the caches must see)."""
    st = path.stat()
    path.write_text(text)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))


def test_an_edited_model_file_is_loaded_again(quad_xml: Path) -> None:
    """Keyed on the file's modification time, as the MJCF cache below it: an edit between two runs of
    one process (a notebook) flies the new file (the airframe file itself: scene.xml includes it)."""
    cfg = load_config(overrides=[f"model.path={quad_xml}"])
    v = load_vehicle(cfg)
    text = quad_xml.read_text()
    heavier = text.replace('mass="0.468"', 'mass="0.6"')
    assert heavier != text
    _bump(quad_xml, heavier)
    w = load_vehicle(cfg)
    assert w is not v and not np.isclose(w.airframe.mass, v.airframe.mass)


def test_compiled_models_are_kept_per_file_version_and_each_call_gets_its_own_copy(quad_xml: Path) -> None:
    """load_model and group_model compile a file once per version (keyed on its mtime) and hand out
    copies: a runner that changes its model (a mass drop) changes no later run's."""
    path = quad_xml
    body = load_vehicle(load_config(overrides=[f"model.path={path}"])).airframe.body_name
    one = load_model(path)
    b = mujoco.mj_name2id(one, mujoco.mjtObj.mjOBJ_BODY, body)
    mass = float(one.body_mass[b])
    one.body_mass[b] = 99.0
    group = group_model(path, body, 3)
    group.body_mass[:] = 7.0
    assert load_model(path).body_mass[b] == mass
    again = group_model(path, body, 3)
    assert again.nbody == group.nbody and again.body_mass[b] == mass
    _bump(path, path.read_text().replace(f'mass="{mass:g}"', 'mass="0.6"'))
    assert load_model(path).body_mass[b] == 0.6 and group_model(path, body, 3).body_mass[b] == 0.6


def test_a_file_mujoco_refuses_is_not_remembered(quad_xml: Path) -> None:
    """An error is not cached: the file mended (even within one mtime tick) loads."""
    path = quad_xml
    good = path.read_text()
    st = path.stat()
    path.write_text(good.replace("<worldbody>", "<worldbody><bogus/>", 1))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    with pytest.raises(ModelError, match="quad.xml: MuJoCo cannot load it"):
        load_model(path)
    path.write_text(good)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert load_model(path).nbody > 1
