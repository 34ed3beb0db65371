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
    cache = root / "cache"
    train(smoke_config(), root / "finished", progress=False, cache_dir=cache)
    try:
        train(smoke_config(), root / "half-finished", progress=False, on_epoch_end=[_stop_after_first], cache_dir=cache)
    except _Stop:
        return root
    raise AssertionError("the half-finished run was not stopped after epoch 1")


@pytest.fixture(scope="session")
def pristine_root(built_once, torch_threads):
    """The folder of the pristine runs and of the data cache they were trained from, trained on
    one torch thread as the cells that retrain them."""

    def build(root: Path) -> Path:
        with torch_threads(1):
            return _train_pristine(root)

    return built_once("pristine", build)


@pytest.fixture(scope="session")
def pristine(pristine_root):
    """{"finished": run folder of 2 epochs, "half-finished": the same run stopped after epoch 1
    (checkpoint of epoch 1, no `done`)}."""
    return {"finished": pristine_root / "finished", "half-finished": pristine_root / "half-finished"}


@pytest.fixture(scope="session")
def data_cache(pristine_root):
    """The data cache (`train(cache_dir=...)`) that holds the pristine runs' dataset and word
    vectors: what `lcil reproduce` keeps for its grid, so that a run it empties and trains again
    does not build its data again."""
    return pristine_root / "cache"


@pytest.fixture
def copy_run(pristine, tmp_path):
    """copy_run(state) → a fresh copy of the pristine run folder of that state."""

    def copy(state: str) -> Path:
        dst = tmp_path / state
        shutil.copytree(pristine[state], dst, ignore=shutil.ignore_patterns("lock"))
        return dst

    return copy
