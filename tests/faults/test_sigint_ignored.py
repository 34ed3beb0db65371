"""Ctrl-C reaches a command that inherited SIGINT ignored (started with `cmd &` by a script,
a CI runner, a job runner), and stopping the workers waits one grace period for all of them."""

import signal
import sys
import time

import pytest
from test_orphans import interrupt_reproduce_and_count_what_is_left

from lcil.experiments import parallel


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts processes through /proc")
def test_ctrl_c_stops_a_reproduce_that_inherited_sigint_ignored(tmp_path):
    interrupt_reproduce_and_count_what_is_left(tmp_path, "Ctrl-C", sigint=signal.SIG_IGN)


class _DeafWorker:
    """A worker that ignores SIGTERM: only a kill stops it. Its `join` advances `clock` by the
    time it was given (the time a real one would have been waited for)."""

    def __init__(self, clock: list[float]) -> None:
        self.clock, self.killed, self.waited = clock, False, 0.0

    def is_alive(self) -> bool:
        return not self.killed

    def terminate(self) -> None:
        pass

    def kill(self) -> None:
        self.killed = True

    def join(self, timeout=None) -> None:
        if not self.killed:
            self.clock[0] += timeout
            self.waited += timeout


class _Pool:
    def __init__(self, workers) -> None:
        self._processes = dict(enumerate(workers))

    def shutdown(self, wait=True, cancel_futures=False) -> None:
        pass


def test_stopping_workers_that_ignore_sigterm_waits_one_grace_period_for_all(monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr(time, "monotonic", lambda: clock[0])
    workers = [_DeafWorker(clock) for _ in range(4)]
    parallel._stop_workers(_Pool(workers))
    assert all(w.killed for w in workers)
    waited = sum(w.waited for w in workers)
    assert 0 < waited <= 5.0, f"waited {waited} s in all for {len(workers)} workers before killing them"
