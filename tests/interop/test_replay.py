"""`lcil.interop.replay`: a demonstration as T + 1 observations, through any (wrapped) env."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import lcil  # noqa: F401  (registers lcil/Warsaw-v0)
from lcil.envs.wrappers import BehaviorOneHotObservation
from lcil.interop.replay import replay
from lcil.world.expert import demonstrate


@pytest.mark.parametrize("bid", ["multi/roundabout_second_exit", "ambiguous/second_left"])
def test_replay_gives_the_demonstration_and_its_final_state(bid):
    [demo] = demonstrate(bid, 1, seed=4)
    T = len(demo)
    ep = replay(gymnasium.make("lcil/Warsaw-v0"), bid, demo, seed=7)
    assert len(ep.observations) == len(ep.infos) == T + 1 and ep.actions.shape == (T, 2)
    np.testing.assert_array_equal(np.stack([o["state"] for o in ep.observations[:T]]), demo.states)
    assert ep.terminations[-1] and not ep.terminations[:-1].any() and not ep.truncations.any()
    assert ep.infos[-1]["success"] and ep.rewards.sum() == pytest.approx(
        100 * (1 - ep.infos[0]["route_progress"]), abs=1e-3
    )
    # Through a wrapper, the same episode in the wrapper's observations (imitation's input).
    flat = gymnasium.wrappers.FlattenObservation(BehaviorOneHotObservation(gymnasium.make("lcil/Warsaw-v0")))
    wrapped = replay(flat, bid, demo, seed=7)
    obs = np.array(wrapped.observations)
    assert obs.shape == (T + 1, flat.observation_space.shape[0])
    np.testing.assert_array_equal(obs[:T, -4:], demo.states)  # Dict keys sorted: behavior, then state


def test_a_demonstration_of_another_behaviour_is_refused():
    [demo] = demonstrate("multi/left_at_krucza", 1, seed=0)
    with pytest.raises(RuntimeError, match=r"did not end in success|left the demonstration"):
        replay(gymnasium.make("lcil/Warsaw-v0"), "multi/right_at_krucza", demo, seed=0)
