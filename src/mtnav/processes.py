"""Worker processes that end with the process that started them.

A pool worker or a Hogwild trainer waits on queues and events that its parent feeds; when the parent is killed
(kill -9, OOM killer) nobody sets them and the worker would run, or wait, forever. ``die_with_parent`` makes it
exit instead: on Linux the kernel sends it SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``), and
everywhere a daemon thread checks every second that the parent is still there.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
POLL_S = 1.0


def _set_pdeathsig() -> bool:
    """Ask Linux to SIGKILL this process when its parent thread exits; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # the pid exists (owned by another user)
        return True
    return True


def die_with_parent(owner: int | None = None) -> None:
    """Make this process exit when its parent dies, or when ``owner`` (the pid of the process that asked for it,
    when a fork server stands between them) does.

    Call it first thing in a worker, started from its parent's main thread (Linux ties the signal to the thread
    that forked). The watchdog thread is the portable fallback and also covers a pool whose workers are children
    of a fork server rather than of the process that owns the pool.
    """
    parent = os.getppid()
    _set_pdeathsig()
    owner = owner if owner is not None and owner != os.getpid() else None
    if owner is not None and not _alive(owner):  # it died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(POLL_S)
            if os.getppid() != parent or (owner is not None and not _alive(owner)):
                os._exit(1)  # no cleanup to run: the parent that would read our results is gone

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


__all__ = ["die_with_parent"]
