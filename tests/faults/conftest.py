"""Run folders to break: one finished and one half-finished smoke run, built once per module
(each test cell copies the one it needs)."""

import shutil
from pathlib import Path

import pytest

from faults import smoke_config
from lcil.train import train


class _Stop(Exception):
    pass


def _stop_after_first(epoch):
    if epoch == 1:
        raise _Stop


@pytest.fixture(scope="module")
def pristine(tmp_path_factory, one_torch_thread):
    """{"finished": run folder of 2 epochs, "half-finished": the same run stopped after epoch 1
    (checkpoint of epoch 1, no `done`)}."""
    root = tmp_path_factory.mktemp("pristine")
    finished = train(smoke_config(), root / "finished", progress=False)
    half = root / "half-finished"
    with pytest.raises(_Stop):
        train(smoke_config(), half, progress=False, on_epoch_end=[_stop_after_first])
    return {"finished": Path(finished), "half-finished": half}


@pytest.fixture
def copy_run(pristine, tmp_path):
    """copy_run(state) → a fresh copy of the pristine run folder of that state."""

    def copy(state: str) -> Path:
        dst = tmp_path / state
        shutil.copytree(pristine[state], dst, ignore=shutil.ignore_patterns("lock"))
        return dst

    return copy
