"""quad-mj's pytest plugin (entry point ``pytest11``: loaded whenever quad-mj is installed).

Fixtures:
- ``quad_mj_fly(config=None, **kwargs)``: :func:`quad_mj.run`, cached within the test session
  for identical arguments (several tests asserting on one flight fly it once);
- ``quad_mj_sweep(spec, **kwargs)``: :func:`quad_mj.sweep` into a fresh temporary folder, cached
  the same way.

The assertions are in :mod:`quad_mj.testing`; their module is registered for pytest's assertion
rewriting. Loading the plugin imports nothing heavy (numpy, MuJoCo and numba load with the
first flight).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pytest

pytest.register_assert_rewrite("quad_mj.testing")


def _key(args: tuple[Any, ...], kwargs: dict[str, Any]) -> str:
    def plain(v: Any) -> Any:
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v if isinstance(v, (str, int, float, bool, type(None))) else repr(v)

    return json.dumps([plain(list(args)), plain(kwargs)], sort_keys=True)


@pytest.fixture(scope="session")
def _quad_mj_cache() -> dict[str, Any]:
    return {}


@pytest.fixture
def quad_mj_fly(_quad_mj_cache: dict[str, Any]) -> Callable[..., Any]:
    """Fly a config (:func:`quad_mj.run`'s arguments), once per session for the same arguments."""

    def fly(config: Any = None, **kwargs: Any) -> Any:
        import quad_mj

        if "out" in kwargs:  # a saved run is the caller's folder: never shared
            return quad_mj.run(config, **kwargs)
        key = "run:" + _key((config,), kwargs)
        if key not in _quad_mj_cache:
            _quad_mj_cache[key] = quad_mj.run(config, **kwargs)
        return _quad_mj_cache[key]

    return fly


@pytest.fixture
def quad_mj_sweep(_quad_mj_cache: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Any]:
    """Run a sweep (:func:`quad_mj.sweep`'s arguments but ``out``) into a temporary folder, once per session."""

    def sweep(spec: Any, **kwargs: Any) -> Any:
        import quad_mj

        key = "sweep:" + _key((spec,), kwargs)
        if key not in _quad_mj_cache:
            _quad_mj_cache[key] = quad_mj.sweep(spec, tmp_path_factory.mktemp("quad_mj_sweep"), **kwargs)
        return _quad_mj_cache[key]

    return sweep
