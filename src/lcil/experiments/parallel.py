"""# Worker processes for `lcil reproduce`: training runs, DAgger rounds, evaluations

`worker_pool(n)` is the one pool every parallel stage uses (`lcil.experiments.runner` for
the training runs, `parallel_map` for DAgger rounds, `parallel_calls` for the closed-loop
and paraphrase evaluations of different runs, which share nothing). Each job is seeded by its own arguments, so the
results do not depend on the pool's size or order (a test checks that against `jobs=1`).

## No orphans

A worker exits by itself soon after its parent's death, however the parent died (Ctrl-C,
SIGTERM, SIGKILL): `lcil.processes.exit_with_parent` is its initialiser. When the parent
itself stops on an error or an interrupt it terminates its workers before re-raising.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from lcil.device import torch_threads
from lcil.processes import exit_with_parent

T = TypeVar("T")

def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel queued runs and terminate the running workers (the parent stops on an error or
    an interrupt and must not leave them training)."""
    procs = list(getattr(pool, "_processes", {}).values())  # the executor has no public handle on them
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()


@contextlib.contextmanager
def worker_pool(n: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of `n` spawn workers that die with this process; on an error or an interrupt
    the running workers are terminated before it is re-raised."""
    pool = ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"),
                               initializer=exit_with_parent, initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)


def run_in_worker(fn: Callable[..., T], args: tuple, kwargs: dict, threads: int) -> T:
    """One job in a worker process (top level, so it pickles)."""
    with torch_threads(threads):
        return fn(*args, **kwargs)


def parallel_map(fn: Callable[..., T], calls: Sequence[tuple[tuple, dict]], jobs: int = 1, threads: int = 1,
                 cost: Sequence[float] | None = None) -> list[T]:
    """`fn(*args, **kwargs)` for every `(args, kwargs)` of `calls`, in order.

    With `jobs` > 1 and more than one call, they run in a pool of `jobs` spawn processes,
    the costliest (`cost`, one per call) submitted first; otherwise here, one by one. `fn`
    and its arguments must pickle (top-level functions, plain data). A job's error is
    raised here (the other workers are stopped).
    """
    return parallel_calls([(fn, args, kwargs) for args, kwargs in calls], jobs, threads, cost)


def parallel_calls(calls: Sequence[tuple[Callable[..., Any], tuple, dict]], jobs: int = 1, threads: int = 1,
                   cost: Sequence[float] | None = None) -> list[Any]:
    """`parallel_map` of different functions in one pool: `fn(*args, **kwargs)` for every
    `(fn, args, kwargs)` of `calls`, in order (so unlike jobs share the workers)."""
    if jobs <= 1 or len(calls) <= 1:
        return [fn(*args, **kwargs) for fn, args, kwargs in calls]
    order = sorted(range(len(calls)), key=lambda i: -(cost[i] if cost is not None else 0.0))
    results: list[Any] = [None] * len(calls)
    with worker_pool(min(jobs, len(calls))) as pool:
        futures = {i: pool.submit(run_in_worker, *calls[i], threads) for i in order}
        for i, f in futures.items():
            results[i] = f.result()
    return results
