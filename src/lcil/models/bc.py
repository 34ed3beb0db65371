"""BC: behavioural cloning from the state alone (thesis §7.3.1).

`state → Linear 128 → ReLU → Linear 2`: one hidden layer, no batch norm, no conditioning.
"""

from __future__ import annotations

import torch

from lcil.models.base import ModelSpec, SeedPolicyNet
from lcil.models.layers import SeedMLP
from lcil.registry import Learner, register_learner


class BC(SeedPolicyNet):
    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.mlp = SeedMLP(spec.n_seeds, spec.input_dim, spec.hidden, 1, spec.action_dim, batch_norm=False)

    def act(self, states: torch.Tensor, code: torch.Tensor | None = None) -> torch.Tensor:
        return self.mlp(self.normalize(states))


LEARNER = register_learner(
    Learner(id="bc", label="BC", model=BC, conditioning="none", cost=0.05, color="#222222", thesis=True, order=0)
)
