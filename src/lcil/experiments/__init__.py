"""# The thesis's experiments (Table 7.1): the grid of runs, training it, reading it, the report

| module | what |
|---|---|
| `grid` | the runs of a preset (`RunSpec`, `ReadPoint`), their `TrainConfig`s and folder names (config hash) |
| `runner` | `run_grid`: trains the grid under `OUT/runs/`, resuming, optionally in worker processes |
| `deviations` | how a preset's runs differ from the thesis's record (`lcil.thesis`), and the readings they take |
| `results` | Table 8.1's numbers, curves, BLEU and sentence embeddings read from the runs |
| `rollouts` | seed-0 rollouts of the runs for Figs. 15–17 |
| `closed_loop` | the closed-loop section: DAgger rounds, evaluation, `closed_loop.json` |
| `ablation` | a preset's ablation (each lever on and off): its runs' evaluation, `ablation.json`, its section |
| `paraphrases` | which runs drive the shipped paraphrases under which unknown-word policies, `paraphrases.json` |
| `recombination` | the recombination and transfer splits: ambiguity check, branch choice, swap, table rows |
| `parallel` | the one worker pool (training runs, DAgger rounds, evaluations, figures) |
| `stages` | one stage of jobs: in the pool, or its evaluations and DAgger rounds on an executor |
| `ray_grid` | the runs, DAgger rounds and evaluations as Ray tasks |
| `studies` | what `lcil reproduce` measures and reports after training: one module per study |
| `reproduce` | `lcil reproduce`: train the grid, run the studies, write `report.md` |
| `worlds` | `lcil reproduce --preset babyai`: another world's grid trained, collected, its `report.md` |

The experiments, algorithms and Table 8.1's columns are `lcil.registry`'s; the presets
`lcil.presets`'. The names below are re-exported for the CLI, the tests and the benchmarks.
"""

from lcil.device import default_jobs, default_threads
from lcil.experiments.deviations import deviations, readings
from lcil.experiments.grid import (
    ReadPoint,
    RunSpec,
    ablation_grid,
    config_dict,
    config_hash,
    grid,
    run_dir_name,
    train_config,
)
from lcil.experiments.reproduce import reproduce
from lcil.experiments.results import EmbeddingResults, OfflineResults, metric_curves, read_embeddings, read_offline
from lcil.experiments.rollouts import RolloutSet, rollouts, test_starts
from lcil.experiments.runner import RunRecord, run_grid
from lcil.presets import PRESETS, Preset, UnknownPresetError, get_preset

__all__ = [
    "PRESETS",
    "EmbeddingResults",
    "OfflineResults",
    "Preset",
    "ReadPoint",
    "RolloutSet",
    "RunRecord",
    "RunSpec",
    "UnknownPresetError",
    "ablation_grid",
    "config_dict",
    "config_hash",
    "default_jobs",
    "default_threads",
    "deviations",
    "get_preset",
    "grid",
    "metric_curves",
    "read_embeddings",
    "read_offline",
    "readings",
    "reproduce",
    "rollouts",
    "run_dir_name",
    "run_grid",
    "test_starts",
    "train_config",
]
