"""What the commands share: the progress bar, the CI gate's options and its judging, the command
line as typed (for report.md and the CI reports). Imported by :mod:`.cli` and :mod:`.sweep_cli`."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from typing import Any

ALLOW_LOST_HELP = ("exit 0 even when a flight was lost or diverged (default: exit 1; the verdict is printed and "
                   "saved either way)")


class Progress:
    """A one-line progress bar on a terminal, shown only for work that takes over a second."""

    def __init__(self, label: str, enabled: bool | None = None) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.shown = False
        self.first: tuple[float, float] | None = None

    def __call__(self, frac: float) -> None:
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        if el < 1.0 and not self.shown:
            return
        self.shown = True
        n = int(30 * frac)
        # the rate since the first report: the first chunk also loaded (or compiled) the step
        if self.first is None:
            self.first = (el, frac)
        t1, f1 = self.first
        eta = f"eta {(el - t1) / (frac - f1) * (1 - frac):4.1f}s" if frac > f1 else "eta  ..."
        sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}%  {eta}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


def add_gate_args(sp: argparse.ArgumentParser, sweep: bool = False) -> None:
    """The CI gate's options (docs/ci.md) on ``run``, ``compare`` and ``sweep``."""
    g = sp.add_argument_group("CI gate (docs/ci.md: exit 1 when a check fails or a metric regresses)")
    g.add_argument("--check", action="append", metavar="EXPR",
                   help="METRIC OP NUMBER [UNIT], e.g. 'rmse_z < 2 cm' (repeatable; with the config's checks:"
                        + (" and the sweep's, which may be aggregates: 'max rmse_z < 5 cm', '95%% z_recovery_time"
                           " <= 2 s')" if sweep else ")"))
    g.add_argument("--baseline", metavar="PATH",
                   help="compare the metrics with a stored run, compare or sweep folder (or its results.csv)")
    g.add_argument("--tol", action="append", metavar="METRIC=TOL",
                   help="baseline tolerance: 'rmse_z=5%%' relative, 'rmse_z=1mm' absolute, '*=...' every metric "
                        "(default rel 1e-6, abs 1e-9)")
    if sweep:
        g.add_argument("--baseline-test", choices=("paired", "mannwhitney"), default="paired",
                       help="paired: row by row (default); mannwhitney: the distributions, for unpaired draws")
    g.add_argument("--junit", metavar="FILE", help="write a JUnit XML report (one test case per flight and check)")
    g.add_argument("--summary", metavar="FILE",
                   help="append a markdown job summary (default: the file $GITHUB_STEP_SUMMARY names, if set)")


def gate_spec(args: argparse.Namespace, spec_checks: Any = (), aggregates: bool = False) -> Any:
    """The command's gate, parsed and validated before anything flies (:func:`quad_mj.checks.gate.prepare`)."""
    from quad_mj.checks.gate import prepare

    return prepare(cli_checks=args.check, spec_checks=spec_checks, aggregates=aggregates, baseline=args.baseline,
                   tolerances=args.tol, test=getattr(args, "baseline_test", "paired"), junit=args.junit,
                   summary=args.summary)


def finish_gate(args: argparse.Namespace, gs: Any, flights: list[Any], out: Any, *, rows: Any = None,
                figures: Any = (), single: bool = False) -> bool:
    """Judge what flew (verdicts, checks, baseline), write the reports, print one line per failure;
    True when everything passed."""
    from quad_mj.checks.gate import judge, write_reports

    cmd = command_line(args)
    g = judge(gs, cmd, flights, rows=rows, figures=figures, single=single)
    for line in write_reports(gs, g, out):
        print(line)
    return g.ok


def command_line(args: argparse.Namespace) -> str:
    """The command as typed (main's argv), for report.md and the CI reports."""
    return "quad-mj " + shlex.join(getattr(args, "argv", None) or [args.cmd])
