"""The route verifier, checked with the expert and with hand-written policies."""

import numpy as np
import pytest

from lcil.evaluate.closed_loop import closed_loop
from lcil.evaluate.verifier import FAILURE_KINDS, VerifierConfig, executed_branches, verify
from lcil.sim.rollout import rollout
from lcil.world.behaviors import BEHAVIORS, get_behavior
from lcil.world.expert import Expert, sample_starts

N = 24  # episodes per behaviour: enough to cover the start distribution's corners


def straight(states, sentences=None):
    """Throttle to 5 px/step (the expert's cruise speed), never steer."""
    a = np.zeros((len(states), 2), np.float32)
    a[:, 0] = np.clip(5.0 - states[:, 3], -1.0, 1.0)
    return a


@pytest.mark.parametrize("bid", list(BEHAVIORS))
def test_expert_succeeds_and_follows_on_every_behaviour(bid):
    res = closed_loop(Expert(bid), bid, N, seed=3)
    assert res.success_rate == 1.0, res.failures
    assert res.following_rate == 1.0
    assert sum(res.failures.values()) == 0
    o = res.outcomes[0][0]
    assert o.lanes == get_behavior(bid).route  # the lanes read off the map are the route's
    assert [d.executed for d in o.decisions] == [d.branch for d in get_behavior(bid).decisions]


TURNING = [
    "multi/right_at_krucza",
    "multi/left_at_krucza",
    "multi/uturn_at_krucza",
    "composite/u_shape",
    "composite/second_right",
    "ambiguous/second_left",
]


@pytest.mark.parametrize("bid", TURNING)
def test_driving_straight_is_a_wrong_branch_on_turning_behaviours(bid):
    res = closed_loop(straight, bid, N, seed=0)
    assert res.failures["wrong_branch"] == N
    assert res.success_rate == 0.0 and res.following_rate == 0.0
    # The first decision that is not "straight" is where it went wrong: it went straight.
    b = get_behavior(bid)
    k = next(i for i, d in enumerate(b.decisions) if d.branch != "straight")
    for o in res.outcomes[0]:
        assert o.decisions[k].executed == "straight"
        assert all(d.executed == "straight" for d in o.decisions[:k])


def test_driving_straight_at_the_roundabout_hits_the_island():
    # The westbound lane runs 30-70 px from the roundabout's centre, inside its 125 px
    # island: no exit is taken, so this is off_road, not a wrong branch.
    for bid in ("multi/roundabout_first_exit", "multi/roundabout_second_exit"):
        res = closed_loop(straight, bid, N, seed=0)
        assert res.failures["off_road"] == N
        assert all(o.decisions[0].executed is None and o.decisions[0].reached for o in res.outcomes[0])
    # ...and on the one straight route, driving straight is right.
    res = closed_loop(straight, "multi/straight_to_roundabout", N, seed=0)
    assert res.success_rate == 1.0 and res.following_rate == 1.0


SAME_START = [  # (driven, judged against): behaviours whose routes start on the same lane
    ("multi/straight_to_roundabout", "multi/right_at_krucza"),
    ("multi/right_at_krucza", "multi/left_at_krucza"),
    ("multi/left_at_krucza", "multi/uturn_at_krucza"),
    ("multi/uturn_at_krucza", "multi/straight_to_roundabout"),
    ("multi/roundabout_first_exit", "multi/roundabout_second_exit"),
    ("multi/roundabout_second_exit", "multi/roundabout_first_exit"),
    ("composite/second_right", "ambiguous/second_left"),
    ("ambiguous/second_left", "composite/second_right"),
]


@pytest.mark.parametrize("driven,judged", SAME_START)
def test_another_behaviours_expert_is_read_as_its_own_branch(driven, judged):
    a, b = get_behavior(driven), get_behavior(judged)
    starts = sample_starts(b, N, np.random.default_rng(1))
    res = rollout(Expert(a).act, starts, b.path())  # judged against b's route; stops at b's limit
    out = verify(res, b)
    branch_a = {d.at: d.branch for d in a.decisions}
    for o in out:
        assert o.failure == "wrong_branch" and not o.success and not o.followed
        for d in o.decisions:
            assert d.executed == branch_a[d.at]
    assert set(executed_branches(out)) == {d.at for d in b.decisions}


def test_standing_still_is_stalled_and_crawling_is_a_timeout():
    bid = "multi/left_at_krucza"
    still = lambda s: np.zeros((len(s), 2), np.float32)  # noqa: E731
    res = closed_loop(still, bid, 4, seed=0)
    assert res.failures["stalled"] == 4
    expert = Expert(bid)

    def crawl(s):  # the expert's steering at 0.5 px/step: on the road, far too slow
        a = expert.act(s)
        a[:, 0] = np.clip(0.5 - s[:, 3], -1, 1)
        return a

    res = closed_loop(crawl, bid, 4, seed=0)
    assert res.failures["timeout"] == 4
    assert all(o.rollout_outcome == "timeout" and o.steps == res.time_limit for o in res.outcomes[0])
    # A stall shorter than stall_steps stays a time-out.
    res = closed_loop(still, bid, 2, seed=0, config=VerifierConfig(stall_steps=10_000))
    assert res.failures["timeout"] == 2


def test_full_lock_leaves_the_road():
    def circle(s):
        a = straight(s)
        a[:, 1] = 1.0
        return a

    res = closed_loop(circle, "composite/second_right", 6, seed=0)
    assert res.failures["off_road"] == 6
    assert list(res.failures) == list(FAILURE_KINDS)
