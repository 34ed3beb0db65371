"""The report's ablation table (`lcil.report.ablation`) of runs trained by hand with `lcil train`.

For the README's "Cars that drive" table: train each learner with and without each lever,

    lcil train --algo cil --experiment multi-confusion --preset quick --seeds 5 --threads 1 \\
        [--observation ego] [--dart-noise 0.3] --out runs/ablation/multi_cil_ego

then evaluate every run once (`lcil.evaluate.suite.evaluate_run`, `--episodes` per behaviour and
seed; the evaluation is kept in `--store`, default `ablation_evals/`, not in the run folder,
which holds only what lcil wrote):

    .venv/bin/python benchmarks/ablation_table.py evaluate --episodes 20 runs/ablation/multi_cil_ego

and print the table of any evaluated runs, each named by its lever set:

    .venv/bin/python benchmarks/ablation_table.py table "ego=runs/ablation/multi_cil_ego" ...

The rows are the report's (`lcil.report.ablation.ablation_table`): per column, learner and lever
set, test MSE (mean ± 95 % t over seeds), success, following and new-word success (mean ± t over
seeds, Wilson of the pooled episodes) and the failure kinds.
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path

import torch

from lcil.evaluate.suite import RunRef, evaluate_run
from lcil.report.ablation import ablation_table

STORE = Path("ablation_evals")


def stored(run_dir: Path, store: Path = STORE) -> Path:
    """Where the evaluation of `run_dir` is kept: one file per run folder (a DAgger round too)."""
    return store / (str(Path(run_dir)).strip("/").replace("/", "__") + ".pkl")


def evaluate(run_dir: Path, episodes: int, seed: int = 0, store: Path = STORE) -> Path:
    """Evaluate `run_dir` and keep the `RunEval` in `store`."""
    cfg = json.loads((run_dir / "config.json").read_text())
    ref = RunRef(cfg["algo"], cfg["experiment"], run_dir)
    ev = evaluate_run(ref, episodes, seed, keep_trajectories=False)
    path = stored(run_dir, store)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(ev))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("evaluate")
    e.add_argument("runs", nargs="+", type=Path)
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--store", type=Path, default=STORE)
    t = sub.add_parser("table")
    t.add_argument("runs", nargs="+", help="LEVERS=RUN_DIR (already evaluated)")
    t.add_argument("--store", type=Path, default=STORE)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.cmd == "evaluate":
        for d in args.runs:
            print(evaluate(d, args.episodes, store=args.store), flush=True)
        return
    runs, order = [], []
    for item in args.runs:
        levers, _, d = item.rpartition("=")
        runs.append((levers, pickle.loads(stored(Path(d), args.store).read_bytes())))
        order.append(levers)
    print(ablation_table(runs, list(dict.fromkeys(order))))


if __name__ == "__main__":
    main()
