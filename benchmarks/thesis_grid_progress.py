"""A long grid's finished runs, published while the rest still trains.

    .venv/bin/python benchmarks/thesis_grid_progress.py GRID_OUT --preset thesis \\
        [--results benchmarks/results/thesis_grid] [--commit REV]

`GRID_OUT` is a `lcil reproduce --preset P --out GRID_OUT` folder, finished or not (its runs
resume from their folders). For every run of the preset's grid this writes, under
`--results` (default `benchmarks/results/<preset>_grid`):

- `progress.json`: each run's epochs done of its total and the wall time its epochs took,
  and for a finished run its last epoch's offline MSEs per seed and, per column and sentence
  kind, its closed-loop success and following per seed beside the column's offline MSE;
- `runs/<run>/config.json` and `metrics.jsonl` of each finished run (not its weights);
- `closed_loop/<run>.json`: a finished run's closed loop per behaviour, kind and seed, in the
  layout of the report's `closed_loop.json` (`lcil.report.closed_loop.summary_json`).

The closed loop is the one `lcil reproduce` runs (`lcil.evaluate.suite.evaluate_run`, the
preset's episodes per behaviour and seed, episode seed 0), so the final report's numbers for
these runs are the same. A run is evaluated once: its closed loop is kept against the sha256 of
its metrics and re-used while they are unchanged. The grid folder is only read.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import platform
import shutil
from pathlib import Path
from typing import Any

from lcil.evaluate.rates import experiment_behaviors, offline_mse, rate
from lcil.evaluate.suite import RunRef, evaluate_run
from lcil.experiments.grid import ablation_grid, grid, run_dir_name, train_config
from lcil.experiments.report_folder import RUNS
from lcil.files import atomic_write_text
from lcil.presets import get_preset
from lcil.report.closed_loop import summary_json
from lcil.train.rundir import RunDir

FORMAT = 2
"""The layout of a kept closed loop; one of another layout is computed again."""
MSE_FIELDS = ("test_mse", "new_word_mse", "confusion_test_mse", "confusion_new_word_mse")
"""The last epoch's offline errors kept per seed (those a run logs)."""


def epoch_lines(metrics: Path) -> list[dict[str, Any]]:
    """The run's epoch lines (one per epoch and seed); none where it has not started."""
    if not metrics.is_file():
        return []
    return [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]


def epochs_done(lines: list[dict[str, Any]]) -> int:
    return max((r["epoch"] for r in lines), default=0)


def epoch_seconds(lines: list[dict[str, Any]]) -> float:
    """Wall time of the run's epochs: each epoch's seeds train together, so an epoch counts once."""
    per_epoch: dict[int, float] = {}
    for r in lines:
        per_epoch[r["epoch"]] = max(per_epoch.get(r["epoch"], 0.0), float(r.get("seconds", 0.0)))
    return sum(per_epoch.values())


def closed_loop(
    run: Path, algo: str, experiment: str, episodes: int, max_steps: int | None, cached: Path, sha: str
) -> dict[str, Any]:
    """The run's closed loop, `summary_json` layout plus its columns' per-seed rates; read
    from `cached` when it was computed for these metrics."""
    if cached.is_file():
        doc = json.loads(cached.read_text())
        same = (doc.get("format"), doc.get("metrics_sha256"), doc.get("episodes_per_behavior_and_seed"))
        if same == (FORMAT, sha, episodes):
            return doc
    ev = evaluate_run(RunRef(algo, experiment, run), episodes, 0, keep_trajectories=False, max_steps=max_steps)
    columns: dict[str, Any] = {}
    for label, behaviors in experiment_behaviors(ev):
        for kind in ("test", "new_word"):
            cells = {}
            for what in ("success", "following"):
                r = rate(ev, behaviors, kind, what)
                if r.n:
                    cells[what] = {"per_seed": r.per_seed.tolist(), "k": r.k, "n": r.n}
            mse = offline_mse(ev, label, kind)
            if cells and mse is not None:  # the column's offline error, as the report pairs them
                cells["mse"] = {"per_seed": mse.tolist()}
            if cells:
                columns.setdefault(label, {})[kind] = cells
    doc = {
        "format": FORMAT,
        "metrics_sha256": sha,
        "episodes_per_behavior_and_seed": episodes,
        "episode_seed": 0,
        "columns": columns,
        "runs": summary_json([ev]),
    }
    atomic_write_text(cached, json.dumps(doc, indent=1) + "\n")
    return doc


def collect(grid_out: Path, preset_name: str, results: Path, commit: str) -> dict[str, Any]:
    preset = get_preset(preset_name)
    rows = []
    seen: set[str] = set()
    for spec in grid(preset) + ablation_grid(preset):
        config = train_config(spec, preset, "auto")
        name = run_dir_name(spec, config)
        if name in seen:  # an ablation run that is a grid run
            continue
        seen.add(name)
        run = RunDir(grid_out / RUNS / name)
        lines = epoch_lines(run.metrics)
        row: dict[str, Any] = {
            "run": name,
            "algo": spec.algo,
            "experiment": spec.train_experiment,
            "seeds": spec.seeds,
            "epochs": spec.epochs,
            "epochs_done": epochs_done(lines),
            "done": run.is_done,
            "epoch_seconds": epoch_seconds(lines),
        }
        if run.is_done:
            if not run.verify():
                raise SystemExit(f"{run.path}: its files fail their check (manifest, metrics); not published")
            sha = hashlib.sha256(run.metrics.read_bytes()).hexdigest()
            last = [r for r in lines if r["epoch"] == spec.epochs]
            row["last_epoch"] = {k: [r[k] for r in last] for k in MSE_FIELDS if k in last[0]}
            kept = results / RUNS / name
            kept.mkdir(parents=True, exist_ok=True)
            for f in ("config.json", "metrics.jsonl"):
                shutil.copyfile(run.path / f, kept / f)
            cl = closed_loop(
                run.path,
                spec.algo,
                spec.train_experiment,
                preset.closed_loop_episodes,
                preset.closed_loop_max_steps,
                results / "closed_loop" / f"{name}.json",
                sha,
            )
            row["closed_loop"] = cl["columns"]
        rows.append(row)
    return {
        "preset": preset_name,
        "command": f"lcil reproduce --preset {preset_name} --out GRID_OUT --jobs 2",
        "collected_by": f"benchmarks/thesis_grid_progress.py GRID_OUT --preset {preset_name}",
        "grid_code_commit": commit,
        "closed_loop_episodes_per_behavior_and_seed": preset.closed_loop_episodes,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "load_avg_1min": os.getloadavg()[0],
        "runs_done": sum(r["done"] for r in rows),
        "runs": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("grid_out", type=Path, help="the grid's `lcil reproduce --out` folder")
    ap.add_argument("--preset", default="thesis")
    ap.add_argument("--results", type=Path, default=None, help="default benchmarks/results/<preset>_grid")
    ap.add_argument("--commit", default="", help="the commit of the code that trains the grid")
    args = ap.parse_args()
    if not (args.grid_out / RUNS).is_dir():
        raise SystemExit(f"{args.grid_out}: no {RUNS}/ folder; give a `lcil reproduce --out` folder")
    results = args.results or Path(__file__).parent / "results" / f"{args.preset}_grid"
    results.mkdir(parents=True, exist_ok=True)
    doc = collect(args.grid_out, args.preset, results, args.commit)
    atomic_write_text(results / "progress.json", json.dumps(doc, indent=1) + "\n")
    print(f"{results / 'progress.json'}: {doc['runs_done']} of {len(doc['runs'])} runs finished")


if __name__ == "__main__":
    main()
