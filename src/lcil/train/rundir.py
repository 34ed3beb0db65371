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
| `tensorboard/` | optional: TensorBoard event files mirroring `metrics.jsonl` and the config (`lcil train --log tensorboard`); `metrics.jsonl` stays the source of truth |

Every other module asks a `RunDir` for a path, or to read or write one of them, instead of
spelling a file name. Checkpoints are read with weights-only deserialisation (no pickled
code runs); an unusable one raises `CheckpointError`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcil.files import atomic_copy, atomic_torch_save, atomic_write_text
from lcil.lang.word2vec import WordVectors
from lcil.models import ModelSpec, SeedPolicyNet, build_model
from lcil.train.config import TrainConfig
from lcil.train.data import Dataset

CHECKPOINT_FORMAT = 1
#: Config fields that may differ when a run folder is resumed (they do not change the numbers).
RESUMABLE_FIELDS = frozenset({"epochs", "device"})


class RunConfigMismatchError(ValueError):
    """A run folder holds a run of a different config; it is never resumed with this one."""


class CheckpointError(ValueError):
    """A checkpoint that is corrupt, truncated or from an incompatible version."""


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
    #: The vocabulary and word vectors: what a run trained on the same sentences shares.
    LANGUAGE_FILES = (VOCAB, WORD_VECTORS)
    #: The training state after the last epoch: what a warm-started run continues from.
    RESUME_FILES = (CHECKPOINT, METRICS)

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

    @property
    def tensorboard(self) -> Path:
        """TensorBoard event files mirroring metrics.jsonl and config.json (`lcil train --log tensorboard`)."""
        return self.path / "tensorboard"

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

    def check_config(self, config: TrainConfig) -> None:
        """Write `config.json`; `RunConfigMismatchError` if the folder holds a run of another
        config (only `RESUMABLE_FIELDS` may differ)."""
        new = config.to_dict()
        if self.config.exists():
            old = json.loads(self.config.read_text())
            diff = sorted(k for k in set(old) | set(new) if k not in RESUMABLE_FIELDS and old.get(k) != new.get(k))
            if diff:
                details = "; ".join(f"{k}: folder has {old.get(k)!r}, asked {new.get(k)!r}" for k in diff)
                raise RunConfigMismatchError(
                    f"{self.path} holds a run with a different config ({details}); use another --out folder"
                )
        atomic_write_text(self.config, json.dumps(new, indent=2) + "\n")

    # --- the checkpoint ----------------------------------------------------------------

    @property
    def has_checkpoint(self) -> bool:
        return self.checkpoint.exists()

    def load_checkpoint(self) -> dict:
        """The checkpoint (`load_checkpoint`)."""
        return load_checkpoint(self.checkpoint)

    def save_checkpoint(self, state: Mapping[str, Any]) -> None:
        """Write the checkpoint atomically, stamped with `CHECKPOINT_FORMAT`."""
        atomic_torch_save({"format": CHECKPOINT_FORMAT, **state}, self.checkpoint)

    def restore_model(self) -> SeedPolicyNet:
        """The seed-batched model of the checkpoint (CPU)."""
        return restore_model(self.load_checkpoint(), self.checkpoint)

    # --- the data and the language ---------------------------------------------------------

    @property
    def has_data(self) -> bool:
        """The dataset and the vocabulary are cached here (a resumed run reads them)."""
        return self.dataset.exists() and self.vocab.exists()

    def load_dataset(self) -> Dataset:
        return Dataset.load(self.dataset)

    def save_dataset(self, dataset: Dataset) -> None:
        dataset.save(self.dataset)

    def load_vocab(self) -> tuple[list[str], np.ndarray] | None:
        """(words, vectors) the sentences were encoded with; None if the folder has none."""
        if not self.vocab.exists():
            return None
        try:
            vocab = torch.load(self.vocab, map_location="cpu", weights_only=True)
            return list(vocab["words"]), vocab["vectors"].numpy()
        except Exception as e:
            raise CheckpointError(f"{self.vocab}: unreadable vocabulary ({type(e).__name__}: {e})") from e

    def save_vocab(self, words: Iterable[str], vectors: np.ndarray) -> None:
        atomic_torch_save({"words": list(words), "vectors": torch.tensor(np.array(vectors, dtype=np.float32))}, self.vocab)

    def load_word_vectors(self) -> WordVectors | None:
        """The run's `lcil.lang.WordVectors` (None for runs on caller-made data)."""
        return WordVectors.load(self.word_vectors) if self.word_vectors.exists() else None

    def save_word_vectors(self, wv: WordVectors) -> None:
        wv.save(self.word_vectors)

    def copy_to(self, other: RunDir, names: Iterable[str]) -> None:
        """Copy the files `names` (e.g. `LANGUAGE_FILES`) that exist here into `other`, atomically."""
        for name in names:
            if (self.path / name).exists():
                atomic_copy(self.path / name, other.path / name)


# --- the same, from a path (the package's public functions) ------------------------------


def read_metrics(run_dir: str | os.PathLike) -> list[dict]:
    """The rows of a run's metrics file (one per epoch per seed, `lcil.train.METRICS`)."""
    rd = RunDir(run_dir)
    if not rd.metrics.exists():
        raise FileNotFoundError(rd.metrics)
    return rd.read_metrics()


def load_word_vectors(run_dir: str | os.PathLike) -> WordVectors | None:
    """The run's `lcil.lang.WordVectors` (None for runs on caller-made data)."""
    return RunDir(run_dir).load_word_vectors()


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint with weights-only deserialisation; `CheckpointError` if unusable."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"{path}: no checkpoint (has the run finished an epoch?)")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(f"{path}: corrupt or truncated checkpoint ({type(e).__name__}: {e})") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointError(f"{path}: not an lcil checkpoint of format {CHECKPOINT_FORMAT} (found {found!r})")
    missing = [k for k in ("epoch", "config", "spec", "seeds", "model", "behaviors") if k not in ckpt]
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {missing}")
    return ckpt


def restore_model(ckpt: dict, path: str | os.PathLike = "checkpoint") -> SeedPolicyNet:
    """Rebuild the seed-batched model of a checkpoint (CPU); `CheckpointError` if incompatible."""
    try:
        model = build_model(ModelSpec.from_dict(ckpt["spec"]))
        model.load_state_dict(ckpt["model"])
    except Exception as e:
        raise CheckpointError(f"{path}: checkpoint does not fit the model ({type(e).__name__}: {e})") from e
    return model
