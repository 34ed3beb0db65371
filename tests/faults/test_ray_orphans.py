"""Interrupting `lcil reproduce --executor ray`: Ctrl-C, SIGTERM or SIGKILL of the parent
leaves no process of the local Ray cluster it started (its raylet's agents included), and
the folders it trained in are free again."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_orphans import SRC, interrupt_reproduce_and_count_what_is_left, session_processes, wait_until

from lcil.processes import Reaper

#: A parent that starts a tree (a child with a child of its own, as a raylet and its agents),
#: hands it to a `Reaper`, prints the tree's pids once both are up, then (argument "reap")
#: asks the reaper to kill it, and sleeps.
_PARENT_OF_A_TREE = """
import subprocess, sys, time
from lcil.processes import Reaper, children
sleeper = [sys.executable, "-c", "import time; time.sleep(600)"]
parent_of_sleeper = f"import subprocess, time; subprocess.Popen({sleeper!r}); time.sleep(600)"
child = subprocess.Popen([sys.executable, "-c", parent_of_sleeper])
while not children(child.pid):
    time.sleep(0.05)
reaper = Reaper.start([child.pid])
print(child.pid, *children(child.pid), flush=True)
if sys.argv[1] == "reap":
    reaper.reap()
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts processes through /proc")
@pytest.mark.parametrize("how", ["SIGKILL of the parent", "reap"])
def test_the_reaper_kills_the_tree_it_was_given(how):
    parent = subprocess.Popen(
        [sys.executable, "-c", _PARENT_OF_A_TREE, how.split()[0]],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    tree = []
    try:
        tree = [int(p) for p in parent.stdout.readline().split()]
        assert len(tree) == 2, tree
        if how == "SIGKILL of the parent":
            os.kill(parent.pid, signal.SIGKILL)
        assert wait_until(lambda: not any(_alive(p) for p in tree), 10), f"alive after {how}: {tree}"
    finally:
        for pid in [*tree, parent.pid]:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        parent.wait()


#: A tree that keeps starting processes while it is reaped, as a raylet spawning workers: a
#: child that forks a sleeping grandchild every millisecond.
_FORKER = """
import os, time
for _ in range(5000):
    if os.fork() == 0:
        time.sleep(600)
        os._exit(0)
    time.sleep(0.001)
time.sleep(600)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts processes through /proc")
def test_the_reaper_kills_a_tree_that_keeps_starting_processes():
    tag = f"lcil-reaper-test-{os.getpid()}"
    root = subprocess.Popen([sys.executable, "-c", _FORKER, tag], env={**os.environ, "PYTHONPATH": SRC})

    def tagged() -> list[int]:
        return [p for p in session_processes(os.getsid(0)) if tag.encode() in _cmdline(p)]

    try:
        assert wait_until(lambda: len(tagged()) > 50, 30), "the tree never grew"
        reaper = Reaper.start([root.pid])
        assert reaper is not None
        time.sleep(0.5)  # the reaper has looked at the tree while it grows
        reaper.reap()
        assert wait_until(lambda: tagged() == [], 10), f"{len(tagged())} processes of the tree outlived the reap"
    finally:
        for pid in tagged():
            os.kill(pid, signal.SIGKILL)
        root.kill()
        root.wait()


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _ray_training(out: Path, session: int) -> bool:
    """A Ray worker of the session runs a training task."""
    return any(_cmdline(pid).startswith(b"ray::_train_task") for pid in session_processes(session))


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts processes through /proc")
@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM", "Ctrl-C"])
def test_interrupting_a_ray_reproduce_leaves_no_process_of_its_cluster(tmp_path, how):
    pytest.importorskip("ray")
    interrupt_reproduce_and_count_what_is_left(tmp_path, how, "--executor", "ray", training=_ray_training)
