"""The configuration schema: one dataclass per section, YAML only as the file format.

``load_config(path, overrides)`` reads a YAML file (or the bundled ``paper.yaml``),
applies ``dotted.key=value`` overrides (values parsed as YAML scalars), and returns a
:class:`Config`. Unknown keys, wrong types and out-of-range values raise
:class:`~quad_mj.errors.ConfigError` naming the dotted key (and the closest valid key
for a typo). ``dump_config`` writes the resolved config next to every result.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from quad_mj.analysis.verdict import VerdictCfg
from quad_mj.cfgbase import check, from_dict, plain_copy, set_dotted, to_dict
from quad_mj.controllers.cascade import LimitsCfg
from quad_mj.controllers.filters import FilterCfg
from quad_mj.controllers.gftsm import GFTSMCfg
from quad_mj.controllers.lag import ActuatorsCfg
from quad_mj.controllers.rbf import RBFCfg
from quad_mj.controllers.sliding import ChannelGains
from quad_mj.errors import ConfigError
from quad_mj.paths import absolute_paths, not_regular, paths_beside, resolve_config
from quad_mj.plant.disturbances import DisturbanceCfg
from quad_mj.plant.drag import DragCfg
from quad_mj.plant.events import EventsCfg
from quad_mj.plant.sensors import SensorsCfg
from quad_mj.plant.wind import WindCfg
from quad_mj.references import TrajectoryCfg, make_reference
from quad_mj.vehicle.airframe import MAX_MOTOR_TAU

__all__ = ["Config", "SimCfg", "ModelCfg", "PlantCfg", "ControllerCfg", "NominalCfg", "load_config", "dump_config",
           "absolute_paths", "parse_overrides", "yaml_load", "MAX_PHYSICS_HZ", "MIN_CONTROL_HZ", "MAX_STEPS"]

MAX_PHYSICS_HZ = 1e6
"""Highest physics rate accepted, Hz (a 1 us step; MuJoCo's own step costs ~3 us)."""
MIN_CONTROL_HZ = 50.0
"""Lowest control (and physics) rate accepted, Hz: a sampled-data floor for the paper's gains
(at 50 Hz the paper's scenario still tracks to ~1 cm; at 1 Hz it "completes" 30 m off)."""
MAX_STEPS = 10**9
"""Most physics steps in one run (about two hours of wall time at 7 us per step)."""


class _Loader(yaml.SafeLoader):
    """YAML 1.1 safe loading with two fixes: floats in every common form (``1e-3``, ``2e0``,
    ``1E6``, not only ``1.0e+3``) and duplicate keys refused (instead of the last one winning)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        """Count the values while composing: a long plain list stops at the limit, not after it is all read."""
        self._values = getattr(self, "_values", 0) + 1
        if self._values > MAX_YAML_VALUES:
            raise yaml.composer.ComposerError(None, None, f"the document holds more than {MAX_YAML_VALUES:,} values",
                                              self.peek_event().start_mark)
        return super().compose_node(parent, index)

    def construct_document(self, node: yaml.Node) -> Any:
        _check_expansion(node)
        return super().construct_document(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
            except TypeError:  # an unhashable key: the base class reports it
                break
            if dup:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        """An int, or a YAML error with the line: Python refuses to read an int of more than
        4300 digits (a ValueError, which would escape as a traceback)."""
        try:
            return super().construct_yaml_int(node)
        except ValueError:
            raise yaml.constructor.ConstructorError(
                None, None, f"an integer of {len(str(node.value))} characters is too long", node.start_mark) from None


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
                  |[-+]?\.[0-9_]+[eE][-+]?[0-9]+)$""", re.X),
    list("-+0123456789."),
)


MAX_YAML_VALUES = 100_000
"""A YAML document may expand (its aliases followed) to at most this many values: a config or a
sweep file holds a few hundred; a "billion laughs" alias bomb would take exponential time."""


def _check_expansion(root: yaml.Node) -> None:
    """Refuse recursive aliases and documents that expand beyond :data:`MAX_YAML_VALUES` values
    (memoised on the node graph: linear in its size, whatever the aliases)."""
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(n: yaml.Node) -> int:
        k = id(n)
        if k in sizes:
            return sizes[k]
        if k in active:
            raise yaml.constructor.ConstructorError(None, None, "an alias refers to a value that contains it "
                                                    "(a recursive value)", n.start_mark)
        active.add(k)
        if isinstance(n, yaml.SequenceNode):
            total = 1 + sum(size(c) for c in n.value)
        elif isinstance(n, yaml.MappingNode):
            total = 1 + sum(size(a) + size(b) for a, b in n.value)
        else:
            total = 1
        active.discard(k)
        if total > MAX_YAML_VALUES:
            raise yaml.constructor.ConstructorError(
                None, None, f"the document expands to more than {MAX_YAML_VALUES:,} values (aliases repeated "
                "within aliases)", n.start_mark)
        sizes[k] = total
        return total

    size(root)


def yaml_load(text: str) -> Any:
    """Parse YAML text as quad-mj does everywhere (see :class:`_Loader`).

    Raises:
      yaml.YAMLError: not valid YAML, or a duplicate key.
    """
    return copy.deepcopy(_parse(text))  # the caller may change what it gets


try:  # PyYAML's libyaml binding, where its wheel has it
    from yaml.cyaml import CParser as _CParser
except ImportError:  # pragma: no cover  (a PyYAML built without libyaml)
    _CParser = None


if _CParser is not None:
    class _CLoader(_CParser, _Loader):  # type: ignore[misc]
        """:class:`_Loader`'s rules on libyaml's parser: the same constructors and resolvers, the
        scanning and composing in C (paper.yaml 30 -> 3 ms). A document it refuses is read again by
        :class:`_Loader`, whose error the user sees (libyaml words them otherwise, and refuses nesting
        beyond 1000 levels, which ``_Loader`` reports as too deep)."""

        def __init__(self, stream: str) -> None:
            _CParser.__init__(self, stream)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)


@functools.lru_cache(maxsize=128)
def _parse(text: str) -> Any:
    """:func:`yaml_load` without the copy, cached on the text (a sweep builds every run's config from
    the same files): by libyaml where PyYAML has it, else (and for every document libyaml or the
    checks refuse, so that the error is always the same) by PyYAML's pure-Python loader."""
    # a text of MAX_YAML_VALUES characters or more may hold more values than that (aliases aside, which
    # _check_expansion counts): _Loader reads it, stopping at the limit where libyaml would compose it all
    if _CParser is not None and len(text) < MAX_YAML_VALUES:
        try:
            return yaml.load(text, Loader=_CLoader)  # noqa: S506 (SafeLoader's constructors)
        except (yaml.YAMLError, RecursionError):
            pass
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except RecursionError:
        raise yaml.YAMLError("nested too deeply") from None


@dataclasses.dataclass
class SimCfg:
    """Time base, integrator, initial state and divergence envelope."""

    duration: float = 20.0
    """Simulated time, s."""
    physics_hz: float = 1000.0
    """Physics rate, Hz (overrides the MJCF timestep)."""
    control_hz: float = 1000.0
    """Control rate, Hz; must divide physics_hz. The control output is held between ticks."""
    log_every: int = 1
    """Log one sample every this many control ticks."""
    integrator: Literal["euler", "rk4", "implicit", "implicitfast", "model"] = "euler"
    """MuJoCo integrator ('model' keeps the MJCF's)."""
    initial_position: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    """m, world: where the free body's frame starts (the paper: the origin). Logs and metrics track the centre of
    mass, which an airframe may hold off its frame (Menagerie's X2: 5.4 cm above; `quad-mj inspect` prints it)."""
    initial_yaw: float = 0.0
    """rad."""
    box_min: list[float] | None = None
    """A world box's lower corner [x, y, z], m: leaving the box stops the run as diverged (null: no
    lower bound; gym tasks set one). Divergence from the reference is ``verdict.diverge_error``."""
    box_max: list[float] | None = None
    """The world box's upper corner [x, y, z], m (null: no upper bound)."""
    floor_lift: bool = True
    """A vehicle that would start touching the world (a floor under the paper's helix, which starts
    at z = 0): true raises the start and the whole trajectory (``trajectory.offset``) until it is
    ``floor_clearance`` above the contact, so the flight starts hovering at the reference and is
    judged from t = 0; false flies it from the floor as configured (docs/verdicts.md)."""
    floor_clearance: float = 1.0
    """m: the height the lift leaves between the vehicle and what it touched (above ground effect)."""
    seed: int = 0
    """Seed for everything random in a run (wind turbulence, sensor noise): an integer in
    [0, 2**53]; the same seed gives the same bits."""

    def validate(self, path: str) -> None:
        check(self.duration > 0, f"{path}.duration", f"must be > 0, got {self.duration}")
        check(MIN_CONTROL_HZ <= self.physics_hz <= MAX_PHYSICS_HZ, f"{path}.physics_hz",
              f"must be in [{MIN_CONTROL_HZ:g}, {MAX_PHYSICS_HZ:g}] Hz, got {self.physics_hz:g}")
        check(self.control_hz >= MIN_CONTROL_HZ, f"{path}.control_hz",
              f"must be >= {MIN_CONTROL_HZ:g} Hz (slower control does not fly the vehicle), got {self.control_hz:g}")
        ratio = self.physics_hz / self.control_hz
        check(abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1, f"{path}.control_hz",
              f"must be an integer divisor of sim.physics_hz ({self.physics_hz:g} Hz), got {self.control_hz:g} Hz")
        steps = self.duration * self.physics_hz
        check(steps <= MAX_STEPS, f"{path}.duration",
              f"{self.duration:g} s at {self.physics_hz:g} Hz is {steps:.3g} physics steps, more than the "
              f"{MAX_STEPS:.0e} one run may take")
        check(round(steps) >= 1, f"{path}.duration", f"{self.duration:g} s is less than one physics step")
        ticks = int(round(steps)) // self.substeps
        check(self.log_every >= 1, f"{path}.log_every", f"must be >= 1, got {self.log_every}")
        check(self.log_every <= max(ticks, 1), f"{path}.log_every",
              f"{self.log_every} is more than the run's {ticks} control ticks (the log would hold one sample)")
        for k in ("initial_position", "box_min", "box_max"):
            v = getattr(self, k)
            check(v is None or len(v) == 3, f"{path}.{k}", f"needs 3 values, got {len(v or [])}")
        lo, hi = self.box
        check(all(a < b for a, b in zip(lo, hi)), f"{path}.box_max", "must exceed sim.box_min on every axis")
        check(all(a < p < b for a, p, b in zip(lo, self.initial_position, hi)),
              f"{path}.initial_position", "must lie inside the world box (sim.box_min, sim.box_max)")
        check(abs(self.initial_yaw) <= 1e3, f"{path}.initial_yaw",
              f"must be within +-1000 rad, got {self.initial_yaw:g}")
        check(self.seed >= 0, f"{path}.seed", f"must be an integer >= 0, got {self.seed}")
        check(math.isfinite(self.floor_clearance) and 0 <= self.floor_clearance <= 100, f"{path}.floor_clearance",
              f"must be in [0, 100] m, got {self.floor_clearance}")

    @property
    def box(self) -> tuple[list[float], list[float]]:
        """The world box's corners, m (-inf / inf where sim.box_min / box_max is null)."""
        return (list(self.box_min) if self.box_min is not None else [-math.inf] * 3,
                list(self.box_max) if self.box_max is not None else [math.inf] * 3)

    @property
    def n_log(self) -> int:
        """Log rows of a run (one per ``log_every`` control ticks, plus the start)."""
        return (int(round(self.duration * self.physics_hz)) // self.substeps) // self.log_every + 1

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return int(round(self.physics_hz / self.control_hz))


MIN_AIRFRAME_SCALE = 0.01
"""Lower bound of model.thrust_scale and model.inertia_scale (the upper is 100): a hundredth of
the inertia is 100 times the authority, beyond any airframe a study means."""


@dataclasses.dataclass
class ModelCfg:
    """Which airframe flies."""

    path: str = "paper_quad"
    """A bundled airframe name (``quad-mj models``) or a path to an MJCF file."""
    body: str | None = None
    """Name of the free-jointed vehicle body (found automatically when there is one)."""
    thrust_scale: float = 1.0
    """Multiplies the command limits of every thrust-carrying actuator (rotor ctrlrange and
    forcerange): scales the thrust-to-weight ratio and the headroom above hover (authority studies)."""
    inertia_scale: float = 1.0
    """Multiplies every body's own inertia (``body_inertia``): the roll/pitch/yaw authority
    scales by 1/inertia_scale for a single-body vehicle (authority studies)."""
    force: bool = False
    """Fly even when ``quad-mj inspect`` judges the airframe unable to fly the scenario."""

    def validate(self, path: str) -> None:
        for k in ("thrust_scale", "inertia_scale"):  # 1e-300 made a vehicle no controller can fly
            v = getattr(self, k)
            check(MIN_AIRFRAME_SCALE <= v <= 100, f"{path}.{k}", f"must be in [{MIN_AIRFRAME_SCALE:g}, 100], got {v}")


@dataclasses.dataclass
class PlantCfg:
    """Effects the plant adds on top of MuJoCo's rigid-body dynamics."""

    gyroscopic: bool = True
    """Apply the rotor gyroscopic torque -omega x (0, 0, I_r Omega_r) (Table 1's I_r, Omega_r)."""
    motor_tau: float = 0.0
    """Motor time constant, s (0 = off: the MJCF's own actuator dynamics, ideal motors for every
    bundled airframe). > 0 gives every actuator MuJoCo's first-order dynamics
    ``act' = (ctrl - act) / motor_tau``, force = gain act, set on the MJCF through ``mujoco.MjSpec``
    before compiling (it adds one activation state per actuator; see docs/airframes.md)."""
    motor_dyntype: Literal["filterexact", "filter"] = "filterexact"
    """How MuJoCo integrates the motor lag: 'filterexact' (exact exponential step) or 'filter'
    (explicit Euler of the same ODE; needs motor_tau >= the physics timestep)."""
    com_offset: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Centre-of-mass error, m, body frame: the plant's CoM sits this far from where the airframe
    (and so the controller) puts it. Applied to the compiled model's ``body_ipos`` of the vehicle
    body (:func:`quad_mj.vehicle.airframe.apply_mismatch`); the controller is not told."""

    def validate(self, path: str) -> None:
        check(math.isfinite(self.motor_tau) and 0 <= self.motor_tau <= MAX_MOTOR_TAU, f"{path}.motor_tau",
              f"must be a time constant in [0, {MAX_MOTOR_TAU:g}] s (0 = off), got {self.motor_tau}")
        check(len(self.com_offset) == 3, f"{path}.com_offset",
              f"needs 3 values (x, y, z m), got {len(self.com_offset)}")
        check(all(abs(v) <= 1.0 for v in self.com_offset), f"{path}.com_offset",
              f"each component must be within +-1 m, got {self.com_offset}")


@dataclasses.dataclass
class NominalCfg:
    """The airframe the controller is designed with, as scale factors of the plant's (model mismatch)."""

    mass_scale: float = 1.0
    """The controller's mass = mass_scale x the plant's (1.2: it believes the vehicle 20 % heavier)."""
    inertia_scale: float = 1.0
    """The controller's inertia tensor = inertia_scale x the plant's."""

    def validate(self, path: str) -> None:
        for k in ("mass_scale", "inertia_scale"):
            v = getattr(self, k)
            check(0.1 <= v <= 10.0, f"{path}.{k}", f"must be in [0.1, 10], got {v}")


@dataclasses.dataclass
class ControllerCfg:
    """The controller and its gains (the paper's Section 3 values by default)."""

    name: str = "gftsm_rbf"
    """A registered controller: gftsm_rbf (the paper's), gftsm (its baseline), pid or se3 (standard
    baselines, gains in ``params``), or your own."""
    module: str | None = None
    """Import this module (dotted name or .py path) first, so a user controller can register."""
    position: ChannelGains = dataclasses.field(default_factory=ChannelGains)
    """x, y, z channels (the paper's set 1 by default; errata: slower loop outside)."""
    attitude: ChannelGains = dataclasses.field(
        default_factory=lambda: ChannelGains(alpha=8.2, beta=2.5, q=3.5, r=7.5, lam=20.0, delta=2.0, eta=14.5)
    )
    """roll, pitch, yaw channels (the paper's set 2)."""
    limits: LimitsCfg = dataclasses.field(default_factory=LimitsCfg)
    attitude_filter: FilterCfg = dataclasses.field(default_factory=FilterCfg)
    rbf: RBFCfg = dataclasses.field(default_factory=RBFCfg)
    gftsm: GFTSMCfg = dataclasses.field(default_factory=GFTSMCfg)
    params: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Settings of a user controller, validated against its ``Params`` dataclass."""
    nominal: NominalCfg = dataclasses.field(default_factory=NominalCfg)
    """Model mismatch: the controller's mass and inertia as multiples of the plant's."""
    actuators: ActuatorsCfg = dataclasses.field(default_factory=ActuatorsCfg)
    """The actuator rule (gains follow the motors' time constant and the delay) and lag compensation
    (:mod:`quad_mj.controllers.lag`; docs/airframes.md)."""


@dataclasses.dataclass
class Config:
    """The whole configuration of one run."""

    sim: SimCfg = dataclasses.field(default_factory=SimCfg)
    model: ModelCfg = dataclasses.field(default_factory=ModelCfg)
    plant: PlantCfg = dataclasses.field(default_factory=PlantCfg)
    trajectory: TrajectoryCfg = dataclasses.field(default_factory=TrajectoryCfg)
    disturbance: DisturbanceCfg = dataclasses.field(default_factory=DisturbanceCfg)
    events: EventsCfg = dataclasses.field(default_factory=EventsCfg)
    controller: ControllerCfg = dataclasses.field(default_factory=ControllerCfg)
    wind: WindCfg = dataclasses.field(default_factory=WindCfg)
    """The air's velocity: constant wind, gusts, Dryden turbulence (:mod:`quad_mj.plant.wind`; off by default)."""
    drag: DragCfg = dataclasses.field(default_factory=DragCfg)
    """Aerodynamic drag in that air: body (MuJoCo's ellipsoid model) and rotor drag (:mod:`quad_mj.plant.drag`; off)."""
    sensors: SensorsCfg = dataclasses.field(default_factory=SensorsCfg)
    """What the controller sees: noise, gyro bias, delay (:mod:`quad_mj.plant.sensors`; off by default)."""
    verdict: VerdictCfg = dataclasses.field(default_factory=VerdictCfg)
    """When a flight counts as tracked, lost or diverged (:mod:`quad_mj.analysis.verdict`)."""
    checks: list[Any] = dataclasses.field(default_factory=list)
    """Checks on the run's metrics that make ``quad-mj run``/``compare`` exit 1 when one fails, e.g.
    ``['rmse_z < 2 cm', 'z_recovery_time <= 2 s']`` (:mod:`quad_mj.checks`, docs/ci.md)."""

    def validate(self, path: str) -> None:
        from quad_mj.checks import parse_checks
        from quad_mj.controllers.base import load_module, resolve_controller

        parse_checks(self.checks, f"{path}.checks" if path else "checks", aggregates=False)

        if self.controller.module:
            load_module(self.controller.module)  # (re)imported on every load: a user edits their module
        cls = resolve_controller(self.controller)
        if cls.Params is not None:
            from_dict(cls.Params, self.controller.params, "controller.params")
        elif self.controller.params:
            raise ConfigError(f"controller.params: controller '{self.controller.name}' takes no params")
        if self.wind.enabled and not self.drag.enabled:
            raise ConfigError("wind: the air acts on the vehicle only through drag: set drag.rotor and/or drag.body "
                              "to true (docs/robustness.md)")
        e0 = math.dist(self.sim.initial_position, make_reference(self.trajectory).sample_array(np.zeros(1))[0, :3])
        check(e0 < self.verdict.diverge_error, "sim.initial_position",
              f"{self.sim.initial_position} is {e0:.4g} m from the reference's start, beyond "
              f"verdict.diverge_error = {self.verdict.diverge_error:g} m (the run would diverge at once)")
        dt = 1.0 / self.sim.physics_hz
        p = self.plant
        if p.motor_dyntype == "filter" and 0 < p.motor_tau < dt * (1 - 1e-12):
            raise ConfigError(f"plant.motor_tau: {p.motor_tau:g} s is below the physics timestep {dt:g} s; "
                              "'filter' (explicit Euler) overshoots there: use motor_dyntype 'filterexact'")

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    def check_events(self) -> None:
        """Refuse a mass drop outside the run's time span.

        Raises:
          ConfigError: naming events.mass_drop.time.
        """
        md = self.events.mass_drop
        if md.enabled and md.fraction > 0:
            check(md.time < self.sim.duration, "events.mass_drop.time",
                  f"{md.time:g} s is not inside the run (sim.duration = {self.sim.duration:g} s)")


def parse_overrides(items: list[str], origin: str = "--set") -> list[tuple[str, Any]]:
    """``["a.b=1", ...]`` -> ``[("a.b", 1), ...]``; values parsed as YAML scalars.

    Raises:
      ConfigError: an item without ``=`` (the message starts with ``origin``: what the caller
        calls an override).
    """
    out = []
    for it in items:
        if "=" not in it:
            raise ConfigError(f"{origin} {it}: expected dotted.key=value")
        k, v = it.split("=", 1)
        try:
            val = yaml_load(v) if v.strip() else ""
        except yaml.YAMLError:
            val = v
        out.append((k.strip(), val))
    return out


def _long_key(text: str, mark: Any) -> str | None:
    """What a "mapping values are not allowed here" error at ``mark`` means when the line's key is
    longer than YAML allows in a key (1024 characters), else None."""
    if mark is None:
        return None
    lines = text.splitlines()
    line = lines[mark.line] if mark.line < len(lines) else ""
    key = line[:mark.column].strip()
    if len(key) <= 1024:
        return None
    return f"a key of {len(key)} characters ({key[:20]!r}...): YAML allows at most 1024 in a key"


def read_yaml(path: Path) -> dict[str, Any]:
    """A YAML mapping from ``path``.

    Raises:
      ConfigError: not a regular file (a FIFO would block the read), unreadable, not YAML, or not a
        mapping (names the file).
    """
    try:
        kind = not_regular(path.stat().st_mode)  # one stat: what it is, or None for a regular file
        if kind is not None:
            raise ConfigError(f"{path}: is {kind}, not a YAML file")
        raw = path.read_bytes()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a text file (byte {e.start} is not UTF-8)") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: not a text file (it holds NUL bytes)")
    try:
        data = yaml_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f": line {mark.line + 1}" if mark is not None else ""
        long = _long_key(text, mark) if getattr(e, "problem", None) == "mapping values are not allowed here" else None
        raise ConfigError(f"{path}{where}: {long or 'not valid YAML'} "
                          f"({getattr(e, 'problem', None) or e})") from None
    if data is None:
        raise ConfigError(f"{path}: the file is empty (write at least one section, e.g. 'sim: {{}}')")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    return data


def load_config(path: str | Path | None = None, overrides: list[str] | list[tuple[str, Any]] | None = None,
                data: dict[str, Any] | None = None, origin: str = "--set") -> Config:
    """Load a config: ``path`` (None: the bundled paper.yaml), then ``overrides``.

    Raises:
      ConfigError: see the module docstring; messages that come from the file are
        prefixed with its name, those of an override with ``origin`` (the CLI's ``--set``;
        the Python API passes ``overrides``, its argument's name).
    """
    if data is None:
        p = resolve_config("paper") if path is None else resolve_config(str(path))
        data = paths_beside(read_yaml(p), p.parent)
        src = str(p)
    else:
        src = "<dict>"
    pairs = parse_overrides(overrides, origin) if overrides and isinstance(overrides[0], str) else (overrides or [])
    # A mass drop asked for by an override (`--set events.mass_drop.*`, or a sweep varying it)
    # must happen inside the run; a drop left after the end by shortening sim.duration (or in a
    # file: a resolved config.yaml of such a run) is not refused, it simply does not happen.
    try:
        cfg = from_dict(Config, plain_copy(data, "config"), "")
    except ConfigError as e:
        if src != "<dict>":
            raise ConfigError(f"{src}: {e}") from None
        raise
    if not pairs:
        return cfg
    return with_overrides(data, pairs, origin)  # type: ignore[arg-type]


def with_overrides(data: dict[str, Any], pairs: list[tuple[str, Any]], origin: str = "--set") -> Config:
    """The Config of config data ``data`` that :func:`load_config` has accepted alone, with the
    override ``pairs`` (key, value) applied: :func:`load_config`'s second half, for a caller that
    builds many configs from one checked base (a sweep's runs: half the time of each).

    Raises:
      ConfigError: an override is refused, prefixed with ``origin``.
    """
    data = plain_copy(data, "config")
    for k, v in pairs:
        set_dotted(data, k, v, origin)
    try:
        cfg = from_dict(Config, data, "")
        if any(k == "events" or k.startswith("events.mass_drop") for k, _ in pairs):
            cfg.check_events()
        return cfg
    except ConfigError as e:  # the base was fine: an override is to blame
        raise ConfigError(f"{origin}: {e}") from None


@functools.cache
def _field_names(cls: type) -> tuple[str, ...]:
    """The field names of dataclass ``cls``, in order (read once per class: :func:`revalidate` walks
    every section of every config a runner flies)."""
    return tuple(f.name for f in dataclasses.fields(cls))


def revalidate(cfg: Config) -> None:
    """Validate ``cfg`` again, as :func:`load_config` did: a Config is a mutable dataclass, and one
    changed since (``cfg.sim.physics_hz = 0``) must fail here, naming the key, not deep in a run.

    Raises:
      ConfigError: ``cfg`` is not a Config, or a value it now holds is refused (named by its key).
    """
    if not isinstance(cfg, Config):
        raise ConfigError(f"expected a quad_mj Config, got {type(cfg).__name__}")

    def walk(obj: Any, path: str) -> None:  # each section's validate(), children first, as from_dict runs them
        for name in _field_names(type(obj)):
            v = getattr(obj, name)
            if hasattr(type(v), "__dataclass_fields__"):  # (dataclasses.is_dataclass of an instance)
                walk(v, f"{path}.{name}" if path else name)
        validate = getattr(obj, "validate", None)
        if validate is not None:
            try:
                validate(path)
            except TypeError as e:  # a value of another type put in by hand
                raise ConfigError(f"{path or 'config'}: a value of the wrong type ({e})") from None

    walk(cfg, "")


_DUMPER: Any = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
"""``yaml.safe_dump``'s dumper, libyaml's emitter where PyYAML has it (2.5x faster; the same text:
tests/unit/test_config.py compares the two on every bundled config)."""


def dump_config(cfg: Config, absolute: bool = False) -> str:
    """The resolved config as YAML text; ``absolute``: its file paths made absolute (the
    ``config.yaml`` of a run folder, which must fly again from any working directory)."""
    d = cfg.to_dict()
    return yaml.dump(absolute_paths(d) if absolute else d, Dumper=_DUMPER, sort_keys=False)
