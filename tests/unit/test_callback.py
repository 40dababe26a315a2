"""MuJoCo's one control callback, shared by threads that step native runners (quad_mj.sim.callback)."""

from __future__ import annotations

import threading

import mujoco

from quad_mj.sim.callback import _SharedNative


def _a(m, d):  # noqa: ANN001, ANN202  (two distinct callbacks stand for two compiled steps)
    pass


def _b(m, d):  # noqa: ANN001, ANN202
    pass


def test_runners_of_two_different_steps_take_turns_and_the_callback_is_restored():
    shared = _SharedNative()
    a_in, a_out, seen = threading.Event(), threading.Event(), {}

    def runner_a() -> None:
        with shared.installed(_a, print):
            a_in.set()
            a_out.wait(30)
            seen["a"] = mujoco.get_mjcb_control()

    def runner_b() -> None:
        with shared.installed(_b, print):
            seen["b"] = mujoco.get_mjcb_control()
            seen["b_while_a_done"] = a_out.is_set()

    ta = threading.Thread(target=runner_a)
    ta.start()
    assert a_in.wait(30)
    tb = threading.Thread(target=runner_b)
    tb.start()
    tb.join(0.5)
    assert tb.is_alive() and "b" not in seen  # b waits: a's step is installed
    a_out.set()
    ta.join(30)
    tb.join(30)
    assert seen["a"] is _a and seen["b"] is _b and seen["b_while_a_done"]
    assert mujoco.get_mjcb_control() is None and shared.users == 0  # the previous callback is back


def test_runners_of_one_step_share_it():
    shared = _SharedNative()
    inside, release = threading.Barrier(2, timeout=30), threading.Event()

    def runner() -> None:
        with shared.installed(_a, print):
            inside.wait()  # both are inside at once
            release.wait(30)

    ts = [threading.Thread(target=runner) for _ in range(2)]
    for t in ts:
        t.start()
    for _ in range(300):
        if shared.users == 2:
            break
        threading.Event().wait(0.01)
    assert shared.users == 2 and mujoco.get_mjcb_control() is _a
    release.set()
    for t in ts:
        t.join(30)
    assert mujoco.get_mjcb_control() is None
