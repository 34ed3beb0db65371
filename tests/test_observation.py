"""observation="ego": one feature function for the env, batched rollouts, demonstrations and the Policy."""

import numpy as np
import pytest
import torch

from lcil.envs.warsaw import WarsawEnv
from lcil.evaluate.closed_loop import closed_loop
from lcil.policy import Policy
from lcil.sim.features import EgoFeatures, FeatureError, observation_features
from lcil.sim.mapfile import load_map
from lcil.train import ConfigError, make_config, train
from lcil.train.data import SampleSet
from lcil.world.expert import demonstrate

B = "multi/roundabout_second_exit"


def _env_observations(start, actions):
    """The env's `state` observations (features="ego") driving `actions` from `start`, step by step."""
    env = WarsawEnv(features="ego", behavior=B)
    obs, _ = env.reset(seed=0, options={"start": start, "instruction": "go"})
    seen = [obs["state"]]
    for a in actions[:-1]:
        obs, *_ = env.step(a)
        seen.append(obs["state"])
    return np.stack(seen)


def test_env_batched_features_and_demonstration_samples_agree():
    trajs = demonstrate(B, 3, seed=2)
    feats = EgoFeatures()(np.concatenate([t.states for t in trajs]), load_map())  # every car at once
    samples = SampleSet(
        torch.from_numpy(np.concatenate([t.states for t in trajs])),
        torch.zeros(len(feats), 2),
        torch.zeros(len(feats), dtype=torch.long),
        torch.zeros(len(feats), dtype=torch.long),
    )
    np.testing.assert_array_equal(samples.observed("ego").states.numpy(), feats)  # the training data's inputs
    tr = trajs[0]
    np.testing.assert_array_equal(_env_observations(tr.states[0], tr.actions), feats[: len(tr)])
    lane = feats[:, 12:]
    assert set(np.unique(lane[:, 0])) == {0.0, 1.0}  # on lanes and in the roundabout/junctions
    assert np.all(lane[lane[:, 0] == 0] == 0) and np.abs(lane[lane[:, 0] == 1, 2]).max() < np.pi / 2


@pytest.mark.slow
def test_policy_reads_in_a_batched_rollout_what_the_env_observes(tmp_path, one_torch_thread):
    config = make_config("smoke", algo="cil", experiment="multi-confusion", seeds=2, device="cpu", observation="ego")
    policy = Policy.load_all(train(config, tmp_path / "run"))
    assert policy.model.spec.state_dim == 16
    read = []
    act = policy.model.act
    policy.model.act = lambda x, code: (read.append(x[0].numpy().copy()), act(x, code))[1]
    n = 3
    res = closed_loop(policy, B, n, seed=0, keep_trajectories=True, max_steps=40)
    cars = [t for row in res.trajectories for t in row]  # car k: seed row k // n, episode k % n
    for t, x in enumerate(read):
        running = [k for k in range(len(cars)) if len(cars[k]) > t]
        want = np.concatenate([EgoFeatures()(cars[k][t : t + 1], load_map()) for k in running])  # one car at a time
        np.testing.assert_array_equal(x, want)
    # the env, driven step by step with the policy's own actions from the first start, observes the same
    one = Policy.load(tmp_path / "run", seed=config.first_seed)
    actions = one.act(cars[0], [B] * len(cars[0]))
    np.testing.assert_array_equal(_env_observations(cars[0][0], actions), np.stack(read)[: len(cars[0]), 0])


def test_unknown_observation_is_refused():
    with pytest.raises(ConfigError, match="observation"):
        make_config("smoke", observation="route")
    with pytest.raises(FeatureError, match="observation"):
        observation_features("route")
