"""BoW-CIL: EL-CIL's action network conditioned on the mean of the sentence's word vectors.

```
mean of the word vectors (8) → Linear 32 → tanh → r ─┐
state ────────────────────────────────────────────────┴→ ⊕ → [Linear 128 → BN → ReLU] × 2 → Linear 2
```

A learner written outside lcil, as any other would be: this one file holds its model (a
`SeedPolicyNet`: `act`, `code`, and `encode`, the code of sentences that evaluation and the
policy read) and its declaration (`Learner`), registered when the module is imported and
named by the entry point of group `lcil.learners` in this folder's pyproject.toml, so that
lcil finds it once the folder is installed. A bag of words is the cheapest sentence code:
it forgets word order, which EL-CIL's GRU reads.
"""

from __future__ import annotations

import torch

from lcil import Learner, register_learner
from lcil.models import ModelSpec, SeedPolicyNet, SentenceTable
from lcil.models.layers import SeedLinear, SeedMLP


class BagOfWordsCIL(SeedPolicyNet):
    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.project = SeedLinear(spec.n_seeds, spec.word_dim, spec.gru_hidden)
        self.mlp = SeedMLP(
            spec.n_seeds, spec.input_dim + spec.gru_hidden, spec.hidden, 2, spec.action_dim, batch_norm=True
        )

    def encoder_parameters(self) -> list[torch.nn.Parameter]:
        return list(self.project.parameters())

    def encode(self, sentence_ids: torch.Tensor, table: SentenceTable) -> torch.Tensor:
        """Sentence codes r `(S, U, gru_hidden)` of table rows `sentence_ids (S, U)`."""
        lengths = table.lengths[sentence_ids].unsqueeze(-1).to(table.vectors.dtype)
        mean = table.vectors[sentence_ids].sum(2) / lengths  # zero past each sentence's end
        return torch.tanh(self.project(mean))

    def code(self, ids: torch.Tensor | None, table: SentenceTable | None) -> tuple[torch.Tensor, dict]:
        assert ids is not None and table is not None  # a sentence learner is always given both
        return self.encode(ids, table), {}

    def act(self, states: torch.Tensor, code: torch.Tensor | None) -> torch.Tensor:
        assert code is not None
        return self.mlp(torch.cat([self.normalize(states), code], -1))


LEARNER = register_learner(
    Learner(
        id="bow-cil",
        label="BoW-CIL",
        model=BagOfWordsCIL,
        conditioning="sentence",
        cost=0.3,
        color="#bcbd22",
        defaults={"gru_hidden": 16},
    )
)
