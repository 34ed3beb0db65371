"""# The closed-loop part of `lcil reproduce`: DAgger rounds, evaluation, closed_loop.json, section

Here the preset is used up: its DAgger rounds become a `lcil.dagger.DaggerConfig` (and
are trained, on the runs of `Preset.dagger_experiments`), its evaluation size becomes
plain numbers (episodes per behaviour and seed, a step limit) for
`lcil.evaluate.suite.evaluate_run`, and `lcil.report.closed_loop` renders the result.
Different runs' DAgger rounds and evaluations run in parallel (`lcil.experiments.parallel`),
costliest first, or as Ray tasks (`lcil.experiments.ray_grid`); one progress line (or a
bar, on a terminal) per run's rounds and per evaluated run.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from lcil.dagger import DaggerConfig, dagger
from lcil.evaluate.suite import EXPERT, RunEval, RunRef, evaluate_run
from lcil.experiments.parallel import parallel_map
from lcil.experiments.runner import RunRecord
from lcil.files import atomic_write_text
from lcil.presets import Preset
from lcil.progress import Progress
from lcil.registry import ALGORITHMS
from lcil.report.closed_loop import closed_loop_section, summary_json


def _cost(algo: str, seeds: int) -> float:
    """Relative cost of a run's DAgger rounds or episodes (the expert's row: cheapest)."""
    return (ALGORITHMS[algo].cost if algo in ALGORITHMS else 0.01) * seeds


def closed_loop_refs(preset: Preset, records: Sequence[RunRecord], dagger_rounds: int | None = None,
                     log: Callable[[str], None] | None = None, jobs: int = 1, threads: int = 1,
                     executor: Any = None) -> list[RunRef]:
    """The runs the closed-loop section evaluates: the expert of every training experiment,
    every run of the grid and, with DAgger rounds (None: the preset's), the last round of
    each run of the preset's DAgger experiments (trained here, resuming; `jobs` runs' rounds
    at once, or as tasks of `executor`, a `lcil.experiments.ray_grid.RayExecutor`)."""
    k = preset.dagger_rounds if dagger_rounds is None else int(dagger_rounds)
    refs = [RunRef(EXPERT, e, None) for e in dict.fromkeys(r.spec.train_experiment for r in records)]
    refs += [RunRef(r.spec.algo, r.spec.train_experiment, r.dir) for r in records]
    if k > 0:
        # The learner's episodes get the same step limit as the evaluation's (smoke: short).
        dc = DaggerConfig(rounds=k, max_steps=preset.closed_loop_max_steps)
        only = preset.dagger_experiments
        chosen = [r for r in records if only is None or r.spec.train_experiment in only]
        cost = [_cost(r.spec.algo, r.spec.seeds) * k for r in chosen]
        with Progress(len(chosen), f"DAgger, {k} round(s) a run", log=log, total_weight=sum(cost)) as progress:

            def finished(i: int, _last: Path) -> None:
                progress.step(f"DAgger: {k} round(s) of {chosen[i].dir.name}", weight=cost[i])

            if executor is not None:
                lasts = executor.dagger_all([(r.config, r.dir) for r in chosen], dc, threads, cost, finished)
            else:  # the workers' own bars and lines would garble the progress shown here
                lasts = parallel_map(dagger, [((r.config, r.dir), {"dagger_config": dc, "progress": False})
                                              for r in chosen], jobs, threads, cost, finished)
        refs += [RunRef(r.spec.algo, r.spec.train_experiment, last, dagger_round=k) for r, last in zip(chosen, lasts)]
    return refs


def reproduce_section(out_dir: Path, preset: Preset, records: Sequence[RunRecord], dagger_rounds: int | None = None,
                      seed: int = 0, log: Callable[[str], None] | None = None, jobs: int = 1,
                      threads: int = 1, executor: Any = None) -> tuple[str, list[tuple[str, str]]]:
    """What `lcil reproduce` adds: optional DAgger rounds on the runs of the grid, the
    closed-loop evaluation of every run (and of the expert), `closed_loop.json`, and the
    report section with its figures. `jobs` runs are worked on at once (or every DAgger run
    and evaluation is a task of `executor`); `log` gets one line per finished unit."""
    refs = closed_loop_refs(preset, records, dagger_rounds, log=log, jobs=jobs, threads=threads, executor=executor)
    n = preset.closed_loop_episodes
    seeds = {(r.spec.algo, r.spec.train_experiment): r.spec.seeds for r in records}
    cost = [_cost(ref.algo, seeds.get((ref.algo, ref.experiment), 1)) for ref in refs]
    with Progress(len(refs), f"closed loop, {n} episodes per behaviour and seed", log=log,
                  total_weight=sum(cost)) as progress:

        def finished(i: int, _ev: RunEval) -> None:
            progress.step(f"closed loop: {refs[i].label} ({refs[i].experiment})", weight=cost[i])

        if executor is not None:
            evals = executor.evaluate_all(refs, n, seed, preset.closed_loop_max_steps, threads, cost, finished)
        else:
            evals = parallel_map(evaluate_run, [((ref, n, seed), {"max_steps": preset.closed_loop_max_steps})
                                                for ref in refs], jobs, threads, cost, finished)
    atomic_write_text(Path(out_dir) / "closed_loop.json", json.dumps(summary_json(evals), indent=1) + "\n")
    return closed_loop_section(out_dir, evals, n, seed)
