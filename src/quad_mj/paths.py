"""Where the bundled models and configs are, from a checkout or an installed wheel, and how a
config's own file paths (``model.path``, ``controller.module``) are resolved.

The top-level ``models/`` and ``configs/`` folders install as the data packages
``quad_mj.models`` and ``quad_mj.configs`` (see ``pyproject.toml``), so the same
lookup works from ``pip install .``, ``pip install -e .`` and a bare checkout.
"""

from __future__ import annotations

import functools
import importlib.resources
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from quad_mj.errors import ConfigError

_CHECKOUT = Path(__file__).resolve().parents[2]


def not_regular(mode: int) -> str | None:
    """What a path of ``mode`` (``os.stat(path).st_mode``) is when it is not a regular file: ``'a FIFO'``
    (a reader would block on it for ever), ``'a folder'`` or ``'not a regular file'``; None for a
    regular file. The one test of the MJCF's named files and of config files before they are read."""
    if stat.S_ISREG(mode):
        return None
    return "a FIFO" if stat.S_ISFIFO(mode) else "a folder" if stat.S_ISDIR(mode) else "not a regular file"


@functools.cache
def _data_dir(package: str, folder: str) -> Path:
    """Where the package's data ``package`` is (an installed wheel's, or the checkout's ``folder``):
    found once per process."""
    try:
        p = Path(str(importlib.resources.files(package)))
        if p.is_dir():
            return p
    except ModuleNotFoundError:
        pass
    return _CHECKOUT / folder


def models_dir() -> Path:
    """Folder of the bundled airframes (one sub-folder each)."""
    return _data_dir("quad_mj.models", "models")


def configs_dir() -> Path:
    """Folder of the bundled YAML configs."""
    return _data_dir("quad_mj.configs", "configs")


def bundled_models() -> dict[str, Path]:
    """Bundled airframe name -> its ``scene.xml`` (or the single XML in the folder). The folder is
    listed once per version of it (its mtime: a folder added or removed lists it again); every
    runner resolves its model name through this."""
    d = models_dir()
    return dict(_bundled(d, d.stat().st_mtime_ns))


@functools.lru_cache(maxsize=4)
def _bundled(folder: Path, mtime_ns: int) -> tuple[tuple[str, Path], ...]:
    out = []
    for d in sorted(folder.iterdir()):
        if d.is_dir() and not d.name.startswith(("_", ".")):
            scene = d / "scene.xml"
            if scene.is_file():
                out.append((d.name, scene))
    return tuple(out)


def resolve_model(name_or_path: str, key: str = "model.path") -> Path:
    """A bundled airframe name (``paper_quad``) or a path to an MJCF file -> the file.

    Raises:
      ConfigError: neither a bundled name nor an existing file (names ``key``).
    """
    bundled = {} if "/" in name_or_path or os.sep in name_or_path else bundled_models()  # (a name has no "/")
    if name_or_path in bundled:
        return bundled[name_or_path]
    p = Path(name_or_path).expanduser()
    if p.is_dir() and (p / "scene.xml").is_file():
        return p / "scene.xml"
    if p.is_file():
        return p
    raise ConfigError(
        f"{key}: '{name_or_path}' is neither a bundled airframe ({', '.join(bundled or bundled_models())}) nor an "
        "MJCF file"
    )


def resolve_config(name_or_path: str) -> Path:
    """A bundled config name (``paper`` or ``paper.yaml``) or a path -> the file."""
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    if p.exists() or p.is_symlink():
        what = "a folder" if p.is_dir() else "a dangling link" if not p.exists() else "not a regular file"
        raise ConfigError(f"config: '{name_or_path}' is {what}, not a config file")
    for cand in (configs_dir() / name_or_path, configs_dir() / f"{name_or_path}.yaml"):
        if cand.is_file():
            return cand
    raise ConfigError(f"config: no such file '{name_or_path}' (bundled: {', '.join(bundled_configs())})")


def bundled_configs() -> list[str]:
    """Names of the bundled configs (without ``.yaml``)."""
    return sorted(p.stem for p in configs_dir().glob("*.yaml"))


#: a config's keys that may name a file: (section, key) -> (does a value name a file rather than a
#: bundled model's or a module's name, is that file there); a model may be a folder holding scene.xml
_FILE_KEYS: dict[tuple[str, str], tuple[Callable[[str], bool], Callable[[Path], bool]]] = {
    ("model", "path"): (lambda v: "/" in v or v.endswith(".xml"), Path.exists),
    ("controller", "module"): (lambda v: v.endswith(".py"), Path.is_file),
}


def _as_file(section: str, key: str, value: Any, folder: Path | None = None) -> Any:
    """``value`` of ``section.key`` as an absolute path when it names a file that is there (a relative
    one looked up in ``folder``, or with None in the working directory); else ``value`` as given."""
    names_file, there = _FILE_KEYS[(section, key)]
    if not (isinstance(value, str) and names_file(value)):
        return value
    p = Path(value).expanduser()
    if folder is not None:
        if p.is_absolute():
            return value
        p = folder / p
    return str(p.resolve()) if there(p) else value


def paths_beside(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """A config file's relative ``model.path`` and ``controller.module`` (a .py) taken from the file's
    own ``folder`` when they are there (as a sweep's ``base:`` is), in place; else left as given, for
    the working directory (and the errors that name them)."""
    for section, key in _FILE_KEYS:
        sec = data.get(section)
        if isinstance(sec, dict) and key in sec:
            sec[key] = _as_file(section, key, sec[key], folder)
    return data


def absolute_paths(cfg: dict[str, Any]) -> dict[str, Any]:
    """A config dict's relative file paths (model.path, a controller.module .py) made absolute, in
    place, so that a worker, or a later run from another working directory, finds the same files."""
    for section, key in _FILE_KEYS:
        sec = cfg.get(section, {})
        if key in sec:
            sec[key] = _as_file(section, key, sec[key])
    return cfg


def absolute_config(cfg: Any) -> Any:
    """:func:`absolute_paths` of a :class:`quad_mj.config.Config`, in place (a sweep's runs carry their
    checked Config)."""
    for section, key in _FILE_KEYS:
        sec = getattr(cfg, section)
        setattr(sec, key, _as_file(section, key, getattr(sec, key)))
    return cfg
