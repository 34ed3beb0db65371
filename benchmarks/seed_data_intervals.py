"""Table 8.1's intervals of trained runs: offline test MSE and closed-loop success, with 95 % intervals.

For shared against independent seed data (README, "Independent seeds"): train each learner
both ways, then give this script the run folders (`ALGO=DIR`, one per run):

    lcil train --preset quick --experiment multi-confusion --seeds 5 --threads 1 --algo cil \\
        --seed-data shared --out runs/shared/cil        # and --seed-data independent, other learners
    .venv/bin/python benchmarks/seed_data_intervals.py --episodes 20 \\
        cil=runs/shared/cil cil=runs/indep/cil elcil=runs/shared/elcil ...

Per run: test MSE on T and N at the last epoch (mean ± 95 % t half-width over seeds), and
closed-loop success on the test and new-word sentences and instruction-following at the
start groups' decision points (`lcil.evaluate.suite.evaluate_run`, `--episodes` per behaviour
and seed), as the report's cell: mean ± t half-width over seeds (Wilson interval of the
pooled episodes), in %.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lcil.evaluate.rates import pooled_rate, rate, sensitivity
from lcil.evaluate.suite import RunRef, evaluate_run
from lcil.metrics.intervals import seed_interval
from lcil.train import read_metrics


def _mse(rows: list[dict], key: str) -> str:
    if key not in rows[0]:
        return "–"
    iv = seed_interval([r[key] for r in rows])
    return f"{iv.estimate:.4f} ± {(iv.high - iv.low) / 2:.4f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="ALGO=RUN_DIR")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--experiment", default="multi-confusion")
    args = ap.parse_args()
    print("| learner | data | test MSE T | test MSE N | success T | success N | following |")
    print("|---|---|---|---|---|---|---|")
    for item in args.runs:
        algo, _, d = item.partition("=")
        rows = read_metrics(d)
        last = max(r["epoch"] for r in rows)
        rows = sorted((r for r in rows if r["epoch"] == last), key=lambda r: r["seed"])
        ev = evaluate_run(RunRef(algo, args.experiment, Path(d)), args.episodes, 0, keep_trajectories=False)
        success = {k: rate(ev, ev.behaviors, k).cell() for k in ev.kinds}
        following = pooled_rate(sensitivity(ev), "following").cell()
        data = json.loads((Path(d) / "config.json").read_text()).get("seed_data", "shared")  # older runs: shared
        print(
            f"| {algo} | {data} | {_mse(rows, 'test_mse')} | {_mse(rows, 'new_word_mse')} | "
            f"{success.get('test', '–')} | {success.get('new_word', '–')} | {following} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
