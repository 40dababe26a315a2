"""The compiled ticks of quad-mj's own controllers, by kind number (the runner's dispatch).

Every compiled controller tick has the signature ``tick(st, so, ref, ro, ws, wo)``: the
state at st[so:so+20] (:data:`quad_mj.types.STATE`), the reference at ref[ro:ro+12]
(:data:`quad_mj.types.REF`), the controller's own workspace at ws[wo:]; it writes the
controller's ``out`` field (:data:`quad_mj.sim.kernels.OUT`) and allocates nothing.
:func:`controller_tick` runs kind ``k`` of :data:`BUILTIN`; the runner's generated step
(:mod:`quad_mj.sim.stepgen`) extends it with user kernels numbered from ``len(BUILTIN)``.
"""

from __future__ import annotations

import numpy as np

from quad_mj.controllers.cascade import cascade_tick
from quad_mj.controllers.pid import pid_step
from quad_mj.controllers.se3 import se3_step
from quad_mj.jit import njit

__all__ = ["BUILTIN", "builtin_tick", "controller_tick"]

BUILTIN = (cascade_tick, pid_step, se3_step)
"""quad-mj's compiled ticks; a controller's kind is its tick's index here."""


@njit(inline=True)
def builtin_tick(kind: int, st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int) -> None:
    """Run built-in tick number ``kind`` (see :data:`BUILTIN`)."""
    if kind == 0:
        cascade_tick(st, so, ref, ro, ws, wo)
    elif kind == 1:
        pid_step(st, so, ref, ro, ws, wo)
    elif kind == 2:
        se3_step(st, so, ref, ro, ws, wo)


@njit
def controller_tick(kind: int, st: np.ndarray, so: int, ref: np.ndarray, ro: int, ws: np.ndarray, wo: int) -> None:
    """The dispatch of the runner's step when every controller is quad-mj's."""
    builtin_tick(kind, st, so, ref, ro, ws, wo)
