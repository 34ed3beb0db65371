"""# One stage of jobs after training: in the worker pool, or partly on an executor

`run_stage(jobs, ...)` runs jobs that share nothing (`lcil.experiments.parallel.Job`), longest
first, and returns their results in the jobs' order. Without an executor every job runs in
the one worker pool (`run_jobs`). With one (`lcil.experiments.ray_grid.RayExecutor`) the
jobs that say how it runs them (`Job.remote`) go there: an `Evaluation` is a closed-loop
evaluation of a run folder, `DaggerRounds` a run's DAgger rounds and then its last round's
evaluation (two executor stages: the rounds, then the evaluations); every other job (figures,
t-SNE, rollouts, tables read from the runs) stays in the pool. Each job is seeded by its own
arguments, so either way the results are the same.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from lcil.dagger import DaggerConfig
from lcil.evaluate.suite import RunEval, RunRef
from lcil.experiments.parallel import Job, run_jobs
from lcil.experiments.runner import RunRecord
from lcil.progress import Progress


@dataclass(frozen=True)
class Evaluation:
    """`lcil.evaluate.suite.evaluate_run(ref, n_episodes, seed, max_steps=max_steps)`: a job's
    result is its `RunEval`."""

    ref: RunRef
    n_episodes: int
    seed: int
    max_steps: int | None


@dataclass(frozen=True)
class DaggerRounds:
    """`lcil.dagger.dagger` of a finished run, then the `Evaluation` of its last round: a
    job's result is (the last round's folder, its `RunEval`)."""

    rec: RunRecord
    dagger_config: DaggerConfig
    n_episodes: int
    seed: int
    max_steps: int | None
    evaluation_cost: float
    """the cost of its last round's evaluation alone (the job's cost counts the rounds too)"""


def run_stage(
    jobs: Sequence[Job],
    title: str,
    log: Callable[[str], None] | None,
    n_jobs: int = 1,
    threads: int = 1,
    executor: Any = None,
) -> list[Any]:
    """The results of `jobs`, in their order: with no executor all of them in `n_jobs`
    worker processes (one progress of them, `title`); with one, those with a `remote`
    form on it, the rest in the pool first."""
    if executor is None:
        return run_jobs(jobs, title, log, n_jobs, threads)
    results: list[Any] = [None] * len(jobs)
    local = [i for i, j in enumerate(jobs) if j.remote is None]
    for i, res in zip(local, run_jobs([jobs[i] for i in local], title, log, n_jobs, threads) if local else []):
        results[i] = res
    rounds = [(i, j.cost, j.remote) for i, j in enumerate(jobs) if isinstance(j.remote, DaggerRounds)]
    lasts = _dagger_on(executor, rounds, threads, log)
    evaluations = [(i, j.remote, j.cost, j.what) for i, j in enumerate(jobs) if isinstance(j.remote, Evaluation)]
    for i, _, d in rounds:
        ref = RunRef(d.rec.spec.algo, d.rec.spec.train_experiment, lasts[i], dagger_round=d.dagger_config.rounds)
        what = f"closed loop: {ref.label} ({ref.experiment})"
        evaluations.append((i, Evaluation(ref, d.n_episodes, d.seed, d.max_steps), d.evaluation_cost, what))
    for i, ev in _evaluate_on(executor, evaluations, title, threads, log).items():
        results[i] = (lasts[i], ev) if i in lasts else ev
    return results


def _groups(items: Sequence[tuple[Any, ...]], key: Callable[[Any], Any]) -> list[list[tuple[Any, ...]]]:
    """`items` in groups of one `key(item)` each, in their first item's order."""
    out: dict[Any, list[tuple[Any, ...]]] = {}
    for item in items:
        out.setdefault(key(item), []).append(item)
    return list(out.values())


def _with_progress(
    title: str,
    names: Sequence[str],
    cost: Sequence[float],
    log: Callable[[str], None] | None,
    call: Callable[[Callable[[int, Any], None]], list[Any]],
) -> list[Any]:
    """`call(on_done)` (an executor's batch, `on_done(i, result)` as each task ends) with a
    progress of its tasks: one line per task, `names[i]`."""
    with Progress(len(names), title, log=log, total_weight=sum(cost)) as progress:
        return call(lambda i, _: progress.step(names[i], cost[i]))


def _dagger_on(
    executor: Any,
    items: Sequence[tuple[int, float, DaggerRounds]],
    threads: int,
    log: Callable[[str], None] | None,
) -> dict[int, Path]:
    """The rounds of every (index, cost, `DaggerRounds`) as tasks of `executor` (one progress
    per DAgger setting): {index: its last round's folder}."""
    out: dict[int, Path] = {}
    for group in _groups(items, lambda item: item[2].dagger_config):
        dc: DaggerConfig = group[0][2].dagger_config
        runs: list[RunRecord] = [d.rec for _, _, d in group]
        cost = [c for _, c, _ in group]
        lasts = _with_progress(
            f"DAgger, {dc.rounds} round(s) a run",
            [f"DAgger: {dc.rounds} round(s) of {r.dir.name}" for r in runs],
            cost,
            log,
            partial(executor.dagger_all, [(r.config, r.dir) for r in runs], dc, threads, cost),
        )
        out.update({i: Path(last) for (i, _, _), last in zip(group, lasts)})
    return out


def _evaluate_on(
    executor: Any,
    evaluations: Sequence[tuple[int, Evaluation, float, str]],
    title: str,
    threads: int,
    log: Callable[[str], None] | None,
) -> dict[int, RunEval]:
    """Every (index, evaluation, cost, progress line) as a task of `executor` (one progress
    per episodes, seed and step limit): {index: its `RunEval`}."""
    out: dict[int, RunEval] = {}
    for group in _groups(evaluations, lambda item: (item[1].n_episodes, item[1].seed, item[1].max_steps)):
        first: Evaluation = group[0][1]
        cost = [c for _, _, c, _ in group]
        evals = _with_progress(
            title,
            [what for _, _, _, what in group],
            cost,
            log,
            partial(
                executor.evaluate_all,
                [e.ref for _, e, _, _ in group],
                first.n_episodes,
                first.seed,
                first.max_steps,
                threads,
                cost,
            ),
        )
        out.update({i: ev for (i, _, _, _), ev in zip(group, evals)})
    return out
