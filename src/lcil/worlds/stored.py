"""A world run's demonstrations, kept in its run folder (`demonstrations.npz`), as a Warsaw run keeps its data.

`demonstrations(world, task, count, seed, folder)` draws them from the world's expert the first
time and writes them beside the run's other files (atomically); a run that resumes, or is judged
again, reads them back instead of driving the expert again. What they were drawn for (world,
its source, task, count, seed, held-out words) is written with them and checked on reading: a
file drawn for another run, or one that does not read, is refused with its name.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lcil.files import atomic_path
from lcil.worlds.protocol import Episodes, World, WorldError

FILE = "demonstrations.npz"


def drawn_for(world: World, task: str, count: int, seed: int) -> dict[str, Any]:
    """What a run's demonstrations are: the world and its source, the task, the count and the seed."""
    return {
        "world": world.name,
        "source": world.source,
        "task": task,
        "count": int(count),
        "seed": int(seed),
        "held_out_words": list(getattr(world, "held_out_words", ())),
    }


def save(path: Path, episodes: Episodes, about: dict[str, Any]) -> None:
    """Write `episodes` (and `about`) to `path` atomically, compressed."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(
            f,
            observations=episodes.observations,
            actions=episodes.actions,
            bounds=episodes.bounds,
            instructions=np.asarray(episodes.instructions, dtype=np.str_),
            about=np.asarray(json.dumps(about, sort_keys=True)),
        )


def load(path: Path, about: dict[str, Any]) -> Episodes:
    """The episodes of `path`; `WorldError` naming it unless they read and were drawn for `about`."""
    try:
        with np.load(path, allow_pickle=False) as z:
            found = json.loads(str(z["about"]))
            episodes = Episodes(z["observations"], z["actions"], tuple(str(s) for s in z["instructions"]), z["bounds"])
    except (OSError, ValueError, KeyError) as e:
        raise WorldError(f"{path}: not a readable demonstrations file ({e}); delete it to draw them again") from None
    if found != about:
        raise WorldError(f"{path} holds demonstrations drawn for {found}, not for this run ({about})")
    return episodes


def demonstrations(world: World, task: str, count: int, seed: int, folder: Path | None = None) -> Episodes:
    """The world's `count` demonstrations of `task` drawn with `seed`: from `folder`'s file where it
    has one, else from the expert (then written there)."""
    about = drawn_for(world, task, count, seed)
    path = None if folder is None else Path(folder) / FILE
    if path is not None and path.exists():
        return load(path, about)
    episodes = world.demonstrations(task, count, seed)
    if path is not None:
        save(path, episodes, about)
    return episodes
