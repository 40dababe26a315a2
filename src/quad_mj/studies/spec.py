"""The sweep spec: ``SWEEP.yaml`` parsed and checked into a :class:`SweepSpec` (its keys,
distributions and size limits; the format is in :mod:`quad_mj.studies.sweeps`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.cfgbase import closest, plain_copy
from quad_mj.errors import ConfigError, QuadMjError

if TYPE_CHECKING:
    pass


SPEC_FILE = "sweep.yaml"
RUNS_DIR = "runs"

TOP_LEVEL = ("base", "set", "grid", "cases", "random", "repeat_over", "checks")
RANDOM_KEYS = ("samples", "seed", "params")
DISTRIBUTIONS = ("uniform", "loguniform", "choice", "uniform_vector", "integers")
#: statuses of a row; "completed" and "diverged" are final, "error" is retried by resume
STATUSES = ("completed", "diverged", "error")
_FINAL = ("completed", "diverged")
#: most runs a sweep may have (grid points x cases x samples x repeat values): expanding one run
#: takes ~3 ms and ~12 kB before anything flies, so 100,000 runs already take ~5 min and ~1.2 GB
MAX_RUNS = 100_000
#: most values of one ``uniform_vector`` draw
MAX_VECTOR_SIZE = 10_000
_INT64 = (-(2**63), 2**63 - 1)


# --------------------------------------------------------------------------- the spec


@dataclasses.dataclass(frozen=True)
class Distribution:
    """One random parameter: ``kind`` is one of :data:`DISTRIBUTIONS`."""

    kind: str
    lo: float = 0.0
    hi: float = 0.0
    size: int = 0
    choices: tuple[Any, ...] = ()

    def sample(self, rng: np.random.Generator) -> Any:
        """One draw, as plain Python data (float, list of floats, or one of ``choices``)."""
        if self.kind == "uniform":
            return float(rng.uniform(self.lo, self.hi))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))
        if self.kind == "uniform_vector":
            return [float(v) for v in rng.uniform(self.lo, self.hi, self.size)]
        if self.kind == "integers":
            return int(rng.integers(int(self.lo), int(self.hi), endpoint=True))
        return _copy(self.choices[int(rng.integers(len(self.choices)))])

    def to_data(self) -> dict[str, Any]:
        """The YAML form, as in a sweep file."""
        if self.kind in ("uniform", "loguniform"):
            return {self.kind: [self.lo, self.hi]}
        if self.kind == "uniform_vector":
            return {self.kind: {"size": self.size, "range": [self.lo, self.hi]}}
        if self.kind == "integers":
            return {self.kind: [int(self.lo), int(self.hi)]}
        return {self.kind: [_copy(c) for c in self.choices]}


@dataclasses.dataclass
class SweepSpec:
    """A parsed sweep file (see the module docstring)."""

    base: str = "paper"
    """The base config as written in the sweep file."""
    base_path: Path | None = None
    """The resolved base config file."""
    set: dict[str, Any] = dataclasses.field(default_factory=dict)
    grid: dict[str, list[Any]] = dataclasses.field(default_factory=dict)
    cases: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """Case name -> its overrides (dotted key -> value), in file order."""
    samples: int = 0
    """Random draws (0: no ``random`` section)."""
    seed: int = 0
    params: dict[str, Distribution] = dataclasses.field(default_factory=dict)
    repeat_over: dict[str, list[Any]] = dataclasses.field(default_factory=dict)
    source: str = "<sweep>"
    """Where the spec came from (error messages start with it)."""
    checks: list[Any] = dataclasses.field(default_factory=list)
    """The ``checks`` section, parsed (:class:`quad_mj.checks.Check`): what makes ``quad-mj sweep`` exit 1
    (docs/ci.md). Not part of the study: left out of :meth:`to_data` and the spec hash, so a resumed
    sweep may change them."""

    @property
    def varied_keys(self) -> list[str]:
        """Grid keys, ``case`` and every key a case sets, random keys, repeat keys, in file order."""
        return [*self.grid, *(["case", *self.case_keys] if self.cases else []), *self.params,
                *self.repeat_over]

    @property
    def case_keys(self) -> list[str]:
        """Every key some case sets, in order of first appearance."""
        return list(dict.fromkeys(k for c in self.cases.values() for k in c))

    @property
    def portable_base(self) -> str:
        """The base as a bundled name if it is one, else the absolute path of the file."""
        from quad_mj.paths import configs_dir

        if self.base_path is None:
            return self.base
        bundled = configs_dir() / self.base_path.name
        if self.base_path.parent == configs_dir().resolve() and bundled.is_file():
            return self.base_path.stem
        return str(self.base_path)

    @property
    def n_combinations(self) -> int:
        """Runs before duplicates are collapsed."""
        n = max(self.samples, 1)
        for vals in (*self.grid.values(), *self.repeat_over.values()):
            n *= len(vals)
        return n * max(len(self.cases), 1)

    def to_data(self) -> dict[str, Any]:
        """The resolved spec as plain data (what ``DIR/sweep.yaml`` holds)."""
        out: dict[str, Any] = {"base": self.portable_base}
        if self.set:
            out["set"] = _copy(self.set)
        if self.grid:
            out["grid"] = _copy(self.grid)
        if self.cases:
            out["cases"] = _copy(self.cases)
        if self.samples:
            out["random"] = {"samples": self.samples, "seed": self.seed,
                             "params": {k: d.to_data() for k, d in self.params.items()}}
        if self.repeat_over:
            out["repeat_over"] = _copy(self.repeat_over)
        return out


@dataclasses.dataclass
class RunSpec:
    """Everything one run needs, as plain picklable data (the argument of :func:`run_one`)."""

    run_id: str
    index: int
    """Position in the expanded sweep."""
    sample: int | None
    """Index of the random draw (None without a ``random`` section)."""
    varied: dict[str, Any]
    """Varied key -> value of this run."""
    overrides: list[tuple[str, Any]]
    """Every override applied to the base config, in order."""
    config_data: dict[str, Any] | None
    """The resolved config (``Config.to_dict()``), or None: made from :attr:`cfg` when first read
    (:attr:`config`; a sweep's expansion leaves it to the runs that need it: a fifth of its time)."""
    log_dir: str | None = None
    """Write log.npz, metrics.json, config.yaml here (in the worker)."""
    log_csv: bool = False
    """With ``log_dir``: also log.csv."""
    return_log: bool = False
    """Return the log in the row under ``_log`` (for the parent to write)."""
    cfg: Any = dataclasses.field(default=None, compare=False, repr=False)
    """The :class:`~quad_mj.config.Config` of ``config`` as the expansion loaded and checked it (its paths
    made absolute too), sent along so that neither the parent nor a worker loads it again; None: load
    ``config``."""

    @property
    def config(self) -> dict[str, Any]:
        """The resolved config as plain data (``Config.to_dict()`` of :attr:`cfg`, made once)."""
        if self.config_data is None:
            if self.cfg is None:
                raise QuadMjError(f"run {self.run_id}: neither its config's data nor its Config")
            self.config_data = self.cfg.to_dict()
        return self.config_data

    def physics_steps(self) -> float:
        """Physics steps this run flies (sim.duration x sim.physics_hz), read without making :attr:`config`."""
        if self.cfg is not None:
            return float(self.cfg.sim.duration) * float(self.cfg.sim.physics_hz)
        sim = self.config.get("sim", {})
        return float(sim.get("duration", 0.0)) * float(sim.get("physics_hz", 0.0))

    def load(self) -> Any:
        """This run's Config, checked: :attr:`cfg` (as the expansion checked it; nothing changes it
        after), or ``config`` loaded (and so checked) now. A runner flies it without validating it
        again (:func:`quad_mj.studies.rows.run_group`)."""
        if self.cfg is not None:
            return self.cfg
        from quad_mj.config import load_config

        return load_config(data=self.config)


def _copy(d: Any) -> Any:
    return plain_copy(d, "sweep", tuples=True)


def _short(v: Any, limit: int = 80) -> str:
    """``repr(v)``, cut to ``limit`` characters (a 400-digit bound stays on one readable line)."""
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def is_finite_number(v: Any) -> bool:
    """Whether ``v`` is an int or float (not a bool) with a finite value (an int beyond the float
    range is not)."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an int beyond the float range
        return False


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (structure and distributions; see :func:`expand` for config keys).

    Raises:
      ConfigError: one line starting with the file name.
    """
    from quad_mj.config import read_yaml

    p = Path(path)
    return parse_sweep(read_yaml(p), source=str(p), root=p.parent)


def parse_sweep(data: Mapping[str, Any], source: str = "<sweep>", root: Path | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from plain data; ``root``: folder that a relative ``base`` is relative to.

    Raises:
      ConfigError: unknown top-level key, wrong types, bad distributions, a key in two
        sections; the message starts with ``source``.
    """

    def err(where: str, msg: str) -> ConfigError:
        return ConfigError(f"{source}: {where}: {msg}")

    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: the top level must be a mapping")
    for k in data:
        if k not in TOP_LEVEL:
            hint = closest(str(k), list(TOP_LEVEL))
            extra = f" (did you mean '{hint}'?)" if hint else f" (valid: {', '.join(TOP_LEVEL)})"
            raise ConfigError(f"{source}: unknown top-level key '{k}'{extra}")
    spec = SweepSpec(source=source)

    base = data.get("base", "paper")
    if base is None:
        base = "paper"
    if not isinstance(base, str) or not base:
        raise err("base", f"expected a config name or path, got {base!r}")
    spec.base = base
    spec.base_path = _resolve_base(base, root, source)

    def mapping(section: str) -> dict[str, Any]:
        v = data.get(section)
        if v is None:
            return {}
        if not isinstance(v, Mapping):
            raise err(section, f"expected a mapping of dotted.key: ..., got {v!r}")
        for k in v:
            if not isinstance(k, str) or not k or not all(k.split(".")):
                raise err(section, f"{k!r} is not a dotted config key")
        return dict(v)

    spec.set = _copy(mapping("set"))
    for section in ("grid", "repeat_over"):
        out: dict[str, list[Any]] = {}
        for k, vals in mapping(section).items():
            if not isinstance(vals, list) or not vals:
                raise err(f"{section}.{k}", f"expected a non-empty list of values, got {vals!r}")
            seen: list[Any] = []
            for v in vals:
                if v in seen:
                    raise err(f"{section}.{k}", f"duplicate value {v!r}")
                seen.append(v)
            out[k] = _copy(vals)
        setattr(spec, section, out)
    spec.cases = _parse_cases(data.get("cases"), err)

    rnd = data.get("random")
    if rnd is not None:
        if not isinstance(rnd, Mapping):
            raise err("random", f"expected a mapping with samples, seed, params; got {rnd!r}")
        for k in rnd:
            if k not in RANDOM_KEYS:
                hint = closest(str(k), list(RANDOM_KEYS))
                extra = f" (did you mean 'random.{hint}'?)" if hint else f" (valid: {', '.join(RANDOM_KEYS)})"
                raise err(f"random.{k}", f"unknown key{extra}")
        n = rnd.get("samples")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise err("random.samples", f"expected an integer >= 1, got {n!r}")
        seed = rnd.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise err("random.seed", f"expected an integer >= 0, got {seed!r}")
        params = rnd.get("params")
        if not isinstance(params, Mapping) or not params:
            raise err("random.params", f"expected a non-empty mapping of dotted.key: distribution, got {params!r}")
        spec.samples, spec.seed = n, seed
        for k, d in params.items():
            if not isinstance(k, str) or not k or not all(k.split(".")):
                raise err("random.params", f"{k!r} is not a dotted config key")
            spec.params[k] = _parse_distribution(d, f"random.params.{k}", err)

    _check_overlaps(spec, err)
    check_size(spec)
    if data.get("checks") is not None:
        from quad_mj.checks import parse_checks, validate_columns

        spec.checks = parse_checks(data["checks"], f"{source}: checks", aggregates=True)
        validate_columns(spec.checks, columns(spec), "results.csv")
    return spec


def check_size(spec: SweepSpec) -> None:
    """Refuse a sweep of more than :data:`MAX_RUNS` runs, counted without expanding it.

    Raises:
      ConfigError: one line naming the sections that multiply and the count.
    """
    n = spec.n_combinations
    if n <= MAX_RUNS:
        return
    parts = []
    if spec.grid:
        parts.append(("grid", " x ".join(str(len(v)) for v in spec.grid.values())))
    if spec.cases:
        parts.append(("cases", str(len(spec.cases))))
    if spec.samples:
        parts.append(("random.samples", str(spec.samples)))
    if spec.repeat_over:
        parts.append(("repeat_over", " x ".join(str(len(v)) for v in spec.repeat_over.values())))
    where = " x ".join(f"{name} ({count})" for name, count in parts)
    total = f"{n:,}" if n < 10**21 else f"about 1e{int(math.log10(n))}"  # (str() of a huge int is refused)
    raise ConfigError(f"{spec.source}: {where}: {total} runs, more than the {MAX_RUNS:,} a sweep may "
                      "have; split the study into several sweeps")


def _parse_cases(v: Any, err: Callable[[str, str], ConfigError]) -> dict[str, dict[str, Any]]:
    """``cases:``: a mapping of case name -> mapping of dotted.key: value (``{}`` or empty: the base)."""
    if v is None:
        return {}
    if not isinstance(v, Mapping) or not v:
        raise err("cases", f"expected a non-empty mapping of case name -> {{dotted.key: value}}, got {v!r}")
    out: dict[str, dict[str, Any]] = {}
    for name, ov in v.items():
        if not isinstance(name, str) or not name.strip() or name != name.strip():
            raise err("cases", f"{name!r} is not a case name (a non-empty string without surrounding spaces)")
        if ov is None:
            ov = {}
        if not isinstance(ov, Mapping):
            raise err(f"cases.{name}", f"expected a mapping of dotted.key: value, got {ov!r}")
        for k in ov:
            if not isinstance(k, str) or not k or not all(k.split(".")):
                raise err(f"cases.{name}", f"{k!r} is not a dotted config key")
            for other in ov:
                if other != k and (k.startswith((other + ".", other + "["))):
                    raise err(f"cases.{name}.{k}", f"overlaps '{other}' in the same case")
        out[name] = _copy(dict(ov))
    return out


def _resolve_base(base: str, root: Path | None, source: str) -> Path:
    from quad_mj.paths import resolve_config

    if root is not None:
        p = (root / base).expanduser()
        if p.is_file():
            return p.resolve()
    try:
        p = resolve_config(base)
    except ConfigError as e:
        raise ConfigError(f"{source}: base: {str(e).removeprefix('config: ')}") from None
    return p.resolve()


def _parse_distribution(d: Any, where: str, err: Callable[[str, str], ConfigError]) -> Distribution:
    if not isinstance(d, Mapping) or len(d) != 1:
        raise err(where, f"expected one of {{{': ..., '.join(DISTRIBUTIONS)}: ...}}, got {d!r}")
    ((kind, arg),) = d.items()
    if kind not in DISTRIBUTIONS:
        hint = closest(str(kind), list(DISTRIBUTIONS))
        extra = f" (did you mean '{hint}'?)" if hint else f" (valid: {', '.join(DISTRIBUTIONS)})"
        raise err(where, f"unknown distribution '{kind}'{extra}")

    def bounds(v: Any, what: str, span: bool = False) -> tuple[float, float]:
        if not (isinstance(v, list) and len(v) == 2 and all(is_finite_number(x) for x in v)):
            raise err(where, f"{what}: expected [lo, hi] (two finite numbers), got {_short(v)}")
        lo, hi = float(v[0]), float(v[1])
        if lo > hi:
            raise err(where, f"{what}: lo {lo:g} > hi {hi:g}")
        if span and not math.isfinite(hi - lo):
            raise err(where, f"{what}: hi - lo must be finite, got [{lo:g}, {hi:g}]")
        return lo, hi

    if kind == "uniform":
        lo, hi = bounds(arg, kind, span=True)
        return Distribution(kind, lo, hi)
    if kind == "loguniform":
        lo, hi = bounds(arg, kind)
        if lo <= 0:
            raise err(where, f"loguniform: bounds must be > 0, got [{lo:g}, {hi:g}]")
        return Distribution(kind, lo, hi)
    if kind == "integers":
        if not (isinstance(arg, list) and len(arg) == 2
                and all(isinstance(x, int) and not isinstance(x, bool) for x in arg)):
            raise err(where, f"integers: expected [lo, hi] (two integers, both included), got {arg!r}")
        if arg[0] > arg[1]:
            raise err(where, f"integers: lo {arg[0]} > hi {arg[1]}")
        if arg[0] < _INT64[0] or arg[1] > _INT64[1]:
            raise err(where, f"integers: bounds must be within int64 [-2**63, 2**63 - 1], got {_short(arg)}")
        return Distribution(kind, int(arg[0]), int(arg[1]))  # kept as ints: a float rounds beyond 2**53
    if kind == "choice":
        if not isinstance(arg, list) or not arg:
            raise err(where, f"choice: expected a non-empty list of values, got {arg!r}")
        return Distribution(kind, choices=tuple(_copy(arg)))
    if not isinstance(arg, Mapping) or set(arg) != {"size", "range"}:
        raise err(where, f"uniform_vector: expected {{size: N, range: [lo, hi]}}, got {arg!r}")
    size = arg["size"]
    if isinstance(size, bool) or not isinstance(size, int) or not 1 <= size <= MAX_VECTOR_SIZE:
        raise err(where, f"uniform_vector: size must be an integer in 1..{MAX_VECTOR_SIZE}, got {_short(size)}")
    lo, hi = bounds(arg["range"], "uniform_vector range", span=True)
    return Distribution(kind, lo, hi, size=size)


def _check_overlaps(spec: SweepSpec, err: Callable[[str, str], ConfigError]) -> None:
    owner: dict[str, str] = {}
    for section, keys in (("set", spec.set), ("grid", spec.grid), ("random.params", spec.params),
                          ("repeat_over", spec.repeat_over)):
        for k in keys:
            for other, where in owner.items():
                if k == other or k.startswith((other + ".", other + "[")) or other.startswith((k + ".", k + "[")):
                    what = "also set" if k == other else f"overlaps '{other}'"
                    raise err(f"{section}.{k}", f"{what} in {where}")
            owner[k] = section
    for name, ov in spec.cases.items():
        for k in ov:
            for other, where in owner.items():
                if where.startswith("cases."):
                    continue
                if k == other or k.startswith((other + ".", other + "[")) or other.startswith((k + ".", k + "[")):
                    what = "also set" if k == other else f"overlaps '{other}'"
                    raise err(f"cases.{name}.{k}", f"{what} in {where}")

def columns(spec: SweepSpec) -> list[str]:
    """The header of ``results.csv`` (see the module docstring)."""
    from quad_mj.analysis.metrics import METRIC_DOCS

    return ["run_id", *(["sample"] if spec.samples else []), *spec.varied_keys, "status", "message",
            *METRIC_DOCS, "wall_time_s"]
