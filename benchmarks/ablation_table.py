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

or the closed-loop section's detail tables of evaluated runs (success and following per
behaviour, failure kinds, instructed × executed manoeuvre), as `lcil reproduce` writes them:

    .venv/bin/python benchmarks/ablation_table.py details runs/ablation/multi_cil_ego ...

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

from lcil.evaluate.rates import experiment_behaviors
from lcil.evaluate.suite import RunRef, evaluate_run
from lcil.report.ablation import ablation_table
from lcil.report.closed_loop import behavior_table, confusion_tables, failure_table, summary_table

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


def details(evals: list) -> str:
    """The closed-loop section's tables of `evals` (`lcil.report.closed_loop`): the summary,
    success and following per behaviour of every column, failure kinds, the confusion matrices."""
    labels = list(dict.fromkeys(lab for ev in evals for lab, _ in experiment_behaviors(ev)))
    parts = ["### Success / following", summary_table(evals)]
    for lab in labels:
        for what in ("success", "following"):
            parts += [f"### {lab}: {what} per behaviour", behavior_table(evals, lab, what)]
    parts += [
        "### Failure kinds (test sentences)",
        failure_table(evals),
        "### Instructed × executed manoeuvre (test sentences)",
        confusion_tables(evals),
    ]
    return "\n\n".join(parts)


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
    d = sub.add_parser("details")
    d.add_argument("runs", nargs="+", type=Path, help="run folders (already evaluated)")
    d.add_argument("--store", type=Path, default=STORE)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.cmd == "evaluate":
        for d in args.runs:
            print(evaluate(d, args.episodes, store=args.store), flush=True)
        return
    if args.cmd == "details":
        print(details([pickle.loads(stored(d, args.store).read_bytes()) for d in args.runs]))
        return
    runs, order = [], []
    for item in args.runs:
        levers, _, d = item.rpartition("=")
        runs.append((levers, pickle.loads(stored(Path(d), args.store).read_bytes())))
        order.append(levers)
    print(ablation_table(runs, list(dict.fromkeys(order))))


if __name__ == "__main__":
    main()
