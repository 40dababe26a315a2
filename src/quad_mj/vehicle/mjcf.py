"""Reading an MJCF file: the files it names checked, compiled once per process, the elements a run
finds by name named, motor dynamics set on its spec, and its custom numerics read as numbers.

:mod:`quad_mj.vehicle.airframe` derives the vehicle from the model compiled here; the group model of
:mod:`quad_mj.vehicle.groups` compiles its copies through the same :func:`name_unnamed` and
:func:`set_motor_dynamics`.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import re
from pathlib import Path

import mujoco

from quad_mj.errors import ModelError
from quad_mj.paths import not_regular

__all__ = ["load_model", "check_named_files", "set_motor_dynamics", "name_unnamed", "custom_numeric"]


def set_motor_dynamics(spec: mujoco.MjSpec, tau: float, dyntype: str = "filterexact") -> None:
    """Give every actuator of ``spec`` MuJoCo's first-order dynamics with time constant
    ``tau`` s (``dynprm[0]``; ``dyntype`` 'filterexact' or 'filter'); tau <= 0 leaves it as is.

    This changes the number of activation states, so it is done on the spec before compiling
    (a compiled MjModel cannot gain activations)."""
    if not tau > 0:
        return
    dyn = mujoco.mjtDyn.mjDYN_FILTER if dyntype == "filter" else mujoco.mjtDyn.mjDYN_FILTEREXACT
    for a in spec.actuators:
        a.dyntype = dyn
        a.dynprm[0] = tau


def name_unnamed(spec: mujoco.MjSpec) -> None:
    """Name the free-jointed bodies and the actuators ``spec`` leaves unnamed (MJCF allows both; many
    public models name neither) ``body{id}`` and ``actuator{id}``, their compiled ids, as
    :func:`quad_mj.vehicle.airframe.airframe_from_model` shows them (a name already taken gets ``_`` appended).

    A run finds each vehicle's body and actuators by name: in a group model its copies are the
    file's names behind a lane prefix (:mod:`quad_mj.vehicle.groups`), and an unnamed element
    has no name to put a prefix on."""
    free = [j.parent for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE]
    for kind, elements in (("body", spec.bodies), ("actuator", spec.actuators)):  # (in compiled id order)
        taken = {e.name for e in elements if e.name}
        for i, e in enumerate(elements):
            if e.name or (kind == "body" and not any(e == b for b in free)):
                continue
            name = f"{kind}{i}"
            while name in taken:
                name += "_"
            e.name = name
            taken.add(name)


def _unnamed(model: mujoco.MjModel) -> bool:
    """Does ``model`` have a free-jointed body or an actuator without a name (:func:`name_unnamed`)?"""
    body, act = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_ACTUATOR
    free = {int(model.jnt_bodyid[j]) for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE}
    return any(not mujoco.mj_id2name(model, body, b) for b in free) or any(
        not mujoco.mj_id2name(model, act, a) for a in range(model.nu))


# file=, and a cube or skybox texture's six faces (fileright= ... fileback=); the folders they are under
_FILE_ATTR = re.compile(
    rb"""\b(file(?:right|left|up|down|front|back)?|meshdir|texturedir|assetdir)\s*=\s*(?:"([^"]*)"|'([^']*)')""")
_INCLUDE = re.compile(rb"""<\s*include\b[^>]*?\bfile\s*=\s*(?:"([^"]*)"|'([^']*)')""")


def _check_regular(p: Path, what: str, top: Path) -> None:
    """Refuse an existing path that is not a regular readable file (a FIFO would block the reader)."""
    try:
        st = p.stat()
    except OSError:
        return  # missing: MuJoCo says so, naming it
    kind = not_regular(st.st_mode)
    if kind is not None:
        raise ModelError(f"{top}: {what} {p} is {kind}; MJCF files and the assets they name must be regular files")
    if not os.access(p, os.R_OK):
        raise ModelError(f"{top}: {what} {p} is not readable")


def check_named_files(path: Path) -> None:
    """Check that every file the MJCF at ``path`` names (includes, meshes, textures, height
    fields, skins; relative to the file's folder and its compiler's meshdir / texturedir /
    assetdir) that exists is a regular, readable file, before MuJoCo opens any of them.

    Raises:
      ModelError: one of them is a FIFO, a folder, a device or unreadable (naming it).
    """
    top = path
    seen: set[Path] = set()
    todo = [path]
    files: list[bytes] = []
    dirs: list[bytes] = []
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        _check_regular(p, "included file" if p != top else "MJCF", top)
        try:
            text = p.read_bytes()
        except OSError:
            return  # MuJoCo reports it
        for m in _INCLUDE.finditer(text):
            todo.append(top.parent / os.fsdecode(m.group(1) if m.group(1) is not None else m.group(2)))
        for m in _FILE_ATTR.finditer(text):
            val = m.group(2) if m.group(2) is not None else m.group(3)
            (files if m.group(1).startswith(b"file") else dirs).append(val)
    bases = [top.parent] + [top.parent / os.fsdecode(d) for d in dirs]
    for f in files:
        name = os.fsdecode(f)
        if not name:
            continue
        for b in bases:
            q = b / name
            if q not in seen:
                _check_regular(q, "asset file", top)


def load_model(path: str | Path, motor_tau: float = 0.0, motor_dyntype: str = "filterexact") -> mujoco.MjModel:
    """Compile an MJCF file (a fresh copy of a per-process cache keyed on path, mtime and the
    motor settings; the 32 last used kept). motor_tau > 0 (s): :func:`set_motor_dynamics` on the file's spec first.

    Raises:
      ModelError: the file is missing, a file it names is not a regular readable file
        (:func:`check_named_files`), MuJoCo cannot load it or warns while loading it
        (MuJoCo's own message, on one line).
    """
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: no such MJCF file")
    return copy.copy(_compiled(str(p), str(p.resolve()), p.stat().st_mtime_ns, float(motor_tau), motor_dyntype))


@functools.lru_cache(maxsize=32)
def _compiled(shown: str, path: str, mtime_ns: int, motor_tau: float, motor_dyntype: str) -> mujoco.MjModel:
    """:func:`load_model`'s model of ``path`` as modified at ``mtime_ns``; errors name ``shown``."""
    p = Path(shown)
    check_named_files(p)
    warned: list[str] = []  # MuJoCo's parser warnings (a NaN in the XML) are not printed
    prev = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(warned.append)
    try:
        model = None if motor_tau > 0 else mujoco.MjModel.from_xml_path(path)
        if model is None or _unnamed(model):  # (the same model, but for its names: name_unnamed)
            spec = mujoco.MjSpec.from_file(path)
            name_unnamed(spec)
            set_motor_dynamics(spec, motor_tau, motor_dyntype)
            model = spec.compile()
    except Exception as e:  # MuJoCo raises ValueError with a multi-line message
        msg = " ".join(str(e).split())
        raise ModelError(f"{p}: MuJoCo cannot load it: {msg}") from None
    finally:
        mujoco.set_mju_user_warning(prev)
    if warned:  # e.g. "XML contains a 'NaN'": refused like any other non-finite input
        raise ModelError(f"{p}: MuJoCo warns: {' '.join(warned[0].split())}")
    return model


def custom_numeric(model: mujoco.MjModel, name: str, source: str, default: float | None = None,
                   low: float = -math.inf, high: float = math.inf, unit: str = "") -> float | None:
    """The MJCF custom numeric ``name`` (``<custom><numeric name=... data=.../>``) as one finite
    float in [``low``, ``high``] (``unit``: its unit, for the error); ``default`` if the model has none.

    Raises:
      ModelError: it holds more or fewer than one number, or one that is not finite or is outside the
        range (named with ``source``, the file)."""
    try:
        data = model.numeric(name).data
    except KeyError:
        return default
    where = f"{source}: custom numeric '{name}'"
    if data.size != 1:
        raise ModelError(f"{where}: must be one number, got {data.size}")
    v = float(data[0])
    if not (math.isfinite(v) and low <= v <= high):
        unit = f" {unit}" if unit else ""
        want = (f"in [{low:g}, {high:g}]{unit}" if high < math.inf else
                f"a finite number{f' >= {low:g}' if low > -math.inf else ''}{unit}")
        raise ModelError(f"{where}: must be {want}, got {v:g}")
    return v
