"""Estimate the wall time of `lcil reproduce --preset thesis` from a few epochs per run.

Every run of the thesis grid (Table 7.1 at Table 6.1's settings: 100 trajectories per
behaviour, every step, batch 128, 10 seeds, 5 for BC, composite runs shared and 200 epochs
long) is trained for `--epochs` epochs (default 1) in a scratch folder, with the torch
thread count `lcil reproduce` uses. The estimate of one run is

    data + its full epoch count × the mean measured epoch time

where `data` is the measured time before the first epoch (demonstrations, word vectors,
model set-up), and the grid's is the sum over runs (one training process) and the
makespan of longest-first scheduling on `--jobs` processes. Evaluation each epoch is part
of the epoch time, as in a real run; the report's figures and the closed-loop section are
not included. On a shared machine the numbers are pessimistic.

    .venv/bin/python benchmarks/estimate_thesis_grid.py [--epochs 1] [--jobs 2]

Writes benchmarks/results/estimate_thesis_grid.json.

`--rescale` trains nothing: it takes the last measured estimate and multiplies each run's
epoch time by the ratio `benchmarks/bench_train.py` measured side by side, in one process,
between the trainer's current GRU path and the stepwise one that estimate was measured
with (`grid.*.epoch_s / epoch_s_stepwise`, mean over the experiments of the run's model
family; BC and CIL have no GRU and keep their time). For a machine too busy to train the
grid's epochs in reasonable time: the ratio survives the load, absolute times do not.
Writes benchmarks/results/estimate_thesis_grid_rescaled.json.
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import torch

from lcil.device import default_threads
from lcil.experiments import grid, train_config
from lcil.files import atomic_write_json
from lcil.presets import get_preset
from lcil.registry import get_algorithm
from lcil.train import read_metrics, train

RESULTS = Path(__file__).parent / "results"


def makespan(seconds: list[float], jobs: int) -> float:
    """Longest-first scheduling of runs on `jobs` processes."""
    loads = [0.0] * max(1, jobs)
    for t in sorted(seconds, reverse=True):
        heapq.heapreplace(loads, loads[0] + t)
    return max(loads)


def rescale(estimate: dict, bench: dict) -> dict:
    """`estimate` (estimate_thesis_grid.json) with GRU families' epochs scaled by bench_train's ratios."""
    ratios: dict[str, list[float]] = {}
    for key, row in bench["grid"].items():
        family = key.split("/")[1]
        if "epoch_s_stepwise" in row and family in ("elcil", "lcil"):
            ratios.setdefault(family, []).append(row["epoch_s"] / row["epoch_s_stepwise"])
    factor = {f: sum(v) / len(v) for f, v in ratios.items()}
    rows = []
    for r in estimate["runs"]:
        f = factor.get(get_algorithm(r["algo"]).family, 1.0)
        rows.append(
            {**r, "epoch_s": r["epoch_s"] * f, "estimate_s": r["data_s"] + r["epochs"] * r["epoch_s"] * f, "factor": f}
        )
    serial = sum(r["estimate_s"] for r in rows)
    return {
        "derived_from": ["estimate_thesis_grid.json", "bench_train.json"],
        "factors": factor,
        "jobs": estimate["jobs"],
        "serial_s": serial,
        "makespan_s": makespan([r["estimate_s"] for r in rows], estimate["jobs"]),
        "measured_serial_s": estimate["serial_s"],
        "measured_makespan_s": estimate["makespan_s"],
        "runs": rows,
        "load_avg_1min": os.getloadavg()[0],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--epochs", type=int, default=1, help="epochs measured per run")
    ap.add_argument("--jobs", type=int, default=2, help="parallel training processes for the makespan")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: as lcil reproduce)")
    ap.add_argument(
        "--rescale",
        action="store_true",
        help="train nothing: rescale the last estimate by bench_train.json's side-by-side ratios",
    )
    args = ap.parse_args()
    if args.rescale:
        result = rescale(
            json.loads((RESULTS / "estimate_thesis_grid.json").read_text()),
            json.loads((RESULTS / "bench_train.json").read_text()),
        )
        out = RESULTS / "estimate_thesis_grid_rescaled.json"
        atomic_write_json(out, result)
        print(
            f"factors {result['factors']}; grid, one process: {result['serial_s'] / 3600:.1f} h (measured "
            f"{result['measured_serial_s'] / 3600:.1f} h); {result['jobs']} processes (longest first): "
            f"{result['makespan_s'] / 3600:.1f} h (measured {result['measured_makespan_s'] / 3600:.1f} h); wrote {out}"
        )
        return
    threads = default_threads() if args.threads is None else args.threads
    torch.set_num_threads(threads)
    preset = get_preset("thesis")
    rows = []
    with tempfile.TemporaryDirectory(prefix="lcil-thesis-estimate-") as tmp:
        for spec in grid(preset):
            full = train_config(spec, preset, device="cpu")
            cfg = type(full).from_dict({**full.to_dict(), "epochs": args.epochs})
            run_dir = Path(tmp) / f"{spec.train_experiment}__{spec.algo}"
            t0 = time.perf_counter()
            train(cfg, run_dir, progress=False)
            total = time.perf_counter() - t0
            per_epoch = {r["epoch"]: r["seconds"] for r in read_metrics(run_dir)}
            epoch_s = sum(per_epoch.values()) / len(per_epoch)
            data_s = total - sum(per_epoch.values())
            est = data_s + spec.epochs * epoch_s
            ds = torch.load(run_dir / "dataset.pt", weights_only=True)
            n_train = int(ds["splits"]["train"]["states"].shape[0])
            rows.append(
                {
                    "experiment": spec.train_experiment,
                    "algo": spec.algo,
                    "seeds": spec.seeds,
                    "epochs": spec.epochs,
                    "train_samples": n_train,
                    "data_s": data_s,
                    "epoch_s": epoch_s,
                    "estimate_s": est,
                }
            )
            print(
                f"{spec.train_experiment:20s} {spec.algo:8s} seeds {spec.seeds:2d}  samples {n_train:6d}  "
                f"data {data_s:6.1f} s  epoch {epoch_s:7.1f} s  × {spec.epochs} → {est / 3600:6.2f} h",
                flush=True,
            )
    serial = sum(r["estimate_s"] for r in rows)
    span = makespan([r["estimate_s"] for r in rows], args.jobs)
    print(f"grid, one process: {serial / 3600:.1f} h; {args.jobs} processes (longest first): {span / 3600:.1f} h")
    result = {
        "measured_epochs_per_run": args.epochs,
        "threads": threads,
        "jobs": args.jobs,
        "serial_s": serial,
        "makespan_s": span,
        "runs": rows,
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "torch": torch.__version__,
            "load_avg_1min": os.getloadavg()[0],
        },
    }
    out = Path(__file__).parent / "results" / "estimate_thesis_grid.json"
    out.parent.mkdir(exist_ok=True)
    fd, tmpf = tempfile.mkstemp(dir=out.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(result, fh, indent=2)
    os.replace(tmpf, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
