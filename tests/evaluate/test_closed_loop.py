"""closed_loop: per-car instructions, seeds batched, determinism, trained policies."""

import numpy as np
import pytest

from lcil.evaluate.closed_loop import ClosedLoopInputError, closed_loop
from lcil.world.expert import Expert


class ByInstruction:
    """A hand-written 'language' policy: each car drives the expert of the behaviour id it is told."""

    def __init__(self, ids):
        self.experts = {b: Expert(b) for b in ids}

    def act(self, states, sentences):
        out = np.zeros((len(states), 2), np.float32)
        sentences = np.asarray(sentences, dtype=object)
        for b, e in self.experts.items():
            m = sentences == b
            if m.any():
                out[m] = e.act(states[m])
        return out


class Seeds:
    """A stand-in for an all-seeds `lcil.Policy`: seed row k drives like `policies[k]`."""

    all_seeds = True

    def __init__(self, policies):
        self.policies = policies
        self.seeds = list(range(10, 10 + len(policies)))

    def act(self, states, sentences=None):
        return np.stack([p.act(states) for p in self.policies])


class Straight:
    def act(self, states, sentences=None):
        a = np.zeros((len(states), 2), np.float32)
        a[:, 0] = np.clip(5.0 - states[:, 3], -1.0, 1.0)
        return a


def test_each_car_keeps_its_own_instruction():
    left, uturn = "multi/left_at_krucza", "multi/uturn_at_krucza"
    told = [left, uturn] * 6  # the U-turn cars drive longer: cars finish at different steps
    res = closed_loop(ByInstruction([left, uturn]), left, len(told), seed=1, sentences=told)
    ok = res.success[0]
    assert ok.tolist() == [t == left for t in told]
    for o, t in zip(res.outcomes[0], told):
        assert o.decisions[0].executed == ("left" if t == left else "uturn")
        assert o.failure == (None if t == left else "wrong_branch")
    assert res.instructions == told
    assert res.failures["wrong_branch"] == 6 and res.success_rate == 0.5


def test_seeds_drive_the_same_starts_in_one_batch():
    b = "multi/right_at_krucza"
    policy = Seeds([Expert(b), Straight(), Expert(b)])
    res = closed_loop(policy, b, 8, seed=0)
    assert res.seeds == [10, 11, 12]
    assert res.success.shape == (3, 8)
    assert res.per_seed().tolist() == [1.0, 0.0, 1.0]
    assert res.failures["wrong_branch"] == 8
    assert res.interval_episodes().n == 24 and res.interval_seeds().n == 3
    iv = res.interval_seeds()
    assert iv.low < 2 / 3 < iv.high
    single = closed_loop(Expert(b), b, 8, seed=0)
    np.testing.assert_array_equal(single.starts, res.starts)


def test_same_seed_same_episodes_other_seed_other_starts():
    b = "multi/roundabout_first_exit"
    r1 = closed_loop(Expert(b), b, 5, seed=7, keep_trajectories=True)
    r2 = closed_loop(Expert(b), b, 5, seed=7, keep_trajectories=True)
    r3 = closed_loop(Expert(b), b, 5, seed=8)
    np.testing.assert_array_equal(r1.starts, r2.starts)
    for a, c in zip(r1.trajectories[0], r2.trajectories[0]):
        np.testing.assert_array_equal(a, c)
    assert not np.array_equal(r1.starts, r3.starts)


def test_bad_inputs_get_clear_errors():
    b = "multi/left_at_krucza"
    with pytest.raises(ClosedLoopInputError, match="3 sentences for 4 episodes"):
        closed_loop(Expert(b), b, 4, 0, sentences=["a", "b", "c"])
    with pytest.raises(ClosedLoopInputError, match="n_episodes"):
        closed_loop(Expert(b), b, 0, 0)
    with pytest.raises(KeyError, match="valid ids"):
        closed_loop(Expert(b), "multi/nowhere", 2, 0)


# -- trained policies (smoke preset: tiny, their numbers mean nothing) -------------------


@pytest.fixture(scope="session")
def smoke_runs(tmp_path_factory):
    from lcil.train import make_config, train

    root = tmp_path_factory.mktemp("closed_loop_runs")
    runs = {}
    for algo in ("elcil", "cil"):
        cfg = make_config("smoke", algo=algo, experiment="multi-confusion", seeds=2, device="cpu")
        runs[algo] = train(cfg, root / algo, progress=False, cache_dir=root / "cache")
    return runs


def test_trained_policy_all_seeds_equal_one_by_one(smoke_runs):
    from lcil import Policy
    from lcil.lang import sentences

    b = "multi/left_at_krucza"
    allp = Policy.load_all(smoke_runs["elcil"])
    res = closed_loop(allp, b, 6, seed=0, keep_trajectories=True, max_steps=150)
    assert res.seeds == [0, 1] and res.success.shape == (2, 6)
    pool = sentences(b, "test", seed=allp.config["data_seed"])
    assert res.split == "test" and res.instructions == [pool[i % len(pool)] for i in range(6)]
    for k, seed in enumerate(res.seeds):
        one = closed_loop(
            Policy.load(smoke_runs["elcil"], seed=seed), b, 6, seed=0, keep_trajectories=True, max_steps=150
        )
        for a, c in zip(one.trajectories[0], res.trajectories[k]):
            np.testing.assert_allclose(a, c, atol=1e-4)
    nw = closed_loop(allp, b, 6, seed=0, split="new_word", max_steps=5)
    assert nw.split == "new_word" and set(nw.instructions).isdisjoint(pool)


def test_instructed_equals_act(smoke_runs):
    from lcil import Policy

    p = Policy.load_all(smoke_runs["elcil"])
    res = closed_loop(Expert("multi/uturn_at_krucza"), "multi/uturn_at_krucza", 3, seed=0, keep_trajectories=True)
    states = np.concatenate(res.trajectories[0])[::7]
    told = closed_loop(p, "multi/uturn_at_krucza", 3, seed=0, max_steps=1).instructions  # three test sentences
    rows = np.arange(len(states)) % 3
    np.testing.assert_allclose(p.instructed(told)(states, rows), p.act(states, [told[r] for r in rows]), atol=1e-6)


def test_cil_is_told_the_behaviour_id(smoke_runs):
    from lcil import Policy

    policy = Policy.load_all(smoke_runs["cil"])
    res = closed_loop(policy, "multi/uturn_at_krucza", 3, seed=0, max_steps=150, keep_trajectories=True)
    assert res.instructions == ["multi/uturn_at_krucza"] * 3 and res.split is None
    assert sum(res.failures.values()) + int(res.success.sum()) == 6
    # the id reaches the network: told it explicitly, the same cars; told another behaviour's, other cars
    told = closed_loop(
        policy,
        "multi/uturn_at_krucza",
        3,
        0,
        sentences=["multi/uturn_at_krucza"] * 3,
        max_steps=150,
        keep_trajectories=True,
    )
    other = closed_loop(
        policy,
        "multi/uturn_at_krucza",
        3,
        0,
        sentences=["multi/left_at_krucza"] * 3,
        max_steps=150,
        keep_trajectories=True,
    )
    same = [np.array_equal(a, b) for ra, rb in zip(res.trajectories, told.trajectories) for a, b in zip(ra, rb)]
    moved = [np.array_equal(a, b) for ra, rb in zip(res.trajectories, other.trajectories) for a, b in zip(ra, rb)]
    assert len(same) == 6 and all(same)
    assert len(moved) == 6 and not all(moved)  # (a car can drive the same until the cars' branches part)
