"""# Training the grid: every run of `grid(preset)` under `OUT/runs/`, resuming

The preset's ablation runs (`lcil.experiments.grid.ablation_grid`) train with the grid, each
folder once. A folder whose run is done (`RunDir.is_done`) is skipped; any other is handed to the
trainer, which resumes from its last checkpoint. A folder whose files fail their check
(`RunDir.verify`: the manifest; a finished run's metrics complete) is emptied and trained
again, with a line saying so, instead of failing every later call. Several runs can train
at once in worker processes (`jobs`), longest first (`lcil.registry.Learner.cost`).

The workers come from `lcil.experiments.parallel.worker_pool`: they die with their parent,
however it dies, and a killed worker's run resumes at the next call (its folder's lock dies
with it).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lcil.device import default_threads
from lcil.evaluate.probe import probe_hooks
from lcil.experiments.grid import RunSpec, ablation_grid, grid, run_dir_name, train_config
from lcil.experiments.parallel import run_in_worker, worker_pool
from lcil.experiments.report_folder import RUNS, claim_report_folder
from lcil.experiments.report_folder import check_out_dir as check_out_dir  # its old address
from lcil.presets import Preset
from lcil.progress import Progress
from lcil.registry import ALGORITHMS
from lcil.train import train
from lcil.train.rundir import RunDir, RunDirIntegrityError


@dataclass
class RunRecord:
    """One run of the grid after `run_grid`."""

    spec: RunSpec
    """What it is."""
    config: Any
    """Its full training config."""
    dir: Path
    """Its run folder."""
    status: str
    """"trained", "resumed" or "skipped (done)"."""


TrainFn = Callable[[Any, Path], Any]


def print_line(message: str) -> None:
    """The default progress log of `run_grid` and `reproduce`."""
    print(message, flush=True)  # progress lines must show up at once, also through a pipe


DATA_CACHE = "data_cache"
"""Folder of `out_dir` where the grid's datasets and word vectors are kept for its runs."""


def _cost(spec: RunSpec) -> float:
    algo = ALGORITHMS.get(spec.algo)
    return (algo.cost if algo is not None else 1.0) * spec.epochs * spec.seeds


def check_run(run_dir: RunDir, log: Callable[[str], None] | None = None) -> None:
    """Empty `run_dir` (under its lock) if its files fail their check, saying why, so that it is
    trained afresh; a sound (or legacy) folder is left as is."""
    if not run_dir.path.exists():
        return
    try:
        run_dir.verify()
        if run_dir.is_done:
            run_dir.read_checked_metrics()
    except RunDirIntegrityError as e:
        (log or (lambda s: None))(f"{run_dir.name}: failed its integrity check, training it again ({e})")
        with run_dir.lock():
            run_dir.reset()


def run_grid(
    preset: Preset,
    out_dir: str | Path,
    device: str = "auto",
    train_fn: TrainFn | None = None,
    progress: bool | None = None,
    log: Callable[[str], None] | None = print_line,
    jobs: int = 1,
    threads: int | None = None,
    executor: Any = None,
) -> list[RunRecord]:
    """Train every run of `grid(preset)` and of its ablation (`ablation_grid`) under
    `out_dir/runs/`, skipping finished ones; an ablation run whose folder is a grid run's is
    trained once and recorded twice (`RunRecord.spec.levers` tells them apart).

    `train_fn(config, run_dir)` defaults to `lcil.train.train`; a folder whose run is done
    is not handed to it at all. `jobs` > 1 trains that many runs at once in worker
    processes of `threads` torch threads each, longest first (only with the default
    `train_fn`). `executor` (e.g. `lcil.experiments.ray_grid.RayExecutor`) trains them
    elsewhere instead, also longest first. Records come back in grid order.
    """
    claim_report_folder(out_dir)
    root = Path(out_dir) / RUNS
    # The runs of one experiment train on the same data (each seed's own, under independent
    # seeds): each dataset and word-vector set is built once for the grid, not once per run.
    cache = os.environ.get("LCIL_CACHE_DIR") or str(Path(out_dir) / DATA_CACHE)
    records: list[RunRecord] = []
    todo: list[RunRecord] = []
    specs = grid(preset) + ablation_grid(preset)
    by_dir: dict[Path, RunRecord] = {}
    for spec in specs:
        config = train_config(spec, preset, device)
        run_dir = RunDir(root / run_dir_name(spec, config))
        if run_dir.path in by_dir:  # an ablation run that is a grid run: one folder, trained once
            records.append(RunRecord(spec, config, run_dir.path, by_dir[run_dir.path].status))
            continue
        check_run(run_dir, log)
        if run_dir.is_done:
            status = "skipped (done)"
        else:
            status = "resumed" if run_dir.has_started else "trained"
        rec = RunRecord(spec, config, run_dir.path, status)
        records.append(rec)
        by_dir[rec.dir] = rec
        if status != "skipped (done)":
            todo.append(rec)
    say = log or (lambda s: None)
    n = len(todo)

    def started(i: int, rec: RunRecord, queued: bool = False) -> None:
        verb = "resuming" if rec.status == "resumed" else "training"
        say(
            f"[{i}/{n}] {'queued for ' + verb if queued else verb} {rec.dir.name} "
            f"({rec.spec.seeds} seeds, {rec.spec.epochs} epochs)"
        )

    t = default_threads() if threads is None else max(1, int(threads))
    order = sorted(todo, key=lambda r: -_cost(r.spec))
    if executor is not None:
        for i, rec in enumerate(order, 1):
            started(i, rec, queued=True)
        executor.train_all([(rec.config, rec.dir) for rec in order], t, say)
        return records

    if train_fn is not None or jobs <= 1 or n <= 1:
        if train_fn is None:

            def train_fn(config: Any, run_dir: Path) -> Any:
                return train(config, run_dir, progress=progress, cache_dir=cache, eval_hooks=probe_hooks(config))

        for i, rec in enumerate(todo, 1):
            started(i, rec)
            train_fn(rec.config, rec.dir)
        return records

    with worker_pool(min(jobs, n)) as pool:
        futures = {}
        for i, rec in enumerate(order, 1):
            started(i, rec, queued=True)
            kwargs = {"progress": False, "cache_dir": cache, "eval_hooks": probe_hooks(rec.config)}
            futures[pool.submit(run_in_worker, train, (rec.config, rec.dir), kwargs, t)] = rec
        with Progress(n, "training runs", log=log, total_weight=sum(_cost(r.spec) for r in order)) as bar:
            for f in as_completed(futures):
                f.result()  # a run's error stops the grid here (worker_pool stops the others)
                rec = futures[f]
                bar.step(f"finished {rec.dir.name}", weight=_cost(rec.spec))
    return records
