"""CIL: conditional imitation learning on a one-hot behaviour code (thesis §7.3.2).

```
one-hot (K + 1) → Linear 128 → tanh ─┐
state (4) ───────────────────────────┴→ ⊕ → [Linear 128 → BN → ReLU] × 2 → Linear 2
```

K is the number of training behaviours; slot K is never trained on and stands for any
behaviour not in the training set (the ambiguous behaviour at test time), so CIL sees a
code it has never learned from — as the thesis's CIL did.
"""

from __future__ import annotations

import torch

from lcil.models.base import ModelSpec, SeedPolicyNet, SentenceTable
from lcil.models.layers import SeedEmbeddingLinear, SeedMLP
from lcil.registry import Learner, register_learner


class CIL(SeedPolicyNet):
    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        if spec.n_behaviors < 1:
            raise ValueError("CIL needs n_behaviors >= 1")
        self.n_slots = spec.n_behaviors + 1
        self.label = SeedEmbeddingLinear(spec.n_seeds, self.n_slots, spec.hidden)
        self.mlp = SeedMLP(spec.n_seeds, spec.input_dim + spec.hidden, spec.hidden, 2, spec.action_dim, batch_norm=True)

    def code(self, ids: torch.Tensor | None, table: SentenceTable | None = None) -> tuple[torch.Tensor, dict]:
        assert ids is not None, "CIL reads each sample's behaviour"
        return torch.tanh(self.label(ids.clamp(max=self.n_slots - 1))), {}

    def act(self, states: torch.Tensor, code: torch.Tensor | None) -> torch.Tensor:
        assert code is not None, "CIL acts on a behaviour's code"
        return self.mlp(torch.cat([self.normalize(states), code], -1))


LEARNER = register_learner(
    Learner(id="cil", label="CIL", model=CIL, conditioning="behavior", cost=0.3, color="#1f77b4", thesis=True, order=1)
)
