"""# The instruction swap of the recombination and transfer splits: does the instruction pick the branch?

At each decision point of a test behaviour the same approach starts (states just before
the decision) are driven once per branch available there, each time with an instruction
that asks for that branch: the test behaviour's own instruction for its branch, and for
every other branch the instruction of a training behaviour that takes it there, arriving
on the same lane (`lcil.world.ambiguity.arriving_behaviors`). Every run is judged by the
test behaviour's verifier (the same reference path: a policy that reads no instruction
drives exactly the same cars each time), which records the branch each car took.

The measure is paired: a start (of one seed) counts when its car took one of the compared
branches under every instruction (`SwapDecision.paired`); over the counted starts, each
instructed branch's share of cars that took it, then their mean (balanced over the
branches). A policy that ignores its instruction drives each counted start to the same
branch whatever it is told, so its shares over the k instructed branches sum to 1 and it
scores exactly 1/k — chance, 50 % with two branches — whatever branch it commits to; one
that follows every instruction scores 100 %, one that does the opposite 0 %. Starts whose
car left the road, or took a branch nobody asked for, under some instruction are not
counted (`SwapDecision.coverage` says how many were). Every instructed branch has the
same counted starts, so the pooled share (all seeds' counted starts, Wilson interval) is
balanced too; the per-seed shares give the mean over seeds and its Student-t interval
(`lcil.evaluate.rates.Rate`), the headline.

Two readings guard the measure against flattering:

- **50 % is the metric's floor, not evidence.** Any policy that ignores its instruction and
  keeps the road scores exactly 1/k, whatever the split, so a score of 50 % says nothing about
  whether the state tells the branches apart; only the margin above it measures following.
- **Dropped starts cost nothing in the share.** A policy that crashes under one instruction
  and follows the other scores 100 % on what remains. The crash-penalised share
  (`penalised_rate`) counts every start: one whose car left the road or took a branch nobody
  asked for under any instruction is a failed swap for every branch (per seed it is the
  share times the seed's coverage). The report prints it, and the coverage, beside the share.

`SwapDecision.branch_rate(0)` is the test behaviour's own branch alone at each decision: the
balanced share averages it with the branches the training instructions ask for.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from lcil.evaluate.closed_loop import ClosedLoopResult, DrivingPolicy, closed_loop, default_instructions
from lcil.evaluate.rates import Rate, matrix_rate
from lcil.world.ambiguity import arriving_behaviors
from lcil.world.behaviors import Behavior, get_behavior


class SwapInputError(ValueError):
    """Bad arguments to `instruction_swap` (a decision point without approach starts)."""


def _nanmean(x: np.ndarray, axis: int) -> np.ndarray:
    with warnings.catch_warnings():  # an all-NaN slice is NaN, which is what we mean
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(x, axis=axis)


@dataclass(frozen=True)
class SwapDecision:
    """The swap at one decision point: one closed loop per instructed branch."""

    at: str
    """node id of the decision"""
    branches: tuple[str, ...]
    """the instructed branches, the test behaviour's first"""
    sources: tuple[str, ...]
    """the behaviour whose instruction asked for each branch"""
    hits: np.ndarray
    """(k, S, n) bool: told branch i, seed s's car from start j took branch i"""
    counted: np.ndarray
    """(k, S, n) bool: ... took one of the compared branches"""

    @property
    def chance(self) -> float:
        """1/k: what a policy that ignores its instruction scores."""
        return 1.0 / len(self.branches)

    @property
    def paired(self) -> np.ndarray:
        """(S, n) bool: the starts whose car took one of the compared branches under every instruction."""
        return np.asarray(self.counted.all(axis=0))

    def branch_shares(self) -> np.ndarray:
        """(k, S) share of each seed's counted starts whose car took the instructed branch (NaN: none counted)."""
        n = self.paired.sum(axis=1)
        k = (self.hits & self.paired).sum(axis=2)
        return np.where(n > 0, k / np.maximum(n, 1), np.nan)

    def per_seed(self) -> np.ndarray:
        """(S,) balanced share: the mean over the instructed branches (NaN: the seed counted no start)."""
        return self.branch_shares().mean(axis=0)

    def rate(self) -> Rate:
        """Balanced share over seeds (t) and over every counted start pooled (Wilson)."""
        return _rate(self.per_seed(), [self.hits & self.paired], [np.broadcast_to(self.paired, self.hits.shape)])

    def branch_rate(self, i: int) -> Rate:
        """The share for instructed branch `i` alone (over the counted starts)."""
        return matrix_rate(self.hits[i] & self.paired, self.paired)

    @property
    def coverage(self) -> float:
        """Share of the starts (every seed) that count."""
        return float(self.paired.mean()) if self.paired.size else float("nan")

    def penalised_shares(self) -> np.ndarray:
        """(k, S) share of each seed's starts, every one, whose car took the instructed branch and a
        compared branch under every other instruction (a start that fails anywhere fails here)."""
        n = self.paired.shape[1]
        k = (self.hits & self.paired).sum(axis=2)
        return k / n if n else np.full(k.shape, np.nan)

    def penalised_per_seed(self) -> np.ndarray:
        """(S,) crash-penalised balanced share: the mean of `penalised_shares` over the branches."""
        return self.penalised_shares().mean(axis=0)

    def penalised_rate(self) -> Rate:
        """The crash-penalised share over seeds (t) and over every start pooled (Wilson)."""
        return _rate(self.penalised_per_seed(), [self.hits & self.paired], [np.ones_like(self.hits, dtype=bool)])


def _rate(per_seed: np.ndarray, hits: Sequence[np.ndarray], counted: Sequence[np.ndarray]) -> Rate:
    ok = per_seed[np.isfinite(per_seed)]
    if ok.size == 0:  # no seed counted a start: nothing to compare
        return Rate(np.zeros(0), 0, 0)
    return Rate(ok.astype(float), int(sum(int(h.sum()) for h in hits)), int(sum(int(c.sum()) for c in counted)))


@dataclass(frozen=True)
class InstructionSwap:
    """The swap at every decision point of a test behaviour, with one kind of sentence."""

    behavior: str
    split: str
    """"test" (seen words) or "new_word"; "test" for a policy that reads no sentence"""
    decisions: tuple[SwapDecision, ...]

    def per_seed(self) -> np.ndarray:
        """(S,) each seed's balanced share, averaged over the decision points where it counted starts."""
        return _nanmean(np.stack([d.per_seed() for d in self.decisions]), axis=0)

    def rate(self) -> Rate:
        """Over seeds (t) and over the counted starts of every decision pooled (Wilson)."""
        return _rate(
            self.per_seed(),
            [d.hits & d.paired for d in self.decisions],
            [np.broadcast_to(d.paired, d.hits.shape) for d in self.decisions],
        )

    def penalised_per_seed(self) -> np.ndarray:
        """(S,) each seed's crash-penalised share, averaged over the decision points."""
        return _nanmean(np.stack([d.penalised_per_seed() for d in self.decisions]), axis=0)

    def penalised_rate(self) -> Rate:
        """The crash-penalised share over seeds (t) and over every start of every decision pooled (Wilson)."""
        return _rate(
            self.penalised_per_seed(),
            [d.hits & d.paired for d in self.decisions],
            [np.ones_like(d.hits, dtype=bool) for d in self.decisions],
        )

    def own_branch_rates(self) -> list[tuple[str, str, Rate]]:
        """(decision point, the test behaviour's branch there, the share of the counted starts told
        the test behaviour's own instruction whose car took it), per decision."""
        return [(d.at, d.branches[0], d.branch_rate(0)) for d in self.decisions]

    @property
    def coverage(self) -> float:
        """Share of the starts (every decision and seed) that count."""
        return float(np.mean([d.paired.mean() for d in self.decisions]))

    @property
    def chance(self) -> float:
        return float(np.mean([d.chance for d in self.decisions]))


def _executed(res: ClosedLoopResult, node: str) -> np.ndarray:
    """(S, n) object: the branch each car took at `node` (None: it took none there)."""
    return np.array(
        [[next((d.executed for d in o.decisions if d.at == node), None) for o in row] for row in res.outcomes],
        dtype=object,
    )


def swap_sources(behavior: Behavior | str, training: Sequence[Behavior | str]) -> list[tuple[str, dict[str, str]]]:
    """Per decision point of `behavior`: (node, {branch: behaviour whose instruction asks for
    it}), the test behaviour's branch first, then each other branch a training behaviour
    arriving on the same lane takes there (the first such behaviour)."""
    test = get_behavior(behavior)
    train = [get_behavior(b) for b in training]
    out = []
    for dec in test.decisions:
        sources = {dec.branch: test.id}
        for b, d in arriving_behaviors(dec, train):  # the transfer split: one branch trained there
            sources.setdefault(d.branch, b.id)
        out.append((dec.at, sources))
    return out


def instruction_swap(
    policy: DrivingPolicy,
    behavior: Behavior | str,
    training: Sequence[Behavior | str],
    approach: Mapping[str, np.ndarray],
    split: str = "test",
    max_steps: int | None = None,
    driven: Mapping[str, ClosedLoopResult] | None = None,
) -> InstructionSwap:
    """The swap measure of `policy` (any `closed_loop` policy, all seeds) on `behavior`.

    `approach[node]`: (n, 4) starts before each decision point; `split`: which sentences a
    language policy is told (each behaviour's `split` sentences, as `closed_loop` draws
    them; CIL: behaviour ids). `driven[node]`: a closed loop already driven from those
    starts with the test behaviour's own instruction (`closed_loop(policy, behavior, ...,
    split=split, starts=approach[node])`), reused instead of driving it again."""
    test = get_behavior(behavior)
    driven = driven or {}
    out = []
    for node, sources in swap_sources(test, training):
        if node not in approach:
            raise SwapInputError(f"no approach starts for decision point {node!r} of {test.id}")
        starts = np.asarray(approach[node], dtype=np.float32)
        hits, counted = [], []
        for branch, src in sources.items():
            res = driven.get(node) if src == test.id else None
            if res is None:
                told, _ = default_instructions(policy, get_behavior(src), len(starts), split)
                res = closed_loop(
                    policy, test, len(starts), 0, sentences=told, split=split, starts=starts, max_steps=max_steps
                )
            ex = _executed(res, node)
            hits.append(np.array([[x == branch for x in row] for row in ex], dtype=bool).reshape(ex.shape))
            counted.append(np.array([[x in sources for x in row] for row in ex], dtype=bool).reshape(ex.shape))
        out.append(
            SwapDecision(
                node,
                tuple(sources),
                tuple(sources.values()),
                np.stack(hits).astype(bool),
                np.stack(counted).astype(bool),
            )
        )
    return InstructionSwap(test.id, split, tuple(out))
