"""Every unknown-word policy on the shipped paraphrases: which default reads everyday words best.

Run: `.venv/bin/python benchmarks/unknown_word_policies.py RUNS_FOLDER [--episodes 2]`, where
RUNS_FOLDER is a `lcil reproduce` output (its `runs/` holds the Multi runs; the quick preset's
is the reference). Writes `benchmarks/results/unknown_word_policies.json`.

For each word-vector learner's Multi run (EL-CIL, L-CIL) and each policy of
`lcil.lang.unknown.CONCRETE_POLICIES` — plus `spelling` without its English-dictionary guard
(how `spelling` worked before the guard: "hang" could become "an") — the 36 shipped
paraphrases are driven from `--episodes` starts per seed (the report's paraphrase section's
starts, `lcil.evaluate.paraphrases.paraphrase_success`), every seed of the run. Per policy:
closed-loop success and following as mean ± 95 % t half-width over seeds (the headline),
the Wilson interval of the episodes pooled over seeds beside it, and the paraphrases refused.
The default, `auto`, is `encoder` where the pretrained encoder is installed, else `spelling`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path
from unittest import mock

import torch

from lcil.evaluate.paraphrases import evaluate_paraphrases
from lcil.evaluate.rates import Rate
from lcil.lang import encoder, unknown
from lcil.metrics.intervals import seed_interval, wilson

RESULTS = Path(__file__).parent / "results" / "unknown_word_policies.json"
LEARNERS = ("elcil", "lcil")
UNGUARDED = "spelling (no dictionary guard)"


def _summary(r: Rate) -> dict:
    t = seed_interval(r.per_seed)
    w = wilson(r.k, r.n)
    return {
        "per_seed": [float(x) for x in r.per_seed],
        "mean": r.mean,
        "seed_t_half_width": (t.high - t.low) / 2,
        "pooled_episodes_wilson": [w.low, w.high],
        "cell": r.cell(),
    }


def _commit() -> str:
    git = ["git", "rev-parse", "--short", "HEAD"]
    return subprocess.run(git, capture_output=True, text=True, cwd=Path(__file__).parent).stdout.strip()


def _run_of(folder: Path, algo: str) -> Path:
    found = sorted(folder.glob(f"runs/multi-confusion__{algo}__*"))
    if not found:
        raise SystemExit(f"{folder}: no Multi run of {algo} under runs/")
    return found[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="a lcil reproduce output folder")
    ap.add_argument("--episodes", type=int, default=2, help="starts per paraphrase and seed (the quick report's: 2)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    policies = [p for p in unknown.CONCRETE_POLICIES if encoder.available() or p not in ("vector", "encoder")]
    out: dict = {
        "command": f"benchmarks/unknown_word_policies.py {args.folder} --episodes {args.episodes}",
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "torch": torch.__version__,
        },
        "load_avg_1min_start": os.getloadavg()[0],
        "episodes_per_paraphrase_and_seed": args.episodes,
        "default": unknown.resolve_policy(unknown.DEFAULT_POLICY),
        "learners": {},
    }
    for algo in LEARNERS:
        run = _run_of(args.folder, algo)
        rows: dict = {}
        for policy in [*policies, UNGUARDED]:
            t0 = time.perf_counter()
            if policy == UNGUARDED:
                with mock.patch.object(unknown, "is_english_word", lambda w: False):
                    r = evaluate_paraphrases(run, "spelling", args.episodes)
            else:
                r = evaluate_paraphrases(run, policy, args.episodes)
            rows[policy] = {
                "success": _summary(r.rate),
                "following": _summary(r.following),
                "refused": sum(r.refused.values()),
                "seconds": time.perf_counter() - t0,
            }
            print(f"{algo:6s} {policy:32s} success {r.rate.cell():22s} following {r.following.cell()}", flush=True)
        out["learners"][algo] = {"run": str(run), "policies": rows}
    out["load_avg_1min_end"] = os.getloadavg()[0]
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
