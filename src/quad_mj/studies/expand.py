"""A spec expanded into its runs: one :class:`~quad_mj.studies.spec.RunSpec` (id, overrides,
resolved config) per grid point x case x random draw x repeat value; results.csv's columns."""

from __future__ import annotations

import hashlib
import itertools
import json
import zlib
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from quad_mj.errors import ConfigError

if TYPE_CHECKING:
    pass

from quad_mj.studies.spec import RunSpec, SweepSpec, _copy, check_size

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
    from quad_mj.config import load_config, with_overrides
    from quad_mj.paths import absolute_config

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
                    try:  # (the first run checks the base alone too: every later run shares it)
                        cfg = with_overrides(base, overrides) if runs else load_config(data=base, overrides=overrides)
                    except ConfigError as e:
                        raise _blame(spec, e, overrides, c) from None
                    varied = {} if c is None else {"case": c}
                    varied.update((k, v) for k, v in overrides if k not in spec.set)
                    runs.append(RunSpec(rid, len(runs), i, varied, overrides, None, cfg=absolute_config(cfg)))
    return runs

