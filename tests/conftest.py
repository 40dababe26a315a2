"""Shared fixtures of the specification tests: the paper's airframe, small MJCF
airframes written to ``tmp_path``, a controller that only holds a wrench, and a guard
that no test leaves MuJoCo's process-global control callback installed.

The tiers are folders: ``unit/`` (one piece alone: a kernel, a parser, a controller's law; at
most a short flight), ``integration/`` (pieces flying together: the runner, batches, sweeps, the
API, the viewer's server, the gym envs) and ``system/`` (quad-mj as a user meets it: the paper's
claims over whole flights, the CLI and the docs' commands, installs, killed processes, a
browser, a cluster). Each test gets its folder's marker (``-m unit``), and ``subprocess`` when
it (or a helper of its module) starts another process (docs/testing.md)."""

from __future__ import annotations

import inspect
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest

import quad_mj.jit  # noqa: F401  (seeds this session's cache folder with the prebuilt closed loops: below)
from quad_mj.controllers.base import Controller
from quad_mj.paths import models_dir
from quad_mj.vehicle.airframe import Airframe, airframe_from_model
from quad_mj.vehicle.mjcf import load_model

# The prebuilt closed loops (quad_mj.jit.PREBUILT) were seeded into this session's cache folder when
# quad_mj.jit was imported above; the processes the tests start with a cache
# folder of their own (cold compiles, read-only caches, two processes compiling one step) compile as
# a fresh machine without them would. tests/integration/test_prebuilt.py turns them on where it
# tests them.
os.environ["QUAD_MJ_PREBUILT"] = "0"

# Ray instances the tests start stay on loopback: with this, Ray's single-node mode uses 127.0.0.1
# instead of the machine's own address (the two-node cluster test sets it per process)
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

#: Table 1 and Section 2.1 of the paper (and the errata's b, c): the numbers the bundled model must carry.
PAPER_MASS = 0.468  # kg
PAPER_INERTIA = (0.0075, 0.0075, 0.0013)  # kg m^2 (Iz as printed, errata)
PAPER_ARM = 0.25  # l, m
PAPER_YAW_PER_N = 0.03826  # c/b = 1.140e-7 / 2.980e-6, m
G = 9.81  # m/s^2


TIERS = ("unit", "integration", "system")


def _starts(src: str) -> bool:
    return "subprocess." in src or "Popen(" in src


class _ModuleSource:
    """One test module's functions (and its classes' methods) by the line their code starts on (the first
    decorator's, as ``co_firstlineno``), each with its source text, from one ``ast`` parse of the file:
    ``inspect.getsource`` per test tokenized the file from each function on, half of each worker's
    collection (10-18 s of a 2-core machine's load)."""

    def __init__(self, module: object) -> None:
        import ast

        self.by_line: dict[int, str] = {}
        self.starters: frozenset[str] = frozenset()
        path = getattr(module, "__file__", None)
        self.file = str(path)
        try:
            text = Path(path).read_text() if path else ""
            tree = ast.parse(text)
        except (OSError, SyntaxError, ValueError):
            return
        lines = text.splitlines(keepends=True)
        todo: list[ast.AST] = [tree]  # the module's and its classes' functions (a test is one of them)
        while todo:
            for node in getattr(todo.pop(), "body", ()):
                if isinstance(node, ast.ClassDef):
                    todo.append(node)
                elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                    self.by_line[first] = "".join(lines[first - 1 : node.end_lineno])
        key = getattr(module, "__name__", "")
        self.starters = frozenset(  # the module's own functions whose source starts a process
            name for name, obj in vars(module).items()
            if inspect.isfunction(obj) and obj.__module__ == key and _starts(self.source(obj) or ""))

    def source(self, fn: object) -> str | None:
        """``fn``'s source text if it is a function of this module's file, else None."""
        code = getattr(inspect.unwrap(fn), "__code__", None)  # type: ignore[arg-type]
        if code is None or code.co_filename != self.file:
            return None
        return self.by_line.get(code.co_firstlineno)


_SOURCES: dict[str, _ModuleSource] = {}


def _module_source(module: object) -> _ModuleSource:
    key = getattr(module, "__name__", "")
    if key not in _SOURCES:
        _SOURCES[key] = _ModuleSource(module)
    return _SOURCES[key]


def _starts_processes(fn: object, module: object) -> bool:
    """Does ``fn``'s source, or that of a module-level function it names, start a process?"""
    mod = _module_source(module)
    starters = mod.starters
    name = getattr(fn, "__name__", "")
    if name in starters and vars(module).get(name) is fn:
        return True
    src = mod.source(fn)
    if src is None:  # not a function of the module's file (imported, generated): ask inspect
        try:
            src = inspect.getsource(fn)  # type: ignore[arg-type]
        except (OSError, TypeError):
            return False
    return _starts(src) or any(f"{n}(" in src for n in starters if n != name)


def _schedule_rank(item: pytest.Item) -> int:
    """Where ``item``'s module goes in the run order: the longest modules first (the two-node Ray
    cluster, the rest of the system tier, the browser, the integration tier, the unit tier last), so
    that pytest-xdist's workers, which take one module at a time in this order (scripts/test.sh passes
    ``--no-loadscope-reorder``: by default xdist takes the modules with the most tests first), end
    together instead of one of them starting the cluster's minutes when the other has nothing left. (The browser
    comes after the other system modules rather than beside the cluster: its software-rendered
    frames are what a loaded machine slows most.)"""
    if item.get_closest_marker("ray_cluster"):
        return 0
    if item.get_closest_marker("browser"):
        return 2
    for rank, tier in ((1, "system"), (3, "integration"), (4, "unit")):
        if item.get_closest_marker(tier):
            return rank
    return 5


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tier marker of each test's folder, and ``subprocess`` for the tests that start processes;
    then the longest modules first (:func:`_schedule_rank`; each module's own order is kept)."""
    for item in items:
        parts = Path(str(item.fspath)).parts
        tier = next((t for t in TIERS if t in parts[-3:-1]), None)
        if tier is not None:
            item.add_marker(getattr(pytest.mark, tier))
        fn = getattr(item, "function", None)
        if fn is not None and _starts_processes(fn, item.module):
            item.add_marker(pytest.mark.subprocess)
    first = {}  # module -> its rank (the smallest of its tests': a module stays together)
    for item in items:
        key = str(item.fspath)
        first[key] = min(first.get(key, 9), _schedule_rank(item))
    order = {id(it): i for i, it in enumerate(items)}
    items.sort(key=lambda it: (first[str(it.fspath)], order[id(it)]))


@pytest.fixture(autouse=True)
def _no_leaked_control_callback():
    """Every test starts and must end without a global mjcb_control."""
    mujoco.set_mjcb_control(None)
    yield
    leaked = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    assert leaked is None, "a test left mujoco's global control callback installed"


@pytest.fixture
def small_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    """quad-mj's figures (runs, comparisons, sweep plots) rendered at 30 dpi instead of 120, every
    artist still drawn: for the tests that check which figures are written and that each is a PNG,
    not how they look (a figure's rendering is most of a short compare's or sweep's time)."""
    from quad_mj.analysis import figures

    monkeypatch.setattr(figures, "DPI", 30)


@pytest.fixture(scope="session")
def paper_xml() -> Path:
    """The bare airframe file of the paper's quadrotor (no scene)."""
    return models_dir() / "paper_quad" / "quad.xml"


def paper_quad_variant(path: Path, *edits: tuple[str, str], count: int = 1) -> Path:
    """The paper quad's airframe file with each ``(old, new)`` of ``edits`` replaced (``count`` times;
    -1: everywhere), written to ``path``. Each ``old`` must be in the file: a test written against the
    bundled file fails here, naming the text, when that file changes, instead of testing an unedited copy."""
    text = (models_dir() / "paper_quad" / "quad.xml").read_text()
    for old, new in edits:
        assert old in text, f"paper quad: {old!r} is not in models/paper_quad/quad.xml"
        text = text.replace(old, new, count)
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def paper_airframe(paper_xml: Path) -> Airframe:
    return airframe_from_model(load_model(paper_xml), str(paper_xml))


def quad_mjcf(
    *,
    rotor_pos: list[tuple[float, float]] | None = None,
    yaw_gear: list[float] | None = None,
    ctrlrange: str | None = "0 2.5",
    mass: float = PAPER_MASS,
    inertia: tuple[float, float, float] = PAPER_INERTIA,
    freejoint: bool = True,
    extra_body: str = "",
    extra_actuator: str = "",
    actuator_attr: str = "",
) -> str:
    """A single-body '+' quadrotor in MJCF, by default the paper's (Section 2.1 layout)."""
    l, k = PAPER_ARM, PAPER_YAW_PER_N
    rotor_pos = rotor_pos or [(-l, 0.0), (0.0, -l), (l, 0.0), (0.0, l)]
    yaw_gear = yaw_gear or [-k, k, -k, k]
    sites = "\n".join(
        f'      <site name="s{i}" pos="{x} {y} 0" size="0.005"/>' for i, (x, y) in enumerate(rotor_pos)
    )
    cr = f' ctrlrange="{ctrlrange}"' if ctrlrange is not None else ""
    acts = "\n".join(
        f'    <general name="rotor{i}" site="s{i}" gear="0 0 1 0 0 {g}"{cr} {actuator_attr}/>'
        for i, g in enumerate(yaw_gear)
    )
    fj = '<freejoint name="root"/>' if freejoint else ""
    ix, iy, iz = inertia
    return f"""<mujoco model="test_quad">
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="quad" pos="0 0 0">
      {fj}
      <inertial pos="0 0 0" mass="{mass}" diaginertia="{ix} {iy} {iz}"/>
{sites}
{extra_body}
    </body>
  </worldbody>
  <actuator>
{acts}
{extra_actuator}
  </actuator>
</mujoco>
"""


@pytest.fixture
def write_mjcf(tmp_path: Path) -> Callable[[str, str], Path]:
    """write_mjcf(text, name='model.xml') -> the path of the written file."""

    def write(text: str, name: str = "model.xml") -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p

    return write


class HoldController(Controller):
    """Commands a fixed wrench (default: hover thrust, zero torque); counts its updates.

    ``wrench`` may be set at any time; ``nan=True`` makes it output a non-finite thrust.
    """

    name = "hold"

    def __init__(self, airframe: Airframe, cfg, dt: float, wrench: tuple[float, ...] | None = None) -> None:
        super().__init__(airframe, cfg, dt)
        self.wrench = tuple(wrench) if wrench is not None else (airframe.weight, 0.0, 0.0, 0.0)
        self.calls = 0
        self.nan = False

    def reset(self) -> None:
        self.calls = 0

    def update(self, t, state, ref) -> None:
        self.calls += 1
        self.ut, self.tx, self.ty, self.tz = self.wrench
        if self.nan:
            self.ut = math.nan


def rot_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(3, 3) body-to-world rotation of ZYX Euler angles."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def quat_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(4,) wxyz quaternion of ZYX Euler angles."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, rot_zyx(roll, pitch, yaw).ravel())
    return q


def wait_until(pred: Callable[[], bool], timeout: float = 30.0, dt: float = 0.02) -> bool:
    """Poll ``pred`` until it holds or ``timeout`` (s) passes; its last value (for servers and loops)."""
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        if pred():
            return True
        time.sleep(dt)
    return pred()


def cold_steps_cache(base: Path) -> Path:
    """A cache base folder (``QUAD_MJ_CACHE_DIR``) at ``base`` holding this session's compiled kernels but no
    compiled step and no native callback (its ``steps`` folder is left out, and numba's own cache of the
    native callback's cfunc, ``quad_mj-sim/native_build.*``, which a step compiled for this host in the
    same cache folder leaves there): a process there compiles only the step it needs, not the plant and
    controller kernels again, which test nothing of the step's cache, lock or machine code (and were
    most of a minute of 2-core CPU per process)."""
    import shutil

    from quad_mj.jit import cache_dir

    warm = Path(cache_dir())
    target = base / warm.name

    def ignore(d: str, names: list[str]) -> list[str]:
        return [n for n in names if (Path(d) == warm and n == "steps") or n.endswith(".lock")
                or (Path(d).name == "quad_mj-sim" and n.startswith("native_build."))]

    if warm.is_dir():
        shutil.copytree(warm, target, ignore=ignore)
    assert not (target / "steps").exists()
    return base


@pytest.fixture
def make_app():  # noqa: ANN201  (Iterator[Callable[..., ViewerApp]])
    """make_app(cfg=None, **kw) -> a ViewerApp on 127.0.0.1 and a free port; stopped at teardown
    (joining the sim-loop thread: a JIT compile can hold it for a while)."""
    from quad_mj.apps.viewer import ViewerApp  # the viewer (viser) only for the tests that use it
    from quad_mj.config import load_config

    apps: list = []

    def make(cfg=None, **kw) -> ViewerApp:  # noqa: ANN001, ANN003
        app = ViewerApp(cfg if cfg is not None else load_config(), host="127.0.0.1", port=0, **kw)
        apps.append(app)
        return app

    yield make
    for a in apps:
        a.stop(timeout=60)
