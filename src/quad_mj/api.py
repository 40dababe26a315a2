"""quad-mj from Python: run, compare and sweep in one call each (see docs/api.md).

The command line (``quad-mj run``, ``compare``, ``sweep``) composes these functions, so a
call here and the matching command give the same logs, metrics and files, and raise
the same errors (:class:`~quad_mj.errors.ConfigError`, :class:`~quad_mj.errors.ModelError`,
both ``ValueError``; the message is the CLI's one line without the ``quad-mj: error:``
prefix). Nothing is imported until a function is called.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Union

from quad_mj.errors import QuadMjError
from quad_mj.outcomes import Comparison, Result, SweepResult, _path, _run_folder, _saved

if TYPE_CHECKING:

    from quad_mj.analysis.results import RunFolder
    from quad_mj.config import Config
    from quad_mj.sim.load import LoadedVehicle
    from quad_mj.studies.executors import Executor
    from quad_mj.studies.sweeps import SweepSpec

__all__ = ["Comparison", "Result", "SweepResult", "compare", "load_run", "make_config", "run", "sweep"]

ConfigLike = Union[str, "os.PathLike[str]", Mapping[str, Any], "Config", None]
"""A bundled config name (``"paper"``), a YAML path, a dict of sections, or a Config."""
Overrides = Mapping[str, Any] | Sequence[str] | Sequence[tuple[str, Any]] | str | None
"""``{"sim.duration": 5}``, ``["sim.duration=5"]``, ``[("sim.duration", 5)]`` or ``"sim.duration=5"``."""

RUN_FILES = ("log.npz", "metrics.json", "config.yaml")
"""What a saved run's folder holds (``csv=True``: and log.csv; ``figures=True``: and the figures)."""


def _callable(fn: Any, key: str) -> None:
    """Refuse, before anything runs, a ``progress`` that is neither None nor callable."""
    if fn is not None and not callable(fn):
        raise QuadMjError(f"{key}: expected a callable or None, got {fn!r}")


def _is_int(x: Any) -> bool:
    import numbers

    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def _pairs(overrides: Overrides, origin: str) -> list[tuple[str, Any]]:
    from quad_mj.config import parse_overrides
    from quad_mj.errors import ConfigError

    if overrides is None:
        return []
    if isinstance(overrides, str):
        return parse_overrides([overrides], origin)
    if isinstance(overrides, Mapping):
        return [(str(k), v) for k, v in overrides.items()]
    if isinstance(overrides, (bytes, bytearray)) or not isinstance(overrides, Iterable):
        raise ConfigError(f"overrides: expected a dict, a list of 'dotted.key=value' or (key, value), or one "
                          f"'dotted.key=value' string, got {overrides!r}")
    items = list(overrides)
    if all(isinstance(it, str) for it in items):
        return parse_overrides(items, origin)
    out = []
    for it in items:
        if isinstance(it, str):
            out.extend(parse_overrides([it], origin))
        elif isinstance(it, (tuple, list)) and len(it) == 2 and isinstance(it[0], str):
            out.append((it[0], it[1]))
        else:
            raise ConfigError(f"overrides: expected 'dotted.key=value' or (key, value), got {it!r}")
    return out


def make_config(config: ConfigLike = None, *, model: str | os.PathLike[str] | None = None,
                controller: str | None = None, overrides: Overrides = None, origin: str = "overrides") -> Config:
    """The resolved :class:`~quad_mj.config.Config` of a run, as ``quad-mj run`` builds it.

    config: bundled name, YAML path, dict of sections or Config (None: the paper's scenario).
    model: airframe, bundled name or MJCF path (``model.path``). controller: ``controller.name``.
    overrides: dotted keys applied after the file, then ``controller`` and ``model``. origin: what an
    error calls them (the CLI passes ``--set``, its option).

    Raises:
      ConfigError: unknown key, bad value or unreadable file (one line naming the key/file); an
        argument of the wrong type (naming the argument).
    """
    from quad_mj.config import Config, load_config
    from quad_mj.errors import ConfigError

    if not (config is None or isinstance(config, (Config, Mapping))):
        config = _path(config, "config", "a bundled config name or a YAML path (str or os.PathLike), a dict of "
                       "sections or a Config", ConfigError)
    pairs = _pairs(overrides, origin)
    if controller is not None:
        if not isinstance(controller, str):
            raise ConfigError(f"controller: expected a controller name (a str), got {controller!r}")
        pairs.append(("controller.name", controller))
    if model is not None:
        path = _path(model, "model", "a bundled airframe name or an MJCF path (str or os.PathLike)", ConfigError)
        pairs.append(("model.path", path))
    if isinstance(config, Config):
        return load_config(data=config.to_dict(), overrides=pairs, origin=origin)
    if isinstance(config, Mapping):
        return load_config(data=dict(config), overrides=pairs, origin=origin)
    return load_config(config, pairs, origin=origin)


# --------------------------------------------------------------------------- one run


def check_flyable(cfg: Config) -> LoadedVehicle:
    """Before any flight, the one load of the airframe (returned, for the runner to fly), and two checks:

    * refuse an airframe that ``quad-mj inspect`` judges unable to fly the default scenario,
      when the config flies its trajectory (unless ``model.force``). The checks' thresholds
      were measured on that helix: for another trajectory (a hover, a user's path) the
      verdict is a :class:`QuadMjWarning` and the run flies;
    * a :class:`QuadMjWarning` when the vehicle starts in contact with something (a floor its
      geoms collide with: the paper's helix starts at z = 0): with ``sim.floor_lift`` (the
      default) it says how far the start and the trajectory are raised, without it that the
      flight starts touching it.

    Raises:
      QuadMjError: one line with the verdict's reasons.
    """
    import warnings

    import mujoco

    from quad_mj.config import load_config
    from quad_mj.errors import QuadMjWarning
    from quad_mj.sim.load import load_vehicle
    from quad_mj.vehicle.flyability import judge
    from quad_mj.vehicle.groups import floor_lift, start_contacts

    vehicle = load_vehicle(cfg)
    path, m, af = vehicle.path, vehicle.model, vehicle.airframe
    v = judge(af)
    if v.level == "unable" and not cfg.model.force:
        if cfg.trajectory == load_config().trajectory:
            raise QuadMjError(f"{path}: {v.summary()}; not flown (--force or model.force=true flies it anyway)")
        warnings.warn(f"{path}: {v.summary()}; flying trajectory '{cfg.trajectory.kind}' anyway (the checks are "
                      "for the default helix)", QuadMjWarning, stacklevel=3)
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, af.body_name)
    touching = start_contacts(m, root, cfg.sim.initial_position, cfg.sim.initial_yaw)
    if touching:
        more = f" (and {len(touching) - 1} more)" if len(touching) > 1 else ""
        if cfg.sim.floor_lift:
            dz = floor_lift(m, root, cfg.sim.initial_position, cfg.sim.initial_yaw, cfg.sim.floor_clearance)
            warnings.warn(f"{path}: at t = 0 the vehicle would touch: {touching[0]}{more}; the start and the "
                          f"trajectory are raised by {dz:.3f} m (sim.floor_lift, {cfg.sim.floor_clearance:g} m "
                          "clear; docs/verdicts.md)", QuadMjWarning, stacklevel=3)
        else:
            warnings.warn(f"{path}: at t = 0 the vehicle touches: {touching[0]}{more}; the flight feels those "
                          "contacts (sim.floor_lift raises the start and the trajectory clear of them; "
                          "docs/verdicts.md)", QuadMjWarning, stacklevel=3)
    return vehicle


def _simulate(cfg: Config, progress: Callable[[float], None] | None, vehicle: LoadedVehicle | None = None) -> Result:
    from quad_mj.analysis.metrics import compute_metrics
    from quad_mj.sim.simulation import Simulation

    sim = Simulation(cfg, vehicle=vehicle)
    log = sim.run(progress=progress)
    return Result(sim.cfg, log, compute_metrics(log, sim.cfg))  # sim.cfg: lifted off a floor (sim.floor_lift)


def run(config: ConfigLike = None, *, model: str | os.PathLike[str] | None = None, controller: str | None = None,
        overrides: Overrides = None, out: str | os.PathLike[str] | RunFolder | None = None, figures: bool = False,
        progress: Callable[[float], None] | None = None, csv: bool = False) -> Result:
    """Fly one run (``quad-mj run``) and return its :class:`Result`.

    config, model, controller, overrides: see :func:`make_config`. out: also save the run
    there (a new or empty folder, claimed before flying, so a second command writing there is
    refused; the files appear together at the end: log.npz, metrics.json, config.yaml). figures,
    csv: with ``out``, also the single-run figures, log.csv. progress: called with the fraction done
    (0..1) now and then.

    A lost or diverged flight is a result (``result.verdict``, ``result.verdict_text`` say how and
    from when; ``result.ok`` is True only for a flight that tracked), not an exception.

    Raises:
      ConfigError, ModelError: bad config or airframe. QuadMjError: a bad ``out`` or ``progress``
        (before flying); an airframe ``quad-mj inspect`` judges unable to fly (``model.force`` flies it anyway).
    """
    _callable(progress, "progress")
    cfg = make_config(config, model=model, controller=controller, overrides=overrides)
    vehicle = check_flyable(cfg)
    folder = None if out is None else _run_folder(out, cfg.controller.name)
    try:
        res = _simulate(cfg, progress, vehicle)
    except BaseException:
        if folder is not None:
            folder.abort()
        raise
    if folder is not None:
        res.folder = _saved(folder, lambda tmp: res._write(tmp, figures, csv))
    return res


def load_run(folder: str | os.PathLike[str]) -> Result:
    """A run saved by :func:`run`, :meth:`Result.save`, ``quad-mj run`` or a sweep's ``--save-logs``.

    The log comes from log.npz (or log.csv), the config from config.yaml, the metrics from
    metrics.json (recomputed from the log if that file is missing).

    Raises:
      QuadMjError: no log in the folder; ConfigError: a bad config.yaml.
    """
    import json

    from quad_mj.analysis.metrics import compute_metrics
    from quad_mj.analysis.results import load_log
    from quad_mj.config import load_config

    folder = Path(folder)
    if not folder.is_dir():
        raise QuadMjError(f"{folder}: no such run folder")
    log = load_log(folder)
    cfg_file = folder / "config.yaml"
    cfg = load_config(cfg_file) if cfg_file.is_file() else make_config()
    mfile = folder / "metrics.json"
    if mfile.is_file():
        try:
            metrics = json.loads(mfile.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise QuadMjError(f"{mfile}: not readable JSON ({e})") from None
        if not isinstance(metrics, dict):
            raise QuadMjError(f"{mfile}: not a metrics file (expected a JSON object)")
        status = metrics.pop("status", None)
        if not log.get("status"):  # a log read from log.csv alone
            log["status"] = status if isinstance(status, str) else (
                "diverged" if metrics.get("diverged") else "completed")
    else:
        metrics = compute_metrics(log, cfg)
    return Result(cfg, log, metrics, folder)


# --------------------------------------------------------------------------- comparisons


def compare(config: ConfigLike = None, *, controllers: Iterable[str] | str = ("gftsm_rbf", "gftsm"),
            model: str | os.PathLike[str] | None = None, overrides: Overrides = None,
            out: str | os.PathLike[str] | RunFolder | None = None, command: str | None = None,
            progress: Callable[[str, float], None] | None = None, csv: bool = False) -> Comparison:
    """Fly each controller on the same scenario (``quad-mj compare``).

    controllers: names, or one comma-separated string. config, model, overrides: see
    :func:`make_config` (``controller.name`` is set per run). out: also save there (run
    folders, figures, report.md; checked before flying; ``csv``: each run folder's log.csv too).
    progress: ``progress(name, fraction)``.
    command: report.md's ``Command:`` line (default: this call, marked as made through the
    Python API: ``quad_mj.compare(controllers=[...]) (Python API)``).

    Raises:
      ConfigError, ModelError: bad config, airframe or controller name (before any run).
      QuadMjError: a bad ``out`` or ``progress``; an airframe judged unable to fly (see :func:`run`).
    """
    from quad_mj.config import load_config

    _callable(progress, "progress")
    base = make_config(config, model=model, overrides=overrides)
    names = _controller_names(controllers)
    if command is None:
        command = f"quad_mj.compare(controllers={list(names)!r}) (Python API)"
    cfgs = {n: load_config(data=base.to_dict(), overrides=[f"controller.name={n}"]) for n in names}
    vehicle = check_flyable(base)  # one load for every controller (each flies a copy of its model)
    folder = None if out is None else _run_folder(out, "compare")

    def fly() -> Comparison:
        results = {}
        for n, cfg in cfgs.items():
            bar = None
            if progress is not None:
                progress(n, 0.0)
                bar = functools.partial(progress, n)
            results[n] = _simulate(cfg, bar, vehicle)
        return Comparison(results)

    try:
        comp = fly()
    except BaseException:
        if folder is not None:
            folder.abort()
        raise
    if folder is not None:
        figs: list[Path] = []
        comp.folder = _saved(folder, lambda tmp: figs.extend(comp._write(tmp, command, csv)))
        comp.figures = [comp.folder / p.name for p in figs]
    return comp


def _controller_names(controllers: Iterable[str] | str, name: str = "controllers") -> list[str]:
    """The names of ``controllers`` ("a,b,..." or a list), each registered (after ``controller.module`` loaded);
    errors name ``name`` (the argument; the CLI passes ``--controllers``).

    Raises:
      ConfigError: an empty or repeated name, or one no controller is registered as.
    """
    from quad_mj.controllers.base import get_controller
    from quad_mj.errors import ConfigError

    given = [controllers] if isinstance(controllers, str) else (
        list(controllers) if isinstance(controllers, Iterable) else None)
    if given is None or not all(isinstance(n, str) for n in given):
        raise ConfigError(f"{name}: expected names (a list of str or one comma-separated str), "
                          f"got {controllers!r}")
    arg = ",".join(given)
    names = [n.strip() for n in arg.split(",")]
    if not all(names):
        raise ConfigError(f"{name}: empty name in '{arg}' (expected names separated by commas: gftsm_rbf,pid)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{name}: '{dup[0]}' is listed twice")
    for n in names:
        get_controller(n, name)
    return names


# --------------------------------------------------------------------------- sweeps


def _sweep_spec(spec: str | os.PathLike[str] | Mapping[str, Any] | SweepSpec) -> SweepSpec:
    from quad_mj.studies.sweeps import SweepSpec, load_sweep, parse_sweep

    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, Mapping):
        return parse_sweep(spec, source="<sweep>", root=Path.cwd())
    from quad_mj.errors import ConfigError

    return load_sweep(_path(spec, "spec", "a sweep file (str or os.PathLike), its content as a dict, or a SweepSpec",
                           ConfigError))


def sweep(spec: str | os.PathLike[str] | Mapping[str, Any] | SweepSpec, out: str | os.PathLike[str] | None = None,
          *, executor: str | Executor = "local", workers: int | None = None, address: str | None = None,
          resume: bool = False, force: bool = False, save_logs: bool = False, batch: int = 1,
          progress: Callable[[int, int], None] | None = None, csv: bool = False) -> SweepResult:
    """Run a sweep or Monte Carlo study (``quad-mj sweep``) and return its results table.

    spec: a sweep file, its content as a dict (format: docs/monte_carlo.md), or a SweepSpec.
    out: the sweep folder (results.csv, sweep.yaml, runs/ with ``save_logs``); None: a
    temporary folder, removed afterwards (the rows are returned). executor: ``"local"``,
    ``"ray"`` or an executor object (left open); workers, address: as ``--workers``,
    ``--address``. resume, force, save_logs, batch, csv: as the CLI flags. progress: ``progress(done, total)``.

    Raises:
      ConfigError: bad spec (one line naming the file, section and key).
      QuadMjError: ``out`` not empty without resume; an unreachable Ray cluster; an argument of the
        wrong type (before any run).
    """
    from quad_mj.errors import ConfigError
    from quad_mj.studies.execute import check_csv
    from quad_mj.studies.executors import check_workers, make_executor
    from quad_mj.studies.sweeps import execute, plan, read_results

    check_csv(save_logs, csv)
    if address is not None and isinstance(executor, str) and executor != "ray":
        raise QuadMjError("address: only with executor='ray'")
    _callable(progress, "progress")
    if not (isinstance(executor, str) or callable(getattr(executor, "imap_unordered", None))):
        raise QuadMjError(f"executor: expected 'local', 'ray' or an executor object (quad_mj.studies.executors), "
                          f"got {executor!r}")
    check_workers(workers, "workers")
    if not _is_int(batch):
        raise ConfigError(f"batch: must be an integer >= 1, got {batch!r}")
    if batch < 1:
        raise ConfigError(f"batch: must be >= 1, got {batch}")
    batch = int(batch)
    s = _sweep_spec(spec)
    out = None if out is None else _path(out, "out", "a folder path (str or os.PathLike)")
    tmp = None if out is not None else tempfile.mkdtemp(prefix="quad-mj-sweep-")
    folder = Path(out) if out is not None else Path(tmp) / "sweep"  # type: ignore[arg-type]
    try:
        p = plan(s, folder, resume=resume, force=force)
        if isinstance(executor, str):
            try:
                ex, own = make_executor(executor, workers=workers, address=address, runs=p.todo), True
            except BaseException:
                if p.lock is not None:
                    p.lock.release()
                raise
        else:
            ex, own = executor, False
        try:
            outcome = execute(p, ex, save_logs=save_logs, progress=progress, batch=batch, csv=csv)
        finally:
            if own:
                ex.close()
        rows = read_results(folder)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return SweepResult(rows, outcome, folder if out is not None else None)
