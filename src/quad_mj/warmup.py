"""``quad-mj warmup``: compile ahead what runs will use, so that no run waits for numba.

A run compiles one *step* per combination of controller kernels and effects its lanes use
(:mod:`quad_mj.sim.stepgen`); the machine code is cached in :func:`quad_mj.jit.cache_dir`, a
folder named by the hash of quad-mj's sources, so it is valid for every airframe and
scenario and is reused until quad-mj changes. :func:`steps_of` names the steps a config (or a
sweep file) needs; :func:`warm` compiles those not yet in the cache, one after the other,
reporting each. ``--all`` compiles every built-in controller alone and all of them together
(the lanes of a mixed batch), each with every combination of drag and sensors: every step a
run of quad-mj's own controllers can need.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["Step", "steps_of", "all_steps", "warm"]

#: per kernel kind (quad_mj.controllers.ticks.BUILTIN), a registered controller that uses it
_BY_KIND = ("gftsm_rbf", "pid", "se3")
_DRAG = [("drag.body", True), ("drag.rotor", True)]
_SENSORS = [("sensors.preset", "onboard")]


@dataclass
class Step:
    """One step to compile: the configs of the lanes of a runner that needs it, and its name."""

    label: str
    cfgs: list[Any]
    name: str = ""


def _cfg(base: Any, controller: str | None, drag: bool, sensors: bool) -> Any:
    from quad_mj.api import make_config

    ov: list[tuple[str, Any]] = [("sim.duration", 0.01)]
    ov += _DRAG if drag else [("drag.body", False), ("drag.rotor", False)]
    ov += _SENSORS if sensors else [("sensors.preset", "none"), ("sensors.delay_ticks", 0)]
    return make_config(base, controller=controller, overrides=ov)


def _label(cfgs: Sequence[Any]) -> str:
    c = cfgs[0]
    names = "+".join(dict.fromkeys(x.controller.name for x in cfgs))
    fx = [w for w, on in (("drag", c.drag.enabled), ("sensors", c.sensors.enabled)) if on]
    return f"{names}, {' + '.join(fx) or 'no effects'}"


def steps_of(source: str) -> list[Step]:
    """The steps the runs of ``source`` need: a config (bundled name or YAML path) or a sweep file
    (every run it expands to; one lane per runner, as ``quad-mj sweep`` flies without ``--batch``).

    Raises:
      ConfigError: a bad config or sweep file (naming it).
    """
    from quad_mj.api import make_config

    p = Path(source)
    if p.suffix in (".yaml", ".yml") and p.is_file() and _is_sweep(p):
        from quad_mj.config import load_config
        from quad_mj.studies.sweeps import expand, load_sweep

        cfgs = [load_config(data=r.config) for r in expand(load_sweep(p))]
    else:
        cfgs = [make_config(source)]
    return [Step(_label([c]), [c]) for c in cfgs]


def _is_sweep(p: Path) -> bool:
    import yaml

    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and "base" in data and not {"sim", "controller"} & set(data)


def all_steps(base: Any = None) -> list[Step]:
    """Every step quad-mj's own controllers can need: each kernel alone and all together, each with
    drag and sensors on or off (16)."""
    out = []
    for drag in (False, True):
        for sensors in (False, True):
            for names in [[n] for n in _BY_KIND] + [list(_BY_KIND)]:
                cfgs = [_cfg(base, n, drag, sensors) for n in names]
                out.append(Step(_label(cfgs), cfgs))
    return out


def _runner(step: Step) -> Any:
    from quad_mj.sim.runner import Runner

    if len(step.cfgs) == 1:
        from quad_mj.sim.simulation import Simulation

        return Simulation(step.cfgs[0])
    return Runner(step.cfgs)


def warm(steps: Sequence[Step], report: Callable[[str], None] = print) -> tuple[int, int, float]:
    """Compile the steps not in the cache yet, reporting each; (compiled, already cached, seconds).

    Raises:
      ConfigError, ModelError: a config that cannot fly (as ``quad-mj run`` would say).
    """
    from quad_mj.jit import JIT, active_dir

    if not JIT:
        report("QUAD_MJ_NO_JIT is set: nothing to compile")
        return 0, 0, 0.0
    runners, seen = [], set()
    for s in steps:  # build every runner first: a bad config fails before anything compiles
        r = _runner(s)
        s.name = r._step_mod.name
        if s.name not in seen:
            seen.add(s.name)
            runners.append((s, r))
    todo = [(s, r) for s, r in runners if r.needs_compile]
    report(f"{len(runners)} compiled step(s) needed, {len(runners) - len(todo)} cached already in {active_dir()}")
    t_all = time.perf_counter()
    for i, (s, r) in enumerate(todo, 1):
        report(f"[{i}/{len(todo)}] compiling {s.label} ...")
        t0 = time.perf_counter()
        r.compile()
        report(f"[{i}/{len(todo)}] {s.label}: {time.perf_counter() - t0:.1f} s")
    return len(todo), len(runners) - len(todo), time.perf_counter() - t_all


def sweep_notice(runs: Sequence[Any]) -> str | None:
    """The first-run line of a sweep whose workers will compile (None when every step its runs need
    is cached): the runs' distinct (controller, effects) combinations, each checked in the cache
    folder's index without compiling. ``runs``: :class:`quad_mj.studies.sweeps.RunSpec` s."""
    from quad_mj.config import load_config
    from quad_mj.jit import JIT

    if not JIT:
        return None
    seen: dict[str, Any] = {}
    for r in runs:
        c = r.load()  # (its Config, read: each run's config as data would take 0.45 ms a run)
        key = repr((c.controller.name, c.controller.module, c.drag, c.sensors, c.wind))
        if key not in seen:
            seen[key] = load_config(data=r.config)  # (a copy: the run's own Config flies in a worker)
    todo, secs = [], 0.0
    for cfg in seen.values():
        try:
            r = _runner(Step("", [cfg]))
        except Exception:  # noqa: BLE001  (the run reports its own error)
            continue
        if r.needs_compile:
            todo.append(_label([cfg]))
            secs += r.compile_estimate()
    if not todo:
        return None
    return (f"compiling the closed loop{'s' if len(todo) > 1 else ''} for {'; '.join(todo)} in the workers (first "
            f"run on this machine only, about {secs:.0f} s on 2 cores in all; `quad-mj warmup SWEEP.yaml` compiles "
            "ahead)")
