"""Per-seed encoder freezing (the rule is the learner's declared `Learner.freeze`).

- "epochs" (`elcil-f`): a seed's encoder is frozen once `freeze_after_epochs` epochs are done.
- "rises" (`lcil-f`): a seed's encoder is frozen after `freeze_patience` consecutive epochs in
  which the sentence loss of the `test` split's sentences rose (free-running decoding, so
  deterministic).

The frozen seeds' encoder gradients are zeroed and their encoder slices restored after
each optimiser step, so Adam's momentum cannot move them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from lcil.models import SeedPolicyNet
from lcil.registry import get_algorithm
from lcil.train.config import TrainConfig


class Freezer:
    """Per-seed encoder freezing: state, decisions and the masked optimiser step."""

    def __init__(self, config: TrainConfig, model: SeedPolicyNet, device: torch.device) -> None:
        self.mode = get_algorithm(config.algo).freeze  # None, "epochs" or "rises"
        self.config = config
        S = config.seeds
        self.frozen = torch.zeros(S, dtype=torch.bool)
        self.frozen_epoch = torch.full((S,), -1, dtype=torch.int64)
        self.rises = torch.zeros(S, dtype=torch.int64)
        self.last = torch.full((S,), float("inf"), dtype=torch.float64)
        self.params = model.encoder_parameters()
        self.device = device
        self._index: torch.Tensor | None = None

    def state(self) -> dict:
        return {"frozen": self.frozen, "frozen_epoch": self.frozen_epoch, "rises": self.rises, "last": self.last}

    def load(self, state: Mapping[str, torch.Tensor]) -> None:
        self.frozen, self.frozen_epoch = state["frozen"].clone(), state["frozen_epoch"].clone()
        self.rises, self.last = state["rises"].clone(), state["last"].clone()
        self._index = None

    @property
    def index(self) -> torch.Tensor | None:
        if self._index is None and self.frozen.any():
            self._index = torch.nonzero(self.frozen).flatten().to(self.device)
        return self._index

    def step(self, optimizer: torch.optim.Optimizer) -> None:
        idx = self.index
        if idx is None:
            optimizer.step()
            return
        saved = []
        for p in self.params:
            if p.grad is not None:
                p.grad[idx] = 0
            saved.append(p.detach()[idx].clone())
        optimizer.step()
        with torch.no_grad():
            for p, v in zip(self.params, saved):
                p[idx] = v

    def end_of_epoch(self, epoch: int, metrics: Mapping[str, Sequence[float]]) -> None:
        if self.mode is None:
            return
        if self.mode == "epochs":
            new = ~self.frozen & (epoch >= self.config.freeze_after_epochs)
        else:
            loss = torch.tensor(metrics["test_sentence_loss"], dtype=torch.float64)
            self.rises = torch.where(loss > self.last, self.rises + 1, torch.zeros_like(self.rises))
            self.last = loss
            new = ~self.frozen & (self.rises >= self.config.freeze_patience)
        if new.any():
            self.frozen |= new
            self.frozen_epoch[new] = epoch
            self._index = None
