"""The runner's compiled step for one run: the controller kernels and the effects it uses.

The step (:mod:`quad_mj.sim.step`) calls each lane's controller tick through
``controller_tick(kind, ...)`` and the realistic-plant effects through ``effects_loads`` /
``effects_sense`` / ``effects_unsense``. Compiling the template as it is would compile every
built-in controller and every effect for every run (numba compiles whatever a function can
reach, taken branch or not). So for each run this module writes the step's source again
with a dispatch that names only the kernels the run's lanes use (quad-mj's by their
module, the user's by ``from user_module import their_tick``) and, for an effect no lane
has on, the effect's no-op stand-in (:func:`quad_mj.sim.effects.no_loads`, ...), into quad-mj's
cache folder under a name that is the hash of that text and of the user kernels' source
files; numba then compiles it once and caches it like any other module.

Cache correctness: the folder's name is the hash of every quad-mj source file
(:func:`quad_mj.jit.cache_dir`), so editing quad-mj gives a new folder; editing the user's
file changes the step's name. A stale step is never loaded. Kind numbers are the same in
every variant (a kernel's index in ``BUILTIN + user kernels``), so a lane's table row does
not depend on which other lanes fly with it.

:func:`variant` names the step a run needs without compiling anything, and
:func:`compiled` tells from the cache folder's index whether it was compiled before (the
"compiling, first run only" line of the command line and viewer).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

from quad_mj._atomic import write_bytes
from quad_mj.errors import ConfigError
from quad_mj.jit import JIT, active_dir
from quad_mj.sim import step as _step

__all__ = ["StepModule", "step_module", "variant", "compiled", "mark_compiled", "compile_lock"]

_MARK = "from quad_mj.controllers.ticks import controller_tick  # DISPATCH  # isort: skip\n"
_DRAG = "from quad_mj.sim.effects import effects_loads  # DRAG  # isort: skip\n"
_SENSORS = "from quad_mj.sim.effects import effects_sense, effects_unsense  # SENSORS  # isort: skip\n"


class StepModule:
    """The compiled step for a set of kernels: ``runner_step``, ``step_begin``, ``step_end``, and
    each kernel's kind number (:meth:`kind_of`); ``name`` is the generated module's name."""

    def __init__(self, mod: ModuleType, user: list[Any], name: str, kinds: list[int], drag: bool,
                 sensors: bool) -> None:
        from quad_mj.controllers.ticks import BUILTIN

        self.module = mod
        self.name = name
        self.kinds, self.n_user, self.drag, self.sensors = kinds, len(user), drag, sensors
        self.runner_step, self.step_begin, self.step_end = mod.runner_step, mod.step_begin, mod.step_end
        self._kinds = {id(k): i for i, k in enumerate((*BUILTIN, *user))}

    def kind_of(self, kernel: Any) -> int:
        return self._kinds[id(kernel)]


_MODULES: dict[tuple, StepModule] = {}


def _py_func(k: Any) -> Any:
    return getattr(k, "py_func", k)


def _split(kernels: list[Any]) -> tuple[list[int], list[Any]]:
    """The built-in kinds used (sorted) and the user kernels (first-seen order) among ``kernels``."""
    from quad_mj.controllers.ticks import BUILTIN

    builtin = {id(k): i for i, k in enumerate(BUILTIN)}
    kinds: set[int] = set()
    user: list[Any] = []
    for k in kernels:
        if id(k) in builtin:
            kinds.add(builtin[id(k)])
        elif all(k is not u for u in user):
            user.append(k)
    return sorted(kinds), user


def step_module(kernels: list[Any], drag: bool = True, sensors: bool = True) -> StepModule:
    """The step for the compiled kernels ``kernels`` (any order, repeats allowed), with the drag
    kernel if ``drag`` and the sensor kernels if ``sensors`` (False: some lane has them on is
    not allowed; the runner passes whether any lane has).

    Raises:
      ConfigError: a kernel is not a module-level function of an importable module (the
        generated step imports it by name).
    """
    kinds, user = _split(kernels)
    key = (tuple(kinds), tuple(id(k) for k in user), drag, sensors)
    if key not in _MODULES:
        name, src = _source(kinds, user, drag, sensors)
        _MODULES[key] = StepModule(_load(name, src), user, name, kinds, drag, sensors)
    return _MODULES[key]


def variant(kernels: list[Any], drag: bool = True, sensors: bool = True) -> str:
    """The name of the generated step :func:`step_module` would compile (nothing is compiled)."""
    kinds, user = _split(kernels)
    return _source(kinds, user, drag, sensors)[0]


def _index(name: str) -> Path:
    return Path(active_dir()) / "steps" / f"{name}.compiled"


def compiled(name: str) -> bool:
    """Is the step ``name`` (:func:`variant`) in the cache folder's index of compiled steps (so a run
    of it loads machine code instead of compiling)? Always True with numba off."""
    return not JIT or _index(name).exists()


def mark_compiled(name: str, seconds: float) -> None:
    """Enter the step ``name`` in the index (after its native callback or halves are compiled and
    cached); a read-only cache folder is left as it is."""
    try:
        _index(name).write_text(f"{seconds:.1f}\n")
    except OSError:
        pass


@contextlib.contextmanager
def compile_lock(name: str) -> Iterator[None]:
    """Hold the step ``name``'s compile lock, across processes (``fcntl.flock`` on a file in the cache
    folder's ``steps``): processes that need the same step at once (both test workers of a cold
    CI job, eight runs started together, a sweep's worker processes) compile it once, and the
    others then load it from the cache instead of each compiling it again on the same cores. A
    cache folder that cannot hold the lock file (read-only), or a system without ``fcntl``,
    compiles unlocked, as before."""
    try:
        import fcntl

        folder = Path(active_dir()) / "steps"
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / f"{name}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # (closing releases the lock)


def _source(kinds: list[int], user: list[Any], drag: bool, sensors: bool) -> tuple[str, str]:
    """(module name, source text) of the step for built-in kinds ``kinds``, user kernels ``user``."""
    from quad_mj.controllers.ticks import BUILTIN

    nb = len(BUILTIN)
    imports, branches, files = [], [], []
    for i in kinds:
        f = _py_func(BUILTIN[i])
        imports.append(f"from {f.__module__} import {f.__name__} as _kind{i}\n")
        branches.append(f"    {'if' if not branches else 'elif'} kind == {i}:\n"
                        f"        _kind{i}(st, so, ref, ro, ws, wo)\n")
    for i, k in enumerate(user):
        f = _py_func(k)
        mod, name = f.__module__, f.__name__
        if mod not in sys.modules or getattr(sys.modules[mod], name, None) is not k or "<locals>" in f.__qualname__:
            raise ConfigError(f"controller kernel {f.__qualname__}: must be a module-level function of an imported "
                              f"module (found in '{mod}')")
        if JIT and not hasattr(k, "py_func"):
            raise ConfigError(f"controller kernel {mod}.{name}: must be compiled (decorate it with "
                              "quad_mj.jit.njit or numba.njit)")
        src = inspect.getsourcefile(f)
        files.append(Path(src).read_bytes() if src else b"")
        imports.append(f"from {mod} import {name} as _user{i}\n")
        branches.append(f"    {'if' if not branches else 'elif'} kind == {nb + i}:\n"
                        f"        _user{i}(st, so, ref, ro, ws, wo)\n")
    body = "".join(branches) or "    pass\n"  # no compiled controller: Python controllers only
    dispatch = ("".join(imports) + "\n\n@njit\n"
                "def controller_tick(kind, st, so, ref, ro, ws, wo):  # noqa: ANN001, ANN201\n"
                "    \"\"\"The run's controller kernels by kind number.\"\"\"\n" + body)
    template = Path(_step.__file__).read_text()
    for mark in (_MARK, _DRAG, _SENSORS):
        if mark not in template:
            raise RuntimeError(f"quad_mj/sim/step.py lost its line {mark.strip()!r}")
    if not drag:
        template = template.replace(_DRAG, "from quad_mj.sim.effects import no_loads as effects_loads\n")
    if not sensors:
        template = template.replace(_SENSORS, "from quad_mj.sim.effects import no_sense as effects_sense\n"
                                              "from quad_mj.sim.effects import no_unsense as effects_unsense\n")
    head, tail = template.split(_MARK)
    src = head + tail.replace("\n\n@njit\ndef step_begin", "\n\n" + dispatch + "\n\n@njit\ndef step_begin", 1)
    h = hashlib.sha256(src.encode())
    for b in files:
        h.update(b)
    return f"quad_mj_step_{h.hexdigest()[:16]}", src


def _load(name: str, src: str) -> ModuleType:
    """Import the generated module ``name`` (written into the cache folder's ``steps`` unless it is there)."""
    if name in sys.modules:
        return sys.modules[name]
    folder = Path(active_dir()) / "steps"
    path = folder / f"{name}.py"
    try:
        same = path.read_text() == src
    except OSError:
        same = False
    if not same:  # (a read-only warm cache has every step it was warmed for already)
        write_bytes(path, src.encode(), durable=False)  # whole: another process may be importing it
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
