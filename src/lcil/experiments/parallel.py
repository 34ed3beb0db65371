"""# Independent jobs of `lcil reproduce` on every core: costliest first, results in order

DAgger rounds and closed-loop evaluations of different runs share nothing, so they run in
a pool of `jobs` spawn processes of `threads` torch threads each, like the training runs
(`lcil.experiments.runner`). Each job is seeded by its own arguments, so the results do not
depend on the pool's size or order (a test checks that against `jobs=1`).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from lcil.device import torch_threads

T = TypeVar("T")


def _call(fn: Callable[..., T], args: tuple, kwargs: dict, threads: int) -> T:
    """One job in a worker process (top level, so it pickles)."""
    with torch_threads(threads):
        return fn(*args, **kwargs)


def parallel_map(fn: Callable[..., T], calls: Sequence[tuple[tuple, dict]], jobs: int = 1, threads: int = 1,
                 cost: Sequence[float] | None = None) -> list[T]:
    """`fn(*args, **kwargs)` for every `(args, kwargs)` of `calls`, in order.

    With `jobs` > 1 and more than one call, they run in a pool of `jobs` spawn processes,
    the costliest (`cost`, one per call) submitted first; otherwise here, one by one. `fn`
    and its arguments must pickle (top-level functions, plain data). A job's error is
    raised here, once the jobs already running have ended.
    """
    if jobs <= 1 or len(calls) <= 1:
        return [fn(*args, **kwargs) for args, kwargs in calls]
    order = sorted(range(len(calls)), key=lambda i: -(cost[i] if cost is not None else 0.0))
    results: list[Any] = [None] * len(calls)
    with ProcessPoolExecutor(max_workers=min(jobs, len(calls)), mp_context=mp.get_context("spawn")) as pool:
        futures = {i: pool.submit(_call, fn, *calls[i], threads) for i in order}
        try:
            for i, f in futures.items():
                results[i] = f.result()
        except BaseException:
            for f in futures.values():
                f.cancel()  # jobs not started yet; the running ones finish
            raise
    return results
