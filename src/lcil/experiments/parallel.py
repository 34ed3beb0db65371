"""# Worker processes for `lcil reproduce`: training runs, DAgger rounds, evaluations, figures

`worker_pool(n)` is the one pool every parallel stage uses (`lcil.experiments.runner` for
the training runs, `parallel_calls` / `parallel_map` for the DAgger rounds, closed-loop and
paraphrase evaluations, t-SNE and rollouts of different runs, which share nothing). Each job
is seeded by its own arguments, so the results do not depend on the pool's size or order
(tests check that against `jobs=1`).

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
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, TypeVar

from lcil.device import torch_threads
from lcil.processes import exit_with_parent, stop_processes
from lcil.progress import Progress

T = TypeVar("T")


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel queued runs and terminate the running workers (the parent stops on an error or
    an interrupt and must not leave them training), one grace period for all of them."""
    procs = list(getattr(pool, "_processes", {}).values())  # the executor has no public handle on them
    pool.shutdown(wait=False, cancel_futures=True)
    stop_processes(procs)


@contextlib.contextmanager
def worker_pool(n: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of `n` spawn workers that die with this process; on an error or an interrupt
    the running workers are terminated before it is re-raised."""
    pool = ProcessPoolExecutor(
        max_workers=n, mp_context=mp.get_context("spawn"), initializer=exit_with_parent, initargs=(os.getpid(),)
    )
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


Call = tuple[Callable[..., Any], tuple, dict]
"""`(fn, args, kwargs)`: one job of `parallel_calls`."""


def parallel_calls(
    calls: Sequence[Call],
    jobs: int = 1,
    threads: int = 1,
    cost: Sequence[float] | None = None,
    on_done: Callable[[int, Any], None] | None = None,
) -> list:
    """`fn(*args, **kwargs)` for every `(fn, args, kwargs)` of `calls`; the results in order.

    With `jobs` > 1 and more than one call, they run in a pool of `jobs` spawn processes,
    the costliest (`cost`, one per call) submitted first; otherwise here, one by one. Every
    `fn` and its arguments must pickle (top-level functions, plain data). `on_done(i, result)`
    is called here as each call finishes (progress). A job's error is raised here (the
    other workers are stopped).
    """
    done = on_done or (lambda i, r: None)
    results: list[Any] = [None] * len(calls)
    if jobs <= 1 or len(calls) <= 1:
        for i, (fn, args, kwargs) in enumerate(calls):
            results[i] = fn(*args, **kwargs)
            done(i, results[i])
        return results
    order = sorted(range(len(calls)), key=lambda i: -(cost[i] if cost is not None else 0.0))
    with worker_pool(min(jobs, len(calls))) as pool:
        futures = {pool.submit(run_in_worker, calls[i][0], calls[i][1], calls[i][2], threads): i for i in order}
        for f in as_completed(futures):
            i = futures[f]
            results[i] = f.result()
            done(i, results[i])
    return results


def parallel_map(
    fn: Callable[..., T],
    calls: Sequence[tuple[tuple, dict]],
    jobs: int = 1,
    threads: int = 1,
    cost: Sequence[float] | None = None,
    on_done: Callable[[int, T], None] | None = None,
) -> list[T]:
    """`parallel_calls` of one function: `fn(*args, **kwargs)` for every `(args, kwargs)`."""
    return parallel_calls([(fn, args, kwargs) for args, kwargs in calls], jobs, threads, cost, on_done)


@dataclass(frozen=True)
class Job:
    """One unit of work of a stage: `fn(*args, **kwargs)`, its relative `cost` (longest
    first, and the weight of the progress's time left) and `what` its progress line says."""

    fn: Callable[..., Any]
    args: tuple
    kwargs: dict
    cost: float
    what: str
    remote: object = None
    """How an executor runs it instead of the pool (`lcil.experiments.stages`); None: the pool only."""


def run_jobs(
    jobs: Sequence[Job], title: str, log: Callable[[str], None] | None, n_jobs: int = 1, threads: int = 1
) -> list:
    """`parallel_calls` of `jobs` (results in order) with a `lcil.progress.Progress` of them:
    a bar on a terminal, one line per finished job to `log` otherwise (None: quiet)."""
    cost = [j.cost for j in jobs]
    with Progress(len(jobs), title, unit="job", log=log, total_weight=sum(cost)) as progress:
        return parallel_calls(
            [(j.fn, j.args, j.kwargs) for j in jobs],
            n_jobs,
            threads,
            cost,
            lambda i, _: progress.step(jobs[i].what, cost[i]),
        )
