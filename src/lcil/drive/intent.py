"""Which behaviour a sentence asks for, and where the car starts.

`infer_behavior(policy, sentence)` picks one of the run's behaviours (those it trained on,
then its test-only ones):

1. **grammar**: the first behaviour whose grammar produces the sentence as the learner
   reads it (after its unknown-word policy);
2. else **encoder+words** (with the optional extra `encoder`): the behaviour with the
   largest sum of its training sentences' nearest cosine under the pretrained sentence
   encoder and their largest share of the words the learner reads (Jaccard);
3. else (no extra) **words**: that share of words alone.

`start_state(behavior, start, seed)` is the episode's start: by default the first start
`lcil.evaluate.closed_loop` draws for that seed (the thesis's start distribution), a lane
id (the car at that lane's entry, on its centre line; the lane must be where the
behaviour's route begins), or "x,y,θ" in px, px, radians (standing still).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lcil.evaluate.closed_loop import episode_starts, seed_data_seeds
from lcil.lang import generates, tokenize
from lcil.lang import sentences as split_sentences
from lcil.lang.encoder import SentenceEncoder, default_encoder
from lcil.lang.encoder import available as encoder_available
from lcil.world.behaviors import BEHAVIORS, Behavior, get_behavior

INTENT_METHODS = ("grammar", "encoder+words", "words", "given")


class StartError(ValueError):
    """A --start that is no lane of the map, no "x,y,θ", or a lane the route does not begin on."""


@dataclass(frozen=True)
class Intent:
    """The behaviour a sentence was read as, and how."""

    behavior: str
    """behaviour id"""
    method: str
    """one of `INTENT_METHODS`"""
    score: float
    """grammar/given: 1; encoder+words: cosine + Jaccard; words: Jaccard"""


def _pool(behavior: str, seed: int) -> list[str]:
    return list(split_sentences(behavior, "train", seed=seed))


def run_behaviors(policy: object) -> list[str]:
    """The run's behaviours that the shipped world knows (training ones first)."""
    out = [b for b in getattr(policy, "behaviors", []) if b in BEHAVIORS]
    return out or list(BEHAVIORS)


def infer_behavior(
    policy: object,
    sentence: str,
    behaviors: list[str] | None = None,
    tokens: tuple[str, ...] | None = None,
    encoder: SentenceEncoder | None = None,
) -> Intent:
    """The behaviour `sentence` most likely asks for (see the module docstring).

    `tokens`: what the learner reads of it (default: the sentence's own tokens).
    """
    cands = behaviors or run_behaviors(policy)
    toks = list(tokens) if tokens is not None else tokenize(sentence)
    for b in cands:
        if generates(b, toks):
            return Intent(b, "grammar", 1.0)
    seed = seed_data_seeds(policy)[0]  # the sentence splits the (first) seed trained on
    pools = {b: _pool(b, seed) for b in cands}
    words = set(toks)
    overlap = {
        b: max(len(words & set(tokenize(s))) / len(words | set(tokenize(s))) for s in p) for b, p in pools.items()
    }
    if encoder is None and not encoder_available():
        b = max(cands, key=overlap.__getitem__)
        return Intent(b, "words", overlap[b])
    if encoder is None:
        encoder = default_encoder()
    q = encoder.encode([sentence])[0]
    # The encoder alone confuses "left" and "right", "first" and "second" (its sentence
    # similarity is about topic); the shared words carry them. On the shipped paraphrases
    # the sum reads 30 of 36 right, the encoder alone 24, the words alone 28.
    score = {b: float(np.max(encoder.encode(p) @ q)) + overlap[b] for b, p in pools.items()}
    b = max(cands, key=score.__getitem__)
    return Intent(b, "encoder+words", score[b])


def behaviors_starting_on(lane: str, behaviors: list[str]) -> list[str]:
    """Those of `behaviors` whose route begins on `lane`."""
    return [b for b in behaviors if get_behavior(b).route[0] == lane]


def start_state(behavior: Behavior | str, start: str | None = None, seed: int = 0) -> np.ndarray:
    """(4,) float32 start ⟨x, y, θ, v⟩ of an episode of `behavior` (see the module docstring)."""
    b = get_behavior(behavior)
    if start is None:
        return episode_starts(b, 1, seed)[0]
    text = start.strip()
    path = b.path()
    if text in path.roadmap.lanes:
        if b.route[0] != text:
            raise StartError(f"{b.id} begins on lane {b.route[0]!r}, not {text!r}")
        out = np.zeros(4, np.float32)
        out[:3] = path.pose_at(np.array([0.0]), 0.0)[0]
        return out
    parts = text.split(",")
    if len(parts) == 3:
        try:
            x, y, theta = (float(p) for p in parts)
        except ValueError:
            pass
        else:
            if np.all(np.isfinite([x, y, theta])):
                return np.array([x, y, theta, 0.0], np.float32)
    raise StartError(f"--start {start!r} is neither a lane id (e.g. {b.route[0]!r}) nor 'x,y,θ' in px, px, radians")
