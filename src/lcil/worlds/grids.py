"""Named grids of world runs: `lcil reproduce --preset babyai` (and `lcil world-train --preset`).

A grid (`WorldGrid`) is a tuple of `WorldRun`s (a level, a learner, a demonstration count, and
the words its demonstrations leave out, if any) with the settings every run of it shares (seeds,
epochs, judged episodes); each run is one `train_in_world` folder under the grid's folder, named
`LEVEL-ALGO-dDEMOS` (`-without-WORD` after it for each held-out word), so the collector
(`lcil.report.worlds.collect_world_runs`) reads the folders as they are. A finished folder (its
`success.json` written) is skipped, so a grid stopped part way resumes where it stopped.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from lcil.worlds.protocol import WorldError


@dataclass(frozen=True)
class WorldRun:
    """One run of a grid."""

    level: str
    algo: str
    demos: int
    held_out_words: tuple[str, ...] = ()

    @property
    def folder(self) -> str:
        """Its run folder's name inside the grid's folder."""
        without = "".join(f"-without-{w}" for w in self.held_out_words)
        return f"{self.level.removeprefix('BabyAI-').removesuffix('-v0')}-{self.algo}-d{self.demos}{without}"


@dataclass(frozen=True)
class WorldGrid:
    """A named set of world runs and the settings they share."""

    name: str
    about: str
    """One line: what the grid measures."""
    runs: tuple[WorldRun, ...]
    seeds: int = 3
    epochs: int = 20
    eval_episodes: int = 512
    """Held-out episodes judged per seed (the BabyAI papers': 512)."""

    def __iter__(self) -> Iterator[WorldRun]:
        return iter(self.runs)

    def __len__(self) -> int:
        return len(self.runs)


BABYAI_LEVELS = ("BabyAI-GoToRedBallGrey-v0", "BabyAI-GoToRedBall-v0", "BabyAI-GoToLocal-v0", "BabyAI-PickupLoc-v0")
"""Four single-room levels of the BabyAI papers, from the easiest."""
BABYAI_LEARNERS = ("bc", "elcil", "lcil", "film-cil", "st-cil")
"""BC (instruction-blind) and the sentence learners that learn in any world."""
BABYAI_SWEEP = (250, 500, 1000, 2000)
"""The demonstration counts of the demonstrations-to-99 % curve (BC on GoToRedBallGrey)."""

BABYAI_HELD_OUT_WORDS = ("purple", "box")
"""The new-word test on GoToLocal: a colour, then an object type, each left out of the demonstrations apart."""

GRIDS: dict[str, WorldGrid] = {
    grid.name: grid
    for grid in (
        WorldGrid(
            "babyai",
            "four BabyAI levels × five learners at 1,000 demonstrations, and BC's demonstrations-to-99 % curve",
            (
                *(WorldRun(level, algo, 1000) for level in BABYAI_LEVELS for algo in BABYAI_LEARNERS),
                *(WorldRun(BABYAI_LEVELS[0], "bc", n) for n in BABYAI_SWEEP if n != 1000),
            ),
        ),
        WorldGrid(
            "babyai-words",
            "every learner on GoToLocal from demonstrations without one word: a colour, then an object type",
            tuple(
                WorldRun("BabyAI-GoToLocal-v0", algo, 1000, (word,))
                for word in BABYAI_HELD_OUT_WORDS
                for algo in BABYAI_LEARNERS
            ),
        ),
        WorldGrid(
            "babyai-smoke",
            "BC and EL-CIL on GoToRedBallGrey from 20 demonstrations: the grid's code path in seconds",
            (WorldRun(BABYAI_LEVELS[0], "bc", 20), WorldRun(BABYAI_LEVELS[0], "elcil", 20)),
            seeds=2,
            epochs=2,
            eval_episodes=16,
        ),
    )
}
"""The grids `lcil reproduce --preset` and `lcil world-train --preset` know."""


def get_grid(name: str) -> WorldGrid:
    """The grid `name`; `WorldError` naming the known ones otherwise."""
    if name not in GRIDS:
        raise WorldError(f"unknown world grid {name!r}; grids: {', '.join(GRIDS)}")
    return GRIDS[name]
