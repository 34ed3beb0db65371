"""Run folders to break: one finished and one half-finished smoke run, built once for the test
run (each test cell copies the one it needs)."""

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


def _train_pristine(root: Path) -> Path:
    train(smoke_config(), root / "finished", progress=False)
    try:
        train(smoke_config(), root / "half-finished", progress=False, on_epoch_end=[_stop_after_first])
    except _Stop:
        return root
    raise AssertionError("the half-finished run was not stopped after epoch 1")


@pytest.fixture(scope="session")
def pristine(built_once, torch_threads):
    """{"finished": run folder of 2 epochs, "half-finished": the same run stopped after epoch 1
    (checkpoint of epoch 1, no `done`)}, trained on one torch thread as the cells that retrain it."""

    def build(root: Path) -> Path:
        with torch_threads(1):
            return _train_pristine(root)

    root = built_once("pristine", build)
    return {"finished": root / "finished", "half-finished": root / "half-finished"}


@pytest.fixture
def copy_run(pristine, tmp_path):
    """copy_run(state) → a fresh copy of the pristine run folder of that state."""

    def copy(state: str) -> Path:
        dst = tmp_path / state
        shutil.copytree(pristine[state], dst, ignore=shutil.ignore_patterns("lock"))
        return dst

    return copy
