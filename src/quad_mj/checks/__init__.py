"""Checks, baselines and CI reports: what makes a quad-mj command fail a CI job.

- :mod:`~quad_mj.checks.spec`: ``rmse_z < 2 cm``, parsed and validated up front;
- :mod:`~quad_mj.checks.evaluate`: checks on a run's metrics or a sweep's rows;
- :mod:`~quad_mj.checks.baseline`: metrics against a stored run, compare or sweep, with tolerances;
- :mod:`~quad_mj.checks.report`: JUnit XML and the markdown job summary.

Exit codes of the commands that take them (``docs/ci.md``): 0 all good; 1 a check failed, a
flight was lost or diverged, or a metric regressed against the baseline; 2 bad input.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quad_mj.checks.baseline import BaselineReport, Tolerance, compare_rows, load_baseline, parse_tolerances
    from quad_mj.checks.evaluate import Outcome, check_metrics, check_rows, validate_columns
    from quad_mj.checks.report import Case, Gate
    from quad_mj.checks.spec import Check, parse_check, parse_checks

_WHERE = {
    "baseline": ("BaselineReport", "Tolerance", "compare_rows", "load_baseline", "parse_tolerances"),
    "evaluate": ("Outcome", "check_metrics", "check_rows", "validate_columns"),
    "report": ("Case", "Gate"),
    "spec": ("Check", "parse_check", "parse_checks"),
}
_MODULE = {name: mod for mod, names in _WHERE.items() for name in names}


def __getattr__(name: str) -> Any:
    """A name of the package, from its module when first asked for: every config is validated with
    :func:`parse_checks`, and the reports' imports (``xml.etree``, the baselines) were 25-30 ms of a
    run that has no checks."""
    mod = _MODULE.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


__all__ = ["Check", "parse_check", "parse_checks", "Outcome", "check_metrics", "check_rows", "validate_columns",
           "BaselineReport", "Tolerance", "compare_rows", "load_baseline", "parse_tolerances", "Case", "Gate"]
