"""ST-CIL: the action module of EL-CIL conditioned on a frozen pretrained sentence embedding.

```
all-MiniLM-L6-v2 (frozen, 384) → Linear 32 → tanh → r ─┐
state (4) ──────────────────────────────────────────────┴→ ⊕ → [Linear 128 → BN → ReLU] × 2 → Linear 2
```

Not a learner of the thesis: it answers its conclusion's pointer to human–computer
interaction, as current language-conditioned policies do (CALVIN/HULC condition on a
pretrained sentence encoder). The encoder is not part of this module: each distinct
sentence is embedded once, before training (`lcil.lang.encoder`, cached in the run
folder), and reaches the model as `SentenceTable.sentence_embeddings`; only the
projection to r (the size of EL-CIL's GRU state) and the action network train. Any word
reaches the encoder, so ST-CIL has no unknown words.
"""

from __future__ import annotations

import torch

from lcil.models.base import ModelSpec, SeedPolicyNet, SentenceTable
from lcil.models.layers import SeedLinear, SeedMLP
from lcil.registry import Learner, register_learner


class MissingSentenceEmbeddingsError(ValueError):
    """ST-CIL was given a sentence table without pretrained-encoder embeddings."""


class STCIL(SeedPolicyNet):
    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.project = SeedLinear(spec.n_seeds, spec.sentence_dim, spec.gru_hidden)
        self.mlp = SeedMLP(
            spec.n_seeds, spec.input_dim + spec.gru_hidden, spec.hidden, 2, spec.action_dim, batch_norm=True
        )

    def encoder_parameters(self) -> list[torch.nn.Parameter]:
        return list(self.project.parameters())

    def _embeddings(self, table: SentenceTable) -> torch.Tensor:
        e = table.sentence_embeddings
        if e is None:
            raise MissingSentenceEmbeddingsError(
                "ST-CIL needs the sentences' pretrained-encoder embeddings (SentenceTable.sentence_embeddings)"
            )
        return e

    def encode(
        self, sentence_ids: torch.Tensor, table: SentenceTable, vectors: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Sentence codes r `(S, U, gru_hidden)` of table rows `sentence_ids (S, U)`."""
        return torch.tanh(self.project(self._embeddings(table)[sentence_ids]))

    def code(self, ids: torch.Tensor | None, table: SentenceTable | None) -> tuple[torch.Tensor, dict]:
        # Every sentence of the table projected once per batch (a few hundred rows of 384),
        # then gathered per sample: cheaper than projecting each sample's copy.
        assert ids is not None and table is not None, "ST-CIL reads each sample's sentence"
        e = self._embeddings(table)
        r = torch.tanh(self.project(e.unsqueeze(0).expand(self.n_seeds, -1, -1)))
        code = torch.gather(r, 1, ids.unsqueeze(-1).expand(*ids.shape, r.shape[-1]))
        return code, {"r": r}

    def act(self, states: torch.Tensor, code: torch.Tensor | None) -> torch.Tensor:
        assert code is not None, "ST-CIL acts on a sentence's code"
        return self.mlp(torch.cat([self.normalize(states), code], -1))


LEARNER = register_learner(
    Learner(
        id="st-cil",
        label="ST-CIL",
        family="stcil",
        model=STCIL,
        conditioning="sentence",
        inputs=("sentence_embeddings",),
        cost=0.4,
        color="#8c564b",
        extra="encoder",
        order=6,
    )
)
