"""Divergence: a run whose loss or weights are no longer finite (NaN or inf).

The loss of an epoch is computed before each step, so a step that overflows the weights
shows in no loss of that epoch (with one batch per epoch, in none at all): the weights are
checked too, after the epoch's last step and before any checkpoint holds them. Either stops
the run with `TrainingDivergedError`, naming the epoch and the seeds; that epoch is not
written, and neither is `done`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

from lcil.train.integrity import CheckpointError

#: State-dict entries of a seed-batched model that are not stacked over seeds.
SHARED_STATE = ("state_shift", "state_scale")


class TrainingDivergedError(RuntimeError):
    """The loss or the weights became non-finite (NaN or inf): the run stopped before writing that epoch."""

    def __init__(self, message: str, epoch: int, seeds: Sequence[int]) -> None:
        super().__init__(message)
        self.epoch = epoch
        self.seeds = list(seeds)

    # It crosses from a `reproduce` worker to its parent.
    def __reduce__(self) -> tuple[type, tuple[str, int, list[int]]]:
        return type(self), (self.args[0], self.epoch, self.seeds)


def seeds_text(seeds: Sequence[int]) -> str:
    return ", ".join(str(s) for s in seeds)


def non_finite_seeds(state: Mapping[str, torch.Tensor], seeds: Sequence[int]) -> tuple[list[int], list[str]]:
    """(the seeds whose weights in a seed-batched model's state dict are not all finite, the
    entries that hold them); a non-finite entry shared by the seeds counts for all of them."""
    bad: set[int] = set()
    names: list[str] = []
    for name, value in state.items():
        if not (isinstance(value, torch.Tensor) and value.is_floating_point()):
            continue
        finite = torch.isfinite(value.detach())
        if bool(finite.all()):
            continue
        names.append(name)
        if name in SHARED_STATE or value.dim() == 0 or value.shape[0] != len(seeds):
            bad.update(range(len(seeds)))
        else:
            bad.update(i for i, ok in enumerate(finite.reshape(len(seeds), -1).all(dim=1).tolist()) if not ok)
    return [seeds[i] for i in sorted(bad)], names


def _stopped(epoch: int) -> str:
    kept = f"epochs 1–{epoch - 1} are kept" if epoch > 1 else "no epoch is kept"
    return f"the run stopped ({kept}, it is not marked done). Lower the learning rate (--lr)" + (
        " and train into another --out folder" if epoch > 1 else ""
    )


def check_finite(epoch: int, seeds: Sequence[int], metrics: Mapping[str, Sequence[float]], run_dir: Path) -> None:
    """`TrainingDivergedError` if a training loss of the epoch is not finite for some seed."""
    bad = sorted(
        {seeds[s] for k, v in metrics.items() if k.startswith("train_") for s, x in enumerate(v) if not np.isfinite(x)}
    )
    if bad:
        raise TrainingDivergedError(
            f"{run_dir}: training diverged at epoch {epoch}: the loss of seed(s) {seeds_text(bad)} is not finite; "
            + _stopped(epoch),
            epoch,
            bad,
        )


def check_finite_weights(epoch: int, seeds: Sequence[int], state: Mapping[str, torch.Tensor], run_dir: Path) -> None:
    """`TrainingDivergedError` if the weights after the epoch's last step are not finite for some seed."""
    bad, names = non_finite_seeds(state, seeds)
    if bad:
        raise TrainingDivergedError(
            f"{run_dir}: training diverged at epoch {epoch}: after its last step the weights of seed(s) "
            f"{seeds_text(bad)} are not finite ({', '.join(names[:3])}{', ...' if len(names) > 3 else ''}); "
            + _stopped(epoch),
            epoch,
            bad,
        )


def check_checkpoint_weights(state: Mapping[str, object], path: Path) -> None:
    """`CheckpointError` if the checkpoint `state` about to be written at `path` holds
    non-finite weights (its "model" state dict, stacked over its "seeds")."""
    model, seeds = state.get("model"), state.get("seeds")
    if isinstance(model, Mapping) and isinstance(seeds, Sequence):
        bad, names = non_finite_seeds(model, seeds)
        if bad:
            raise CheckpointError(
                f"{path}: not written: the weights of seed(s) {seeds_text(bad)} are not finite ({', '.join(names[:3])})"
            )
