"""The batched closed-loop rollout engine (lcil.sim.rollout)."""

import numpy as np
import pytest

from lcil.sim.dynamics import step
from lcil.sim.rollout import PolicyOutputError, default_max_steps, rollout
from lcil.world.behaviors import BEHAVIORS
from lcil.world.expert import Expert
from lcil.world.starts import sample_starts

B = BEHAVIORS["multi/left_at_krucza"]
P = B.path()


@pytest.fixture(scope="module")
def starts():
    return sample_starts(B, 6, np.random.default_rng(0))


def test_expert_rollout_records_what_the_policy_saw(starts):
    expert = Expert(B)
    seen = []

    def act(s):
        seen.append(s.copy())
        return expert.act(s)

    r = rollout(act, starts, P)
    assert r.success.all() and r.outcome == ["success"] * 6
    assert np.all(r.progress == 1.0)
    for i in range(6):
        st, ac = r.states[i], r.actions[i]
        assert st.dtype == np.float32 and ac.dtype == np.float32
        assert st.shape == (len(ac), 4) and len(st) > 100
        np.testing.assert_array_equal(st[0], starts[i])  # the state before the first action
        # each recorded state is the previous one stepped by the recorded action
        nxt = step(st[:-1].astype(np.float64), ac[:-1].astype(np.float64))
        np.testing.assert_allclose(st[1:], nxt, atol=1e-3)
        np.testing.assert_array_equal(ac, expert.act(st))  # a pure function of the state
    assert all(s.dtype == np.float32 for s in seen)
    np.testing.assert_array_equal(r.lengths, [len(s) for s in r.states])


def test_only_running_cars_are_passed_to_the_policy(starts):
    # Car 0 steers hard left into the kerb; the expert drives the others to the end.
    expert = Expert(B)
    sizes = []

    def act(s):
        sizes.append(len(s))
        a = expert.act(s)
        if len(s) == 6:  # running cars come in their original order: car 0 is row 0
            a[0] = (1.0, 1.0)
        return a

    r = rollout(act, starts, P)
    assert r.outcome == ["off_road"] + ["success"] * 5
    assert r.progress[0] < 0.2 and np.all(r.progress[1:] == 1.0)
    assert sizes[0] == 6 and sizes.count(6) == len(r.states[0])
    assert set(sizes) <= {6, 5, 4, 3, 2, 1} and sizes == sorted(sizes, reverse=True)
    assert len(sizes) == max(r.lengths)


def test_timeout():
    starts = sample_starts(B, 3, np.random.default_rng(1))
    r = rollout(lambda s: np.zeros((len(s), 2)), starts, P, max_steps=25)
    assert r.outcome == ["timeout"] * 3 and not r.success.any()
    assert r.lengths.tolist() == [25, 25, 25]
    assert np.all(r.progress < 0.2)
    np.testing.assert_allclose(r.final_states, starts)  # never moved


def test_default_max_steps_leaves_room_for_the_expert():
    p = BEHAVIORS["composite/u_shape"].path()
    assert default_max_steps(p) > 1.5 * p.length / 5.0


def test_bad_policy_outputs(starts):
    with pytest.raises(PolicyOutputError, match="shape"):
        rollout(lambda s: np.zeros((len(s), 3)), starts, P)
    with pytest.raises(PolicyOutputError, match="NaN"):
        rollout(lambda s: np.full((len(s), 2), np.nan), starts, P)
    with pytest.raises(ValueError, match="starts must have shape"):
        rollout(lambda s: np.zeros((len(s), 2)), starts[:, :3], P)


def test_no_cars():
    r = rollout(lambda s: np.zeros((len(s), 2)), np.zeros((0, 4)), P)
    assert len(r) == 0 and r.success.shape == (0,)


def test_rollout_drives_along_a_path_not_a_behaviour(starts):
    """The simulator knows routes, not behaviours: ids and Behavior objects are resolved above it."""
    for not_a_path in (B, B.id):
        with pytest.raises(TypeError, match="ReferencePath"):
            rollout(lambda s: np.zeros((len(s), 2)), starts, not_a_path)
