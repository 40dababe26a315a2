"""Tie the helper processes of a local process pool to the process that started them.

Imported first in the forkserver (as a preload module, see
:class:`quad_mj.studies.executors.LocalExecutor`): if ``QUAD_MJ_LIFELINE`` holds the pid of this
process's parent, the kernel is asked to SIGKILL this process when that parent dies
(``prctl(PR_SET_PDEATHSIG)``, Linux), so a SIGKILLed sweep leaves no forkserver behind. The
pool's workers watch the sweep's process themselves (:func:`watch_parent`). Imported anywhere
else the module does nothing.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import threading

__all__ = ["ENV", "die_with_parent", "pid_alive", "watch_parent"]

ENV = "QUAD_MJ_LIFELINE"
_PR_SET_PDEATHSIG = 1


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (one we may not signal counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent (thread) exits; False where unsupported."""
    import ctypes

    try:  # libc's symbols from the process's own (ctypes.util.find_library runs ldconfig: 20-40 ms)
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(pid: int, poll_s: float = 1.0) -> None:
    """End this process (``os._exit(1)``) as soon as process ``pid`` exits: a daemon thread
    waits on a pidfd (Linux >= 5.3), else polls every ``poll_s`` seconds."""

    def wait_pidfd(fd: int) -> None:
        with contextlib.suppress(OSError, ValueError):
            select.select([fd], [], [])
        os._exit(1)

    def poll() -> None:
        while pid_alive(pid):
            threading.Event().wait(poll_s)
        os._exit(1)

    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        if not pid_alive(pid):
            os._exit(1)
        threading.Thread(target=poll, name="quad-mj-lifeline", daemon=True).start()
        return
    threading.Thread(target=wait_pidfd, args=(fd,), name="quad-mj-lifeline", daemon=True).start()


if os.environ.get(ENV) == str(os.getppid()) and die_with_parent() and os.getppid() != int(os.environ[ENV]):
    os._exit(1)  # the parent died between the check and prctl
