"""Interrupting `lcil reproduce --executor ray`: Ctrl-C, SIGTERM or SIGKILL of the parent
leaves no process of the local Ray cluster it started (its raylet's agents included), and
the folders it trained in are free again."""

import sys
from pathlib import Path

import pytest
from test_orphans import interrupt_reproduce_and_count_what_is_left, session_processes

pytest.importorskip("ray")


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
    interrupt_reproduce_and_count_what_is_left(tmp_path, how, "--executor", "ray", training=_ray_training)
