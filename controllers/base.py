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
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from quad_mj.errors import ConfigError
from quad_mj.workspace import Layout, Workspace

if TYPE_CHECKING:
    from quad_mj.config import ControllerCfg
    from quad_mj.types import RefSample, State
    from quad_mj.vehicle.airframe import Airframe

__all__ = ["Controller", "CompiledController", "KernelController", "runs_compiled", "make_controller", "register",
           "get_controller", "registered", "load_module"]

_REGISTRY: dict[str, type[Controller]] = {}


class Controller(abc.ABC):
    """Base class of every controller (see the module docstring for the protocol)."""

    name: ClassVar[str] = ""
    Params: ClassVar[type | None] = None

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: Any = None) -> None:
        self.airframe = airframe
        self.cfg = cfg
        self.dt = dt
        if params is None and self.Params is not None:  # built directly, not by make_controller
            from quad_mj.cfgbase import from_dict

            params = from_dict(self.Params, cfg.params, "controller.params")
        self.params = params
        """The parsed ``controller.params`` (an instance of ``Params``; None without one)."""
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


class CompiledController(Controller):
    """A controller whose tick is a compiled kernel on its own declared workspace.

    The compiled protocol (docs/controllers.md)::

        @register("my_name")
        class Mine(CompiledController):
            workspace = Workspace("mine", [Field("k", (3,), "1/s^2"), ..., Field("out", (8,))])
            kernel = my_tick             # @njit def my_tick(st, so, ref, ro, ws, wo) -> None
            def __init__(self, airframe, cfg, dt, params=None):
                super().__init__(airframe, cfg, dt, params)   # allocates ws, views in self.v
                self.v.k[:] = ...        # constants, once
            def reset(self): ...         # the tick's state back to its start (views of self.ws)

    ``kernel(st, so, ref, ro, ws, wo)`` reads the state st[so:so+20] (:data:`quad_mj.types.STATE`)
    and the reference ref[ro:ro+12] (:data:`quad_mj.types.REF`) and writes the field ``out`` of
    its workspace ws[wo:] (:data:`quad_mj.sim.kernels.OUT`: [U_t N, tau_x, tau_y, tau_z N m (body),
    roll_d, pitch_d, yaw_d rad, saturated 0/1]); it must allocate nothing. The runner copies the
    workspace into its arena (:meth:`bind`) and calls the kernel from its compiled step, solo,
    batched, in sweeps and in the viewer. :meth:`update` runs the same kernel from Python.
    """

    workspace: ClassVar[Workspace | None] = None
    kernel: ClassVar[Any] = None
    ws: np.ndarray

    def __init__(self, airframe: Airframe, cfg: ControllerCfg, dt: float, params: Any = None) -> None:
        super().__init__(airframe, cfg, dt, params)
        self.layout = self.make_layout()
        """The workspace's layout (offsets, size) for this instance."""
        self.ws = np.zeros(self.layout.size)
        self._st = np.zeros(20)
        self._ref = np.zeros(12)
        self.saturated = False
        """Whether the last tick hit a limit (tilt, thrust, free fall)."""
        self._bound()

    def make_layout(self) -> Layout:
        """The workspace laid out for this instance (override when a field has a size parameter)."""
        ws = type(self).workspace
        if ws is None:
            raise TypeError(f"{type(self).__name__}: a CompiledController declares a workspace")
        return ws.layout()

    @property
    def out_offset(self) -> int:
        """Offset of the ``out`` field in ``ws``."""
        return self.layout.offsets["out"]

    def _bound(self) -> None:
        """Rebuild the named views after ``ws`` changed (subclasses add their own)."""
        self.v = self.layout.views(self.ws)
        """Named views of ``ws``, one per workspace field."""
        o = self.out_offset
        self.OUT = self.ws[o : o + 8]

    def bind(self, ws: np.ndarray) -> None:
        """Run on ``ws`` (the runner's arena block, layout.size) from now on: the current
        content is copied into it and every view rebuilt."""
        ws[:] = self.ws
        self.ws = ws
        self._bound()

    @classmethod
    def compiled_kernel(cls) -> Any:
        """The class's compiled tick (``kernel``, unwrapped from staticmethod)."""
        for k in cls.__mro__:
            if "kernel" in vars(k):
                fn = vars(k)["kernel"]
                return fn.__func__ if isinstance(fn, staticmethod) else fn
        return None

    def update(self, t: float, state: State, ref: RefSample) -> None:
        st = self._st
        for i, k in enumerate(state.__slots__):
            st[i] = getattr(state, k)
        rf = self._ref
        for i, k in enumerate(ref.__slots__):
            rf[i] = getattr(ref, k)
        self.tick(st, rf)

    def tick(self, st: np.ndarray, ref: np.ndarray) -> None:
        """:meth:`update` on packed arrays: st (20,) in State slot order, ref (12,) in RefSample order."""
        self.compiled_kernel()(st, 0, ref, 0, self.ws, 0)
        self.read_outputs()

    def read_outputs(self) -> None:
        """Copy the kernel's outputs (``OUT``) into the attributes of the Controller protocol."""
        (self.ut, self.tx, self.ty, self.tz, self.roll_d, self.pitch_d, self.yaw_d, sat) = self.OUT.tolist()
        self.saturated = sat != 0.0


KernelController = CompiledController
"""The former name of :class:`CompiledController`."""


def runs_compiled(c: Controller) -> bool:
    """Does the runner's compiled step stand in for ``c.update``? True for a
    :class:`CompiledController` with a kernel whose ``update``, ``tick`` and ``read_outputs``
    are not overridden (in a subclass or on the instance): those run through Python."""
    if not isinstance(c, CompiledController) or type(c).compiled_kernel() is None:
        return False
    names = ("update", "tick", "read_outputs")
    if any(n in vars(c) for n in names):
        return False
    return all(getattr(type(c), n) is getattr(CompiledController, n) for n in names)


def make_controller(cls: type[Controller], airframe: Airframe, cfg: ControllerCfg, dt: float) -> Controller:
    """Phase two of a controller's config: parse ``cfg.params`` into ``cls.Params`` (already
    validated when the config loaded) and construct the controller with them."""
    params = None
    if cls.Params is not None:
        from quad_mj.cfgbase import from_dict

        params = from_dict(cls.Params, cfg.params, "controller.params")
    try:
        accepts = "params" in inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):
        accepts = False
    if accepts:
        return cls(airframe, cfg, dt, params=params)
    c = cls(airframe, cfg, dt)  # a controller written for the three-argument protocol
    if getattr(c, "params", None) is None:
        c.params = params
    return c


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
    except SystemExit as e:  # sys.exit() at import would end the caller with the module's code
        raise ConfigError(f"{key}: cannot import '{spec}': SystemExit: {e.code} (the module exited)") from None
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


BUILTIN_MODULES = ("quad_mj.controllers.gftsm", "quad_mj.controllers.gftsm_rbf", "quad_mj.controllers.pid",
                   "quad_mj.controllers.se3", "quad_mj.controllers.crazyflie")
"""The built-in controllers' modules: each registers its controllers when imported. The registry
names them like plug-ins (the interface never imports an implementation's code)."""


def resolve_controller(cfg: ControllerCfg) -> type[Controller]:
    """The class of ``cfg.name``, importing ``cfg.module`` first when the name is not registered in
    this process (a worker that received the config, not loaded it). The config's validation and
    the runner both call this; the registry is its cache (a dictionary look-up once registered).

    Raises:
      ConfigError: the module cannot be imported, or no controller of that name (closest named).
    """
    try:
        return get_controller(cfg.name)
    except ConfigError:
        if not cfg.module:
            raise
        load_module(cfg.module)
        return get_controller(cfg.name)


def _builtins() -> None:
    for m in BUILTIN_MODULES:
        importlib.import_module(m)  # registration side effect
