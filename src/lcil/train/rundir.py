"""A run folder: the one object that knows its files.

| file | what |
|---|---|
| `config.json` | the full `TrainConfig`; a folder is only resumed with the same config (`epochs` and `device` may differ) |
| `dataset.pt` | the generated dataset, so resuming never regenerates it |
| `vocab.pt`, `word_vectors.npz` | the vocabulary and word vectors the sentences were encoded with |
| `metrics.jsonl` | one JSON line per epoch per seed (`lcil.train.METRICS`) |
| `checkpoint.pt` | model, optimiser, RNG and freeze state after the last finished epoch, written atomically |
| `done` | written when the configured epochs are finished |
| `dagger_<k>/`, `dagger.json` | DAgger rounds trained from this run (`lcil.dagger`) and their summary |

Every other module asks a `RunDir` for a path instead of spelling a file name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from lcil.files import atomic_write_text


class RunDir:
    """The files of one training run's folder."""

    CONFIG = "config.json"
    DATASET = "dataset.pt"
    VOCAB = "vocab.pt"
    WORD_VECTORS = "word_vectors.npz"
    METRICS = "metrics.jsonl"
    CHECKPOINT = "checkpoint.pt"
    DONE = "done"
    DAGGER_SUMMARY = "dagger.json"
    DAGGER_ROUND_PREFIX = "dagger_"

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RunDir) and self.path == other.path

    def __hash__(self) -> int:
        return hash(self.path)

    @property
    def name(self) -> str:
        return self.path.name

    # --- the files ---------------------------------------------------------------------

    @property
    def config(self) -> Path:
        return self.path / self.CONFIG

    @property
    def dataset(self) -> Path:
        return self.path / self.DATASET

    @property
    def vocab(self) -> Path:
        return self.path / self.VOCAB

    @property
    def word_vectors(self) -> Path:
        return self.path / self.WORD_VECTORS

    @property
    def metrics(self) -> Path:
        return self.path / self.METRICS

    @property
    def checkpoint(self) -> Path:
        return self.path / self.CHECKPOINT

    @property
    def done(self) -> Path:
        return self.path / self.DONE

    @property
    def dagger_summary(self) -> Path:
        return self.path / self.DAGGER_SUMMARY

    def dagger_round(self, k: int) -> RunDir:
        """The folder of DAgger round `k` (≥ 1) trained from this run."""
        if k < 1:
            raise ValueError(f"DAgger rounds count from 1, got {k}")
        return RunDir(self.path / f"{self.DAGGER_ROUND_PREFIX}{k}")

    def dagger_rounds(self) -> list[RunDir]:
        """The DAgger rounds present, in order (round k's folder exists for k = 1, 2, ...)."""
        out: list[RunDir] = []
        while (r := self.dagger_round(len(out) + 1)).path.is_dir():
            out.append(r)
        return out

    # --- state -------------------------------------------------------------------------

    @property
    def is_done(self) -> bool:
        """The trainer finished every configured epoch here."""
        return self.done.exists()

    @property
    def has_started(self) -> bool:
        """At least one epoch's metrics were written."""
        return self.metrics.exists()

    def mark_done(self, epochs: int) -> None:
        atomic_write_text(self.done, json.dumps({"epochs": epochs}) + "\n")

    def clear_done(self) -> None:
        self.done.unlink(missing_ok=True)

    def read_metrics(self, upto_epoch: int | None = None) -> list[dict]:
        """The rows of `metrics.jsonl` (none if absent), up to `upto_epoch` if given."""
        if not self.metrics.exists():
            return []
        rows = [json.loads(line) for line in self.metrics.read_text().splitlines() if line.strip()]
        return rows if upto_epoch is None else [r for r in rows if r["epoch"] <= upto_epoch]

    def write_metrics(self, rows: list[dict]) -> None:
        atomic_write_text(self.metrics, "".join(json.dumps(r) + "\n" for r in rows))
