"""Experiment tracking where researchers look: a run's metrics mirrored to TensorBoard.

`TensorBoardMirror(run_dir).sync()` writes every row of the run's `metrics.jsonl` (one
per epoch and seed: losses, test errors, BLEU, and any closed-loop probe columns) as
scalars `<metric>/seed_<s>` at step = epoch, and the run's `config.json` as the text
`config`, into `RunDir.tensorboard` (`<run>/tensorboard/`). `metrics.jsonl` stays the
source of truth: the mirror starts afresh from it each time it is opened (a resumed run
gets one consistent event log), and `sync()` adds the rows written since. `lcil train
--log tensorboard` calls it after every epoch. TensorBoard is an optional extra
(`pip install tensorboard`), loaded lazily.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Optional

from lcil.train.rundir import RunDir

#: The trackers `lcil train --log` accepts.
TRACKERS = ("tensorboard",)
_NOT_METRICS = ("epoch", "seed")


class TrackingError(ValueError):
    """A tracker that is unknown or whose package is missing."""


def _summary_writer():
    try:
        from torch.utils.tensorboard import SummaryWriter  # lazily: needs the optional tensorboard package
    except ImportError as e:
        raise TrackingError("--log tensorboard needs tensorboard: pip install tensorboard") from e
    return SummaryWriter


class TensorBoardMirror:
    """Mirrors a run folder's metrics and config into TensorBoard event files."""

    def __init__(self, run_dir) -> None:
        self._writer_class = _summary_writer()  # fails here, before any training, if tensorboard is missing
        self.run = RunDir(run_dir)
        self._writer = None  # opened at the first sync: the folder is then a run's (config.json written)
        self._written: set[tuple[int, int]] = set()
        self._config_written = False

    def _open(self):
        if self._writer is None:
            shutil.rmtree(self.run.tensorboard, ignore_errors=True)  # rebuilt from metrics.jsonl
            self.run.tensorboard.mkdir(parents=True, exist_ok=True)
            self._writer = self._writer_class(log_dir=str(self.run.tensorboard))
        return self._writer

    @property
    def log_dir(self) -> Path:
        return self.run.tensorboard

    def sync(self, epoch: Optional[int] = None) -> int:
        """Write the metric rows not yet mirrored (and the config, once); returns how many.

        `epoch` is ignored: the signature of `lcil.train.train`'s `on_epoch_end` hooks."""
        writer = self._open()
        if not self._config_written and self.run.config.exists():
            config = json.loads(self.run.config.read_text())
            writer.add_text("config", "```\n" + json.dumps(config, indent=2, sort_keys=True) + "\n```", 0)
            self._config_written = True
        new = 0
        for row in self.run.read_metrics():
            key = (int(row["epoch"]), int(row.get("seed", 0)))
            if key in self._written:
                continue
            for name, value in row.items():
                if name in _NOT_METRICS or isinstance(value, bool) or not isinstance(value, (int, float)):
                    continue
                if math.isfinite(value):
                    writer.add_scalar(f"{name}/seed_{key[1]}", float(value), key[0])
            self._written.add(key)
            new += 1
        writer.flush()
        return new

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()

    def __enter__(self) -> "TensorBoardMirror":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_tracker(name: Optional[str], run_dir) -> Optional[TensorBoardMirror]:
    """The tracker `--log name` asks for (None: none); `TrackingError` for an unknown name."""
    if name is None:
        return None
    if name not in TRACKERS:
        raise TrackingError(f"unknown tracker {name!r}; trackers: {', '.join(TRACKERS)}")
    return TensorBoardMirror(run_dir)


__all__ = ["TRACKERS", "TensorBoardMirror", "TrackingError", "make_tracker"]
