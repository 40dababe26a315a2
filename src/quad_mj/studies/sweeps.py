"""Parameter sweeps and Monte Carlo studies: one YAML spec -> one config per run -> ``results.csv``.

This module is the studies' public surface: it gathers the names of the modules that do the work,
:mod:`~quad_mj.studies.spec` (the spec), :mod:`~quad_mj.studies.expand` (its runs),
:mod:`~quad_mj.studies.rows` (one run -> one row), :mod:`~quad_mj.analysis.table` (results.csv),
:mod:`~quad_mj.studies.folder` (lock, plan, resume) and :mod:`~quad_mj.studies.execute`.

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
stretches whose compiled step folds each log row into the lane's metrics, :mod:`quad_mj.sim.reduce`):
no whole-run log is kept unless ``save_logs`` asks for one. The metrics are those of
``compute_metrics`` of the whole log but for the last bits of a sum (compensated sums, sample by sample).
"""


from __future__ import annotations

from quad_mj.analysis.table import RESULTS_FILE, parse_cell, read_results
from quad_mj.studies.execute import SweepOutcome, execute, run_sweep
from quad_mj.studies.expand import draw, expand, run_id
from quad_mj.studies.folder import Plan, plan, spec_hash
from quad_mj.studies.rows import STREAM_STEPS, run_group, run_one, write_run_files
from quad_mj.studies.spec import (
    DISTRIBUTIONS,
    MAX_RUNS,
    MAX_VECTOR_SIZE,
    RUNS_DIR,
    SPEC_FILE,
    STATUSES,
    Distribution,
    RunSpec,
    SweepSpec,
    check_size,
    columns,
    is_finite_number,
    load_sweep,
    parse_sweep,
)

__all__ = [
    "DISTRIBUTIONS",
    "MAX_RUNS",
    "MAX_VECTOR_SIZE",
    "RESULTS_FILE",
    "RUNS_DIR",
    "SPEC_FILE",
    "STATUSES",
    "STREAM_STEPS",
    "Distribution",
    "Plan",
    "RunSpec",
    "SweepOutcome",
    "SweepSpec",
    "check_size",
    "columns",
    "draw",
    "execute",
    "expand",
    "is_finite_number",
    "load_sweep",
    "parse_cell",
    "parse_sweep",
    "plan",
    "read_results",
    "run_group",
    "run_id",
    "run_one",
    "run_sweep",
    "spec_hash",
    "write_run_files",
]
