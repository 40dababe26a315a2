"""What :func:`quad_mj.run`, :func:`~quad_mj.compare` and :func:`~quad_mj.sweep` return
(:class:`Result`, :class:`Comparison`, :class:`SweepResult`: logs, metrics, verdicts, saving),
and the run folders they are saved in (claimed before flying, moved into place at the end)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quad_mj.errors import QuadMjError

if TYPE_CHECKING:
    import pandas as pd

    from quad_mj.analysis.results import RunFolder
    from quad_mj.config import Config
    from quad_mj.studies.sweeps import SweepOutcome


__all__ = ["Comparison", "Result", "SweepResult"]


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise ImportError("to_dataframe() needs pandas, which is not installed: pip install pandas "
                          "(or use .log / .rows, plain numpy arrays and dicts)") from None
    return pandas


def _path(value: Any, key: str, what: str, err: type[QuadMjError] = QuadMjError) -> str:
    """``value`` (a str or os.PathLike) as a str path, else ``err`` naming ``key`` and the value: another
    type, bytes, or a NUL character (which no file name can hold; ``os`` would raise ValueError)."""
    p = os.fspath(value) if isinstance(value, (str, os.PathLike)) else None
    if not isinstance(p, str):
        raise err(f"{key}: expected {what}, got {value!r}")
    if "\0" in p:
        raise err(f"{key}: {p!r} contains a NUL character")
    return p


@dataclasses.dataclass
class Result:
    """One finished run.

    Attributes:
      config: the resolved Config.
      log: the documented arrays (``t`` (N,) s, ``pos`` (N, 3) m world, ... see docs/formats.md
        "Log fields"), plus ``status`` and ``controller`` strings.
      metrics: :func:`~quad_mj.analysis.metrics.compute_metrics` of the log (docs/formats.md, "Metrics").
      folder: where the run was saved (None until :meth:`save`).
    """

    config: Config
    log: dict[str, Any]
    metrics: dict[str, Any]
    folder: Path | None = None

    @property
    def status(self) -> str:
        """How the simulation ended: ``'completed'`` (it reached its configured duration, whether or
        not the vehicle tracked: see :attr:`verdict`) or ``'diverged at t=... s: <reason>'``."""
        return str(self.log.get("status", ""))

    @property
    def completed(self) -> bool:
        """True if the simulation reached its configured duration. A lost flight completes too: test
        :attr:`ok` for a flight that tracked."""
        return self.status == "completed"

    @property
    def verdict(self) -> str:
        """``'tracked'``, ``'lost'`` or ``'diverged'`` (:mod:`quad_mj.analysis.verdict`, thresholds: the config's
        ``verdict`` section)."""
        return str(self._verdict().level)

    @property
    def verdict_text(self) -> str:
        """The verdict in one line, e.g. ``'lost at t = 8.20 s: |e| > 0.5 m for 1 s; ...'`` (what
        ``quad-mj run`` prints as its status line)."""
        return self._verdict().text

    @property
    def ok(self) -> bool:
        """True if the flight tracked its reference (``verdict == 'tracked'``): what ``quad-mj run``
        exits 0 for."""
        return self.verdict == "tracked"

    def _verdict(self) -> Any:
        from quad_mj.analysis.verdict import Verdict, judge_log

        m = self.metrics
        if isinstance(m.get("verdict"), str) and isinstance(m.get("verdict_text"), str):
            return Verdict(m["verdict"], m.get("lost_at"), m["verdict_text"])
        return judge_log(self.log, self.config.verdict)  # metrics saved before verdicts existed

    def save(self, folder: str | os.PathLike[str], *, figures: bool = False, csv: bool = False) -> Path:
        """Write ``folder/`` log.npz, metrics.json, config.yaml (as ``quad-mj run --out``; ``figures``:
        also the single-run figures; ``csv``: also log.csv). The folder must be new or empty; files
        are written to a temporary sibling folder that is moved into place at the end.

        Raises:
          QuadMjError: the folder exists and is not empty, or no folder can be made there.
        """
        self.folder = _saved(_run_folder(folder, "run"), lambda tmp: self._write(tmp, figures, csv))
        return self.folder

    def _write(self, folder: Path, figures: bool, csv: bool = False) -> None:
        from quad_mj.studies.rows import write_run_files

        write_run_files(folder, self.config, self.log, self.metrics, csv=csv)
        if figures:
            from quad_mj.analysis.figures import single_run_figures

            md = self.config.events.mass_drop
            single_run_figures(self.log, folder, md.time if md.enabled else None)

    def to_dataframe(self) -> pd.DataFrame:
        """The per-sample log as a pandas DataFrame, one column per component (the columns of
        ``log.csv``: ``t``, ``pos_x`` ... ``mass``). Needs pandas.

        Raises:
          ImportError: pandas is not installed (the message says how to get it).
        """
        pd = _pandas()
        from quad_mj.analysis.results import log_table

        cols, table = log_table(self.log)
        return pd.DataFrame(table, columns=cols)


def _run_folder(out: str | os.PathLike[str] | RunFolder, tag: str) -> RunFolder:
    """``out`` as a claimed :class:`~quad_mj.analysis.results.RunFolder` (checked now, before any flight)."""
    from quad_mj.analysis.results import RunFolder

    if isinstance(out, RunFolder):
        return out
    return RunFolder(_path(out, "out", "a folder path (str or os.PathLike) or a RunFolder"), tag)


def _saved(folder: RunFolder, write: Callable[[Path], Any]) -> Path:
    """``write`` into the folder's staging area, then move it into place (removed if anything fails)."""
    try:
        write(folder.stage())
        return folder.commit()
    except BaseException:
        folder.abort()
        raise


@dataclasses.dataclass
class Comparison:
    """Several controllers on one scenario (``quad-mj compare``).

    Attributes:
      results: controller name -> :class:`Result`, in the order given.
      folder: where it was saved (None until :meth:`save`).
    """

    results: dict[str, Result]
    folder: Path | None = None
    figures: list[Path] = dataclasses.field(default_factory=list)
    """The figures written by :meth:`save`."""

    @property
    def metrics(self) -> dict[str, dict[str, Any]]:
        """controller name -> metrics."""
        return {n: r.metrics for n, r in self.results.items()}

    @property
    def completed(self) -> bool:
        """True if every run reached its duration (lost flights too: see :attr:`ok`)."""
        return all(r.completed for r in self.results.values())

    @property
    def ok(self) -> bool:
        """True if every controller tracked (``quad-mj compare`` exits 0 only then)."""
        return all(r.ok for r in self.results.values())

    def __getitem__(self, name: str) -> Result:
        return self.results[name]

    def table(self) -> str:
        """The metrics side by side as a Markdown table (as in report.md)."""
        from quad_mj.analysis.metrics import metrics_table

        return metrics_table(self.metrics)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per controller (index ``controller``), one column per metric (``verdict`` among them)
        plus ``status``.

        Raises:
          ImportError: pandas is not installed.
        """
        pd = _pandas()
        rows = [{"controller": n, "status": r.status, "verdict": r.verdict, **r.metrics}
                for n, r in self.results.items()]
        return pd.DataFrame(rows).set_index("controller")

    def save(self, folder: str | os.PathLike[str], *, command: str | None = None) -> Path:
        """Write ``folder/`` one run folder per controller, the comparison figures (the
        paper's Figures 5-10) and report.md (its ``Command:`` line shows ``command``;
        default: ``Comparison.save(...) (Python API)``).

        Raises:
          QuadMjError: the folder exists and is not empty, or no folder can be made there.
        """
        figs: list[Path] = []
        command = command if command is not None else "Comparison.save(...) (Python API)"
        self.folder = _saved(_run_folder(folder, "compare"), lambda tmp: figs.extend(self._write(tmp, command)))
        self.figures = [self.folder / p.name for p in figs]
        return self.folder

    def _write(self, folder: Path, command: str, csv: bool = False) -> list[Path]:
        from quad_mj.analysis.figures import comparison_figures
        from quad_mj.analysis.results import write_text

        for n, r in self.results.items():
            r._write(folder / n, False, csv)
        base = next(iter(self.results.values())).config
        md = base.events.mass_drop
        drop = md.drop_time
        label = f"mass −{100 * md.fraction:.0f} %" if drop is not None else None
        logs = {n: r.log for n, r in self.results.items()}
        figs = comparison_figures(logs, folder, drop, mass_drop_label=label)
        write_text(folder / "report.md", _report(base, self.metrics, logs, figs, command))
        return figs


def _report(cfg: Config, metrics: dict[str, Any], logs: dict[str, Any], figs: list[Path], cmd: str) -> str:
    from quad_mj.analysis.metrics import METRIC_DOCS, metrics_table

    lines = [
        "# quad-mj comparison",
        "",
        f"Command: `{cmd}`",
        "",
        f"Model `{cfg.model.path}`, trajectory `{cfg.trajectory.kind}`, {cfg.sim.duration:g} s at "
        f"{cfg.sim.physics_hz:g} Hz physics / {cfg.sim.control_hz:g} Hz control, disturbances "
        f"{'on x' + format(cfg.disturbance.scale, 'g') if cfg.disturbance.enabled else 'off'}, mass drop "
        + (f"{100 * cfg.events.mass_drop.fraction:g} % at {cfg.events.mass_drop.time:g} s"
           if cfg.events.mass_drop.enabled else "off") + ".",
        "",
        "Verdicts (thresholds: the config's `verdict` section):",
        "",
        *(f"- {n}: {m.get('verdict_text') or lg['status']}" for (n, lg), m in zip(logs.items(), metrics.values())),
        "",
        metrics_table(metrics),
        "",
        "## Figures",
        "",
    ]
    lines += [f"![{p.stem}]({p.name})" for p in figs]
    lines += ["", "## Metric definitions", ""]
    lines += [f"- `{k}` ({u}): {d}" for k, (u, d) in METRIC_DOCS.items()]
    return "\n".join(lines) + "\n"


@dataclasses.dataclass
class SweepResult:
    """The results table of a sweep: one row per run (the rows of ``results.csv``).

    Attributes:
      rows: one dict per run: ``run_id``, ``sample``, every varied key, ``status``
        (completed, diverged, error), ``message``, every metric, ``wall_time_s``.
      outcome: what this call did (runs, skipped, counts per status, wall time).
      folder: the sweep folder (None when run into a temporary folder).
    """

    rows: list[dict[str, Any]]
    outcome: SweepOutcome
    folder: Path | None

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def to_dataframe(self) -> pd.DataFrame:
        """The rows as a pandas DataFrame (columns in results.csv's order).

        Raises:
          ImportError: pandas is not installed.
        """
        pd = _pandas()
        return pd.DataFrame(self.rows)
