"""The instruction swap of the recombination and transfer splits (`lcil.evaluate.swap`): a policy that reads no
instruction scores exactly chance, one that follows every instruction scores 100 %."""

from __future__ import annotations

import numpy as np
import pytest

from lcil.evaluate.swap import InstructionSwap, SwapDecision, SwapInputError, instruction_swap, swap_sources
from lcil.experiments.recombination import APPROACH_START, branch_choice
from lcil.train.data import experiment_behaviors
from lcil.world.behaviors import get_behavior
from lcil.world.expert import Expert, demonstrate
from lcil.world.overlap import approach_states

TEST = "recombined/left_then_right"
TRAIN = experiment_behaviors("recombination")[0]
N = 4


@pytest.fixture(scope="module")
def approach():
    demos = demonstrate(TEST, N, 0)
    return {d.at: approach_states(demos, d.lane_in, APPROACH_START) for d in get_behavior(TEST).decisions}


class Follower:
    """Reads its instruction (a behaviour id, as CIL is told) and drives that behaviour's expert."""

    conditioning = "behavior"

    def __init__(self):
        self.experts = {}

    def act(self, states, sentences):
        states = np.asarray(states, dtype=np.float32).reshape(-1, 4)
        out = np.zeros((len(states), 2), dtype=np.float32)
        told = np.asarray(sentences, dtype=object)
        for b in dict.fromkeys(sentences):
            m = told == b
            out[m] = self.experts.setdefault(b, Expert(b)).act(states[m])
        return out


def test_each_decision_compares_the_test_branch_with_the_training_branch_that_differs():
    assert swap_sources(TEST, TRAIN) == [
        ("swietokrzyska_krucza", {"left": TEST, "straight": "recombination/straight_then_straight"}),
        ("alley_krucza", {"right": TEST, "straight": "recombination/left_then_straight"}),
    ]


@pytest.mark.parametrize("committed", ["recombination/left_then_straight", TEST])
def test_a_policy_that_reads_no_instruction_scores_exactly_chance(approach, committed):
    """Whatever branch a state-only policy commits to (this one: one behaviour's expert), it
    takes it for every instruction: 100 % for one instructed branch, 0 % for the other."""
    swap = instruction_swap(Expert(committed), TEST, TRAIN, approach)
    commits = {d.at: d.branch for d in get_behavior(committed).decisions}
    for d in swap.decisions:
        assert d.coverage == 1.0  # every car took one of the two branches
        shares = d.branch_shares()[:, 0]
        assert sorted(shares) == [0.0, 1.0] and shares[d.branches.index(commits[d.at])] == 1.0
        assert d.rate().mean == 0.5 and d.rate().k * 2 == d.rate().n == 2 * N
    r = swap.rate()
    assert r.mean == 0.5 and r.k / r.n == 0.5 and swap.chance == 0.5


def test_a_policy_that_follows_its_instruction_scores_100(approach):
    swap = instruction_swap(Follower(), TEST, TRAIN, approach)
    for d in swap.decisions:
        assert np.all(d.branch_shares() == 1.0) and d.coverage == 1.0
    r = swap.rate()
    assert r.mean == 1.0 and r.k == r.n == 2 * 2 * N
    assert r.cell().startswith("100")


def test_swap_needs_starts_at_every_decision(approach):
    with pytest.raises(SwapInputError, match="alley_krucza"):
        instruction_swap(Expert(TEST), TEST, TRAIN, {"swietokrzyska_krucza": approach["swietokrzyska_krucza"]})


def test_branch_choice_carries_the_swap_and_both_intervals(tmp_path):
    """The follower through `branch_choice` (a hand-written policy): whole-route success 100 %,
    the swap 100 %; a state-only policy there: the swap exactly 50 %."""
    (fol,) = branch_choice(tmp_path, n_episodes=3, seed=0, policy=Follower())
    assert fol.split == "test" and fol.success_rate.k == fol.success_rate.n == 3
    assert fol.following_rate.mean == 1.0 and fol.swap.rate().mean == 1.0
    (blind,) = branch_choice(tmp_path, n_episodes=3, seed=0, policy=Expert("recombination/left_then_straight"))
    assert blind.swap.rate().mean == 0.5 and blind.success_rate.k == 0


def test_only_starts_counted_under_every_instruction_count():
    """Start 0 follows both instructions; start 1 leaves the road when told the first branch
    (and takes the second when told it): only start 0 counts, so 100 %, n = 2 (one start × 2)."""
    hits = np.array([[[True, False]], [[True, True]]])
    counted = np.array([[[True, False]], [[True, True]]])
    d = SwapDecision("n", ("left", "straight"), ("a/x", "a/y"), hits, counted)
    assert d.paired.tolist() == [[True, False]] and d.coverage == 0.5
    assert d.rate().mean == 1.0 and (d.rate().k, d.rate().n) == (2, 2)
    blind = SwapDecision(
        "n", ("left", "straight"), ("a/x", "a/y"), np.array([[[True, False]], [[False, False]]]), counted
    )  # took "left" from start 0 whatever it was told
    assert blind.rate().mean == 0.5 and (blind.rate().k, blind.rate().n) == (1, 2)


def test_the_crash_penalised_share_fails_a_start_that_fails_under_any_instruction():
    """The same two starts: the share is 100 % on start 0 alone, while the crash-penalised share
    counts start 1 (off the road when told the first branch) as a failed swap for both branches:
    (1/2 + 1/2) / 2 = 50 %, every start pooled: 2 hits of 4."""
    hits = np.array([[[True, False]], [[True, True]]])
    counted = np.array([[[True, False]], [[True, True]]])
    d = SwapDecision("n", ("left", "straight"), ("a/x", "a/y"), hits, counted)
    assert d.penalised_shares().tolist() == [[0.5], [0.5]]
    assert d.penalised_rate().mean == 0.5 and (d.penalised_rate().k, d.penalised_rate().n) == (2, 4)
    assert d.branch_rate(0).mean == 1.0  # the test behaviour's own branch, over the counted starts
    blind = SwapDecision(
        "n", ("left", "straight"), ("a/x", "a/y"), np.array([[[True, False]], [[False, False]]]), counted
    )
    assert blind.penalised_rate().mean == 0.25  # below the 50 % floor once its crash counts
    swap = InstructionSwap("t", "test", (d, blind))
    assert swap.penalised_per_seed().tolist() == [0.375] and swap.penalised_rate().n == 8
    assert [(at, br, r.mean) for at, br, r in swap.own_branch_rates()] == [("n", "left", 1.0), ("n", "left", 1.0)]


def test_a_policy_that_never_fails_loses_nothing_to_the_penalty(approach):
    swap = instruction_swap(Follower(), TEST, TRAIN, approach)
    assert swap.penalised_rate().mean == swap.rate().mean == 1.0
    blind = instruction_swap(Expert(TEST), TEST, TRAIN, approach)
    assert blind.penalised_rate().mean == blind.rate().mean == 0.5  # the floor, whatever it commits to
