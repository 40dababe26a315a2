"""The runners' arenas (quad_mj.sim.arena): an arena nothing holds any longer serves the next runner,
cleared; one that anything still holds (its runner, a lane, a log's view) is never handed out."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from quad_mj.sim import arena


def _address(a: np.ndarray) -> int:
    return int(a.__array_interface__["data"][0])


@pytest.fixture(autouse=True)
def _empty_pool(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(arena, "_KEPT", [])
    gc.disable()  # (reference counts alone must free an arena: no collector run between the steps)
    yield
    gc.enable()


def test_an_arena_no_one_holds_comes_back_cleared() -> None:
    a = arena.zeros(1000)
    where = _address(a)
    a[:] = np.arange(1000.0)
    del a
    b = arena.zeros(800)
    assert _address(b) == where  # the same memory ...
    assert b.shape == (800,) and b.dtype == np.float64 and not np.any(b)  # ... cleared, as np.zeros
    assert not np.signbit(b).any()  # (+0.0, not -0.0)


def test_an_arena_anything_still_views_is_never_handed_out() -> None:
    a = arena.zeros(1000)
    rows = a[100:200].reshape(10, 10)  # a lane's log rows, a log made with copy=False
    rows[:] = 7.0
    where = _address(a)
    del a
    b = arena.zeros(1000)
    assert _address(b) != where and not np.any(b)
    assert np.all(rows == 7.0)  # the view's numbers untouched
    del rows
    b[:] = 1.0
    del b
    assert not np.any(arena.zeros(1000))


def test_a_longer_arena_serves_a_shorter_one_but_not_the_reverse() -> None:
    a = arena.zeros(500)
    where = _address(a)
    del a
    big = arena.zeros(600)  # too long for the kept 500: a new one
    assert _address(big) != where
    del big
    assert _address(arena.zeros(400)) == where  # (the first kept one long enough)


def test_at_most_keep_arrays_of_at_most_max_bytes_are_kept() -> None:
    held = [arena.zeros(100) for _ in range(arena.KEEP + 2)]  # all in use: no room for the last two
    assert len(arena._KEPT) == arena.KEEP
    assert arena.kept() == arena.KEEP * 100 * 8
    del held
    huge = arena.zeros(arena.MAX_BYTES // 8 + 1)
    assert all(k is not huge for k in arena._KEPT)  # freed with its runner, as any array
    assert arena.kept() == arena.KEEP * 100 * 8
