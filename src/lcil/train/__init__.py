"""Training: all seeds of one algorithm as one batched model, resumable, with per-epoch metrics.

```python
from lcil.train import make_config, train
run = train(make_config("smoke", algo="lcil", experiment="multi-confusion", seeds=2), "runs/demo")
```

| module | what |
|---|---|
| `config` | `TrainConfig` (every setting, one docstring each), `make_config` (from `lcil.presets`) |
| `data` | the datasets D, T and N of each experiment |
| `demos` | demonstrations brought in (`lcil train --demos`): a Minari dataset or `lcil world`'s files |
| `rundir` | `RunDir`: the run folder's files (config check, metrics, checkpoint, vocabulary, done) |
| `offline` | the per-epoch metrics on each split (`METRICS`) |
| `freezer` | per-seed encoder freezing of the "f" variants |
| `seeded` | independent seeds: each seed's own data, batched as one model |
| `loop` | `train`, `train_epoch`, `make_optimizer`: the batched, resumable loop |
| `divergence` | `TrainingDivergedError`: a loss or weights no longer finite |

This package re-exports the public names of its modules, so `lcil.train.train` and the
others keep their old addresses.
"""

from lcil.train.config import ConfigError, TrainConfig, make_config
from lcil.train.divergence import TrainingDivergedError
from lcil.train.freezer import Freezer
from lcil.train.loop import (
    PROBE_METRICS,
    EpochContext,
    EvalHook,
    condition_ids,
    make_optimizer,
    model_spec,
    train,
    train_epoch,
)
from lcil.train.offline import METRICS, decode_sentences, evaluate, evaluate_split
from lcil.train.rundir import (
    CHECKPOINT_FORMAT,
    RESUMABLE_FIELDS,
    CheckpointError,
    NotARunDirError,
    RunConfigMismatchError,
    RunDir,
    RunDirIntegrityError,
    load_checkpoint,
    load_word_vectors,
    read_metrics,
    restore_model,
)

__all__ = [
    "CHECKPOINT_FORMAT",
    "METRICS",
    "PROBE_METRICS",
    "RESUMABLE_FIELDS",
    "CheckpointError",
    "ConfigError",
    "EpochContext",
    "EvalHook",
    "Freezer",
    "NotARunDirError",
    "RunConfigMismatchError",
    "RunDir",
    "RunDirIntegrityError",
    "TrainConfig",
    "TrainingDivergedError",
    "condition_ids",
    "decode_sentences",
    "evaluate",
    "evaluate_split",
    "load_checkpoint",
    "load_word_vectors",
    "make_config",
    "make_optimizer",
    "model_spec",
    "read_metrics",
    "restore_model",
    "train",
    "train_epoch",
]
