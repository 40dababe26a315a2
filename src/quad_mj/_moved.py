"""The module paths of quad-mj 0.1's flat package, still importable where they moved (CHANGELOG.md).

``import quad_mj.results`` (or ``from quad_mj.airframe import Airframe``) gives the module at its
new path, ``quad_mj.analysis.results``, with a :class:`DeprecationWarning` naming it: the same
module object, not a copy. ``quad_mj.plant`` is not here: that name is now the realistic plant's
subpackage (the lane kernels it held are ``quad_mj.sim.kernels``)."""

from __future__ import annotations

import importlib
import importlib.machinery
import sys
import warnings
from types import ModuleType

MOVED: dict[str, str] = {f"quad_mj.{old}": f"quad_mj.{new}" for old, new in {
    "airframe": "vehicle.airframe", "mixer": "vehicle.mixer", "flyability": "vehicle.flyability",
    "groups": "vehicle.groups", "physics_only": "vehicle.physics_only", "scene_mesh": "vehicle.scene_mesh",
    "wind": "plant.wind", "drag": "plant.drag", "sensors": "plant.sensors",
    "disturbances": "plant.disturbances", "events": "plant.events",
    "runner": "sim.runner", "simulation": "sim.simulation", "batch": "sim.batch", "effects": "sim.effects",
    "_step": "sim.step", "stepgen": "sim.stepgen", "native": "sim.native",
    "results": "analysis.results", "metrics": "analysis.metrics", "figures": "analysis.figures",
    "verdict": "analysis.verdict",
    "sweeps": "studies.sweeps", "executors": "studies.executors", "sweep_plot": "studies.plots",
}.items()}
"""Old dotted path -> new dotted path."""


class _Alias:
    """Finds an old path and loads it as the module at its new one (warning once per import).

    A meta path finder and loader by protocol (``find_spec``; ``create_module``, ``exec_module``), not
    by ``importlib.abc``'s base classes: importing those imports ``importlib.resources``, 20-70 ms of
    every quad-mj start."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> importlib.machinery.ModuleSpec | None:
        if name not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(name, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        new = MOVED[spec.name]
        warnings.warn(f"{spec.name} moved to {new} (quad-mj 0.2); import it from there", DeprecationWarning,
                      stacklevel=4)
        module = importlib.import_module(new)
        self._spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        module.__spec__ = self._spec  # the import machinery set the old path's spec on the shared module


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.append(_Alias())
