"""Interrupting `lcil reproduce` (defect 1): Ctrl-C, SIGTERM or SIGKILL of the parent leaves no
lcil process alive within a few seconds, and the folders it trained in are free again."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lcil.files import FolderLock

SRC = str(Path(__file__).resolve().parents[2] / "src")
pytestmark = pytest.mark.slow


def session_processes(sid: int) -> list[int]:
    """Live (not zombie) processes of session `sid`."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm)": state, ppid, pgrp, session, ...
        if int(fields[3]) == sid and fields[0] != "Z":
            out.append(int(entry.name))
    return out


def wait_until(condition, timeout: float, step: float = 0.2) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return condition()


def start_reproduce(out: Path) -> subprocess.Popen:
    """`lcil reproduce --preset smoke --jobs 2` in a session of its own (so its processes are countable)."""
    return subprocess.Popen([sys.executable, "-m", "lcil", "reproduce", "--preset", "smoke", "--jobs", "2",
                             "--device", "cpu", "--out", str(out)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONPATH": SRC, "OMP_NUM_THREADS": "1"})


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts processes through /proc")
@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM", "Ctrl-C"])
def test_interrupting_reproduce_leaves_no_process(tmp_path, how):
    parent = start_reproduce(tmp_path)
    try:
        # the two training workers (and the resource tracker) are up and training
        assert wait_until(lambda: len(session_processes(parent.pid)) >= 3 and any(
            (tmp_path / "runs").glob("*/config.json")), 120), "the workers never started"
        time.sleep(1.0)
        if how == "Ctrl-C":
            os.killpg(parent.pid, signal.SIGINT)  # a terminal sends it to the whole foreground group
        else:
            os.kill(parent.pid, getattr(signal, how))
        parent.wait(timeout=30)
        assert wait_until(lambda: session_processes(parent.pid) == [], 10), \
            f"still alive 10 s after {how}: {session_processes(parent.pid)}"
    finally:
        for pid in session_processes(parent.pid):
            os.kill(pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
    for run in (tmp_path / "runs").iterdir():
        with FolderLock(run):  # the next run can take every folder at once
            pass
