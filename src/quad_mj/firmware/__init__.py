"""The Crazyflie firmware's own controllers in quad-mj's loop (docs/firmware.md).

Bitcraze's firmware (GPL-3.0) is never shipped with quad-mj: :mod:`quad_mj.firmware.build`
builds its SWIG Python bindings (``cffirmware``) from a firmware tree the user has, into
quad-mj's cache, and :mod:`quad_mj.firmware.bindings` loads them (one private copy of the
library per controller instance, since the firmware keeps controller state in C statics).
The controllers themselves are ``quad_mj.controllers.crazyflie`` (``cf_pid``,
``cf_mellinger``, ``cf_brescianini``, ``cf_lee``).
"""

from typing import Any

__all__ = ["BuildResult", "build_bindings", "find_source"]


def __getattr__(name: str) -> Any:
    """``quad_mj.firmware.build``'s names, imported when first asked for: the command line imports
    this package for its ``firmware`` command's arguments, and the build's imports (``importlib.metadata``,
    ``tempfile``, ``subprocess``) were 40-60 ms of every ``quad-mj`` start."""
    if name in __all__:
        from quad_mj.firmware import build

        return getattr(build, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
