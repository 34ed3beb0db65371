"""ST-CIL adapter: ST-CIL with a two-layer adapter over the frozen embedding and the behaviour loss.

```
all-MiniLM-L6-v2 (frozen, 384) → Linear 128 → ReLU → Linear 32 → tanh → r ─┐
state ─────────────────────────────────────────────────────────────────────┴→ ⊕ → MLP → Linear 2
r → Linear n_behaviors   (the behaviour loss: training only, `behavior_weight` > 0)
```

MLP: [Linear 128 → BN → ReLU] × 2, EL-CIL's action network.

ST-CIL's successor, beside it (ST-CIL stays as it was). ST-CIL reads the embedding
through one linear map, and has no behaviour head, so the quick preset's behaviour loss
(`LANGUAGE_LEVERS`) never reaches it: the action loss alone must pull apart sentences
whose embeddings sit close together (every Multi sentence names Krucza or the
roundabout), and it only tells them apart at the few states where their behaviours part.
Here the auxiliary behaviour loss (`lcil.models.elcil.add_behavior_loss`, EL-CIL's) names
each training sentence's behaviour from r at every sample, and a hidden layer of 128 lets
the adapter bend the embedding space rather than only rotate it: on the frozen
embeddings, a classifier with one hidden layer names the behaviour of more shipped
paraphrases than a linear one (docs/guides/learners.md renders the closed-loop
numbers from benchmarks/results/stcil_adapter.json).

The encoder stays frozen and outside the module, as for ST-CIL: each distinct sentence is
embedded once before training (`lcil.train.embeddings`, cached in the run folder) and
reaches the model as `SentenceTable.sentence_embeddings`; each batch's distinct sentences
pass through the adapter once per seed. Any word reaches the encoder: no unknown words.

Since any word reaches it, it also trains on everyday sentences beside the grammar's
(`TrainConfig.everyday_sentences`, by default two per training trajectory where a behaviour
has them: `scenarios/everyday_training.toml`, written by an annotator who never saw the
shipped paraphrases).
"""

from __future__ import annotations

import torch

from lcil.models.base import ModelSpec, SeedPolicyNet, SentenceTable, unique_per_seed
from lcil.models.elcil import add_behavior_loss
from lcil.models.layers import SeedLinear, SeedMLP
from lcil.models.stcil import MissingSentenceEmbeddingsError
from lcil.registry import Learner, register_learner

ADAPTER_HIDDEN = 128
"""Width of the adapter's hidden layer (the action network's width)."""


class STCILAdapter(SeedPolicyNet):
    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.adapter_in = SeedLinear(spec.n_seeds, spec.sentence_dim, ADAPTER_HIDDEN)
        self.adapter_out = SeedLinear(spec.n_seeds, ADAPTER_HIDDEN, spec.gru_hidden)
        self.mlp = SeedMLP(
            spec.n_seeds, spec.input_dim + spec.gru_hidden, spec.hidden, 2, spec.action_dim, batch_norm=True
        )
        self.behavior_head = (
            SeedLinear(spec.n_seeds, spec.gru_hidden, spec.n_behaviors) if spec.behavior_weight > 0 else None
        )

    def encoder_parameters(self) -> list[torch.nn.Parameter]:
        return [*self.adapter_in.parameters(), *self.adapter_out.parameters()]

    def encode(
        self, sentence_ids: torch.Tensor, table: SentenceTable, vectors: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Sentence codes r `(S, U, gru_hidden)` of table rows `sentence_ids (S, U)`."""
        e = table.sentence_embeddings
        if e is None:
            raise MissingSentenceEmbeddingsError(
                "ST-CIL adapter needs the sentences' pretrained-encoder embeddings (SentenceTable.sentence_embeddings)"
            )
        return torch.tanh(self.adapter_out(torch.relu(self.adapter_in(e[sentence_ids]))))

    def code(self, ids: torch.Tensor | None, table: SentenceTable | None) -> tuple[torch.Tensor, dict]:
        assert ids is not None and table is not None, "ST-CIL adapter reads each sample's sentence"
        uniq, inverse, counts = unique_per_seed(ids, table.lengths.shape[0])
        r = self.encode(uniq, table)
        code = torch.gather(r, 1, inverse.unsqueeze(-1).expand(*inverse.shape, r.shape[-1]))
        return code, {"uniq": uniq, "counts": counts, "r": r}

    def act(self, states: torch.Tensor, code: torch.Tensor | None) -> torch.Tensor:
        assert code is not None, "ST-CIL adapter acts on a sentence's code"
        return self.mlp(torch.cat([self.normalize(states), code], -1))

    def batch_loss(
        self,
        states: torch.Tensor,
        actions: torch.Tensor,
        ids: torch.Tensor | None,
        table: SentenceTable | None,
        teacher: torch.Tensor | None = None,
        **inputs: torch.Tensor,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        assert ids is not None and table is not None
        code, extra = self.code(ids, table)
        action_loss = self.action_loss(self.act(states, code), actions)
        parts = {"action_loss": action_loss}
        return add_behavior_loss(
            self.behavior_head, self.spec.behavior_weight, action_loss, parts, extra, ids.shape[1], table
        )


LEARNER = register_learner(
    Learner(
        id="st-cil-adapter",
        label="ST-CIL adapter",
        family="stcil-adapter",
        model=STCILAdapter,
        conditioning="sentence",
        losses=("action_loss", "behavior_loss"),
        inputs=("sentence_embeddings",),
        cost=0.45,
        color="#bcbd22",
        extra="encoder",
        order=6,
        # Everyday sentences beside the grammar's (where a behaviour has them): two per training
        # trajectory, the number the held-out everyday sentences chose
        # (`benchmarks/everyday_sentences_study.py`), never the shipped paraphrases.
        defaults={"everyday_sentences": 2},
    )
)
