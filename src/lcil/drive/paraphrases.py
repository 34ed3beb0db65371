"""Paraphrase generalisation: closed-loop success on hand-written instructions outside the grammar.

`load_paraphrases()` reads `scenarios/paraphrases.toml` (behaviour id → paraphrases).
`paraphrase_success(policy, ...)` drives every paraphrase of every behaviour the policy
trained on from `episodes` starts of the evaluation's start distribution (the same starts
for every paraphrase of a behaviour, every policy and every unknown-word policy), under
the policy's unknown-word policy, and counts the successes. A paraphrase the policy
refuses (the "refuse" policy, or a sentence with no known word left) fails all of its
episodes and is counted in `refused`. Every seed of an all-seeds policy drives.

```python
policy = lcil.Policy.load_all("runs/quick/multi-confusion/elcil", unknown="spelling")
res = paraphrase_success(policy, episodes=5)
res.interval            # Wilson 95% interval of the pooled success rate
```
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from lcil.evaluate.closed_loop import closed_loop, episode_starts
from lcil.lang.unknown import NoKnownWordError
from lcil.lang.word2vec import OutOfVocabularyError
from lcil.metrics.intervals import Interval, wilson
from lcil.sim.mapfile import Fields, read_toml, shipped_path
from lcil.world.behaviors import BEHAVIORS, get_behavior

DEFAULT_PARAPHRASES = "paraphrases.toml"

_EVAL_SEED = 7
"""Start seed of the paraphrase episodes (own stream of `episode_starts`)."""


def load_paraphrases(path: str | os.PathLike | None = None) -> dict[str, list[str]]:
    """{behaviour id: its paraphrases}, in file order; a clear error for a bad file."""
    data, source = read_toml(shipped_path(DEFAULT_PARAPHRASES) if path is None else Path(path))
    f = Fields(source)
    f.known(data, "", {"behavior"})
    out: dict[str, list[str]] = {}
    for i, bt in enumerate(f.get(data, "behavior", "", "list")):
        w = f"behavior[{i}]"
        bt = f.table(bt, w)
        f.known(bt, w, {"id", "paraphrases"})
        bid = f.get(bt, "id", w, "str")
        if bid not in BEHAVIORS:
            raise f.error(f"{w}.id", f"unknown behaviour {bid!r}; valid ids: {list(BEHAVIORS)}")
        items = f.get(bt, "paraphrases", w, "list")
        if not items or not all(isinstance(s, str) and s.strip() for s in items):
            raise f.error(f"{w}.paraphrases", "expected a non-empty list of sentences")
        out.setdefault(bid, []).extend(items)
    return out


@dataclass
class ParaphraseResult:
    """Successes on the paraphrases of each behaviour (episodes of every seed pooled)."""

    unknown: str
    """the unknown-word policy used"""
    successes: dict[str, int] = field(default_factory=dict)
    episodes: dict[str, int] = field(default_factory=dict)
    refused: dict[str, int] = field(default_factory=dict)
    """per behaviour: paraphrases the policy would not read"""

    @property
    def total(self) -> tuple[int, int]:
        return sum(self.successes.values()), sum(self.episodes.values())

    @property
    def rate(self) -> float:
        k, n = self.total
        return k / n if n else float("nan")

    @property
    def interval(self) -> Interval:
        """Wilson 95% interval over every episode."""
        return wilson(*self.total)


def paraphrase_success(policy, episodes: int = 5, paraphrases: dict[str, list[str]] | None = None,
                       behaviors: list[str] | None = None, max_steps: int | None = None,
                       seed: int = _EVAL_SEED) -> ParaphraseResult:
    """Closed-loop success of `policy` on the paraphrases (see the module docstring).

    `behaviors`: which behaviours (default: those of `paraphrases` the policy trained on).
    """
    table = paraphrases if paraphrases is not None else load_paraphrases()
    trained = set(getattr(policy, "behaviors", [])[: getattr(policy, "n_train_behaviors", None)])
    bids = behaviors or [b for b in table if b in trained]
    res = ParaphraseResult(str(getattr(policy, "unknown", "refuse")))
    rows = len(getattr(policy, "seeds", [0])) if getattr(policy, "all_seeds", False) else 1
    for bid in bids:
        b = get_behavior(bid)
        starts = episode_starts(b, episodes, seed)
        ok = total = refused = 0
        for sentence in table[bid]:
            total += episodes * rows
            try:
                if policy.model.conditioning == "sentence":
                    policy.rewrite([sentence])  # refused here, before any episode
                instr = bid if policy.model.conditioning == "behavior" else sentence
                r = closed_loop(policy, b, episodes, seed, instr, starts=starts, max_steps=max_steps)
            except (OutOfVocabularyError, NoKnownWordError):
                refused += 1
                continue
            ok += int(r.success.sum())
        res.successes[bid], res.episodes[bid], res.refused[bid] = ok, total, refused
    return res


def paraphrase_table(results: dict[str, dict[str, ParaphraseResult]]) -> str:
    """Markdown: one row per learner label, one column per unknown-word policy:
    success rate [Wilson 95%] (refused paraphrases)."""
    policies = list(dict.fromkeys(p for row in results.values() for p in row))
    lines = ["| learner | " + " | ".join(policies) + " |", "|---" * (len(policies) + 1) + "|"]
    for label, row in results.items():
        cells = []
        for p in policies:
            r = row.get(p)
            if r is None:
                cells.append("–")
                continue
            iv = r.interval
            k, n = r.total
            cells.append(f"{r.rate:.2f} [{iv.low:.2f}, {iv.high:.2f}] ({k}/{n}; {sum(r.refused.values())} refused)")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
