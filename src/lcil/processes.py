"""Worker processes that die with their parent, however it dies (Ctrl-C, SIGTERM, SIGKILL).

On Linux the kernel sends the worker SIGKILL when its parent dies (`prctl(PR_SET_PDEATHSIG)`),
and everywhere a watchdog thread sees `os.getppid()` change within `WATCHDOG_SECONDS`.

This module is deliberately light (standard library only): a spawn worker unpickles its
initialiser before anything else, so the death signal is armed before the worker spends
seconds importing torch and the rest of lcil for its first job.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

WATCHDOG_SECONDS = 0.5
"""How often a worker checks that its parent is alive."""
_PR_SET_PDEATHSIG = 1


def exit_with_parent(parent: int) -> None:
    """Worker initialiser: die with the parent process `parent` (see the module docstring)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watchdog below still works
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_SECONDS)
        os._exit(1)  # no cleanup: the run's files are written atomically and its lock dies with us

    threading.Thread(target=watch, name="lcil-parent-watchdog", daemon=True).start()
