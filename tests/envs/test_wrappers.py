"""`lcil.envs.wrappers`: the instruction as numbers, for numeric-only libraries —
Stable-Baselines3's `check_env` on each wrapper, a short PPO run, and what each encodes."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest

import lcil
from lcil.envs.wrappers import (
    DEFAULT_MAX_WORDS,
    BehaviorOneHotObservation,
    InstructionTooLongError,
    SentenceEmbeddingObservation,
    WordVectorObservation,
)
from lcil.lang.grammar import load_grammar
from lcil.lang.tokenizer import tokenize
from lcil.lang.word2vec import WordVectors
from lcil.world.behaviors import BEHAVIORS, collection_behaviors

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")
MULTI = collection_behaviors("multi")


@pytest.fixture(scope="module")
def lcil_run(tmp_path_factory):
    """A smoke-preset L-CIL run on the multi collection: a trained sentence encoder."""
    from typer.testing import CliRunner

    from lcil.cli import app

    out = tmp_path_factory.mktemp("lcil-run")
    args = [
        "train",
        "--algo",
        "lcil",
        "--experiment",
        "multi-confusion",
        "--preset",
        "smoke",
        "--seeds",
        "1",
        "--out",
        str(out),
        "--device",
        "cpu",
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def word_vectors(lcil_run):
    return WordVectors.load(lcil_run / "word_vectors.npz")


def _wrapped(kind, lcil_run=None, word_vectors=None):
    if kind == "words":
        return WordVectorObservation(gymnasium.make("lcil/Warsaw-v0", behaviors=MULTI), word_vectors, flatten=True)
    if kind == "words-2d":
        return WordVectorObservation(gymnasium.make("lcil/Warsaw-v0", behaviors=MULTI), word_vectors)
    if kind == "embedding":
        return SentenceEmbeddingObservation(
            gymnasium.make("lcil/Warsaw-v0", behaviors=MULTI), lcil.Policy.load(lcil_run)
        )
    return BehaviorOneHotObservation(gymnasium.make("lcil/Warsaw-v0"))


@pytest.mark.parametrize("kind", ["words", "words-2d", "embedding", "one-hot"])
def test_sb3_check_env_passes(kind, lcil_run, word_vectors):
    env = _wrapped(kind, lcil_run, word_vectors)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env)
    messages = [str(w.message) for w in caught]
    if kind == "words-2d":  # SB3 recommends a 1-D vector: what flatten=True gives
        assert all("unconventional shape" in m for m in messages), messages
    else:
        assert messages == []
    obs, _ = env.reset(seed=0)
    assert "instruction" not in obs and env.observation_space.contains(obs)


@pytest.mark.parametrize("kind", ["words", "embedding", "one-hot"])
def test_a_short_ppo_run_completes(kind, lcil_run, word_vectors, tmp_path, monkeypatch):
    # SB3's logger otherwise leaves an empty SB3-<date> folder in the system's temp dir per run.
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))
    env = _wrapped(kind, lcil_run, word_vectors)
    model = PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2,) and env.action_space.contains(action)


def test_word_vectors_are_the_sentences_words_padded(word_vectors):
    env = WordVectorObservation(gymnasium.make("lcil/Warsaw-v0", behaviors=MULTI), word_vectors)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        text = env.unwrapped.instruction
        n = len(tokenize(text))
        assert obs["length"] == n
        np.testing.assert_array_equal(obs["words"][:n], word_vectors.encode(text))
        assert not obs["words"][n:].any()
        step_obs, *_ = env.step(np.zeros(2, np.float32))
        np.testing.assert_array_equal(step_obs["words"], obs["words"])  # fixed during the episode
    flat = WordVectorObservation(gymnasium.make("lcil/Warsaw-v0", behaviors=MULTI), word_vectors, flatten=True)
    np.testing.assert_array_equal(flat.reset(seed=4)[0]["words"], obs["words"].reshape(-1))
    with pytest.raises(InstructionTooLongError, match="max_words=3"):
        WordVectorObservation(gymnasium.make("lcil/Warsaw-v0"), word_vectors, max_words=3).reset(seed=0)


def test_every_grammar_sentence_fits_the_default_max_words():
    g = load_grammar()
    longest = max(int(g.language(b).lengths.max()) for b in BEHAVIORS)
    assert longest <= DEFAULT_MAX_WORDS


def test_sentence_embedding_is_the_encoders(lcil_run):
    policy = lcil.Policy.load(lcil_run)
    env = SentenceEmbeddingObservation(gymnasium.make("lcil/Warsaw-v0", behaviors=MULTI), policy)
    obs, _ = env.reset(seed=2)
    want = policy.embed([env.unwrapped.instruction])[0]
    np.testing.assert_array_equal(obs["embedding"], want)
    other, _ = env.reset(seed=3, options={"instruction": "Turn right at Krucza street and go straight"})
    assert not np.array_equal(other["embedding"], obs["embedding"])
    with pytest.raises(TypeError, match="embed"):
        SentenceEmbeddingObservation(gymnasium.make("lcil/Warsaw-v0"), object())


def test_behavior_one_hot_marks_the_episodes_behaviour():
    env = BehaviorOneHotObservation(gymnasium.make("lcil/Warsaw-v0"))
    ids = list(BEHAVIORS)
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        assert obs["behavior"].sum() == 1 and ids[int(obs["behavior"].argmax())] == info["behavior"]
