"""Fixtures shared by several test modules."""

import json
import os
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from filelock import FileLock

#: Session fixtures that train (a smoke reproduce, the fault tests' smoke runs): a test that
#: needs one is `slow`, whichever module it is in.
TRAINED_FIXTURES = ("smoke_report", "pristine")


@pytest.hookimpl(tryfirst=True)  # before `-m` deselects by mark
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if any(name in getattr(item, "fixturenames", ()) for name in TRAINED_FIXTURES):
            item.add_marker(pytest.mark.slow)


@contextmanager
def _torch_threads(n: int) -> Iterator[None]:
    """torch on `n` threads inside the block, as many as before after it."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny tensors: a second thread only adds synchronisation (and contention on a shared box)."""
    with _torch_threads(1):
        yield


@pytest.fixture(scope="session")
def torch_threads():
    """torch_threads(n): a block run on `n` torch threads, for a session fixture that must compute
    what the tests under `one_torch_thread` compute (it is built before their module's fixtures)."""
    return _torch_threads


@pytest.fixture(scope="session")
def built_once(tmp_path_factory) -> Callable[[str, Callable[[Path], Path]], Path]:
    """built_once(name, build) → what `build(folder)` returned, built once for the whole test run.

    Under pytest-xdist every worker has its own session, so a session fixture alone would build
    it once per worker: the first worker to ask builds it in a folder all workers share, under a
    file lock; the others wait for that lock and read the path it left. A build that fails leaves
    no path, so the next worker to ask tries again (and reports its own error). What it builds is
    shared: tests copy it before they change anything in it."""

    def get(name: str, build: Callable[[Path], Path]) -> Path:
        if os.environ.get("PYTEST_XDIST_WORKER") is None:
            return build(tmp_path_factory.mktemp(name))
        shared = tmp_path_factory.getbasetemp().parent  # the base temp folder of every worker
        folder, built = shared / name, shared / f"{name}.json"
        with FileLock(shared / f"{name}.lock"):
            if built.exists():
                return Path(json.loads(built.read_text()))
            shutil.rmtree(folder, ignore_errors=True)  # a failed build's leftovers
            folder.mkdir()
            result = build(folder)
            built.write_text(json.dumps(str(result)))
            return result

    return get


@pytest.fixture(scope="session")
def smoke_report(built_once):
    """`lcil reproduce --preset smoke`'s report.md, uninterrupted (≈ 40 s on 2 cores), built once
    for all xdist workers: tests read it, or copy its folder before they change it."""
    from lcil.experiments import reproduce  # lazily: the report's pipeline is heavy and most tests need none of it

    return built_once("reproduce_smoke", lambda out: reproduce("smoke", out, log=None))
