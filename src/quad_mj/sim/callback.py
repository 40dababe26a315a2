"""MuJoCo's control callback and warning handler, process-global: the one place quad-mj installs
them (a Python callback for one runner, or a native one shared by every thread stepping a native
runner), restoring the previous ones on exit."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator
from typing import Any

import mujoco

from quad_mj.errors import QuadMjError


def _drop_warning(msg: str) -> None:
    """The warning handler when no run listens: MuJoCo's text is dropped (not printed and not
    appended to ./MUJOCO_LOG.TXT); the runs that step see their own warnings."""


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None] | None,
                     warning: Callable[[str], None] | None = None) -> Iterator[None]:
    """Install ``fn`` as MuJoCo's global control callback and ``warning`` as its warning
    handler (``mju_user_warning``: MuJoCo then neither prints nor writes MUJOCO_LOG.TXT);
    restore the previous ones on exit, also when an exception escapes."""
    if _SHARED.users:
        raise QuadMjError("a Python control callback cannot be installed while native runners step in other "
                          "threads (MuJoCo has one control callback)")
    prev = mujoco.get_mjcb_control()
    prev_w = mujoco.get_mju_user_warning()
    mujoco.set_mjcb_control(fn)
    mujoco.set_mju_user_warning(warning or _drop_warning)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(prev)
        mujoco.set_mju_user_warning(prev_w)


class _SharedNative:
    """The native callback installed once for every thread that steps a native runner.

    MuJoCo's control callback and warning handler are process-global. Runners stepping in
    several threads at once all use the same native callback (it finds each MjData's arrays
    in its registry), so it is installed when the first enters and restored when the last
    leaves; MuJoCo warnings are routed to the runner of the thread that raised them (MuJoCo
    calls the handler in the thread that steps). Runners of *different* compiled steps (a group
    of the GFTSM controllers and one of PID and SE(3): each has its own step) take turns, one
    stretch at a time: a thread whose step is not the installed one waits until the last user
    of that one leaves, and while it waits no new thread joins the installed one."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.turn = threading.Condition(self.lock)
        self.waiting = 0  # threads waiting to install a different step
        self.users = 0
        self.pointer: Any = None
        self.prev: Any = None
        self.prev_w: Any = None
        self.routes: dict[int, Callable[[str], None]] = {}

    def route(self, msg: str) -> None:
        fn = self.routes.get(threading.get_ident())
        if fn is not None:
            fn(msg)

    @contextlib.contextmanager
    def installed(self, pointer: Any, warning: Callable[[str], None]) -> Iterator[None]:
        tid = threading.get_ident()
        with self.lock:
            if self.users and (pointer is not self.pointer or self.waiting):
                self.waiting += 1  # another step is installed (or waited for): our turn comes when it leaves
                try:
                    self.turn.wait_for(lambda: self.users == 0)
                finally:
                    self.waiting -= 1
            if self.users == 0:
                self.prev, self.prev_w = mujoco.get_mjcb_control(), mujoco.get_mju_user_warning()
                mujoco.set_mjcb_control(pointer)
                mujoco.set_mju_user_warning(self.route)
                self.pointer = pointer
            self.users += 1
            self.routes[tid] = warning
        try:
            yield
        finally:
            with self.lock:
                self.routes.pop(tid, None)
                self.users -= 1
                if self.users == 0:
                    mujoco.set_mjcb_control(self.prev)
                    mujoco.set_mju_user_warning(self.prev_w)
                    self.pointer = self.prev = self.prev_w = None
                    self.turn.notify_all()


_SHARED = _SharedNative()

