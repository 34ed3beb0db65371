"""How many everyday sentences a training trajectory takes, chosen without the test set.

    .venv/bin/python benchmarks/everyday_sentences_study.py --out /tmp/everyday --seeds 3 \\
        --variants 0,1,2,4

The shipped paraphrases are the test set of everyday sentences, so they choose nothing here.
The ST-CIL adapter's Multi run is trained as the quick preset trains it, with each variant's
number of everyday sentences per training trajectory (`everyday_sentences`), on the first
20 of each behaviour's 30 everyday training sentences (`scenarios/everyday_training.toml`); its
last 10 are held out as the validation set. Each run is then driven, as the quick report
drives it, on the grammar's test sentences (`lcil.evaluate.suite.evaluate_run`) and on the
held-out everyday sentences, read as the paraphrases are
(`lcil.evaluate.paraphrases.evaluate_paraphrases`, the preset's episodes per sentence and
seed). Writes `benchmarks/results/everyday_sentences_study.json` (or `--results`): per
variant, success and following per seed on both.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import torch

from lcil.evaluate.paraphrases import evaluate_paraphrases
from lcil.evaluate.rates import Rate, rate
from lcil.evaluate.suite import RunRef, evaluate_run
from lcil.presets import get_preset
from lcil.train import data, make_config, train

RESULTS = Path(__file__).parent / "results" / "everyday_sentences_study.json"
ALGO, EXPERIMENT, PRESET = "st-cil-adapter", "multi-confusion", "quick"
VALIDATION = 10
"""Everyday sentences of each behaviour held out (its last ones) to choose the variant on."""


def _summary(r: Rate) -> dict:
    return {"per_seed": [float(x) for x in r.per_seed], "k": r.k, "n": r.n, "cell": r.cell()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="where the runs are trained (a finished one is reused)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--variants", default="0,1,2,4", help="everyday sentences per training trajectory, comma-separated")
    ap.add_argument("--results", type=Path, default=RESULTS)
    args = ap.parse_args()
    variants = [int(v) for v in args.variants.split(",")]
    torch.set_num_threads(1)
    written = data.load_everyday_sentences()
    trained = {b: v[:-VALIDATION] for b, v in written.items()}
    held_out = {b: v[-VALIDATION:] for b, v in written.items()}
    # The runs read only the first sentences of each behaviour; the data cache is not used, so no
    # dataset built from the whole file is read back.
    data.load_everyday_sentences = lambda path=None: trained
    preset = get_preset(PRESET)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    out: dict = {
        "command": f"benchmarks/everyday_sentences_study.py --out {args.out} --seeds {args.seeds} "
        f"--variants {args.variants}",
        "commit": commit,
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "load_avg_1min_start": os.getloadavg()[0],
        "learner": ALGO,
        "preset": PRESET,
        "seeds": args.seeds,
        "trained_sentences_per_behavior": len(next(iter(trained.values()))),
        "held_out_sentences_per_behavior": VALIDATION,
        "closed_loop_episodes_per_behavior_and_seed": preset.closed_loop_episodes,
        "episodes_per_held_out_sentence_and_seed": preset.paraphrase_episodes,
        "variants": {},
    }
    for k in variants:
        config = make_config(PRESET, algo=ALGO, experiment=EXPERIMENT, seeds=args.seeds, everyday_sentences=k)
        run = Path(train(config, args.out / f"everyday-{k}", progress=False))
        ev = evaluate_run(RunRef(ALGO, EXPERIMENT, run), preset.closed_loop_episodes, 0, keep_trajectories=False)
        held = evaluate_paraphrases(run, "refuse", preset.paraphrase_episodes, paraphrases=held_out)
        row = {
            "test": {w: _summary(rate(ev, ev.behaviors, "test", w)) for w in ("success", "following")},
            "held_out_everyday": {"success": _summary(held.rate), "following": _summary(held.following)},
        }
        out["variants"][str(k)] = row
        out["load_avg_1min_end"] = os.getloadavg()[0]
        args.results.write_text(json.dumps(out, indent=1) + "\n")
        print(
            f"everyday_sentences={k}: test {row['test']['success']['cell']}  "
            f"held-out everyday {row['held_out_everyday']['success']['cell']}",
            flush=True,
        )
    print(f"wrote {args.results}")


if __name__ == "__main__":
    main()
