"""FiLM-CIL: EL-CIL's sentence encoder, its code conditioning the action network by FiLM.

```
word vectors (L × 8) → GRU 32 → r ───────────┬──────────────┐
                                              γ₁, β₁          γ₂, β₂
state (4) → Linear 128 → BN → ⊙(1+γ₁)+β₁ → ReLU → Linear 128 → BN → ⊙(1+γ₂)+β₂ → ReLU → Linear 2
```

Not a learner of the thesis: the conditioning of BabyAI (Chevalier-Boisvert et al. 2019),
where the instruction scales and shifts every hidden feature of the network instead of
being one more input beside the state (EL-CIL's concatenation). The state alone enters the
action network; the sentence acts only through the per-layer scale `1 + γ(r)` and shift
`β(r)`, applied after batch norm and before the ReLU as in BabyAI's FiLM blocks. With every
FiLM generator zeroed (`SeedFiLM.identity_`) the network is a plain state-only MLP.
"""

from __future__ import annotations

import torch
from torch import nn

from lcil.models.base import ModelSpec
from lcil.models.elcil import ELCIL
from lcil.models.layers import SeedBatchNorm, SeedFiLM, SeedLinear
from lcil.registry import Learner, register_learner

#: Hidden layers of the action network (EL-CIL's depth).
DEPTH = 2


class FiLMNet(nn.Module):
    """`in → [Linear → BN → FiLM(c) → ReLU] × depth → Linear out`, seed-batched.

    The linear layers before batch norm have no bias (as `SeedMLP`'s: batch norm removes it).
    """

    def __init__(
        self, n_seeds: int, in_features: int, cond_features: int, hidden: int, depth: int, out_features: int
    ) -> None:
        super().__init__()
        widths = [in_features] + [hidden] * depth
        self.linears = nn.ModuleList(SeedLinear(n_seeds, w, hidden, bias=False) for w in widths[:-1])
        self.norms = nn.ModuleList(SeedBatchNorm(n_seeds, hidden) for _ in range(depth))
        self.films = nn.ModuleList(SeedFiLM(n_seeds, cond_features, hidden) for _ in range(depth))
        self.head = SeedLinear(n_seeds, widths[-1], out_features)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        for linear, norm, film in zip(self.linears, self.norms, self.films, strict=True):
            x = torch.relu(film(norm(linear(x)), cond))
        return self.head(x)


class FiLMCIL(ELCIL):
    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        del self.mlp  # EL-CIL's concatenating network is replaced, its encoder kept
        self.film = FiLMNet(spec.n_seeds, spec.input_dim, spec.gru_hidden, spec.hidden, DEPTH, spec.action_dim)

    def act(self, states: torch.Tensor, code: torch.Tensor | None) -> torch.Tensor:
        return self.film(self.normalize(states), code)


LEARNER = register_learner(
    Learner(
        id="film-cil",
        label="FiLM-CIL",
        family="film",
        model=FiLMCIL,
        conditioning="sentence",
        losses=("action_loss", "behavior_loss"),
        cost=0.6,
        color="#e377c2",
        order=7,
    )
)
