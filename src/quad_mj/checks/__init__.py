"""Checks, baselines and CI reports: what makes a quad-mj command fail a CI job.

- :mod:`~quad_mj.checks.spec`: ``rmse_z < 2 cm``, parsed and validated up front;
- :mod:`~quad_mj.checks.evaluate`: checks on a run's metrics or a sweep's rows;
- :mod:`~quad_mj.checks.baseline`: metrics against a stored run, compare or sweep, with tolerances;
- :mod:`~quad_mj.checks.report`: JUnit XML and the markdown job summary.

Exit codes of the commands that take them (``docs/ci.md``): 0 all good; 1 a check failed, a
flight was lost or diverged, or a metric regressed against the baseline; 2 bad input.
"""

from quad_mj.checks.baseline import BaselineReport, Tolerance, compare_rows, load_baseline, parse_tolerances
from quad_mj.checks.evaluate import Outcome, check_metrics, check_rows, validate_columns
from quad_mj.checks.report import Case, Gate
from quad_mj.checks.spec import Check, parse_check, parse_checks

__all__ = ["Check", "parse_check", "parse_checks", "Outcome", "check_metrics", "check_rows", "validate_columns",
           "BaselineReport", "Tolerance", "compare_rows", "load_baseline", "parse_tolerances", "Case", "Gate"]
