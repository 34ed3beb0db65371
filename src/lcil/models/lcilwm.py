"""L-CIL-wm: L-CIL plus the world-model auxiliary task the thesis proposes (§9.3.2).

```
word vectors → GRU 32 → r ─┐                                   ┌→ Linear 2                      action
state (4) ─────────────────┴→ ⊕ → [Linear 128 → BN → ReLU] × 2 → h
                                                                 └→ ⊕ a → Linear 128 → BN → ReLU → Linear 5   Δ̂
r → GRU decoder → the sentence (L-CIL's)
```

§9.3.2: "humans supposedly predict each action's results too … forcing it to learn this
model alongside sentence auto-encoding would use the synergies between these two areas".
A world-model head reads the action network's last hidden features `h` (a function of the
state and the sentence code r) and the demonstration's action `a`, and predicts the change
of the network's input features from this state to the demonstration's next one:

    Δ = (normalize(s′) − normalize(s)) / next_state_scale

`normalize` is the learners' input map (the raw state: x, y, sin θ, cos θ, v, rescaled, so
θ's wrap at ±π does not appear in the target; `ego` / `local` inputs: their features at s and
s′, standardised), and `next_state_scale` (a buffer, per feature: the standard
deviation of Δ over the training set, `fit_next_state_scale`) makes each feature's error
count alike — raw, a step moves x and y by about 1 % of the map. Loss = mean squared error
of Δ̂; its gradient reaches h's layers and the encoder, which the action loss shares. Total
loss per seed = action MSE + `sentence_weight` × sentence loss + `world_model_weight` ×
world-model loss. Acting needs neither the decoder nor the world model.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from lcil.models.base import ModelSpec, SentenceTable
from lcil.models.layers import SeedMLP
from lcil.models.lcil import LCIL
from lcil.registry import Learner, register_learner


class MissingNextStatesError(ValueError):
    """L-CIL-wm's loss was asked for without the batch's next states."""


class LCILWM(LCIL):
    next_state_scale: torch.Tensor

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        self.world_model = SeedMLP(
            spec.n_seeds, spec.hidden + spec.action_dim, spec.hidden, 1, spec.input_dim, batch_norm=True
        )
        # One row per seed (the same for all), so a seed's slice of the model carries its own.
        self.register_buffer("next_state_scale", torch.ones(spec.n_seeds, 1, spec.input_dim))

    def prepare(self, states: torch.Tensor, inputs: Mapping[str, torch.Tensor]) -> None:
        """`fit_next_state_scale` on the training split's samples (every seed's together)."""
        k = states.shape[-1]
        self.fit_next_state_scale(states.reshape(-1, k), inputs["next_states"].reshape(-1, k))

    @torch.no_grad()
    def fit_next_state_scale(self, states: torch.Tensor, next_states: torch.Tensor) -> None:
        """Set `next_state_scale` to the per-feature standard deviation of the change of the
        input features over `states (N, K)` → `next_states (N, K)` (a constant feature: 1)."""
        delta = self.normalize(next_states) - self.normalize(states)
        std = delta.std(0)
        self.next_state_scale.copy_(torch.where(std > 1e-8, std, torch.ones_like(std)).expand_as(self.next_state_scale))

    def next_state_target(self, states: torch.Tensor, next_states: torch.Tensor) -> torch.Tensor:
        """Δ: the scaled change of the input features (see the module docstring)."""
        return (self.normalize(next_states) - self.normalize(states)) / self.next_state_scale

    def predict_change(self, h: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Δ̂ `(S, B, input_dim)` from the action network's hidden features and the actions."""
        return self.world_model(torch.cat([h, actions], -1))

    def batch_loss(
        self,
        states: torch.Tensor,
        actions: torch.Tensor,
        ids: torch.Tensor | None,
        table: SentenceTable | None,
        teacher: torch.Tensor | None = None,
        next_states: torch.Tensor | None = None,
        **inputs: torch.Tensor,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        assert ids is not None and table is not None
        if next_states is None:
            raise MissingNextStatesError("L-CIL-wm's loss needs the batch's next states (next_states)")
        code, extra = self.code(ids, table)
        h = self.mlp.hidden(torch.cat([self.normalize(states), code], -1))
        action_mse = (self.mlp.head(h) - actions).square().mean((1, 2))
        sentence = self.batch_sentence_loss(extra, ids.shape[1], table, teacher)
        world = (self.predict_change(h, actions) - self.next_state_target(states, next_states)).square().mean((1, 2))
        total = action_mse + self.spec.sentence_weight * sentence + self.spec.world_model_weight * world
        return self.with_behavior_loss(
            total,
            {"action_loss": action_mse, "sentence_loss": sentence, "world_model_loss": world},
            extra,
            ids.shape[1],
            table,
        )


LEARNER = register_learner(
    Learner(
        id="lcil-wm",
        label="L-CIL-wm",
        family="lcilwm",
        model=LCILWM,
        conditioning="sentence",
        losses=("action_loss", "sentence_loss", "world_model_loss", "behavior_loss"),
        inputs=("teacher", "next_states"),
        cost=1.2,
        color="#17becf",
        order=8,
    )
)
