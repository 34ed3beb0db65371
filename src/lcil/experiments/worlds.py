"""# A world's grid reproduced: every run trained and judged, collected, and its report written

`reproduce_world_grid(grid, out)` is `lcil reproduce --preset babyai`: it trains every run of
the grid (`lcil.worlds.grids`) that is not finished into `out/runs/<run>`, `--jobs` runs at
once (each a worker process, `lcil.experiments.parallel`), then collects them with the
papers' numbers into `out/results.json` (`lcil.report.worlds.collect_world_runs`, the layout
of the documentation's `benchmarks/results/babyai_levels.json`) and writes `out/report.md`:
the table beside the BabyAI papers and what the sentence auto-encoder adds.

The folder is a report folder (`lcil.experiments.report_folder`), held by one command at a
time; each run folder is held by the job training it and written atomically, so a stopped
grid keeps every finished run and the next call resumes after it. A learner whose optional
extra is missing (ST-CIL without the pretrained encoder) is left out, with a line saying so.
`train_world_grid` alone is `lcil world-train --preset`: the runs, straight under its folder.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from lcil.device import default_jobs, describe_machine
from lcil.experiments.parallel import Call, parallel_calls
from lcil.experiments.report_folder import RUNS, claim_report_folder
from lcil.files import FolderLock, atomic_write_json, atomic_write_text
from lcil.lang.encoder import INSTALL_HINT
from lcil.lang.encoder import available as encoder_available
from lcil.progress import Progress
from lcil.registry import get_algorithm
from lcil.report.worlds import collect_world_runs, render_world_report
from lcil.worlds import WorldRunConfig, get_world, train_in_world
from lcil.worlds.babyai import PUBLISHED
from lcil.worlds.grids import WorldGrid, WorldRun

Log = Callable[[str], None] | None


def run_settings(grid: WorldGrid, seeds: int | None = None) -> dict[str, int]:
    """What every run of `grid` shares: its seeds (or `seeds`), epochs and judged episodes."""
    return {
        "seeds": grid.seeds if seeds is None else int(seeds),
        "epochs": grid.epochs,
        "eval_episodes": grid.eval_episodes,
    }


def runnable(grid: WorldGrid) -> tuple[list[WorldRun], list[str]]:
    """The grid's runs this installation can train, and a line for each learner it leaves out."""
    missing = sorted({r.algo for r in grid if get_algorithm(r.algo).reads_text and not encoder_available()})
    lines = [
        f"{get_algorithm(a).label}: left out, it reads text through the pretrained encoder ({INSTALL_HINT})"
        for a in missing
    ]
    return [r for r in grid if r.algo not in missing], lines


def train_grid_run(run: WorldRun, folder: str, settings: Mapping[str, Any]) -> str:
    """Train and judge one run into `folder` unless it is finished; a line saying which.

    A job of `train_world_grid`: top level, so that it pickles to a worker."""
    path = Path(folder)
    if (path / "success.json").exists():
        return f"{run.folder}: finished already"
    world = get_world("babyai", level=run.level, held_out_words=run.held_out_words)
    judged = train_in_world(world, WorldRunConfig(algo=run.algo, demos=run.demos, **settings), path)
    return f"{run.folder}: success {judged['mean']:.3f}"


def train_world_grid(
    runs: list[WorldRun], folder: Path, settings: Mapping[str, Any], jobs: int = 1, log: Log = print
) -> list[Path]:
    """Every run of `runs` trained into `folder/<run>` (finished ones skipped), `jobs` at a time;
    one progress line per run to `log` (None: quiet). Returns the run folders."""
    paths = [folder / run.folder for run in runs]
    calls: list[Call] = [(train_grid_run, (run, str(path), dict(settings)), {}) for run, path in zip(runs, paths)]
    cost = [float(run.demos) for run in runs]
    with Progress(len(runs), "world runs", log=log, total_weight=sum(cost)) as progress:
        parallel_calls(calls, jobs, 1, cost, lambda i, said: progress.step(said, cost[i]))
    return paths


def reproduce_world_grid(
    grid: WorldGrid,
    out: str | Path | None = None,
    seeds: int | None = None,
    jobs: int | None = None,
    device: str = "auto",
    log: Log = print,
) -> Path:
    """`lcil reproduce --preset <grid>`: train, collect, write `results.json` and `report.md`; the report's path."""
    started = time.perf_counter()
    folder = Path(out) if out is not None else Path("runs") / grid.name
    claim_report_folder(folder)
    with FolderLock(folder, "lcil reproduce output folder"):
        runs, left_out = runnable(grid)
        for line in left_out:
            if log is not None:
                log(line)
        n_jobs = default_jobs(device, 1) if jobs is None else jobs
        settings = run_settings(grid, seeds)
        paths = train_world_grid(runs, folder / RUNS, {**settings, "device": device}, n_jobs, log)
        command = (
            f"lcil reproduce --preset {grid.name} --out {folder}"
            + (f" --device {device}" if device != "auto" else "")
            + (f" --seeds {seeds}" if seeds else "")
        )
        results = {
            "command": command,
            "grid": grid.name,
            "about": grid.about,
            "settings": settings,
            "left_out": left_out,
            "described_machine": describe_machine(device),
            "load_average": [round(x, 2) for x in os.getloadavg()],
            "wall_seconds": round(time.perf_counter() - started, 1),
            **collect_world_runs(paths, published=PUBLISHED),
        }
        atomic_write_json(folder / "results.json", results)
        path = folder / "report.md"
        atomic_write_text(path, render_world_report(results))
    if log is not None:
        log(f"wrote {path} and {folder / 'results.json'} ({time.perf_counter() - started:.0f} s)")
    return path
