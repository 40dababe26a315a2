"""quad-mj: GFTSM-RBF finite-time quadrotor control (Ma, Han, Ding 2023) on MuJoCo.

From Python (docs/api.md)::

    import quad_mj
    res = quad_mj.run("paper", overrides={"sim.duration": 5})
    res.metrics["rmse_z"], res.status, res.to_dataframe()

The functions are imported on first use, so ``import quad_mj`` loads neither MuJoCo nor numba.
On Linux without a display it sets ``MUJOCO_GL`` (if unset) to a headless backend that works
here, EGL or OSMesa, so that rendering never needs one (``quad_mj._gl``).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from quad_mj import _moved
from quad_mj._gl import choose_headless_gl
from quad_mj.errors import ConfigError, DivergenceError, ModelError, QuadMjError

_moved.install()  # quad-mj 0.1's flat module paths still import (quad_mj._moved, CHANGELOG.md)
choose_headless_gl()  # before anything imports mujoco: EGL or OSMesa where there is no display (quad_mj._gl)

__version__: str  # read from the package metadata on first access

if TYPE_CHECKING:
    from quad_mj.analysis.metrics import compute_metrics
    from quad_mj.analysis.results import load_log
    from quad_mj.api import Comparison, Result, SweepResult, compare, load_run, make_config, run, sweep
    from quad_mj.config import Config, load_config

__all__ = [
    "Comparison",
    "Config",
    "ConfigError",
    "DivergenceError",
    "ModelError",
    "QuadMjError",
    "Result",
    "SweepResult",
    "__version__",
    "compare",
    "compute_metrics",
    "load_config",
    "load_log",
    "load_run",
    "make_config",
    "run",
    "sweep",
]

_LAZY = {
    **dict.fromkeys(("Comparison", "Result", "SweepResult", "compare", "load_run", "make_config", "run", "sweep"),
                    "quad_mj.api"),
    "Config": "quad_mj.config",
    "load_config": "quad_mj.config",
    "compute_metrics": "quad_mj.analysis.metrics",
    "load_log": "quad_mj.analysis.results",
}


def _version() -> str:
    """The installed distribution's version (defined once, in pyproject.toml)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quad-mj")
    except PackageNotFoundError:  # a source tree on sys.path without installed metadata
        return "0+unknown"


def __getattr__(name: str) -> Any:
    """Import the public functions (and read ``__version__``) on first use (PEP 562)."""
    if name == "__version__":
        globals()[name] = v = _version()
        return v
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'quad_mj' has no attribute '{name}'")
    value = getattr(import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
