"""ST-CIL adapter through an encoder whose last layer is fine-tuned on the training sentences' behaviours: closed loop.

Run: `OMP_NUM_THREADS=1 .venv/bin/python benchmarks/stcil_finetuned_encoder.py --out FOLDER
[--seeds 3]`. Writes `benchmarks/results/stcil_finetuned_encoder.json` (the layout of
`benchmarks/stcil_adapter.py`'s, whose `measure` trains and measures the run).

A study, not a learner: before the run trains, the last transformer layer of the process's
one all-MiniLM-L6-v2 (`lcil.lang.encoder.default_encoder`) is replaced by a copy trained,
with a behaviour head (`stcil_paraphrase_study.finetune_last_layer`: lr 2e-5, 20 epochs),
on the Multi training sentences that the quick preset pairs with the run's seeds (16 × 8
per behaviour and seed, each seed's own split), less every seed's test sentences (with
independent data one seed's test sentence can be another's training sentence). Every
sentence the run then reads — training, test, new-word, the shipped paraphrases — is
embedded by that encoder. One encoder serves the seeds, so their intervals share it. The
paraphrases never reach the fine-tuning.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
import stcil_adapter
import stcil_paraphrase_study as study
from lcil import lang
from lcil.lang.encoder import default_encoder
from lcil.presets import get_preset
from lcil.train import make_config

RESULTS = Path(__file__).parent / "results" / "stcil_finetuned_encoder.json"
ALGO = "st-cil-adapter"


def training_sentences(seeds: int) -> tuple[list[str], list[int]]:
    """The quick preset's Multi training sentences of every seed of the run, less any seed's test sentence."""
    config = make_config(stcil_adapter.PRESET, algo=ALGO, experiment=stcil_adapter.EXPERIMENT, seeds=seeds)
    names = study.behaviors()
    train: dict[str, int] = {}
    test: set[str] = set()
    for seed in config.seed_list:
        data = config.data_config(seed)
        n_tr = data.n_train
        for i, b in enumerate(names):
            for s in lang.sentences(b, "train", seed=data.seed, n=n_tr * data.sentences_per_trajectory):
                train.setdefault(s, i)
            test.update(lang.sentences(b, "test", seed=data.seed, n=data.trajectories - n_tr))
    kept = [(s, b) for s, b in train.items() if s not in test]
    return [s for s, _ in kept], [b for _, b in kept]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="where the run is trained (a fresh folder)")
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    texts, labels = training_sentences(args.seeds)
    reader = study.Reader()
    t0 = time.perf_counter()
    layer, _ = study.finetune_last_layer(reader, texts, torch.tensor(labels), len(study.behaviors()), seed=0)
    enc = default_encoder()
    enc.model[0].auto_model.encoder.layer[-1].load_state_dict(layer.state_dict())
    enc._cache.clear()  # nothing read through the frozen layer may be reused
    t1 = time.perf_counter()
    out: dict = {
        "command": f"benchmarks/stcil_finetuned_encoder.py --out {args.out} --seeds {args.seeds}",
        "commit": stcil_adapter._commit(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "torch": torch.__version__},
        "load_avg_1min_start": os.getloadavg()[0],
        "preset": stcil_adapter.PRESET,
        "experiment": stcil_adapter.EXPERIMENT,
        "seeds": args.seeds,
        "closed_loop_episodes_per_behavior_and_seed": get_preset(stcil_adapter.PRESET).closed_loop_episodes,
        "paraphrase_episodes_per_paraphrase_and_seed": get_preset(stcil_adapter.PRESET).paraphrase_episodes,
        "finetuning_sentences": len(texts),
        "finetuning_seconds": t1 - t0,
        "learners": {},
    }
    out["learners"][ALGO + "+finetuned-last-layer"] = r = stcil_adapter.measure(ALGO, args.out, args.seeds)
    out["load_avg_1min_end"] = os.getloadavg()[0]
    RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    print("  ".join(f"{k} {r[k]['success']['cell']}" for k in ("test", "new_word", "paraphrases")))
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
