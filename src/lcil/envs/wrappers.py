"""Observation wrappers that turn the instruction into numbers, for numeric-only libraries.

`lcil/Warsaw-v0` observes `{"state": Box, "instruction": Text}`; Stable-Baselines3 and
most RL libraries accept no Text space. Each wrapper here keeps `state` and replaces
`instruction` by numbers (all spaces are `Box` or `Discrete`, so SB3's `check_env` passes
and `PPO("MultiInputPolicy", env)` trains):

| wrapper | replaces the instruction by |
|---|---|
| `WordVectorObservation(env, word_vectors, max_words=32, flatten=False)` | `words` (max_words, dim) \
float32 (`flatten=True`: (max_words × dim,), the 1-D shape SB3 prefers): the sentence's word vectors, \
zero-padded; `length` Discrete(max_words + 1): how many rows are words |
| `SentenceEmbeddingObservation(env, encoder)` | `embedding` (D,) float32: a trained sentence encoder's \
embedding r, e.g. `lcil.Policy.load(run_dir)` of an EL-CIL or L-CIL run (anything with \
`embed(list[str]) -> (B, D)`) |
| `BehaviorOneHotObservation(env)` | `behavior` (n,) float32: the episode's behaviour as a one-hot over \
the env's behaviours (privileged: CIL's command, not language) |

```python
import gymnasium as gym, lcil
from lcil.envs.wrappers import WordVectorObservation
from lcil.lang.word2vec import WordVectors
env = WordVectorObservation(gym.make("lcil/Warsaw-v0"), WordVectors.train("multi"))
```

The instruction is fixed for an episode, so each wrapper encodes it once per reset and
reuses the numbers at every step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lcil.lang.tokenizer import tokenize
from lcil.lang.word2vec import WordVectors

if TYPE_CHECKING:
    from lcil.world.behaviors import Behavior

#: Words of the longest sentence the shipped grammar generates (31), plus one.
DEFAULT_MAX_WORDS = 32


class InstructionTooLongError(ValueError):
    """An instruction has more words than the wrapper's `max_words`."""


class SentenceEncoder(Protocol):
    """What `SentenceEmbeddingObservation` needs: `lcil.Policy` of an EL-CIL or L-CIL run."""

    def embed(self, sentences: Sequence[str]) -> np.ndarray: ...


class BehaviorEnv(Protocol):
    """What `BehaviorOneHotObservation` reads of the unwrapped env (`lcil/Warsaw-v0`)."""

    behaviors: Mapping[str, Behavior]
    """the behaviours the env knows, by id"""
    behavior: Behavior
    """the episode's behaviour (set by `reset`)"""


def _base_spaces(env: gym.Env) -> spaces.Dict:
    space = env.observation_space
    if not isinstance(space, spaces.Dict) or "instruction" not in space.spaces or "state" not in space.spaces:
        raise TypeError(f"expected an lcil env observing {{'state', 'instruction'}}, got {space}")
    return space


class _InstructionObservation(gym.ObservationWrapper):
    """Keeps `state`, replaces `instruction` by `self._encode(text)` (cached per text)."""

    def __init__(self, env: gym.Env, extra: dict[str, spaces.Space]) -> None:
        super().__init__(env)
        base = _base_spaces(env)
        self.observation_space = spaces.Dict({"state": base["state"], **extra})
        self._text: str | None = None
        self._code: dict[str, Any] = {}

    def _encode(self, text: str) -> dict[str, Any]:
        raise NotImplementedError

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        text = observation["instruction"]
        if text != self._text:  # once per episode: the instruction is fixed during one
            self._code, self._text = self._encode(text), text
        # Copies: a caller (or a vector env's buffer) may write into what it is given.
        return {
            "state": observation["state"],
            **{k: v.copy() if isinstance(v, np.ndarray) else v for k, v in self._code.items()},
        }


class WordVectorObservation(_InstructionObservation):
    """`words` (max_words, dim) float32 zero-padded word vectors and `length` (Discrete).

    `word_vectors`: a `lcil.lang.word2vec.WordVectors` (e.g. `WordVectors.train("multi")`)
    or the path of a saved one (a run folder's `word_vectors.npz`). `unk="vector"`
    (default) maps an unknown word to `<unk>`; `unk="error"` raises `OutOfVocabularyError`.
    A sentence of more than `max_words` words raises `InstructionTooLongError`.
    `flatten=True` gives `words` as one (max_words × dim,) vector (row after row), the
    shape SB3's `check_env` recommends.
    """

    def __init__(
        self,
        env: gym.Env,
        word_vectors: WordVectors | str | Path,
        max_words: int = DEFAULT_MAX_WORDS,
        unk: str = "vector",
        flatten: bool = False,
    ) -> None:
        if not isinstance(word_vectors, WordVectors):
            word_vectors = WordVectors.load(word_vectors)
        if int(max_words) < 1:
            raise ValueError(f"max_words must be >= 1, got {max_words}")
        if unk not in ("vector", "error"):
            raise ValueError(f"unk must be 'vector' or 'error', got {unk!r}")
        self.word_vectors, self.max_words, self.unk, self.flatten = word_vectors, int(max_words), unk, bool(flatten)
        bound = float(np.abs(word_vectors.vectors).max()) if len(word_vectors) else 1.0
        shape = (self.max_words * word_vectors.dim,) if self.flatten else (self.max_words, word_vectors.dim)
        super().__init__(
            env,
            {
                "words": spaces.Box(-bound, bound, shape, np.float32),
                "length": spaces.Discrete(self.max_words + 1),
            },
        )

    def _encode(self, text: str) -> dict[str, Any]:
        tokens = tokenize(text)
        if len(tokens) > self.max_words:
            raise InstructionTooLongError(
                f"instruction has {len(tokens)} words, more than max_words={self.max_words}: {text!r}"
            )
        words = np.zeros((self.max_words, self.word_vectors.dim), np.float32)
        if tokens:
            words[: len(tokens)] = self.word_vectors.encode(tokens, unk=self.unk)
        return {"words": words.reshape(-1) if self.flatten else words, "length": np.int64(len(tokens))}


class SentenceEmbeddingObservation(_InstructionObservation):
    """`embedding` (D,) float32: `encoder.embed([instruction])[0]`.

    `encoder`: `lcil.Policy.load(run_dir)` of an EL-CIL or L-CIL run (one seed), or any
    object with `embed(list[str]) -> (1, D)`. Words the run does not know raise its
    `OutOfVocabularyError` (restrict the env's `behaviors` to the run's collection).
    """

    def __init__(self, env: gym.Env, encoder: SentenceEncoder, probe: str | None = None) -> None:
        if not callable(getattr(encoder, "embed", None)):
            raise TypeError(
                f"encoder needs an embed(sentences) method (e.g. lcil.Policy.load(run_dir)), got {encoder!r}"
            )
        self.encoder = encoder
        unwrapped = env.unwrapped
        behaviors = getattr(unwrapped, "behaviors", None)
        # The embedding's size, from one sentence the env can give.
        probe = probe or (next(iter(behaviors.values())).description if behaviors else "go straight")
        dim = self._embed(probe).shape[0]
        super().__init__(env, {"embedding": spaces.Box(-np.inf, np.inf, (dim,), np.float32)})

    def _embed(self, text: str) -> np.ndarray:
        r = np.asarray(self.encoder.embed([text]), dtype=np.float32)
        if r.ndim != 2 or r.shape[0] != 1:
            raise ValueError(
                f"encoder.embed([sentence]) must return shape (1, D), got {r.shape} "
                "(load one seed: lcil.Policy.load(run_dir, seed=0))"
            )
        return r[0]

    def _encode(self, text: str) -> dict[str, Any]:
        return {"embedding": self._embed(text)}


class BehaviorOneHotObservation(_InstructionObservation):
    """`behavior` (n,) float32: the episode's behaviour, one-hot over the env's behaviours
    (`env.unwrapped.behaviors`, in order). A behaviour outside them is all zeros."""

    def __init__(self, env: gym.Env) -> None:
        self.behavior_ids = list(cast(BehaviorEnv, env.unwrapped).behaviors)
        super().__init__(env, {"behavior": spaces.Box(0.0, 1.0, (len(self.behavior_ids),), np.float32)})

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        hot = np.zeros(len(self.behavior_ids), np.float32)
        bid = cast(BehaviorEnv, self.env.unwrapped).behavior.id
        if bid in self.behavior_ids:
            hot[self.behavior_ids.index(bid)] = 1.0
        return {"state": observation["state"], "behavior": hot}


__all__ = [
    "DEFAULT_MAX_WORDS",
    "BehaviorOneHotObservation",
    "InstructionTooLongError",
    "SentenceEmbeddingObservation",
    "SentenceEncoder",
    "WordVectorObservation",
]
