"""L-CIL-wm: the world-model loss's target is the demonstration's next state (or what an ego /
local learner reads there), and it learns."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lcil.models import LCIL, LCILWM, ModelSpec
from lcil.models.lcilwm import MissingNextStatesError
from lcil.sim.features import observation_features
from lcil.sim.mapfile import load_map
from lcil.train import ConfigError, TrainConfig, make_config, read_metrics, train
from lcil.train.data import SampleSet, sentence_table, synthetic_dataset
from lcil.train.next_state import demonstration_next_observations, demonstration_next_states
from lcil.world.expert import demonstrate

pytestmark = pytest.mark.usefixtures("one_torch_thread")
S = 2


@pytest.fixture(scope="module")
def data():
    ds, words, vectors = synthetic_dataset(n_behaviors=2, trajectories=4, samples_per_trajectory=8)
    return ds, sentence_table(ds.tokens, words, vectors)


def _spec(ds, table, **kw) -> ModelSpec:
    return ModelSpec(
        algo="lcilwm",
        n_seeds=S,
        state_shift=ds.state_shift,
        state_scale=ds.state_scale,
        vocab_size=len(table.words),
        **kw,
    )


def test_the_target_is_the_next_state_of_the_demonstration():
    (tr,) = demonstrate("multi/right_at_krucza", 1, seed=3)
    n = len(tr.states) - 1
    split = SampleSet(
        torch.from_numpy(tr.states[:-1]),
        torch.from_numpy(tr.actions[:-1]),
        torch.zeros(n, dtype=torch.long),
        torch.zeros(n, dtype=torch.long),
    )
    predicted = demonstration_next_states(split).numpy()
    assert predicted.shape == (n, 4)
    # Positions in px and speed to float32 rounding; headings modulo the ±π wrap.
    np.testing.assert_allclose(predicted[:, [0, 1, 3]], tr.states[1:, [0, 1, 3]], atol=1e-2)
    dtheta = np.angle(np.exp(1j * (predicted[:, 2] - tr.states[1:, 2])))
    assert np.abs(dtheta).max() < 1e-4
    # Not the trivial "next = this": the car moves.
    assert np.abs(tr.states[1:, :2] - tr.states[:-1, :2]).max() > 1.0


def test_with_ego_or_local_inputs_the_target_is_what_the_learner_reads_at_the_next_state():
    (tr,) = demonstrate("multi/right_at_krucza", 1, seed=3)
    n = len(tr.states) - 1
    split = SampleSet(
        torch.from_numpy(tr.states[:-1]),
        torch.from_numpy(tr.actions[:-1]),
        torch.zeros(n, dtype=torch.long),
        torch.zeros(n, dtype=torch.long),
    )
    for observation in ("ego", "local"):
        predicted = demonstration_next_observations(split, observation).numpy()
        read_there = observation_features(observation)(tr.states[1:], load_map())
        assert predicted.shape == read_there.shape and predicted.shape[1] > 4
        other = [k for k in range(predicted.shape[1]) if k != 2]  # 2: the heading, equal modulo its ±π wrap
        np.testing.assert_allclose(predicted[:, other], read_there[:, other], atol=2e-2)
        assert np.abs(np.angle(np.exp(1j * (predicted[:, 2] - read_there[:, 2])))).max() < 1e-4
        assert np.abs(read_there - observation_features(observation)(tr.states[:-1], load_map())).max() > 1e-2
    np.testing.assert_array_equal(demonstration_next_observations(split, "state"), demonstration_next_states(split))


def test_the_world_model_loss_decreases_on_a_toy_batch(data):
    ds, table = data
    model = LCILWM(_spec(ds, table)).initialize([0, 1], "default")
    split = ds.splits["train"]
    nxt = demonstration_next_states(split)
    model.fit_next_state_scale(split.states, nxt)
    idx = torch.arange(48).expand(S, 48)
    teacher = torch.ones(S, table.max_len, dtype=torch.bool)
    # The scaled target has unit variance per feature (the scale is fitted on it).
    target = model.next_state_target(split.states, nxt)
    assert torch.allclose(target.std(1), torch.ones(S, model.spec.input_dim), atol=1e-4)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = []
    for _ in range(150):
        loss, parts = model.batch_loss(
            split.states[idx], split.actions[idx], split.sentence[idx], table, teacher, next_states=nxt[idx]
        )
        opt.zero_grad()
        loss.sum().backward()
        opt.step()
        losses.append(parts["world_model_loss"].detach())
    assert set(parts) == {"action_loss", "sentence_loss", "world_model_loss"}
    assert torch.all(losses[-1] < 0.2 * losses[0]), (losses[0], losses[-1])


def test_the_weights_enter_the_total_and_zero_weight_is_l_cil(data):
    ds, table = data
    split = ds.splits["train"]
    nxt = demonstration_next_states(split)
    idx = torch.arange(32).expand(S, 32)
    teacher = torch.ones(S, table.max_len, dtype=torch.bool)
    args = (split.states[idx], split.actions[idx], split.sentence[idx], table, teacher)
    wm = LCILWM(_spec(ds, table, world_model_weight=0.0, sentence_weight=0.5)).initialize([0, 1], "default")
    total, parts = wm.batch_loss(*args, next_states=nxt[idx])
    assert torch.allclose(total, parts["action_loss"] + 0.5 * parts["sentence_loss"])
    assert torch.all(parts["world_model_loss"] > 0)
    # Its L-CIL part is L-CIL's: the same seeds give the same encoder, decoder and action network.
    plain = LCIL(ModelSpec(**{**_spec(ds, table, sentence_weight=0.5).to_dict(), "algo": "lcil"}))
    plain.initialize([0, 1], "default")
    plain_total, _ = plain.batch_loss(*args)
    assert torch.allclose(total, plain_total, atol=1e-6)
    with pytest.raises(MissingNextStatesError):
        wm.batch_loss(*args)


@pytest.mark.parametrize("observation", ["state", "ego"])
def test_lcil_wm_trains_and_logs_its_world_model_loss(tmp_path, observation):
    config = make_config(
        "smoke",
        algo="lcil-wm",
        experiment="multi-confusion",
        seeds=2,
        epochs=3,
        world_model_weight=2.0,
        observation=observation,
    )
    rows = read_metrics(train(config, tmp_path / "run", progress=False))
    first = [r["train_world_model_loss"] for r in rows if r["epoch"] == 1]
    last = [r["train_world_model_loss"] for r in rows if r["epoch"] == 3]
    assert all(np.isfinite(first + last)) and np.mean(last) < np.mean(first)


@pytest.mark.parametrize("name", ["world_model_weight", "sentence_weight"])
@pytest.mark.parametrize("value", [-0.5, float("nan"), float("inf")])
def test_a_loss_weight_must_be_finite_and_not_negative(name, value):
    with pytest.raises(ConfigError, match=f"{name} must be >= 0 and finite") as e:
        TrainConfig(algo="lcil-wm", **{name: value})
    assert e.value.field == name
