"""ST-CIL, its successor ST-CIL adapter and EL-CIL on Multi, side by side: closed loop and the shipped paraphrases.

Run: `.venv/bin/python benchmarks/stcil_adapter.py [--out FOLDER] [--seeds 5]`. Writes
`benchmarks/results/stcil_adapter.json` (after each learner, so a stopped run keeps what it
measured). `--set NAME=VALUE` (repeatable) trains every learner with a setting over the
preset's (e.g. `--set sentences_per_trajectory=64`), `--results PATH` writes elsewhere.

Each learner's Multi run is trained here as the quick preset trains it (`make_config("quick",
...)`: its sizes, the driving levers and, on Multi, the language levers: the behaviour loss
and 8 sentences per trajectory), into `--out` (a finished run there is reused, not
retrained). Then, as the quick report measures them: closed-loop success and following of
every Multi behaviour on its test sentences and its new-word sentences
(`lcil.evaluate.suite.evaluate_run`, the preset's episodes per behaviour and seed, start
seed 0), and on the 36 shipped paraphrases (`lcil.evaluate.paraphrases.evaluate_paraphrases`,
the preset's starts per paraphrase and seed) — as typed for the learners that read text
through the pretrained encoder, under the default unknown-word policy for EL-CIL. Each rate
is the mean over seeds ± the 95 % t half-width (`lcil.metrics.intervals.seed_interval`), the
Wilson interval of the episodes pooled over seeds beside it; the paraphrases' successes are
also kept per behaviour. No paraphrase reaches training:
the learners see the grammar's training sentences only.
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
from lcil.lang import unknown
from lcil.metrics.intervals import seed_interval, wilson
from lcil.presets import get_preset
from lcil.registry import ALGORITHMS
from lcil.train import ConfigError, make_config, train

RESULTS = Path(__file__).parent / "results" / "stcil_adapter.json"
LEARNERS = ("st-cil", "st-cil-adapter", "elcil")
EXPERIMENT = "multi-confusion"
PRESET = "quick"


def _summary(r: Rate) -> dict:
    t = seed_interval(r.per_seed)
    w = wilson(r.k, r.n)
    return {
        "per_seed": [float(x) for x in r.per_seed],
        "mean": r.mean,
        "seed_t_half_width": (t.high - t.low) / 2,
        "pooled_episodes_wilson": [w.low, w.high],
        "episodes": r.n,
        "cell": r.cell(),
    }


def _commit() -> str:
    git = ["git", "rev-parse", "--short", "HEAD"]
    return subprocess.run(git, capture_output=True, text=True, cwd=Path(__file__).parent).stdout.strip()


def measure(algo: str, folder: Path, seeds: int, settings: dict | None = None) -> dict:
    """Train (or reuse) `algo`'s Multi run under the quick preset (with `settings` over it) and measure it."""
    preset = get_preset(PRESET)
    t0 = time.perf_counter()
    config = make_config(PRESET, algo=algo, experiment=EXPERIMENT, seeds=seeds, **(settings or {}))
    run = train(config, folder / algo, progress=False)
    t1 = time.perf_counter()
    ev = evaluate_run(RunRef(algo, EXPERIMENT, Path(run)), preset.closed_loop_episodes, 0, keep_trajectories=False)
    t2 = time.perf_counter()
    policy = "refuse" if ALGORITHMS[algo].reads_text else unknown.resolve_policy(unknown.DEFAULT_POLICY)
    para = evaluate_paraphrases(run, policy, preset.paraphrase_episodes)
    t3 = time.perf_counter()
    out: dict = {
        "label": ALGORITHMS[algo].label,
        "run": str(run),
        "settings_over_preset": settings or {},
        "paraphrases_read": "as typed" if policy == "refuse" else policy,
    }
    for kind in ("test", "new_word"):
        out[kind] = {what: _summary(rate(ev, ev.behaviors, kind, what)) for what in ("success", "following")}
    out["paraphrases"] = {"success": _summary(para.rate), "following": _summary(para.following)}
    out["paraphrases_refused"] = sum(para.refused.values())
    out["paraphrase_successes_per_behavior"] = {
        b: {"successes_per_seed": k, "episodes_per_seed": para.episodes_per_seed[b]} for b, k in para.per_seed.items()
    }
    out["seconds"] = {"train": t1 - t0, "closed_loop": t2 - t1, "paraphrases": t3 - t2}
    return out


def _setting(text: str) -> tuple[str, object]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise SystemExit(f"--set {text!r}: expected NAME=VALUE")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        return name, value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/stcil_adapter"), help="where the runs are trained")
    ap.add_argument("--seeds", type=int, default=get_preset(PRESET).seeds, help="seeds per learner (quick: 5)")
    ap.add_argument("--learners", default=",".join(LEARNERS), help="comma-separated learner ids")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a training setting over the quick preset's, for every learner (VALUE read as JSON, else a string)",
    )
    ap.add_argument("--results", type=Path, default=RESULTS, help="where the JSON results are written")
    args = ap.parse_args()
    settings = dict(_setting(s) for s in args.set)
    torch.set_num_threads(1)
    learners = [a.strip() for a in args.learners.split(",") if a.strip()]
    unknown_ids = [a for a in learners if a not in ALGORITHMS]
    if unknown_ids:
        raise SystemExit(f"unknown learner(s) {unknown_ids}; valid: {', '.join(ALGORITHMS)}")
    for algo in learners:  # a bad --set is a usage error before anything trains
        try:
            make_config(PRESET, algo=algo, experiment=EXPERIMENT, seeds=args.seeds, **settings)
        except ConfigError as e:
            raise SystemExit(f"--set: {e}") from None
    preset = get_preset(PRESET)
    out: dict = {
        "command": f"benchmarks/stcil_adapter.py --out {args.out} --seeds {args.seeds} --learners {','.join(learners)}"
        + "".join(f" --set {s}" for s in args.set)
        + ("" if args.results == RESULTS else f" --results {args.results}"),
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "torch": torch.__version__,
        },
        "load_avg_1min_start": os.getloadavg()[0],
        "preset": PRESET,
        "experiment": EXPERIMENT,
        "seeds": args.seeds,
        "closed_loop_episodes_per_behavior_and_seed": preset.closed_loop_episodes,
        "paraphrase_episodes_per_paraphrase_and_seed": preset.paraphrase_episodes,
        "learners": {},
    }
    for algo in learners:
        out["learners"][algo] = r = measure(algo, args.out, args.seeds, settings)
        out["load_avg_1min_end"] = os.getloadavg()[0]
        args.results.write_text(json.dumps(out, indent=1) + "\n")
        cells = "  ".join(f"{k} {r[k]['success']['cell']}" for k in ("test", "new_word", "paraphrases"))
        print(f"{algo:15s} {cells}", flush=True)
    print(f"wrote {args.results}")


if __name__ == "__main__":
    main()
