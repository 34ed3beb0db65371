"""EL-CIL: an action module conditioned on a GRU encoding of the sentence (thesis §7.3.3).

```
word vectors (L × 8) → GRU 32 → r ─┐
state (4) ─────────────────────────┴→ ⊕ → [Linear 128 → BN → ReLU] × 2 → Linear 2
```

r is the GRU state after the sentence's last word. It depends on the sentence only, so
each distinct sentence of a batch is encoded once per seed and its code gathered for
every sample that carries it (`lcil.models.base.unique_per_seed`), longest first so that
the GRUs' steps only compute the sentences still running (`lcil.models.gru.active_prefix`).
"""

from __future__ import annotations

import torch

from lcil.models.base import ModelSpec, SentenceTable, SeedPolicyNet, longest_first, unique_per_seed
from lcil.models.gru import SeedGRU
from lcil.models.layers import SeedMLP


class ELCIL(SeedPolicyNet):
    conditioning = "sentence"

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.encoder = SeedGRU(spec.n_seeds, spec.word_dim, spec.gru_hidden)
        self.mlp = SeedMLP(spec.n_seeds, spec.input_dim + spec.gru_hidden, spec.hidden, 2, spec.action_dim, batch_norm=True)

    def encoder_parameters(self) -> list[torch.nn.Parameter]:
        return list(self.encoder.parameters())

    def encode(self, sentence_ids: torch.Tensor, table: SentenceTable, vectors: torch.Tensor | None = None) -> torch.Tensor:
        """Sentence embeddings r `(S, U, gru_hidden)` of table rows `sentence_ids (S, U)`.

        `vectors`: `table.vectors[sentence_ids]` if the caller has gathered it already."""
        lengths = table.lengths[sentence_ids]
        L = int(lengths.max())  # no step past the longest sentence in view
        vectors = table.vectors[sentence_ids] if vectors is None else vectors
        _, r = self.encoder(vectors[:, :, :L], lengths)
        return r

    def code(self, ids: torch.Tensor | None, table: SentenceTable | None) -> tuple[torch.Tensor, dict]:
        uniq, inverse, counts = longest_first(*unique_per_seed(ids, table.vectors.shape[0]), table.lengths)
        vectors = table.vectors[uniq]  # gathered once for the encoder (and L-CIL's decoder and loss)
        r = self.encode(uniq, table, vectors)
        code = torch.gather(r, 1, inverse.unsqueeze(-1).expand(*inverse.shape, r.shape[-1]))
        return code, {"uniq": uniq, "counts": counts, "r": r, "vectors": vectors}

    def act(self, states: torch.Tensor, code: torch.Tensor | None) -> torch.Tensor:
        return self.mlp(torch.cat([self.normalize(states), code], -1))
