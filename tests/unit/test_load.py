"""One load per vehicle: sim.load.load_vehicle keeps what it loaded (a sweep's worker flies many groups of
one airframe) and loads again when the config asks for another model, time base or motors, or the file changed."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from quad_mj.config import load_config
from quad_mj.paths import resolve_model
from quad_mj.sim.load import load_vehicle


def test_the_same_vehicle_is_loaded_once_and_another_config_loads_its_own() -> None:
    cfg = load_config()
    v = load_vehicle(cfg)
    assert load_vehicle(load_config()) is v and v.fits(cfg)
    for over in ("sim.physics_hz=2000", "plant.motor_tau=0.02", "model.thrust_scale=1.5"):
        w = load_vehicle(load_config(overrides=[over]))
        assert w is not v and not v.fits(load_config(overrides=[over])), over
    assert load_vehicle(load_config(overrides=["sim.physics_hz=2000"])).model.opt.timestep == 1 / 2000


def test_an_edited_model_file_is_loaded_again(tmp_path: Path) -> None:
    """Keyed on the file's modification time, as the MJCF cache below it: an edit between two runs of
    one process (a notebook) flies the new file (the airframe file itself: scene.xml includes it)."""
    src = resolve_model(load_config().model.path)
    folder = tmp_path / "quad"
    shutil.copytree(src.parent, folder)
    path = folder / "quad.xml"
    cfg = load_config(overrides=[f"model.path={path}"])
    v = load_vehicle(cfg)
    text = path.read_text()
    heavier = text.replace('mass="0.468"', 'mass="0.6"')
    assert heavier != text
    path.write_text(heavier)
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    w = load_vehicle(cfg)
    assert w is not v and not np.isclose(w.airframe.mass, v.airframe.mass)
