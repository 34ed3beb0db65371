"""Processes that die with their parent, however it dies (Ctrl-C, SIGTERM, SIGKILL), and an
interrupt that reaches this one.

- `exit_with_parent`, a worker's initialiser: on Linux the kernel sends the worker SIGKILL
  when its parent dies (`prctl(PR_SET_PDEATHSIG)`), and everywhere a watchdog thread sees
  `os.getppid()` change within `WATCHDOG_SECONDS`;
- `stop_processes`: terminate processes, all of them waited for within one grace period;
- `Reaper`: a watchdog process that kills a tree of processes this one started (a local Ray
  cluster, whose agents outlive a killed parent) when this process dies without saying so;
- `restore_interrupt`: Ctrl-C raises `KeyboardInterrupt` even where this process inherited
  SIGINT ignored (a job started with `cmd &` by a script, a CI runner).

This module is deliberately light (standard library only): a spawn worker unpickles its
initialiser before anything else, so the death signal is armed before the worker spends
seconds importing torch and the rest of lcil for its first job; and the reaper runs this
file as a script, with no lcil to import.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Protocol

WATCHDOG_SECONDS = 0.5
"""How often a worker checks that its parent is alive (and the reaper looks at its tree)."""
STOP_GRACE_SECONDS = 5.0
"""How long terminated processes have, all together, before they are killed."""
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


def restore_interrupt() -> None:
    """SIGINT raises `KeyboardInterrupt` again. A process started in the background by a
    non-interactive shell inherits SIGINT ignored, and Python then installs no handler: a
    Ctrl-C (or `kill -INT`) would be lost and the command run on to its end."""
    if threading.current_thread() is threading.main_thread():  # only the main thread may set handlers
        signal.signal(signal.SIGINT, signal.default_int_handler)


class Stoppable(Protocol):
    """What `stop_processes` needs of a process (`multiprocessing.Process`)."""

    def is_alive(self) -> bool: ...
    def terminate(self) -> None: ...
    def kill(self) -> None: ...
    def join(self, timeout: float | None = None) -> None: ...


def stop_processes(procs: Sequence[Stoppable], grace: float = STOP_GRACE_SECONDS) -> None:
    """Terminate every process of `procs`; those still alive `grace` seconds later (one
    deadline for all of them, not one per process) are killed."""
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        p.join(timeout=max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.kill()
            p.join(timeout=1.0)


def children(pid: int) -> list[int]:
    """The live processes whose parent is `pid` (Linux: through /proc; elsewhere none)."""
    return [p for p, (parent, _) in _process_table().items() if parent == pid]


def _process_table() -> dict[int, tuple[int, str]]:
    """{pid: (parent pid, start time)} of every live process (/proc; empty where there is none)."""
    table = {}
    proc = Path("/proc")
    if not proc.is_dir():
        return {}
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm)": state, ppid, ...
        if fields[0] != "Z":
            table[int(entry.name)] = (int(fields[1]), fields[19])  # ppid, starttime
    return table


class Reaper:
    """A watchdog process that kills the process trees rooted at `roots` (and everything they
    start) when this process dies (SIGKILL, `os._exit`, a crash) or calls `reap()`.

    It follows the trees while this process lives, since a killed parent's orphans are
    adopted by init and can no longer be told from any other process. It runs in a process
    group of its own and ignores SIGINT and SIGTERM, so that a Ctrl-C sent to this process's
    group does not stop it before it has reaped.
    Linux only (it reads /proc); elsewhere `start` returns None."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self.proc = proc

    @classmethod
    def start(cls, roots: Iterable[int]) -> Reaper | None:
        if not sys.platform.startswith("linux"):
            return None
        proc = subprocess.Popen(
            # -I: the standard library only, never a module of this folder under a standard name
            [sys.executable, "-I", os.path.abspath(__file__), str(os.getpid()), *map(str, roots)],
            stdin=subprocess.PIPE,  # its end closes when this process dies, however it dies
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            process_group=0,  # a Ctrl-C sent to this process's group does not reach it
        )
        return cls(proc)

    def reap(self, timeout: float = 10.0) -> None:
        """Kill what is left of the trees now, and wait for the reaper to end."""
        with contextlib.suppress(OSError):  # BrokenPipe: it ended already
            assert self.proc.stdin is not None
            self.proc.stdin.write(b"reap\n")
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _reap_when_parent_dies(parent: int, roots: list[int]) -> None:
    """The reaper's loop (see `Reaper`)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    seen: dict[int, str] = {}  # pid → start time (so that a reused pid is never killed)
    table = _process_table()
    for pid in roots:
        if pid in table:
            seen[pid] = table[pid][1]
    while True:
        seen = _grow(seen, _process_table())
        if os.getppid() != parent:
            break
        ready, _, _ = select.select([sys.stdin.fileno()], [], [], WATCHDOG_SECONDS)
        if ready and os.read(sys.stdin.fileno(), 64) in (b"", b"reap\n"):
            parent = -1  # it died (its end of the pipe closed) or asked: one last look, then reap
    _kill_trees(seen)


def _grow(seen: dict[int, str], table: dict[int, tuple[int, str]]) -> dict[int, str]:
    """`seen` without the processes that ended, with every live descendant of the rest."""
    seen = {pid: start for pid, start in seen.items() if table.get(pid, (0, ""))[1] == start}
    grown = True
    while grown:  # the trees' new processes, down to the leaves
        new = {p: s for p, (pp, s) in table.items() if pp in seen and p not in seen and p != os.getpid()}
        seen.update(new)
        grown = bool(new)
    return seen


def _signal(pids: Iterable[int], sig: signal.Signals) -> None:
    for pid in pids:
        with contextlib.suppress(OSError):  # it ended in between
            os.kill(pid, sig)


def _kill_trees(seen: dict[int, str]) -> None:
    """Stop every process of the trees, then kill them all.

    Killing a tree that is still starting processes (a raylet spawning workers) loses the race:
    a child started between the last look and its parent's death is adopted by init and lives
    on. A stopped process starts nothing, and its children keep it as their parent, so the
    trees are frozen first, looked at again until the look finds nothing new, and only then
    killed."""
    stopped: set[int] = set()
    while True:
        seen = _grow(seen, _process_table())
        new = set(seen) - stopped
        if not new:
            break
        _signal(new, signal.SIGSTOP)
        stopped |= new
    _signal(seen, signal.SIGKILL)


if __name__ == "__main__":
    _reap_when_parent_dies(int(sys.argv[1]), [int(a) for a in sys.argv[2:]])
