"""Offline metrics: what the trainer measures on each split after every epoch (`METRICS`).

Action MSE of the clipped policy output on every split but `train`; for L-CIL also the
sentence loss and BLEU (eq. 8.1) of free-running decoding (no teacher forcing, so
deterministic), on every split including `train`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from lcil.metrics.bleu import sentence_bleu
from lcil.models import SeedPolicyNet, SentenceTable
from lcil.train.data import Dataset, SampleSet
from lcil.train.seeded import SeededSplit

#: The columns of a run's metrics file, one row per epoch per seed.
METRICS = {
    "epoch": "1-based epoch just finished",
    "seed": "the seed",
    "train_loss": "mean training loss over the epoch's batches (action MSE + sentence loss for L-CIL)",
    "train_action_loss": "mean training action MSE",
    "train_sentence_loss": "L-CIL: mean training sentence loss (teacher-forced as in training)",
    "<split>_mse": "action MSE of the clipped policy output on a split: test (T), new_word (N), "
    "confusion_test / confusion_new_word (composite-ambiguous only: the composite T and N)",
    "<split>_sentence_loss": "L-CIL: mean sentence loss of the split's distinct sentences, free-running decoding "
    "(also for split 'train')",
    "<split>_bleu": "L-CIL: mean BLEU (eq. 8.1) of the decoded vs input sentences (also for split 'train')",
    "frozen": "f variants: encoder frozen at the end of this epoch",
    "frozen_epoch": "f variants: epoch after which the encoder was frozen (null: not yet)",
    "seconds": "wall-clock seconds of this epoch (training and evaluation)",
}


@torch.no_grad()
def _evaluate_seeded(model: SeedPolicyNet, split: SeededSplit, table: SentenceTable | None, chunk: int) -> torch.Tensor:
    """`evaluate_split` of each seed's own samples (independent data, `lcil.train.seeded`)."""
    total = torch.zeros(model.n_seeds, device=split.states.device)
    valid = split.valid
    conditioning = model.learner.conditioning
    for a in range(0, len(split), chunk):
        b = min(len(split), a + chunk)
        ids = {"sentence": split.sentence, "behavior": split.behavior}.get(conditioning)
        code = model.code(ids[:, a:b], table)[0] if ids is not None else None
        pred = model.act(split.states[:, a:b], code).clamp(-1.0, 1.0)
        total += ((pred - split.actions[:, a:b]).square().sum(2) * valid[:, a:b]).sum(1)
    return total / (split.counts.to(total.device) * split.actions.shape[-1])


@torch.no_grad()
def evaluate_split(
    model: SeedPolicyNet, split: SampleSet | SeededSplit, table: SentenceTable | None, chunk: int = 16384
) -> torch.Tensor:
    """Action MSE `(S,)` of the clipped outputs on every sample of a split (model in eval mode)."""
    if isinstance(split, SeededSplit):
        return _evaluate_seeded(model, split, table, chunk)
    S = model.n_seeds
    n = len(split)
    total = torch.zeros(S, device=split.states.device)
    conditioning = model.learner.conditioning
    if conditioning == "sentence":
        assert table is not None, "a sentence learner is evaluated with its sentence table"
        sent_ids = split.sentence_ids()
        r = model.encode(sent_ids.expand(S, -1), table)
        local = torch.full((table.vectors.shape[0],), -1, dtype=torch.long, device=sent_ids.device)
        local[sent_ids] = torch.arange(len(sent_ids), device=sent_ids.device)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        states = split.states[a:b].expand(S, -1, -1)
        code: torch.Tensor | None
        if conditioning == "sentence":
            code = r[:, local[split.sentence[a:b]]]
        elif conditioning == "behavior":
            code, _ = model.code(split.behavior[a:b].expand(S, -1), None)
        else:
            code = None
        pred = model.act(states, code).clamp(-1.0, 1.0)
        total += (pred - split.actions[a:b]).square().sum((1, 2))
    return total / (n * split.actions.shape[1])


@torch.no_grad()
def decode_sentences(
    model: Any, sentence_ids: torch.Tensor, table: SentenceTable
) -> tuple[torch.Tensor, list[list[list[str]]]]:
    """A decoding learner (its losses include "sentence_loss": L-CIL's `decode`, `sentence_losses`
    and `decoded_words`), free-running: per-sentence loss `(S, n)` and the decoded words per seed per sentence.

    `sentence_ids`: `(n,)` rows every seed decodes, or `(S, n)` each seed's own."""
    S = model.n_seeds
    ids = sentence_ids.expand(S, -1) if sentence_ids.dim() == 1 else sentence_ids
    r = model.encode(ids, table)
    outputs = model.decode(r, ids, table, None)
    losses = model.sentence_losses(outputs, ids, table)
    words = model.decoded_words(outputs, table).cpu().numpy()
    lengths = table.lengths[ids].cpu().numpy()
    vocab = table.words
    decoded = [[[vocab[w] for w in words[s, j, : lengths[s, j]]] for j in range(ids.shape[1])] for s in range(S)]
    return losses, decoded


def _bleu_per_seed(decoded: list[list[list[str]]], references: list[list[list[str]]]) -> list[float]:
    """Mean BLEU of each seed's decoded sentences against its references (one list per seed)."""
    return [
        float(np.mean([sentence_bleu(ref, hyp) for ref, hyp in zip(refs, per_seed)]))
        for refs, per_seed in zip(references, decoded)
    ]


def _decode_metrics(
    model: Any, dataset: Dataset, split: SampleSet | SeededSplit, table: SentenceTable
) -> tuple[list[float], list[float]]:
    """Mean free-running sentence loss and BLEU of each seed over its split's distinct sentences."""
    if isinstance(split, SeededSplit):
        ids, real = split.sentence_ids()
    else:
        ids = split.sentence_ids().expand(model.n_seeds, -1)
        real = torch.ones_like(ids, dtype=torch.bool)
    losses, decoded = decode_sentences(model, ids, table)
    keep = real.cpu().numpy()
    refs = [[dataset.tokens[i] for i, k in zip(row, kr) if k] for row, kr in zip(ids.tolist(), keep)]
    decoded = [[d for d, k in zip(per_seed, kr) if k] for per_seed, kr in zip(decoded, keep)]
    mean = losses.mean(1) if bool(real.all()) else (losses * real).sum(1) / real.sum(1)
    return mean.tolist(), _bleu_per_seed(decoded, refs)


def evaluate(
    model: SeedPolicyNet, dataset: Dataset, splits: Mapping[str, SampleSet], table: SentenceTable | None
) -> dict[str, list[float]]:
    """Every per-split metric of `METRICS` for all seeds: {name: [value per seed]}."""
    was_training = model.training
    model.eval()
    out: dict[str, list[float]] = {}
    for name, split in splits.items():
        if name != "train":
            out[f"{name}_mse"] = evaluate_split(model, split, table).tolist()
    if model.learner.decodes:
        assert table is not None, "a decoding learner is evaluated with its sentence table"
        for name, split in splits.items():
            out[f"{name}_sentence_loss"], out[f"{name}_bleu"] = _decode_metrics(model, dataset, split, table)
    model.train(was_training)
    return out
