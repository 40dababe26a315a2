"""Named workspaces: one declaration gives the offsets, the NumPy views and the named index the
compiled kernels use (``PL.mass``, ``LN.qpos_adr``; dm_control's ``index`` is the model)."""

from __future__ import annotations

import numpy as np
import pytest

from quad_mj.jit import njit
from quad_mj.sim import kernels as K
from quad_mj.workspace import Field, Workspace

WS = Workspace("demo_ws", [Field("a", (3,)), Field("b", (1,)), Field("c", ("n",)), Field("d", (2,))])


def test_the_index_names_every_fixed_offset():
    ix = WS.index()
    assert ix._fields == ("a", "b", "c")  # d follows a sized field: its offset depends on n
    assert (ix.a, ix.b, ix.c) == WS.offsets("a", "b", "c") == (0, 3, 4)
    assert type(ix).__name__ == "DemoWsIndex"


@pytest.mark.parametrize("ws", [K.PLANT, K.LANE, K.CLOCK, K.OUT], ids=lambda w: w.name)
def test_the_kernels_views_are_their_workspaces_offsets_by_name(ws):
    view = {"plant": K.PL, "lane": K.LN, "clock": K.CK, "out": K.OU}[ws.name]
    for name in view._fields:
        assert getattr(view, name) == ws.offset(name), name


_IX = WS.index()


@njit
def _by_view(w: np.ndarray, o: int) -> float:
    return w[o + _IX.a] + 10.0 * w[o + _IX.b] + 100.0 * w[o + _IX.c]


def test_a_compiled_kernel_reads_a_view_as_constants():
    w = np.arange(10.0)
    assert _by_view(w, 2) == w[2] + 10.0 * w[5] + 100.0 * w[6]


def test_a_workspace_lays_out_each_set_of_sizes_once() -> None:
    """A runner lays out the same workspaces for every lane: the layout is made once per sizes, and
    its views are of the array given each time."""
    from quad_mj.workspace import Field, Workspace

    ws = Workspace("w", [Field("a", (2,)), Field("b", ("nu",)), Field("c", (2, "nu"))])
    lay = ws.layout(nu=3)
    assert ws.layout(nu=3) is lay and ws.layout(nu=4) is not lay and (lay.size, ws.layout(nu=4).size) == (11, 14)
    x, y = np.arange(11.0), np.zeros(12)
    v, w = lay.views(x), lay.views(y, 1)
    assert v.c.shape == (2, 3) and v.c[1, 2] == 10.0 and np.shares_memory(v.b, x)
    w.b[:] = 7.0
    assert y.tolist() == [0, 0, 0, 7, 7, 7, 0, 0, 0, 0, 0, 0]
