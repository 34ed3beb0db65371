"""Worlds: where lcil's learners learn — Warsaw (the thesis's) and BabyAI (the field's benchmark).

| module | what |
|---|---|
| `protocol` | `World`: demonstrations (`Episodes`), observation and action spaces, language, encoding, expert, judge |
| `warsaw` | `WarsawWorld`: the thesis's car, expert and verifier behind the protocol, unchanged |
| `babyai` | `BabyAIWorld`: a BabyAI level, its bot and its own success (the `babyai` extra) |
| `samples` | a world's episodes as training samples, its instructions as a sentence table |
| `acting` | a trained learner's seed as a policy of the world |
| `stored` | a run's demonstrations kept in its run folder, checked when read back |
| `learn` | `train_in_world`: train a learner in a world, judge it, write the run folder |
| `grids` | named grids of world runs and their settings (`lcil reproduce --preset babyai`) |

Warsaw's runs keep their own path (`lcil.train`, `lcil.experiments.reproduce`); this package is
the second one, over the same learners and the same training loop: `lcil train --world babyai`
and `lcil reproduce --preset babyai` reach it.
"""

from __future__ import annotations

from lcil.worlds.babyai import BabyAIWorld, WorldUnavailableError
from lcil.worlds.learn import WorldRunConfig, judge_model, train_in_world, train_model
from lcil.worlds.protocol import (
    ActionSpace,
    Episodes,
    Language,
    ObservationEncoding,
    ObservationSpace,
    World,
    WorldError,
    WorldPolicy,
)
from lcil.worlds.warsaw import WarsawWorld

WORLDS = ("warsaw", "babyai")
"""The worlds `get_world` makes."""


def get_world(
    name: str,
    level: str = "BabyAI-GoToRedBallGrey-v0",
    collection: str = "multi",
    held_out_words: tuple[str, ...] = (),
) -> World:
    """The world `name`: BabyAI's `level` (its missions' `held_out_words` never demonstrated), or
    Warsaw's language `collection`. `WorldError` for an unknown name, `WorldUnavailableError`
    (naming the extra) where its extra is not installed."""
    if name == "babyai":
        return BabyAIWorld(level, held_out_words)
    if held_out_words:
        raise WorldError(f"held-out words are BabyAI's only: {name} holds its own out in its test sentences")
    if name == "warsaw":
        return WarsawWorld(collection)
    raise WorldError(f"unknown world {name!r}; worlds: {', '.join(WORLDS)}")


__all__ = [
    "WORLDS",
    "ActionSpace",
    "BabyAIWorld",
    "Episodes",
    "Language",
    "ObservationEncoding",
    "ObservationSpace",
    "WarsawWorld",
    "World",
    "WorldError",
    "WorldPolicy",
    "WorldRunConfig",
    "WorldUnavailableError",
    "get_world",
    "judge_model",
    "train_in_world",
    "train_model",
]
