"""Where the bundled models and configs are, from a checkout or an installed wheel, and how a
config's own file paths (``model.path``, ``controller.module``) are resolved.

The top-level ``models/`` and ``configs/`` folders install as the data packages
``quad_mj.models`` and ``quad_mj.configs`` (see ``pyproject.toml``), so the same
lookup works from ``pip install .``, ``pip install -e .`` and a bare checkout.
"""

from __future__ import annotations

import importlib.resources
import stat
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


def _data_dir(package: str, folder: str) -> Path:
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
    """Bundled airframe name -> its ``scene.xml`` (or the single XML in the folder)."""
    out: dict[str, Path] = {}
    for d in sorted(models_dir().iterdir()):
        if d.is_dir() and not d.name.startswith(("_", ".")):
            scene = d / "scene.xml"
            if scene.is_file():
                out[d.name] = scene
    return out


def resolve_model(name_or_path: str, key: str = "model.path") -> Path:
    """A bundled airframe name (``paper_quad``) or a path to an MJCF file -> the file.

    Raises:
      ConfigError: neither a bundled name nor an existing file (names ``key``).
    """
    bundled = bundled_models()
    if name_or_path in bundled:
        return bundled[name_or_path]
    p = Path(name_or_path).expanduser()
    if p.is_dir() and (p / "scene.xml").is_file():
        return p / "scene.xml"
    if p.is_file():
        return p
    raise ConfigError(
        f"{key}: '{name_or_path}' is neither a bundled airframe ({', '.join(bundled)}) nor an MJCF file"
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


def paths_beside(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """A config file's relative ``model.path`` and ``controller.module`` (a .py) taken from the file's
    own ``folder`` when they are there (as a sweep's ``base:`` is), in place; else left as given, for
    the working directory (and the errors that name them)."""
    for section, key, is_path in (("model", "path", lambda v: "/" in v or v.endswith(".xml")),
                                  ("controller", "module", lambda v: v.endswith(".py"))):
        sec = data.get(section)
        v = sec.get(key) if isinstance(sec, dict) else None
        if isinstance(v, str) and is_path(v) and not Path(v).expanduser().is_absolute() and (folder / v).exists():
            sec[key] = str((folder / v).resolve())
    return data


def _absolute_model(p: Any) -> Any:  # (a path to an existing file, not a bundled model's name)
    ok = isinstance(p, str) and ("/" in p or p.endswith(".xml")) and Path(p).expanduser().exists()
    return str(Path(p).expanduser().resolve()) if ok else p


def _absolute_module(m: Any) -> Any:  # (an existing .py file, not a module's name)
    ok = isinstance(m, str) and m.endswith(".py") and Path(m).expanduser().is_file()
    return str(Path(m).expanduser().resolve()) if ok else m


def absolute_paths(cfg: dict[str, Any]) -> dict[str, Any]:
    """A config dict's relative file paths (model.path, a controller.module .py) made absolute, in
    place, so that a worker, or a later run from another working directory, finds the same files."""
    model, ctrl = cfg.get("model", {}), cfg.get("controller", {})
    if "path" in model:
        model["path"] = _absolute_model(model["path"])
    if "module" in ctrl:
        ctrl["module"] = _absolute_module(ctrl["module"])
    return cfg


def absolute_config(cfg: Any) -> Any:
    """:func:`absolute_paths` of a :class:`quad_mj.config.Config`, in place (a sweep's runs carry their
    checked Config)."""
    cfg.model.path = _absolute_model(cfg.model.path)
    cfg.controller.module = _absolute_module(cfg.controller.module)
    return cfg
