"""What a run folder's files are checked against: the error types, the config fingerprint a
checkpoint carries, content hashes, and reading a checkpoint safely (weights only).

`lcil.train.rundir.RunDir` applies these checks; they live here so that the folder object
stays about its files.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from lcil.models import ModelSpec, SeedPolicyNet, build_model
from lcil.train.config import TrainConfig

CHECKPOINT_FORMAT = 1
#: Config fields that may differ when a run folder is resumed (they do not change the numbers).
RESUMABLE_FIELDS = frozenset({"epochs", "device", "probe_every", "probe_episodes"})
#: Config fields left out of the fingerprint at these (default) values: a config of a run from
#: before they existed keeps its fingerprint, so that run still resumes.
FINGERPRINT_DEFAULTS = {
    "demos": "",
    "demos_sha256": None,
    "dart_noise": 0.0,
    "expert": "smooth",
    "observation": "state",
    "behavior_weight": 0.0,
    "sentences_per_trajectory": 1,
    "everyday_sentences": 0,
}


class RunConfigMismatchError(ValueError):
    """A run folder holds a run of a different config; it is never resumed with this one."""


class CheckpointError(ValueError):
    """A checkpoint that is corrupt, truncated or from an incompatible version."""


class RunDirIntegrityError(CheckpointError):
    """A run folder's file that does not match its manifest, or metrics that are incomplete or
    unreadable: the folder's results are not to be trusted. The message names the file."""


class NotARunDirError(ValueError):
    """A folder that is neither new, nor empty, nor an lcil run folder (it is never written into)."""


MANIFEST_FORMAT = 1


def with_new_defaults(saved: Mapping[str, Any]) -> dict[str, Any]:
    """A config saved by an earlier lcil, with every setting added since at its default: that
    default reproduces what the run computed then (e.g. `state_input`)."""
    return {**{k: v for k, v in TrainConfig().to_dict().items() if k not in saved}, **saved}


def config_fingerprint(config: TrainConfig | Mapping[str, Any]) -> str:
    """SHA-256 (hex) of a config without `RESUMABLE_FIELDS`: equal exactly when a run folder of
    one may be resumed with the other."""
    d = config.to_dict() if isinstance(config, TrainConfig) else with_new_defaults(config)
    d = {
        k: v
        for k, v in d.items()
        if k not in RESUMABLE_FIELDS and not (k in FINGERPRINT_DEFAULTS and v == FINGERPRINT_DEFAULTS[k])
    }
    return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def config_differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """The settings, besides `RESUMABLE_FIELDS`, in which two configs (dicts) differ."""
    return sorted(k for k in set(old) | set(new) if k not in RESUMABLE_FIELDS and old.get(k) != new.get(k))


def check_checkpoint_config(ckpt: Mapping[str, Any], config: TrainConfig, path: str | os.PathLike) -> None:
    """`RunConfigMismatchError` if the checkpoint (at `path`) is of another config than `config`
    (its `config_hash`; a legacy checkpoint's own "config")."""
    found, want = ckpt.get("config_hash") or config_fingerprint(ckpt["config"]), config_fingerprint(config)
    if found != want and "config" in ckpt and config_fingerprint(ckpt["config"]) == want:
        found = want  # saved before a field existed: its config, with today's defaults, is this one
    if found != want:
        old, new = with_new_defaults(ckpt.get("config") or {}), config.to_dict()
        details = (
            "; ".join(f"{k}: checkpoint has {old.get(k)!r}, asked {new.get(k)!r}" for k in config_differences(old, new))
            or "its config_hash differs"
        )
        raise RunConfigMismatchError(
            f"{path} is a checkpoint of another config ({details}); it is never resumed: use another --out folder"
        )


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _finite(v: Any) -> Any:
    """A metric value as strict JSON takes it: non-finite floats become null."""
    return None if isinstance(v, float) and not math.isfinite(v) else v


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
