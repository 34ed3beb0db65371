"""DART: noisy driving, clean labels — the expert's own action at every recorded (perturbed) state."""

import numpy as np
import pytest

from lcil.train import ConfigError, make_config
from lcil.train.data import DataConfig, build_dataset
from lcil.world.dart import DartNoiseError, demonstrate_dart
from lcil.world.expert import Expert, demonstrate

B = "multi/left_at_krucza"


def test_labels_are_the_experts_clean_actions_at_the_visited_states():
    trajs = demonstrate_dart(B, 4, seed=3, noise=0.3)
    clean = demonstrate(B, 4, seed=3)
    expert = Expert(B)
    for tr, cl in zip(trajs, clean, strict=True):
        np.testing.assert_array_equal(tr.actions, expert.act(tr.states))  # the labels: Expert at those states
        np.testing.assert_array_equal(tr.states[0], cl.states[0])  # the same start as the clean demonstration
        assert len(tr) > 10 and not np.array_equal(tr.states[:10], cl.states[:10])  # the noise moved the car


def test_noise_is_seeded_and_zero_noise_is_the_plain_expert():
    a, b = demonstrate_dart(B, 2, seed=1, noise=0.2), demonstrate_dart(B, 2, seed=1, noise=0.2)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.states, y.states)
    for x, y in zip(demonstrate_dart(B, 2, seed=1, noise=0.0), demonstrate(B, 2, seed=1), strict=True):
        np.testing.assert_array_equal(x.states, y.states)
        np.testing.assert_array_equal(x.actions, y.actions)
    with pytest.raises(DartNoiseError):
        demonstrate_dart(B, 1, noise=-0.1)
    with pytest.raises(ConfigError, match="dart_noise"):
        make_config("smoke", dart_noise=float("nan"))


@pytest.mark.slow  # trains
def test_dataset_trains_on_noisy_driving_and_tests_on_clean():
    plain = build_dataset(DataConfig(trajectories=2, train_fraction=0.5, step_stride=5))
    dart = build_dataset(DataConfig(trajectories=2, train_fraction=0.5, step_stride=5, dart_noise=0.3))
    for split in ("test", "new_word"):  # the test trajectories stay clean
        assert np.array_equal(plain.splits[split].states.numpy(), dart.splits[split].states.numpy())
    assert not np.array_equal(plain.splits["train"].states[:20].numpy(), dart.splits["train"].states[:20].numpy())
    # every training label is its behaviour's expert at the recorded state
    tr = dart.splits["train"]
    for i, b in enumerate(dart.behaviors[: dart.n_train_behaviors]):
        m = (tr.behavior == i).numpy()
        np.testing.assert_array_equal(tr.actions.numpy()[m], Expert(b).act(tr.states.numpy()[m]))
