"""BC: behavioural cloning from the state alone (thesis §7.3.1).

`state → Linear 128 → ReLU → Linear 2`: one hidden layer, no batch norm, no conditioning.
"""

from __future__ import annotations

import torch

from lcil.models.base import ModelSpec, SeedPolicyNet
from lcil.models.layers import SeedMLP


class BC(SeedPolicyNet):
    conditioning = "none"

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.mlp = SeedMLP(spec.n_seeds, spec.input_dim, spec.hidden, 1, spec.action_dim, batch_norm=False)

    def act(self, states: torch.Tensor, code: torch.Tensor | None = None) -> torch.Tensor:
        return self.mlp(self.normalize(states))
