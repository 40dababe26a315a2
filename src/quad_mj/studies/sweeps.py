"""Parameter sweeps and Monte Carlo studies: one YAML spec -> one config per run -> ``results.csv``.

SWEEP.yaml
----------
::

    base: paper                  # config name or path (relative to the sweep file, else the cwd); default paper
    set:                         # fixed overrides, applied to every run
      sim.duration: 10.0
    grid:                        # cartesian product of every list (last key varies fastest)
      disturbance.scale: [0.5, 1.0, 2.0]
      controller.rbf.sigma: [1.0, 2.0]
    cases:                       # named sets of overrides, each run once per grid point
      ideal: {}
      lagged_motors: {plant.motor_tau: 0.02}
      windy: {wind.speed: 6.0, wind.turbulence: moderate, drag.body: true, drag.rotor: true}
    random:                      # `samples` random draws, each combined with every grid point
      samples: 100
      seed: 2023                 # default 0
      params:
        events.mass_drop.fraction: {uniform: [0.1, 0.4]}
        controller.rbf.w_max: {loguniform: [5.0, 50.0]}
        trajectory.kind: {choice: [helix, hover]}
        disturbance.phase: {uniform_vector: {size: 6, range: [0.0, 6.283185307179586]}}
        sim.seed: {integers: [0, 1000000]}     # lo..hi inclusive (turbulence and noise realizations)
    repeat_over:                 # every run above once per value (cartesian over keys); all
      controller.name: [gftsm_rbf, gftsm]   # values see the same random draws: paired runs

Keys are the dotted config keys of ``quad-mj run --set`` (``sim.duration``,
``events.mass_drop.time``, ``disturbance.phase`` ...); a value replaces the whole
value at that key. A key may appear in only one of ``set``/``grid``/``random``/
``repeat_over`` (or in ``cases``, where every case may set it), and no key may be a prefix
of another. Random draws are
reproducible: draw ``i`` of key ``k`` comes from its own generator seeded with
``(seed, i, crc32(k))``, so adding samples or parameters never changes earlier draws.

Validation happens up front: :func:`load_sweep` checks the file's structure and
:func:`expand` builds every run's :class:`~quad_mj.config.Config`; the first problem
is one :class:`~quad_mj.errors.ConfigError` naming the sweep file, the section and the
key (with the closest valid key for a typo). A sweep may hold at most :data:`MAX_RUNS` runs
(grid points x cases x samples x repeat values, counted before anything is expanded), a
``uniform_vector`` at most :data:`MAX_VECTOR_SIZE` values; ``uniform`` and ``uniform_vector``
need a finite ``hi - lo``, ``integers`` bounds within int64.

Runs and results
----------------
Each run's id is a hash of its resolved overrides (:func:`run_id`: every ``set``,
grid, case, random and repeat value, and the case's name; not the base file's content). :func:`execute` streams
one row per finished run to ``DIR/results.csv`` (appended and flushed by the parent
process) with the columns of :func:`columns`: ``run_id``, ``sample`` (the random draw's
index, when there is a ``random`` section), every varied key (with ``cases``: ``case``, the
case's name, and every key some case sets, empty where this case does not), ``status``
(``completed``, ``diverged`` or ``error``: how the simulation ended), ``message`` (the
divergence, the exception, or how a completed flight was lost), every metric of
:data:`~quad_mj.analysis.metrics.METRIC_DOCS` (``verdict``: tracked, lost or diverged, and
``verdict_text``, ``lost_at``) and ``wall_time_s``. With ``resume`` the finished ids (completed or diverged) of an
existing ``results.csv`` are skipped; rows with status ``error`` (an exception may be
transient: a killed worker, memory) are dropped and run again. The resolved spec is
written to ``DIR/sweep.yaml``; ``save_logs`` adds ``DIR/runs/<run_id>/`` (log.npz,
log.csv, metrics.json, config.yaml) per run.

Every run goes through the same pure function :func:`run_one`, whichever executor
(:mod:`quad_mj.studies.executors`) runs it, so results do not depend on the executor. A run's rows are
reduced to its metrics in the worker as it flies (a streaming runner of :data:`STREAM_STEPS`-step
stretches and :class:`~quad_mj.analysis.metrics.MetricsReducer`): no whole-run log is kept unless
``save_logs`` asks for one. The metrics are those of ``compute_metrics`` of the whole log but for
the last bits of a sum (the sums are added stretch by stretch).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from quad_mj.cfgbase import closest, plain_copy
from quad_mj.errors import ConfigError, QuadMjError

if TYPE_CHECKING:
    from quad_mj.studies.executors import Executor

__all__ = [
    "DISTRIBUTIONS",
    "MAX_RUNS",
    "MAX_VECTOR_SIZE",
    "RESULTS_FILE",
    "SPEC_FILE",
    "Distribution",
    "Plan",
    "RunSpec",
    "SweepOutcome",
    "SweepSpec",
    "check_size",
    "columns",
    "execute",
    "expand",
    "is_finite_number",
    "load_sweep",
    "parse_sweep",
    "plan",
    "read_results",
    "run_id",
    "run_one",
    "run_sweep",
    "spec_hash",
]

RESULTS_FILE = "results.csv"
SPEC_FILE = "sweep.yaml"
RUNS_DIR = "runs"

TOP_LEVEL = ("base", "set", "grid", "cases", "random", "repeat_over", "checks")
RANDOM_KEYS = ("samples", "seed", "params")
DISTRIBUTIONS = ("uniform", "loguniform", "choice", "uniform_vector", "integers")
#: statuses of a row; "completed" and "diverged" are final, "error" is retried by resume
STATUSES = ("completed", "diverged", "error")
_FINAL = ("completed", "diverged")
_TEXT_COLUMNS = ("run_id", "case", "status", "message")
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
    config: dict[str, Any]
    """The resolved config (``Config.to_dict()``)."""
    log_dir: str | None = None
    """Write log.npz, log.csv, metrics.json, config.yaml here (in the worker)."""
    return_log: bool = False
    """Return the log in the row under ``_log`` (for the parent to write)."""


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


# --------------------------------------------------------------------------- expansion


def run_id(overrides: Iterable[tuple[str, Any]]) -> str:
    """A stable 12-hex-digit id of a run: SHA-256 of its overrides as canonical JSON (sorted by key)."""
    items = sorted(([k, v] for k, v in overrides), key=lambda kv: kv[0])
    text = json.dumps(items, sort_keys=True, separators=(",", ":"), allow_nan=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def draw(spec: SweepSpec, sample: int) -> dict[str, Any]:
    """Random draw ``sample`` of every random parameter (see the module docstring for the seeding)."""
    out = {}
    for k, dist in spec.params.items():
        ss = np.random.SeedSequence([spec.seed, sample, zlib.crc32(k.encode("utf-8"))])
        out[k] = dist.sample(np.random.default_rng(ss))
    return out


def _base_data(spec: SweepSpec) -> dict[str, Any]:
    from quad_mj.config import load_config, read_yaml

    assert spec.base_path is not None
    try:
        load_config(spec.base_path)
        return read_yaml(spec.base_path)
    except ConfigError as e:
        raise ConfigError(f"{spec.source}: base: {e}") from None


def _sections(spec: SweepSpec, case: str | None = None) -> dict[str, str]:
    out = dict.fromkeys(spec.set, "set")
    out.update(dict.fromkeys(spec.grid, "grid"))
    if case is not None:
        out.update(dict.fromkeys(spec.cases[case], f"cases.{case}"))
    out.update(dict.fromkeys(spec.params, "random.params"))
    out.update(dict.fromkeys(spec.repeat_over, "repeat_over"))
    return out


def _blame(spec: SweepSpec, e: ConfigError, overrides: list[tuple[str, Any]],
           case: str | None = None) -> ConfigError:
    """The config error of a run, reworded to name the sweep file and the section of the key."""
    msg = str(e)
    for prefix in ("--set: ", "--set "):
        msg = msg.removeprefix(prefix)
    path = msg.split(":", 1)[0].strip()
    sections = _sections(spec, case)
    for k, _ in overrides:
        if path == k or path.startswith((k + ".", k + "[")):
            return ConfigError(f"{spec.source}: {sections[k]}: {msg}")
    varied = ", ".join(f"{k}={json.dumps(v)}" for k, v in overrides if k in sections and sections[k] != "set")
    if case is not None:
        varied = f"case={json.dumps(case)}" + (f", {varied}" if varied else "")
    return ConfigError(f"{spec.source}: {msg}" + (f" (in the run with {varied})" if varied else ""))


def expand(spec: SweepSpec) -> list[RunSpec]:
    """Every run of the sweep, each with its config built and checked.

    Order: grid points (last key fastest) x cases x random samples x repeat values; runs
    with identical overrides (only possible through ``choice`` draws) are collapsed. A case's
    run id also hashes its name (``("case", name)``), so two cases are two studies even when
    their overrides agree.

    Raises:
      ConfigError: the first run whose config is invalid, naming the sweep file, the
        section and the key.
    """
    from quad_mj.config import absolute_paths, load_config

    check_size(spec)  # (also for a spec built or changed in Python): before any list is made
    base = _base_data(spec)
    grid_points = list(itertools.product(*spec.grid.values()))
    repeats = list(itertools.product(*spec.repeat_over.values()))
    samples: list[int | None] = list(range(spec.samples)) if spec.samples else [None]
    draws = {i: draw(spec, i) for i in samples if i is not None}
    runs: list[RunSpec] = []
    seen: set[str] = set()
    cases: list[str | None] = list(spec.cases) if spec.cases else [None]
    for g in grid_points:
        for c in cases:
            for i in samples:
                for r in repeats:
                    overrides: list[tuple[str, Any]] = [(k, _copy(v)) for k, v in spec.set.items()]
                    overrides += [(k, _copy(v)) for k, v in zip(spec.grid, g)]
                    if c is not None:
                        overrides += [(k, _copy(v)) for k, v in spec.cases[c].items()]
                    if i is not None:
                        overrides += [(k, _copy(v)) for k, v in draws[i].items()]
                    overrides += [(k, _copy(v)) for k, v in zip(spec.repeat_over, r)]
                    rid = run_id(overrides if c is None else [*overrides, ("case", c)])
                    if rid in seen:
                        continue
                    seen.add(rid)
                    try:
                        cfg = load_config(data=base, overrides=overrides)
                    except ConfigError as e:
                        raise _blame(spec, e, overrides, c) from None
                    varied = {} if c is None else {"case": c}
                    varied.update((k, v) for k, v in overrides if k not in spec.set)
                    runs.append(RunSpec(rid, len(runs), i, varied, overrides, absolute_paths(cfg.to_dict())))
    return runs


def columns(spec: SweepSpec) -> list[str]:
    """The header of ``results.csv`` (see the module docstring)."""
    from quad_mj.analysis.metrics import METRIC_DOCS

    return ["run_id", *(["sample"] if spec.samples else []), *spec.varied_keys, "status", "message",
            *METRIC_DOCS, "wall_time_s"]


# --------------------------------------------------------------------------- one run


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


#: physics steps a sweep's runner flies between two reductions of its rows (its log buffer holds
#: the rows of that many steps, not the run's: :meth:`quad_mj.sim.batch.BatchSimulation.run_metrics`)
STREAM_STEPS = 5000


def _fly(specs: list[RunSpec], cfgs: list[Any], made: list[Any] | None = None
         ) -> tuple[Any, list[dict[str, Any]], list[dict[str, Any] | None]]:
    """Fly ``cfgs`` as one runner: (runner, metrics per run, log per run or None; ``made`` gets the
    runner once built). A run that writes or returns its log keeps it whole; otherwise its rows are
    reduced as the runner flies (:data:`STREAM_STEPS`)."""
    from quad_mj.analysis.metrics import compute_metrics
    from quad_mj.sim.batch import BatchSimulation

    whole = any(s.log_dir or s.return_log for s in specs)
    sim = BatchSimulation(cfgs, stream=None if whole else STREAM_STEPS)
    if made is not None:
        made.append(sim)
    if not whole:
        return sim, sim.run_metrics(), [None] * len(cfgs)
    logs: list[dict[str, Any] | None] = list(sim.run(copy=False))  # views of the runner's arena
    return sim, [compute_metrics(lg, lane.cfg) for lg, lane in zip(logs, sim.lanes)], logs  # type: ignore[arg-type]


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Simulate one run and return its row (never raises for a failing run).

    A divergence gives status ``diverged`` (message: the simulation's status, metrics of
    the log up to then); an exception gives status ``error`` (message: type and text,
    after ``failed at t=... s:`` when it escaped the simulation loop).
    """
    t0 = time.perf_counter()
    made: list[Any] = []
    try:
        from quad_mj.config import load_config

        cfg = load_config(data=spec.config)
        sim, metrics, logs = _fly([spec], [cfg], made)
        lane = sim.lanes[0]  # lane.cfg: lifted off a floor (sim.floor_lift)
        return _row(spec, lane.cfg, lane.status, metrics[0], logs[0], time.perf_counter() - t0)
    except Exception as e:  # a failing run is a result, not a crash of the sweep
        status = str(made[0].lanes[0].status) if made else ""
        text = status if status.startswith("failed at") else f"{type(e).__name__}: {e}"
        row: dict[str, Any] = {"run_id": spec.run_id, "sample": spec.sample, **spec.varied}
        row.update(status="error", message=_one_line(text), wall_time_s=time.perf_counter() - t0)
        return row


def run_group(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """:func:`run_one` for several runs at once, flown as one :class:`quad_mj.sim.batch.BatchSimulation`
    (bit-identical logs); runs that cannot share a model, or a group that fails, fly one by one.
    wall_time_s is the group's wall time divided among its runs."""
    if len(specs) == 1:
        return [run_one(specs[0])]
    t0 = time.perf_counter()
    try:
        from quad_mj.config import load_config

        cfgs = [load_config(data=s.config) for s in specs]
        sim, metrics, logs = _fly(specs, cfgs)
    except Exception:  # noqa: BLE001 (each run then records its own error, if any)
        return [run_one(s) for s in specs]
    wall = (time.perf_counter() - t0) / len(specs)
    return [_row(s, lane.cfg, lane.status, m, lg, wall) for s, lane, m, lg in zip(specs, sim.lanes, metrics, logs)]


def _row(spec: RunSpec, cfg: Any, status: str, metrics: dict[str, Any], log: dict[str, Any] | None,
         wall: float) -> dict[str, Any]:
    """The results row of a finished run (and its files, if asked for: ``log``, the whole log)."""
    row: dict[str, Any] = {"run_id": spec.run_id, "sample": spec.sample, **spec.varied}
    if status == "completed":
        row.update(status="completed", message="" if metrics["verdict"] == "tracked" else metrics["verdict_text"])
    elif status.startswith("diverged"):
        row.update(status="diverged", message=_one_line(status))
    else:
        row.update(status="error", message=_one_line(f"run ended with status '{status}'"))
    row.update(metrics)
    if log is not None:
        log["meta"] = {"run_id": spec.run_id, "sample": spec.sample, "varied": spec.varied}
        if spec.log_dir:
            write_run_files(Path(spec.log_dir), cfg, log, metrics)
        if spec.return_log:
            row["_log"] = log
    row["wall_time_s"] = wall
    return row


def write_run_files(folder: Path, cfg: Any, log: Mapping[str, Any], metrics: Mapping[str, Any]) -> None:
    """``folder/`` log.npz, log.csv, metrics.json (the metrics and the run's status), config.yaml
    (atomic writes)."""
    from quad_mj.analysis.results import save_log, write_json, write_text
    from quad_mj.config import dump_config

    save_log(log, folder)
    write_json(folder / "metrics.json", {**metrics, "status": str(log.get("status", ""))})
    write_text(folder / "config.yaml", dump_config(cfg, absolute=True))


# --------------------------------------------------------------------------- results.csv


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (int, str)):
        return str(v)
    return json.dumps(v, separators=(", ", ": "), default=str)


def parse_cell(s: str) -> Any:
    """A results.csv cell back as Python data: '' -> None, true/false, int, float, JSON lists, else str."""
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        pass
    if s[0] in "[{":
        try:
            return json.loads(s)
        except json.JSONDecodeError:
            pass
    return s


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]], bool]:
    """(header, complete rows as text, whether something was dropped: a torn last line)."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise QuadMjError(f"{path}: not a results file (byte {e.start} is not UTF-8 text)") from None
    except OSError as e:
        raise QuadMjError(f"{path}: cannot read: {e.strerror}") from None
    if "\x00" in text:
        raise QuadMjError(f"{path}: not a results file (it holds NUL bytes)")
    torn = bool(text) and not text.endswith("\n")
    lines = text.splitlines(keepends=True)
    if torn:
        lines = lines[:-1]
    reader = csv.reader(lines)
    header = next(reader, [])
    rows = []
    for cells in reader:
        if len(cells) != len(header):
            torn = True
            continue
        rows.append(dict(zip(header, cells)))
    return header, rows, torn


def _torn_header(path: Path, cols: list[str]) -> bool:
    """Whether the file's only (unfinished) line is the start of the header ``cols``: a sweep
    killed while writing it, which resume may replace (any other text is the user's)."""
    cells = next(csv.reader([path.read_text(encoding="utf-8")]), [])
    n = len(cells)
    return 0 < n <= len(cols) and cells[:-1] == cols[:n - 1] and cols[n - 1].startswith(cells[-1])


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``results.csv``, cells parsed with :func:`parse_cell` (run_id, status, message stay text).

    Raises:
      QuadMjError: no such file, or a header without the ``run_id`` or ``status`` column (not
        a results file; an empty file has no rows).
    """
    p = Path(path)
    if p.is_dir():
        p = p / RESULTS_FILE
    if not p.is_file():
        raise QuadMjError(f"{p}: no such file (not a sweep folder?)")
    header, rows, _ = _read_csv(p)
    missing = [c for c in ("run_id", "status") if c not in header]
    if header and missing:
        raise QuadMjError(f"{p}: not a sweep results file (no {' or '.join(map(repr, missing))} column)")
    return [{k: (v if k in _TEXT_COLUMNS else parse_cell(v)) for k, v in r.items()} for r in rows]


# --------------------------------------------------------------------------- running a sweep


class _DirLock:
    """An exclusive flock on the output folder itself (no file is created), held while a sweep writes."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.fd: int | None = None

    def acquire(self) -> None:
        """Take the lock if the folder exists; QuadMjError if another process holds it."""
        if self.fd is not None or not self.folder.is_dir():
            return
        try:
            import fcntl
        except ImportError:  # not on POSIX: no protection
            return
        fd = os.open(self.folder, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise QuadMjError(f"--out {self.folder}: another quad-mj sweep is writing into this folder") from None
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


@dataclasses.dataclass
class Plan:
    """A validated sweep ready to run: its runs, the ones still to do, the output folder."""

    spec: SweepSpec
    runs: list[RunSpec]
    todo: list[RunSpec]
    out: Path
    columns: list[str]
    kept: list[dict[str, str]]
    """Rows of an existing results.csv that stay (resume)."""
    rewrite: bool
    """results.csv must be rewritten with ``kept`` first (error rows or a torn line dropped)."""
    stale: int = 0
    """Kept rows whose run id is not part of this sweep."""
    lock: _DirLock | None = None
    """Held from :func:`plan` (if the folder exists) to the end of :func:`execute`."""


@dataclasses.dataclass
class SweepOutcome:
    """What :func:`execute` did."""

    out: Path
    total: int
    skipped: int
    ran: int
    counts: Counter[str]
    """status -> rows written by this call."""
    wall_time_s: float
    verdicts: Counter[str] = dataclasses.field(default_factory=Counter)
    """verdict (tracked, lost, diverged) -> rows written by this call (runs that raised have none)."""


def plan(spec: SweepSpec, out: str | Path, *, resume: bool = False, force: bool = False) -> Plan:
    """Expand and validate ``spec`` and check the output folder; writes nothing.

    Raises:
      ConfigError: the spec (see :func:`expand`).
      QuadMjError: ``out`` is not empty (without resume), holds another sweep's results
        (other columns, another base, or, unless ``force``, another spec: the first differing
        key is named), or another process is writing into it (the plan holds a lock on the
        folder until :func:`execute` ends).
    """
    if str(out).strip() == "":
        raise QuadMjError("--out: empty path")
    from quad_mj.analysis.results import check_folder_place

    out = Path(out)
    runs = expand(spec)
    if out.exists() and not out.is_dir():
        raise QuadMjError(f"--out {out}: exists and is not a folder")
    if not out.exists():
        check_folder_place(out, f"--out {out}")
    lock = _DirLock(out)
    lock.acquire()
    try:
        return _plan(spec, runs, out, resume, lock, force)
    except BaseException:
        lock.release()
        raise


def _plan(spec: SweepSpec, runs: list[RunSpec], out: Path, resume: bool, lock: _DirLock,
          force: bool = False) -> Plan:
    cols = columns(spec)
    kept: list[dict[str, str]] = []
    rewrite = False
    results = out / RESULTS_FILE
    if not resume:
        if out.exists() and any(out.iterdir()):
            raise QuadMjError(f"--out {out}: folder exists and is not empty (use --resume to continue a sweep)")
    elif out.exists() and any(out.iterdir()):
        for f in (results, out / SPEC_FILE):  # rewritten by execute: a folder there would fail half-way
            if f.exists() and not f.is_file():
                raise QuadMjError(f"--resume: {f}: exists and is not a file (not a sweep folder?)")
        if not results.is_file():
            raise QuadMjError(f"--resume: {out} has no {RESULTS_FILE} (not a sweep folder)")
        header, rows, torn = _read_csv(results)
        if not header and torn and not _torn_header(results, cols):  # one line, and not our header's start
            raise QuadMjError(f"--resume: {results}: not a results file (one line of text, not the start of a "
                              "results header); left as it is")
        if header and header != cols:
            raise QuadMjError(f"--resume: {results} has other columns than this sweep "
                              f"(varied keys differ); use a new --out")
        _check_base(out, spec)
        if not force:
            _check_spec(out, spec)
        kept, ids_kept = [], set()
        for r in rows:  # final rows only, each run once (the first row of a run id wins)
            if r.get("status") in _FINAL and r["run_id"] not in ids_kept:
                kept.append(r)
                ids_kept.add(r["run_id"])
        rewrite = torn or len(kept) != len(rows) or not header
    done = {r["run_id"] for r in kept}
    todo = [r for r in runs if r.run_id not in done]
    ids = {r.run_id for r in runs}
    stale = sum(1 for r in kept if r["run_id"] not in ids)
    return Plan(spec, runs, todo, out, cols, kept, rewrite, stale, lock)


def _check_base(out: Path, spec: SweepSpec) -> None:
    p = out / SPEC_FILE
    if not p.is_file():
        return
    try:
        old = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError):
        return
    if not isinstance(old, dict) or not isinstance(old.get("base"), str):
        return
    try:
        old_path = _resolve_base(old["base"], None, str(p))
    except ConfigError:
        old_path = None
    if old_path != spec.base_path:
        raise QuadMjError(f"--resume: {p} was run on base {old['base']}, this sweep's base is "
                          f"{spec.portable_base}; use a new --out")


def spec_hash(spec: SweepSpec) -> str:
    """SHA-256 (hex) of the resolved spec (:meth:`SweepSpec.to_data` as canonical JSON) and of
    the base config file's bytes: two sweeps with equal hashes run the same study."""
    text = json.dumps(spec.to_data(), sort_keys=True, separators=(",", ":"), allow_nan=True, default=str)
    h = hashlib.sha256(text.encode("utf-8"))
    if spec.base_path is not None:
        h.update(b"\0base\0")
        h.update(_base_digest(spec).encode("ascii"))
    return h.hexdigest()


def _base_digest(spec: SweepSpec) -> str:
    try:
        return hashlib.sha256(Path(spec.base_path or "").read_bytes()).hexdigest()
    except OSError:
        return ""


_HASH_LINE = "# spec sha256: "
_BASE_LINE = "# base sha256: "


def _first_difference(old: Any, new: Any, where: str = "") -> tuple[str, Any, Any] | None:
    """The first dotted key (in ``new``'s order, then ``old``'s) where two plain-data specs differ."""
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        for k in [*new, *(k for k in old if k not in new)]:
            sub = f"{where}.{k}" if where else str(k)
            if k not in old:
                return sub, "(absent)", new[k]
            if k not in new:
                return sub, old[k], "(absent)"
            d = _first_difference(old[k], new[k], sub)
            if d is not None:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new)):
            d = _first_difference(a, b, f"{where}[{i}]")
            if d is not None:
                return d
        return None
    same = old == new and type(old) is type(new) or (is_finite_number(old) and is_finite_number(new) and old == new)
    return None if same else (where or "(spec)", old, new)


def _allow_extension(old: dict[str, Any], new: Mapping[str, Any]) -> None:
    """Make ``old`` equal to ``new`` where ``new`` only extends the same study: more values
    of a grid or repeat_over key (every old value kept), more cases (every old case kept as it
    was), more random samples (same seed and params: the earlier draws do not change). Anything
    else still differs."""
    for section in ("grid", "repeat_over"):
        o, n = old.get(section), new.get(section)
        if isinstance(o, dict) and isinstance(n, Mapping):
            for k, vals in o.items():
                nv = n.get(k)
                if isinstance(vals, list) and isinstance(nv, list) and all(v in nv for v in vals):
                    o[k] = _copy(nv)
    o, n = old.get("cases"), new.get("cases")
    if isinstance(o, dict) and isinstance(n, Mapping) and all(k in n and n[k] == v for k, v in o.items()):
        old["cases"] = _copy(dict(n))
    o, n = old.get("random"), new.get("random")
    if isinstance(o, dict) and isinstance(n, Mapping):
        so, sn = o.get("samples"), n.get("samples")
        if isinstance(so, int) and isinstance(sn, int) and sn >= so:
            o["samples"] = sn


def _check_spec(out: Path, spec: SweepSpec) -> None:
    """Refuse to resume into a folder whose recorded spec is not this one (the first differing key)."""
    from quad_mj.config import yaml_load

    p = out / SPEC_FILE
    if not p.is_file():
        return
    try:
        text = p.read_bytes().decode("utf-8")
        old = yaml_load(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise QuadMjError(f"--resume: {p}: not a readable sweep spec; use --force to continue anyway, "
                          "or a new --out") from None
    if not isinstance(old, dict):
        raise QuadMjError(f"--resume: {p}: not a sweep spec; use --force to continue anyway, or a new --out")
    new = spec.to_data()
    old.pop("base", None)
    new.pop("base", None)  # (the base file itself is compared by path and by content)
    _allow_extension(old, new)
    d = _first_difference(old, new)
    if d is not None:
        key, a, b = d
        raise QuadMjError(f"--resume: {p}: {key}: this sweep has {json.dumps(b, default=str)}, the folder's "
                          f"runs used {json.dumps(a, default=str)}; use --force to mix them, or a new --out")
    base_line = next((ln for ln in text.splitlines() if ln.startswith(_BASE_LINE)), None)
    if base_line is not None and base_line[len(_BASE_LINE):].strip() != _base_digest(spec):
        raise QuadMjError(f"--resume: {p}: base: {spec.portable_base} changed since the folder's runs; "
                          "use --force to mix them, or a new --out")


def _write_spec(p: Plan) -> None:
    from quad_mj.analysis.results import write_text

    target = p.out / SPEC_FILE
    digest = spec_hash(p.spec)
    if target.is_file():  # resumed with --force into another spec: keep the old one beside
        try:
            old_text = target.read_bytes().decode("utf-8", "replace")
        except OSError:
            old_text = ""
        old_hash = next((ln[len(_HASH_LINE):].strip() for ln in old_text.splitlines()
                         if ln.startswith(_HASH_LINE)), "")
        if old_hash != digest:
            tag = old_hash[:12] or hashlib.sha256(old_text.encode("utf-8")).hexdigest()[:12]
            write_text(p.out / f"sweep.{tag}.yaml", old_text)
    head = (f"# quad-mj sweep, resolved from {p.spec.source}: {len(p.runs)} runs\n"
            f"# rerun or continue with: quad-mj sweep {p.out / SPEC_FILE} --out {p.out} --resume\n"
            f"{_HASH_LINE}{digest}\n{_BASE_LINE}{_base_digest(p.spec)}\n")
    write_text(target, head + yaml.safe_dump(p.spec.to_data(), sort_keys=False))


def execute(p: Plan, executor: Executor, *, save_logs: bool = False,
            progress: Callable[[int, int], None] | None = None, batch: int = 1) -> SweepOutcome:
    """Run ``p.todo`` on ``executor``, streaming one row per finished run to ``results.csv``.

    progress: called as ``progress(done, total)`` after every run of this call.
    batch: fly up to this many compatible runs per task as one batched model
    (:func:`run_group`; same results, more runs per second).

    Raises:
      QuadMjError: another process is running a sweep into the same folder.
    """
    t0 = time.perf_counter()
    out = p.out
    runs_dir = out / RUNS_DIR
    if save_logs and runs_dir.exists() and not runs_dir.is_dir():
        raise QuadMjError(f"--save-logs: {runs_dir}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    lock = p.lock or _DirLock(out)
    lock.acquire()
    try:
        return _execute(p, executor, save_logs, progress, t0, batch)
    finally:
        lock.release()


def _execute(p: Plan, executor: Executor, save_logs: bool, progress: Callable[[int, int], None] | None,
             t0: float, batch: int = 1) -> SweepOutcome:
    from quad_mj.analysis.results import write_text

    out = p.out
    results = out / RESULTS_FILE
    try:  # (plan checked these paths; a folder appearing since, or a full disk, is still one line)
        _write_spec(p)
        if p.rewrite or not results.is_file() or results.stat().st_size == 0:
            text = _csv_text(p.columns, p.kept)
            write_text(results, text)
    except OSError as e:
        raise QuadMjError(f"{e.filename2 or e.filename or out}: cannot write: {e.strerror or e}") from None
    todo = p.todo
    shared = getattr(executor, "shared_filesystem", True)
    if save_logs:
        for r in todo:
            if shared:
                r.log_dir = str((out / RUNS_DIR / r.run_id).resolve())
            else:
                r.return_log = True
    counts: Counter[str] = Counter()
    verdicts: Counter[str] = Counter()
    by_id = {r.run_id: r for r in todo}
    with open(results, "a", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        n = 0
        for spec, res in _results(executor, todo, batch):
            n += 1
            row = res if isinstance(res, dict) else _error_row(spec, res)
            log = row.pop("_log", None)
            if log is not None:
                try:
                    _write_returned_log(out, by_id[spec.run_id], log, row)
                except Exception as e:
                    row.update(status="error", message=_one_line(f"saving the log: {type(e).__name__}: {e}"))
            try:
                w.writerow([_cell(row.get(c)) for c in p.columns])
                f.flush()
            except OSError as e:  # a full disk names no file: say which, and that the rows before are kept
                raise QuadMjError(f"{results}: cannot write: {e.strerror or e} (the rows before this one are kept: "
                                  "continue with --resume)") from None
            counts[str(row.get("status"))] += 1
            if row.get("verdict") is not None:
                verdicts[str(row["verdict"])] += 1
            if progress is not None:
                progress(n, len(todo))
    return SweepOutcome(out, len(p.runs), len(p.runs) - len(todo), len(todo), counts,
                        time.perf_counter() - t0, verdicts)


def _results(executor: Executor, todo: list[RunSpec], batch: int) -> Iterator[tuple[RunSpec, Any]]:
    """(spec, row or exception) for every run, as they finish: one task per run, or per
    group of up to ``batch`` runs that can share a batched model."""
    if batch <= 1:
        yield from executor.imap_unordered(run_one, todo)
        return
    from quad_mj.config import load_config
    from quad_mj.sim.batch import group_key

    by_key: dict[Any, list[RunSpec]] = {}
    for r in todo:
        try:  # every controller flies batched (the runner's lanes), grouped by airframe and time base
            key: Any = group_key(load_config(data=r.config))
        except Exception:  # noqa: BLE001 (run_one reports it)
            key = ("single", r.run_id)
        by_key.setdefault(key, []).append(r)
    groups = [g[i : i + batch] for g in by_key.values() for i in range(0, len(g), batch)]
    for group, res in executor.imap_unordered(run_group, groups):
        if isinstance(res, BaseException):
            for spec in group:
                yield spec, res
        else:
            yield from zip(group, res)


def _error_row(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    return {"run_id": spec.run_id, "sample": spec.sample, **spec.varied, "status": "error",
            "message": _one_line(f"{type(exc).__name__}: {exc}")}


def _write_returned_log(out: Path, spec: RunSpec, log: Mapping[str, Any], row: Mapping[str, Any]) -> None:
    from quad_mj.analysis.metrics import METRIC_DOCS
    from quad_mj.config import load_config

    metrics = {k: row.get(k) for k in METRIC_DOCS}
    write_run_files(out / RUNS_DIR / spec.run_id, load_config(data=spec.config), log, metrics)


def _csv_text(cols: list[str], rows: list[dict[str, str]]) -> str:
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([r.get(c, "") for c in cols])
    return buf.getvalue()


def run_sweep(sweep: str | Path | SweepSpec, out: str | Path, *, executor: Executor | None = None,
              resume: bool = False, save_logs: bool = False,
              progress: Callable[[int, int], None] | None = None) -> SweepOutcome:
    """Load (if a path), plan and execute a sweep; the default executor runs in this process.

    Raises:
      ConfigError, QuadMjError: see :func:`plan`; nothing is written then.
    """
    from quad_mj.studies.executors import LocalExecutor

    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    p = plan(spec, out, resume=resume)
    ex = executor or LocalExecutor(workers=1)
    try:
        return execute(p, ex, save_logs=save_logs, progress=progress)
    finally:
        if executor is None:
            ex.close()
