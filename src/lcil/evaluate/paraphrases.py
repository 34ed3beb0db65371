"""Paraphrase generalisation: closed-loop success on hand-written instructions outside the grammar.

`load_paraphrases()` reads `scenarios/paraphrases.toml` (behaviour id → paraphrases).
`paraphrase_success(policy, ...)` drives every paraphrase of every behaviour the policy
trained on from `episodes` starts of the evaluation's start distribution (the same starts
for every paraphrase of a behaviour, every policy and every unknown-word policy), under
the policy's unknown-word policy, and counts the successes per seed. A paraphrase the
policy refuses (the "refuse" policy, or a sentence with no known word left) fails all of
its episodes and is counted in `refused`. Every seed of an all-seeds policy drives; a
behaviour's paraphrases drive in one batched `closed_loop` call.

```python
policy = lcil.Policy.load_all("runs/quick/multi-confusion/elcil", unknown="spelling")
res = paraphrase_success(policy, episodes=5)
res.rate.cell()         # mean over seeds ± t half-width (Wilson interval of all episodes)
```

`lcil reproduce` measures it per learner and unknown-word policy
(`lcil.experiments.paraphrases`); `lcil.report.paraphrases` renders it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, cast

import numpy as np

from lcil.evaluate.closed_loop import DrivingPolicy, closed_loop, episode_starts, policy_conditioning
from lcil.evaluate.rates import Rate
from lcil.lang.unknown import NoKnownWordError, Rewrite
from lcil.lang.word2vec import OutOfVocabularyError
from lcil.metrics.intervals import Interval, wilson
from lcil.policy import Policy
from lcil.sim.mapfile import shipped_path
from lcil.world.behaviors import get_behavior, load_behavior_sentences

DEFAULT_PARAPHRASES = "paraphrases.toml"

AS_TYPED = "as typed"
"""What a learner that reads any word (ST-CIL) drives the paraphrases under, in place of an
unknown-word policy (the report's column, `paraphrases.json`'s key)."""

_EVAL_SEED = 7
"""Start seed of the paraphrase episodes (own stream of `episode_starts`)."""


def load_paraphrases(path: str | os.PathLike | None = None) -> dict[str, list[str]]:
    """{behaviour id: its paraphrases}, in file order; a clear error for a bad file."""
    return load_behavior_sentences(shipped_path(DEFAULT_PARAPHRASES) if path is None else Path(path), "paraphrases")


@dataclass
class ParaphraseResult:
    """Successes on the paraphrases of each behaviour, per seed."""

    unknown: str
    """the unknown-word policy used"""
    seeds: list[int] = field(default_factory=list)
    """the policy's seeds (rows of `per_seed`)"""
    per_seed: dict[str, list[int]] = field(default_factory=dict)
    """per behaviour: successes of each seed"""
    per_seed_following: dict[str, list[int]] = field(default_factory=dict)
    """per behaviour: episodes of each seed that took the instructed branch at every decision point"""
    episodes_per_seed: dict[str, int] = field(default_factory=dict)
    """per behaviour: episodes each seed drove (refused paraphrases' included)"""
    refused: dict[str, int] = field(default_factory=dict)
    """per behaviour: paraphrases the policy would not read"""

    @property
    def successes(self) -> dict[str, int]:
        """per behaviour: successes of every seed pooled"""
        return {b: int(sum(v)) for b, v in self.per_seed.items()}

    @property
    def episodes(self) -> dict[str, int]:
        """per behaviour: episodes of every seed pooled"""
        return {b: n * len(self.seeds) for b, n in self.episodes_per_seed.items()}

    @property
    def total(self) -> tuple[int, int]:
        return sum(self.successes.values()), sum(self.episodes.values())

    @property
    def rate(self) -> Rate:
        """Per seed the share of its episodes that succeeded, with both intervals (`Rate.cell`)."""
        n = sum(self.episodes_per_seed.values())
        k = np.array([sum(v[i] for v in self.per_seed.values()) for i in range(len(self.seeds))], dtype=float)
        return Rate(k / n if n else np.zeros(0), *self.total)

    @property
    def following(self) -> Rate:
        """Per seed the share of its episodes that followed the instruction (`Rate.cell`); a
        refused paraphrase's episodes count as not followed."""
        n = sum(self.episodes_per_seed.values())
        by_bid = self.per_seed_following.values()
        k = np.array([sum(v[i] for v in by_bid) for i in range(len(self.seeds))], dtype=float)
        return Rate(k / n if n else np.zeros(0), int(k.sum()), n * len(self.seeds))

    @property
    def interval(self) -> Interval:
        """Wilson 95% interval over every episode."""
        return wilson(*self.total)


class RewritingPolicy(Protocol):
    """A policy conditioned on sentences (`lcil.Policy`): it says what its learner reads of each
    sentence under its unknown-word policy, and refuses one it cannot read."""

    def rewrite(self, sentences: Sequence[str], /) -> list[Rewrite]: ...


def paraphrase_success(
    policy: DrivingPolicy,
    episodes: int = 5,
    paraphrases: dict[str, list[str]] | None = None,
    behaviors: list[str] | None = None,
    max_steps: int | None = None,
    seed: int = _EVAL_SEED,
) -> ParaphraseResult:
    """Closed-loop success of `policy` on the paraphrases (see the module docstring).

    `behaviors`: which behaviours (default: those of `paraphrases` the policy trained on).
    """
    table = paraphrases if paraphrases is not None else load_paraphrases()
    trained = set(getattr(policy, "behaviors", [])[: getattr(policy, "n_train_behaviors", None)])
    bids = behaviors or [b for b in table if b in trained]
    seeds = list(getattr(policy, "seeds", None) or [0])
    seeds = seeds if getattr(policy, "all_seeds", False) else seeds[:1]
    res = ParaphraseResult(str(getattr(policy, "unknown", "refuse")), seeds)
    cond = policy_conditioning(policy)
    for bid in bids:
        b = get_behavior(bid)
        starts = episode_starts(b, episodes, seed)
        read = []
        for sentence in table[bid]:
            try:
                if cond == "sentence":
                    cast(RewritingPolicy, policy).rewrite([sentence])  # refused here, before any episode
                read.append(sentence)
            except (OutOfVocabularyError, NoKnownWordError):
                pass
        ok = followed = np.zeros(len(seeds), dtype=int)
        if read:
            instr = [bid if cond == "behavior" else s for s in read for _ in range(episodes)]
            r = closed_loop(
                policy, b, len(instr), seed, instr, starts=np.concatenate([starts] * len(read)), max_steps=max_steps
            )
            ok, followed = r.success.sum(axis=1), r.following.sum(axis=1)
        res.per_seed[bid] = [int(x) for x in ok]
        res.per_seed_following[bid] = [int(x) for x in followed]
        res.episodes_per_seed[bid] = episodes * len(table[bid])
        res.refused[bid] = len(table[bid]) - len(read)
    return res


def evaluate_paraphrases(
    run_dir: str | os.PathLike,
    unknown: str,
    episodes: int,
    max_steps: int | None = None,
    paraphrases: dict[str, list[str]] | None = None,
) -> ParaphraseResult:
    """`paraphrase_success` of every seed of a run folder under one unknown-word policy (a
    worker's job: plain arguments in, a plain result out)."""
    policy = Policy.load_all(run_dir, unknown=unknown)
    return paraphrase_success(policy, episodes, paraphrases=paraphrases, max_steps=max_steps)
