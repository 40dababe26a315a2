"""The controller interface and the registry that maps config names to classes.

A controller is constructed once per simulation and called once per control tick::

    ctrl = Cls(airframe, cfg, dt)      # cfg: quad_mj.config.ControllerCfg, dt: control period, s
    ctrl.reset()
    ctrl.update(t, state, ref)         # state: quad_mj.types.State, ref: quad_mj.types.RefSample

After ``update`` the attributes ``ut`` (N), ``tx``, ``ty``, ``tz`` (N m, body frame)
hold the commanded wrench, which the simulation's mixer turns into actuator commands,
and ``roll_d``, ``pitch_d``, ``yaw_d`` (rad) the attitude reference it logs.
``update`` runs inside MuJoCo's control callback: it must not touch MjData and
should create no arrays.

Adding a controller: write one module with a subclass of :class:`Controller` decorated
with ``@register("my_name")`` and put ``controller.name: my_name`` in the config,
with ``controller.module: my_package.my_module`` (or a path to the ``.py`` file) so
quad-mj imports it. Controller-specific settings go under ``controller.params``; give
the class a ``Params`` dataclass and they are validated like the rest of the config.
"""

from __future__ import annotations

import abc
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from quad_mj.errors import ConfigError

if TYPE_CHECKING:
    from quad_mj.airframe import Airframe
    from quad_mj.config import ControllerCfg
    from quad_mj.types import RefSample, State

__all__ = ["Controller", "KernelController", "register", "get_controller", "registered", "load_module"]

_REGISTRY: dict[str, type[Controller]] = {}


class Controller(abc.ABC):
    """Base class of every controller (see the module docstring for the protocol)."""

    name: ClassVar[str] = ""
    Params: ClassVar[type | None] = None

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float) -> None:
        self.airframe = airframe
        self.cfg = cfg
        self.dt = dt
        self.ut = airframe.weight
        self.tx = self.ty = self.tz = 0.0
        self.roll_d = self.pitch_d = self.yaw_d = 0.0

    @abc.abstractmethod
    def reset(self) -> None:
        """Return every internal state (weights, filters) to its initial value."""

    @abc.abstractmethod
    def update(self, t: float, state: State, ref: RefSample) -> None:
        """Compute the wrench for time t (s) into ut, tx, ty, tz."""

    def diagnostics(self) -> dict[str, Any]:
        """Optional read-outs for logs and viewers (not called in the hot loop)."""
        return {}


class KernelController(Controller):
    """A controller whose tick is a compiled kernel on its own flat workspace.

    A subclass sets ``ws`` (its float64 workspace) and ``OUT``, an (8,) view of it the kernel
    writes: [U_t N, tau_x, tau_y, tau_z N m (body), roll_d, pitch_d, yaw_d rad, saturated
    (0/1)], and implements :meth:`tick`, which runs the kernel on the packed state and
    reference and then calls :meth:`read_outputs`.
    """

    OUT: np.ndarray
    ws: np.ndarray

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float) -> None:
        super().__init__(airframe, cfg, dt)
        self._st = np.zeros(20)
        self._ref = np.zeros(12)
        self.saturated = False
        """Whether the last tick hit a limit (tilt, thrust, free fall)."""

    def update(self, t: float, state: State, ref: RefSample) -> None:
        st = self._st
        for i, k in enumerate(state.__slots__):
            st[i] = getattr(state, k)
        rf = self._ref
        for i, k in enumerate(ref.__slots__):
            rf[i] = getattr(ref, k)
        self.tick(st, rf)

    @abc.abstractmethod
    def tick(self, st: np.ndarray, ref: np.ndarray) -> None:
        """:meth:`update` on packed arrays: st (20,) in State slot order, ref (12,) in RefSample order."""

    def read_outputs(self) -> None:
        """Copy the kernel's outputs (``OUT``) into the attributes of the Controller protocol."""
        (self.ut, self.tx, self.ty, self.tz, self.roll_d, self.pitch_d, self.yaw_d, sat) = self.OUT.tolist()
        self.saturated = sat != 0.0


def register(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator: make a controller available as ``controller.name: name``."""

    def deco(cls: type[Controller]) -> type[Controller]:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def registered() -> list[str]:
    """Names of every registered controller (built-ins are imported first)."""
    _builtins()
    return sorted(_REGISTRY)


def load_module(spec: str, key: str = "controller.module") -> None:
    """Import a user module (dotted name or path to a ``.py`` file) so it can register."""
    try:
        if spec.endswith(".py"):
            p = Path(spec).expanduser()
            if not p.is_file():
                raise ConfigError(f"{key}: no such file '{spec}'")
            name = f"quad_mj_user_{p.stem}"
            mspec = importlib.util.spec_from_file_location(name, p)
            assert mspec is not None and mspec.loader is not None
            mod = importlib.util.module_from_spec(mspec)
            sys.modules[name] = mod
            mspec.loader.exec_module(mod)
        else:
            importlib.import_module(spec)
    except ConfigError:
        raise
    except Exception as e:
        raise ConfigError(f"{key}: cannot import '{spec}': {type(e).__name__}: {e}") from None


def get_controller(name: str, key: str = "controller.name") -> type[Controller]:
    """The class registered as ``name``.

    Raises:
      ConfigError: no such controller (names the closest registered one).
    """
    _builtins()
    if name not in _REGISTRY:
        from quad_mj.cfgbase import closest

        hint = closest(name, list(_REGISTRY))
        extra = f" (did you mean '{hint}'?)" if hint else f" (registered: {', '.join(sorted(_REGISTRY))})"
        raise ConfigError(f"{key}: unknown controller '{name}'{extra}")
    return _REGISTRY[name]


def _builtins() -> None:
    from quad_mj.controllers import gftsm, gftsm_rbf, pid, se3  # noqa: F401  (registration side effect)
