"""Fixtures shared by several test modules."""

import pytest


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny tensors: a second thread only adds synchronisation (and contention on a shared box)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def smoke_report(tmp_path_factory):
    """`lcil reproduce --preset smoke`'s report.md, uninterrupted (≈ 40 s on 2 cores)."""
    from lcil.experiments import reproduce  # lazily: the report's pipeline is heavy and most tests need none of it

    out = tmp_path_factory.mktemp("reproduce_smoke")
    return reproduce("smoke", out, log=None)
