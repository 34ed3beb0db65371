"""A run folder: the one object that knows its files.

- `config.json`: the full `TrainConfig`; a folder is only resumed with the same config
  (`epochs` and `device` may differ)
- `dataset.pt`: the generated dataset, so resuming never regenerates it
- `vocab.pt`, `word_vectors.npz`: the vocabulary and word vectors the sentences were encoded with
- `metrics.jsonl`: one JSON line per epoch per seed (`lcil.train.METRICS`)
- `checkpoint.pt`: model, optimiser, RNG and freeze state after the last finished epoch,
  written atomically
- `done`: written when the configured epochs are finished: the epochs and the seeds
- `manifest.json`: the SHA-256 of each file above, rewritten atomically with each of them
- `lcil.json`: lcil's mark on the folder (`lcil.train.marker`): a run folder, with a manifest
- `lock`: the writer's lock file (`lcil.files.FolderLock`): pid, host and command of the last holder
- `seed_data/seed-<k>/`: independent-data runs: seed k's own dataset, vocabulary and word
  vectors, with their manifest (`lcil.train.seeded`; the first seed's are the folder's own)
- `dagger_<k>/`, `dagger.json`: DAgger rounds trained from this run (`lcil.dagger`) and their summary
- `tensorboard/`: optional: TensorBoard event files mirroring `metrics.jsonl` and the config
  (`lcil train --log tensorboard`); `metrics.jsonl` stays the source of truth
- `mlruns/`: optional: the same in a local MLflow store (`lcil train --log mlflow`)

Every other module asks a `RunDir` for a path, or to read or write one of them, instead of
spelling a file name. Checkpoints are read with weights-only deserialisation (no pickled
code runs); an unusable one raises `CheckpointError`.

## Trust

- Only lcil's folders: `check_usable` (before the trainer writes anything) and `reset`
  refuse a folder that is not new, empty or an lcil run folder (marked as one, or from before
  the marker with an lcil manifest or checkpoint): a user's folder is never written into or emptied.
- One writer: `lock()` (the trainer holds it while it trains); a second process refuses at
  once with `lcil.files.FolderLockedError`, naming the holder.
- Integrity: every write of a run file goes through `_commit`, which stages the new files,
  records their hashes in the manifest as *pending*, moves them into place, then records
  them as current. So after a kill at any moment each file matches either its current or
  its pending hash, and anything else (flipped bytes, a truncated or edited file) fails
  `verify` with `RunDirIntegrityError`, naming the file. A folder without a manifest
  (written before it existed) is "legacy": read unverified, as before; but one whose marker
  records a manifest lost it, and fails `verify` too (`lcil.train.manifest`).
- Completeness: `done` records the epochs and seeds finished, and the metrics are checked
  to hold every (epoch, seed) before they are used (`check_metrics`).
- The checkpoint carries `config_hash` (`config_fingerprint`): a checkpoint of another
  config is never resumed.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcil.files import (
    LOCK_NAME,
    FolderLock,
    atomic_write_text,
    commit,
    is_temp_name,
    remove_stale_temps,
    temp_path,
)
from lcil.lang.word2vec import WordVectors, WordVectorsFileError
from lcil.models import SeedPolicyNet
from lcil.train.completion import check_complete, done_text, metrics_text, parse_done, parse_metrics
from lcil.train.config import TrainConfig
from lcil.train.data import Dataset, DatasetFileError
from lcil.train.divergence import check_checkpoint_weights

# The checks a run folder's files go through, kept in their own module (re-exported here).
from lcil.train.integrity import (
    CHECKPOINT_FORMAT,
    MANIFEST_FORMAT,
    CheckpointError,
    NotARunDirError,
    RunConfigMismatchError,
    RunDirIntegrityError,
    check_checkpoint_config,
    config_differences,
    config_fingerprint,
    file_sha256,
    load_checkpoint,
    restore_model,
    with_new_defaults,
)
from lcil.train.integrity import RESUMABLE_FIELDS as RESUMABLE_FIELDS
from lcil.train.manifest import check_files, read_manifest
from lcil.train.marker import MARKER_NAME, RUN_FOLDER, Marker, read_marker, write_marker


class RunDir:
    """The files of one training run's folder."""

    CONFIG = "config.json"
    DATASET = "dataset.pt"
    VOCAB = "vocab.pt"
    WORD_VECTORS = "word_vectors.npz"
    SENTENCE_EMBEDDINGS = "sentence_embeddings.pt"
    METRICS = "metrics.jsonl"
    CHECKPOINT = "checkpoint.pt"
    DONE = "done"
    DAGGER_SUMMARY = "dagger.json"
    TENSORBOARD = "tensorboard"  # a folder derived from metrics.jsonl (lcil.interop.tracking): not in the manifest
    MLFLOW = "mlruns"  # the same, for MLflow
    MANIFEST = "manifest.json"
    MARKER = MARKER_NAME  # lcil's mark on its folders (`lcil.train.marker`): not in the manifest
    LOCK = LOCK_NAME
    DAGGER_ROUND_PREFIX = "dagger_"
    SEED_DATA = "seed_data"
    #: The files the manifest covers.
    TRACKED = (CONFIG, DATASET, VOCAB, WORD_VECTORS, SENTENCE_EMBEDDINGS, METRICS, CHECKPOINT, DONE)
    #: The vocabulary, word vectors and (ST-CIL) sentence embeddings: what a run trained on
    #: the same sentences shares.
    LANGUAGE_FILES = (VOCAB, WORD_VECTORS, SENTENCE_EMBEDDINGS)
    #: The training state after the last epoch: what a warm-started run continues from.
    RESUME_FILES = (CHECKPOINT, METRICS)
    #: Names that are folders in a run folder (any other known name is a file).
    FOLDERS = (TENSORBOARD, MLFLOW, SEED_DATA)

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
        return self.path / self.TENSORBOARD

    @property
    def mlflow(self) -> Path:
        """The local MLflow store mirroring metrics.jsonl and config.json (`lcil train --log mlflow`)."""
        return self.path / self.MLFLOW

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

    @property
    def manifest(self) -> Path:
        return self.path / self.MANIFEST

    # --- one writer, known files --------------------------------------------------------

    def lock(self) -> FolderLock:
        """The folder's exclusive writer lock (a context manager, re-entrant in one process)."""
        return FolderLock(self.path, "run folder")

    def check_usable(self) -> None:
        """`NotARunDirError` unless the folder is new, empty, or an lcil run folder: marked as
        one (`lcil.train.marker`), or, written before the marker, holding an lcil manifest or
        checkpoint; and holding only run-folder files. A foreign folder is never written into."""
        if not self.path.exists():
            return
        if not self.path.is_dir():
            raise NotARunDirError(f"{self.path} is a file, not a run folder; give --out a new or empty folder")
        if not (entries := self._entries()):  # new, or a start that failed at once (its lock alone)
            return
        known = set(self.TRACKED) | {self.MANIFEST, self.MARKER, self.DAGGER_SUMMARY, *self.FOLDERS}
        foreign = sorted(
            p.name
            for p in entries
            if p.name not in known and not (p.is_dir() and re.fullmatch(rf"{self.DAGGER_ROUND_PREFIX}[0-9]+", p.name))
        )
        misplaced = sorted(p.name for p in entries if p.name in known and p.is_dir() != (p.name in self.FOLDERS))
        if foreign or misplaced:
            shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
            held = f"it holds {shown}" if foreign else ""
            wrong = "; ".join(
                f"its {n} is a file where lcil keeps a folder"
                if n in self.FOLDERS
                else f"its {n} is a folder where lcil keeps a file"
                for n in misplaced
            )
            raise NotARunDirError(
                f"{self.path} is not an lcil run folder ({'; '.join(x for x in (held, wrong) if x)}); give --out a "
                "new or empty folder, or one an lcil run wrote"
            )
        marker = read_marker(self.path)
        if marker is not None and marker.kind != RUN_FOLDER:
            raise NotARunDirError(f"{self.path} is an lcil {marker.kind}, not a run folder; give --out another folder")
        why = None if marker is not None else self._unmarked_reason()
        if why is not None:
            raise NotARunDirError(
                f"{self.path} is not an lcil run folder: it has no {self.MARKER} (the mark lcil leaves on its "
                f"run folders) and {why}; lcil never writes into or empties a folder it did not write: give "
                "--out a new or empty folder, or one an lcil run wrote"
            )

    def _unmarked_reason(self) -> str | None:
        """None if this unmarked folder is a run folder of an lcil from before the marker (it holds
        lcil's manifest, or else lcil's checkpoint); else why it is not taken for one."""
        if self.manifest.exists():
            try:
                self.read_manifest()
            except RunDirIntegrityError:
                return f"its {self.MANIFEST} is not an lcil manifest"
            return None
        if self.checkpoint.exists():
            try:
                load_checkpoint(self.checkpoint)
            except CheckpointError as e:
                return f"its {self.CHECKPOINT} is not a readable lcil checkpoint ({e})"
            return None
        return f"it holds neither an lcil {self.MANIFEST} nor an lcil {self.CHECKPOINT}"

    def claim(self) -> None:
        """`check_usable`, then mark a new or empty folder lcil's before `--log`'s store is made in it."""
        self.check_usable()
        with self.lock():
            if not self._entries():
                self._mark(manifest=False)

    def _entries(self) -> list[Path]:
        return [p for p in self.path.iterdir() if p.name != self.LOCK and not is_temp_name(p.name)]

    def _mark(self, manifest: bool) -> None:
        """Write the folder's marker if it does not say so already."""
        if read_marker(self.path) != Marker(RUN_FOLDER, manifest):
            write_marker(self.path, Marker(RUN_FOLDER, manifest))

    def remove_stale_temps(self) -> list[str]:
        """Delete temp files left by an interrupted write (hold `lock()`)."""
        return remove_stale_temps(self.path)

    def reset(self) -> None:
        """Delete the run's files and DAgger rounds (hold `lock()`): the folder starts afresh;
        `NotARunDirError` (nothing deleted) unless it is an lcil run folder (`check_usable`)."""
        self.check_usable()
        self._mark(manifest=False)  # before the manifest goes: the folder stays marked as lcil's
        for name in (*self.TRACKED, self.MANIFEST, self.DAGGER_SUMMARY):
            (self.path / name).unlink(missing_ok=True)
        for r in self.path.glob(f"{self.DAGGER_ROUND_PREFIX}*"):
            if r.is_dir():
                shutil.rmtree(r)
        shutil.rmtree(self.tensorboard, ignore_errors=True)
        shutil.rmtree(self.mlflow, ignore_errors=True)
        shutil.rmtree(self.path / self.SEED_DATA, ignore_errors=True)
        self.remove_stale_temps()

    # --- the manifest ---------------------------------------------------------------------

    def read_manifest(self) -> dict | None:
        """The manifest ({"files": {name: sha256}, "pending": {...}}), None for a legacy folder
        (`lcil.train.manifest.read_manifest`: a lost one is an integrity error)."""
        return read_manifest(self.manifest, self._advice())

    def _advice(self) -> str:
        return (
            f"the folder's files cannot be trusted: delete {self.path} and train again "
            "(`lcil reproduce` retrains such a run itself)"
        )

    def verify(self, names: Iterable[str] | None = None) -> bool:
        """Check the files `names` (default: all tracked) against the manifest.

        True if verified, False for a legacy folder (no manifest: unverified);
        `RunDirIntegrityError`, naming the file, if one was changed, truncated or lost."""
        names = list(self.TRACKED if names is None else names)
        for attempt in (1, 2):
            try:
                return self._verify(names)
            except RunDirIntegrityError:
                if attempt == 2:
                    raise
                # a writer may have committed between our reading the manifest and the file: look again
        raise AssertionError("unreachable: the second attempt returns or raises")

    def _verify(self, names: list[str]) -> bool:
        m = self.read_manifest()
        if m is None:
            return False
        check_files(m, self.manifest, names, self._advice())
        return True

    def _commit(self, writers: Mapping[str, Callable[[str], object]]) -> None:
        """Write the files `writers` ({name: writer(temp_path)}) as one step the manifest records
        (see the module docstring): after a kill at any moment, `verify` passes."""
        m = self.read_manifest()
        if m is None:  # first manifest here: what is already in the folder (a legacy run's files) is taken as is
            files = {n: file_sha256(self.path / n) for n in self.TRACKED if (self.path / n).exists()}
        else:
            files = dict(m["files"])
            for n, h in m.get("pending", {}).items():  # a step a kill interrupted: keep what reached its place
                if (self.path / n).exists() and file_sha256(self.path / n) == h:
                    files[n] = h
        with contextlib.ExitStack() as stack:
            staged = {}
            for name, write in writers.items():
                tmp = stack.enter_context(temp_path(self.path / name))
                write(tmp)
                staged[name] = (tmp, file_sha256(tmp))
            self._write_manifest(files, {n: h for n, (_, h) in staged.items()})
            self._mark(manifest=True)  # after the manifest: a kill in between leaves a manifest, unrecorded
            for name, (tmp, h) in staged.items():
                commit(tmp, self.path / name)
                files[name] = h
            self._write_manifest(files, {})

    def _write_manifest(self, files: Mapping[str, str], pending: Mapping[str, str]) -> None:
        body = {"format": MANIFEST_FORMAT, "files": dict(sorted(files.items()))}
        if pending:
            body["pending"] = dict(sorted(pending.items()))
        atomic_write_text(self.manifest, json.dumps(body, indent=2) + "\n")

    # --- state -------------------------------------------------------------------------

    @property
    def is_done(self) -> bool:
        """The trainer finished every configured epoch here."""
        return self.done.exists()

    @property
    def has_started(self) -> bool:
        """At least one epoch's metrics were written."""
        return self.metrics.exists()

    def mark_done(self, epochs: int, seeds: Iterable[int] | None = None) -> None:
        """Write `done`: the epochs finished by each seed."""
        text = done_text(epochs, seeds)
        self._commit({self.DONE: lambda tmp: Path(tmp).write_text(text, encoding="utf-8")})

    def read_done(self) -> dict[int, int] | None:
        """{seed: epochs finished} from `done` (None if not done); a legacy one's seeds from `config.json`."""
        return parse_done(self.done, self.config, self._advice())

    def clear_done(self) -> None:
        m = self.read_manifest()
        if m is not None and self.DONE in m["files"]:
            # `done` pending while it is deleted: a kill in between leaves a folder that verifies
            files = {k: v for k, v in m["files"].items() if k != self.DONE}
            self._write_manifest(files, {self.DONE: m["files"][self.DONE]})
            self.done.unlink(missing_ok=True)
            self._write_manifest(files, {})
        else:
            self.done.unlink(missing_ok=True)

    def read_metrics(self, upto_epoch: int | None = None) -> list[dict]:
        """The rows of `metrics.jsonl` (none if absent), up to `upto_epoch` if given;
        `RunDirIntegrityError` naming the line if one is not a metrics row."""
        rows = parse_metrics(self.metrics, self._advice())
        return rows if upto_epoch is None else [r for r in rows if r["epoch"] <= upto_epoch]

    def check_metrics(self, rows: list[dict], epochs: int, seeds: Iterable[int]) -> None:
        """`RunDirIntegrityError` unless `rows` hold exactly one row per (epoch, seed), epochs 1..`epochs`."""
        check_complete(self.metrics, rows, epochs, seeds, self._advice())

    def read_checked_metrics(self) -> list[dict]:
        """The metrics, verified against the manifest and complete: every epoch × seed that
        `done` records (a finished run) or the checkpoint has passed (an unfinished one; rows
        of a later epoch, whose checkpoint a kill prevented, are left out)."""
        self.verify([self.METRICS, self.DONE, self.CONFIG])
        rows = self.read_metrics()
        done = self.read_done()
        if done is not None:
            epochs = set(done.values())
            if len(epochs) != 1:
                raise RunDirIntegrityError(f"{self.done}: seeds finished different epochs {done}; {self._advice()}")
            self.check_metrics(rows, epochs.pop(), done)
        elif self.has_checkpoint:
            ckpt = self.load_checkpoint()
            rows = [r for r in rows if r["epoch"] <= int(ckpt["epoch"])]
            self.check_metrics(rows, int(ckpt["epoch"]), ckpt["seeds"])
        return rows

    def write_metrics(self, rows: list[dict]) -> None:
        self._commit({self.METRICS: self._metrics_writer(rows)})

    @staticmethod
    def _metrics_writer(rows: list[dict]) -> Callable[[str], object]:
        text = metrics_text(rows)
        return lambda tmp: Path(tmp).write_text(text, encoding="utf-8")

    def check_config(self, config: TrainConfig) -> None:
        """Write `config.json`; `RunConfigMismatchError` if the folder holds a run of another
        config (only `RESUMABLE_FIELDS` may differ). A folder whose start failed before its
        first epoch (no checkpoint, no metrics) is reset instead: it blocks nothing."""
        new = config.to_dict()
        if self.config.exists():
            try:
                old = json.loads(self.config.read_text(encoding="utf-8"))
                if not isinstance(old, dict):
                    raise ValueError("not a JSON object")
            except (OSError, ValueError) as e:
                raise RunDirIntegrityError(f"{self.config}: unreadable ({e}); {self._advice()}") from None
            old = with_new_defaults(old)
            diff = config_differences(old, new)
            if diff and not (self.has_checkpoint or self.has_started):
                self.reset()
            elif diff:
                details = "; ".join(f"{k}: folder has {old.get(k)!r}, asked {new.get(k)!r}" for k in diff)
                raise RunConfigMismatchError(
                    f"{self.path} holds a run with a different config ({details}); use another --out folder"
                )
            elif old == new:
                return
        text = json.dumps(new, indent=2) + "\n"
        self._commit({self.CONFIG: lambda tmp: Path(tmp).write_text(text, encoding="utf-8")})

    # --- the checkpoint ----------------------------------------------------------------

    @property
    def has_checkpoint(self) -> bool:
        return self.checkpoint.exists()

    def load_checkpoint(self) -> dict:
        """The checkpoint (`load_checkpoint`), verified against the manifest."""
        self.verify([self.CHECKPOINT])
        return load_checkpoint(self.checkpoint)

    def save_checkpoint(self, state: Mapping[str, Any], metrics: list[dict] | None = None) -> None:
        """Write the checkpoint (stamped with `CHECKPOINT_FORMAT` and, from its "config",
        `config_hash`) and, if given, the metrics rows, as one step of the manifest."""
        check_checkpoint_weights(state, self.checkpoint)  # the trainer stops before this (a divergence)
        blob = {"format": CHECKPOINT_FORMAT, **state}
        if "config" in state:
            blob["config_hash"] = config_fingerprint(state["config"])
        writers: dict[str, Callable[[str], object]] = {self.CHECKPOINT: lambda tmp: torch.save(blob, tmp)}
        if metrics is not None:
            writers = {self.METRICS: self._metrics_writer(metrics), **writers}
        self._commit(writers)

    def check_checkpoint_config(self, ckpt: Mapping[str, Any], config: TrainConfig) -> None:
        """`RunConfigMismatchError` if the checkpoint is of another config than `config`
        (`lcil.train.integrity.check_checkpoint_config`)."""
        check_checkpoint_config(ckpt, config, self.checkpoint)

    def restore_model(self) -> SeedPolicyNet:
        """The seed-batched model of the checkpoint (CPU)."""
        return restore_model(self.load_checkpoint(), self.checkpoint)

    # --- the data and the language ---------------------------------------------------------

    def seed_data(self, seed: int, first: bool) -> RunDir:
        """Where seed `seed`'s data live in an independent-data run: here for the run's `first`
        seed, else `seed_data/seed-<k>/` (`lcil.train.seeded`)."""
        return self if first else RunDir(self.path / self.SEED_DATA / f"seed-{int(seed)}")

    @property
    def has_data(self) -> bool:
        """The dataset and the vocabulary are cached here (a resumed run reads them)."""
        return self.dataset.exists() and self.vocab.exists()

    def load_dataset(self) -> Dataset:
        self.verify([self.DATASET])
        try:
            return Dataset.load(self.dataset)
        except DatasetFileError as e:
            raise CheckpointError(str(e)) from None

    def save_dataset(self, dataset: Dataset) -> None:
        self._commit({self.DATASET: dataset.save})

    def load_vocab(self) -> tuple[list[str], np.ndarray] | None:
        """(words, vectors) the sentences were encoded with; None if the folder has none."""
        if not self.vocab.exists():
            return None
        self.verify([self.VOCAB])
        try:
            vocab = torch.load(self.vocab, map_location="cpu", weights_only=True)
            words, vectors = list(vocab["words"]), vocab["vectors"].numpy()
        except Exception as e:
            raise CheckpointError(f"{self.vocab}: unreadable vocabulary ({type(e).__name__}: {e})") from e
        if vectors.ndim != 2 or len(vectors) != len(words) or not all(isinstance(w, str) for w in words):
            raise CheckpointError(f"{self.vocab}: {len(words)} words but vectors of shape {tuple(vectors.shape)}")
        return words, vectors

    def save_vocab(self, words: Iterable[str], vectors: np.ndarray) -> None:
        blob = {"words": list(words), "vectors": torch.tensor(np.array(vectors, dtype=np.float32))}
        self._commit({self.VOCAB: lambda tmp: torch.save(blob, tmp)})

    def load_word_vectors(self) -> WordVectors | None:
        """The run's `lcil.lang.WordVectors` (None for runs on caller-made data), checked
        against the vocabulary the sentences were encoded with."""
        if not self.word_vectors.exists():
            return None
        self.verify([self.WORD_VECTORS])
        try:
            wv = WordVectors.load(self.word_vectors)
        except WordVectorsFileError as e:
            raise CheckpointError(str(e)) from None
        vocab = self.load_vocab()
        if vocab is not None and (
            list(wv.words) != vocab[0] or not np.array_equal(np.asarray(wv.vectors, np.float32), vocab[1])
        ):
            raise RunDirIntegrityError(
                f"{self.word_vectors}: its words or vectors differ from {self.vocab}'s; {self._advice()}"
            )
        return wv

    def save_word_vectors(self, wv: WordVectors) -> None:
        self._commit({self.WORD_VECTORS: wv.save})

    @property
    def sentence_embeddings(self) -> Path:
        """ST-CIL: the pretrained encoder's embedding of every sentence it has seen."""
        return self.path / self.SENTENCE_EMBEDDINGS

    def load_sentence_embeddings(self) -> dict[str, np.ndarray]:
        """{sentence: (dim,) float32} cached here ({} when the folder has none)."""
        if not self.sentence_embeddings.exists():
            return {}
        try:
            blob = torch.load(self.sentence_embeddings, map_location="cpu", weights_only=True)
            return dict(zip(blob["sentences"], blob["embeddings"].numpy()))
        except Exception as e:
            raise CheckpointError(
                f"{self.sentence_embeddings}: unreadable sentence embeddings ({type(e).__name__}: {e})"
            ) from e

    def save_sentence_embeddings(self, table: Mapping[str, np.ndarray]) -> None:
        sentences = list(table)
        emb = np.stack([table[s] for s in sentences]).astype(np.float32) if sentences else np.zeros((0, 0), np.float32)
        blob = {"sentences": sentences, "embeddings": torch.from_numpy(emb)}
        self._commit({self.SENTENCE_EMBEDDINGS: lambda tmp: torch.save(blob, tmp)})

    def copy_to(self, other: RunDir, names: Iterable[str]) -> None:
        """Copy the files `names` (e.g. `LANGUAGE_FILES`) that exist here into `other`, verified
        here and recorded in `other`'s manifest."""
        names = [n for n in names if (self.path / n).exists()]
        self.verify(names)
        other.path.mkdir(parents=True, exist_ok=True)
        other._commit({n: (lambda tmp, n=n: shutil.copyfile(self.path / n, tmp)) for n in names})


# --- the same, from a path (the package's public functions) ------------------------------


def read_metrics(run_dir: str | os.PathLike) -> list[dict]:
    """The rows of a run's metrics file (one per epoch per seed, `lcil.train.METRICS`),
    verified (`RunDir.read_checked_metrics`: the manifest, and every epoch × seed of a
    finished run)."""
    rd = RunDir(run_dir)
    if not rd.metrics.exists():
        raise FileNotFoundError(rd.metrics)
    return rd.read_checked_metrics()


def load_word_vectors(run_dir: str | os.PathLike) -> WordVectors | None:
    """The run's `lcil.lang.WordVectors` (None for runs on caller-made data)."""
    return RunDir(run_dir).load_word_vectors()
