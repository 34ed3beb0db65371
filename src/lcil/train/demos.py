"""Demonstrations a user brings to `lcil train --demos`, instead of the generated ones.

`load_demos(source)` reads one of:

* a **Minari dataset** of `lcil/Warsaw-v0` (what `lcil export --format minari` writes): its
  id, looked up under `MINARI_DATASETS_PATH` (never downloaded), or the path of its folder.
  Each episode's behaviour is its `info["behavior"]`, its sentence the `instruction` it was
  recorded with, its T states the first T of its T + 1 observations. The env must have been
  recorded with the "pose" features (the state ⟨x, y, θ, v⟩ the networks read).
* **lcil's own demonstration files** (`lcil world --out DIR`): the folder, or one `.npz`.
  They record no instruction: their trajectories are paired with the grammar's sentence
  pools, exactly as generated demonstrations are (so such a run equals the generated one).

`Demos.sha256` hashes the content read (behaviour, instruction, states and actions of every
episode, in order): `lcil train` records it in the run's config, so a run is never resumed
on changed demonstrations, and `Demos.take(behavior, n)` gives the first `n` episodes of a
behaviour in the dataset's order. Minari is an optional extra, loaded lazily.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from lcil.world.behaviors import BEHAVIORS
from lcil.world.demonstrations import DemonstrationFileError, load_demonstrations
from lcil.world.expert import Trajectory

#: The env whose Minari datasets lcil trains on.
ENV_ID = "lcil/Warsaw-v0"


class DemosError(ValueError):
    """Demonstrations that cannot be trained on (missing, of another env, without instructions...)."""


@dataclass(frozen=True)
class Demonstration:
    """One episode brought in: its trajectory and the sentence it was recorded with (None: none recorded)."""

    trajectory: Trajectory
    instruction: str | None


@dataclass(frozen=True)
class Demos:
    """The episodes of one source, by behaviour id (each in the source's order)."""

    source: str
    kind: str
    """"minari" or "lcil" (demonstration files)."""
    by_behavior: dict[str, list[Demonstration]]
    sha256: str

    def count(self, behavior: str) -> int:
        return len(self.by_behavior.get(behavior, ()))

    def take(self, behavior: str, n: int) -> list[Demonstration]:
        """The first `n` episodes of `behavior`; `DemosError` if the source has fewer."""
        have = self.count(behavior)
        if have < n:
            held = ", ".join(f"{b} ({len(e)})" for b, e in self.by_behavior.items())
            raise DemosError(
                f"{self.source}: {have} episodes of {behavior}, the run needs {n} per behaviour "
                f"(--trajectories); it holds: {held}"
            )
        return self.by_behavior[behavior][:n]

    def check_covers(self, behaviors: Iterable[str], n: int) -> None:
        """`DemosError` unless every one of `behaviors` has at least `n` episodes."""
        for b in behaviors:
            self.take(b, n)


def load_demos(source: str | os.PathLike) -> Demos:
    """The demonstrations of `source` (see the module docstring); `DemosError` naming the problem."""
    source = os.fspath(source)
    if not source:
        raise DemosError("no demonstrations given (a Minari dataset id or path, or a folder of lcil world)")
    path = Path(source).expanduser()
    if path.is_file() and path.suffix == ".npz":
        return _from_lcil_files(source, [path])
    if path.is_dir():
        data = path / "data" if (path / "data" / "metadata.json").exists() else path
        if (data / "metadata.json").exists():
            return _from_minari(source, data)
        files = sorted(path.rglob("*.npz"))
        if files:
            return _from_lcil_files(source, files)
        raise DemosError(
            f"{source}: neither a Minari dataset folder (no data/metadata.json) nor a folder of lcil "
            "demonstration files (no .npz)"
        )
    if path.exists():
        raise DemosError(f"{source}: not a Minari dataset folder nor an lcil demonstrations file (.npz)")
    return _from_minari(source, None)


def load_checked_demos(source: str, sha256: str | None, behaviors: Iterable[str], n: int) -> Demos:
    """`load_demos(source)`, checked to hold `n` episodes of each of `behaviors` and, when
    `sha256` is given (a run's recorded hash), to be the content that hash records."""
    demos = load_demos(source)
    if sha256 is not None and sha256 != demos.sha256:
        raise DemosError(
            f"{source}: its demonstrations changed since the run started (sha256 {demos.sha256[:12]}…, "
            f"the run recorded {sha256[:12]}…); train on them into another --out folder"
        )
    demos.check_covers(behaviors, n)
    return demos


def _minari() -> ModuleType:
    try:
        import minari  # lazily: an optional extra (pip install "minari[hdf5]")
    except ImportError as e:
        raise DemosError('reading a Minari dataset needs minari: pip install "minari[hdf5]"') from e
    return minari


def _from_minari(source: str, data_path: Path | None) -> Demos:
    try:
        minari = _minari()
    except DemosError as e:
        raise DemosError(
            f"{source}: no such file or folder; as a Minari dataset id, {e}" if data_path is None else str(e)
        ) from None
    if data_path is None:
        try:
            minari.dataset.minari_dataset.parse_dataset_id(source)
        except (ValueError, TypeError):
            raise DemosError(f"{source}: no such file or folder, nor a Minari dataset id (namespace/name-vN)") from None
        if source not in minari.list_local_datasets():
            root = os.environ.get("MINARI_DATASETS_PATH", "~/.minari/datasets")
            raise DemosError(
                f"no Minari dataset {source!r} under {root} (MINARI_DATASETS_PATH); write one with "
                f"lcil export --format minari --out {source}"
            )
        data_path = Path(minari.storage.get_dataset_path(source)) / "data"
    try:
        dataset = minari.MinariDataset(str(data_path))
    except Exception as e:  # a corrupt or foreign folder
        raise DemosError(f"{source}: not a readable Minari dataset ({type(e).__name__}: {e})") from None
    env_spec = dataset.spec.env_spec
    env_id = getattr(env_spec, "id", None)
    if env_id != ENV_ID:
        raise DemosError(f"{source}: a dataset of the env {env_id!r}; lcil trains on datasets of {ENV_ID}")
    features = (getattr(env_spec, "kwargs", None) or {}).get("features", "pose")
    if features != "pose":
        raise DemosError(
            f"{source}: recorded with features={features!r}; lcil train reads the car's pose "
            "(export with --features pose)"
        )
    episodes = []
    for k, ep in enumerate(dataset.iterate_episodes()):
        episodes.append(_minari_episode(source, k, ep))
    if not episodes:
        raise DemosError(f"{source}: the dataset has no episodes")
    return _demos(source, "minari", episodes)


def _text(value: object) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _minari_episode(source: str, k: int, ep: Any) -> Demonstration:
    obs, infos = ep.observations, ep.infos
    if not isinstance(obs, dict) or "state" not in obs:
        raise DemosError(f"{source}: episode {k} has no 'state' observation")
    if "behavior" not in infos or len(infos["behavior"]) == 0:
        raise DemosError(
            f"{source}: episode {k} records no behaviour (info['behavior']; record infos: "
            "DataCollector(record_infos=True))"
        )
    behavior = _text(infos["behavior"][0])
    if behavior not in BEHAVIORS:
        raise DemosError(
            f"{source}: episode {k} is of behaviour {behavior!r}, not one of lcil's: {', '.join(BEHAVIORS)}"
        )
    instructions = [_text(s) for s in obs.get("instruction", ())]
    if not instructions or not instructions[0].strip():
        raise DemosError(
            f"{source}: episode {k} ({behavior}) has no instruction; lcil trains on each episode's "
            "instruction as its sentence"
        )
    if len(set(instructions)) > 1:
        raise DemosError(f"{source}: episode {k} ({behavior}) changes its instruction during the episode")
    actions = np.asarray(ep.actions, dtype=np.float32)
    states = np.asarray(obs["state"], dtype=np.float32)[: len(actions)]
    if actions.ndim != 2 or actions.shape[1] != 2 or len(actions) == 0 or states.shape != (len(actions), 4):
        raise DemosError(
            f"{source}: episode {k} ({behavior}) has actions of shape {actions.shape} and states of "
            f"shape {states.shape}; expected (T, 2) and (T + 1, 4)"
        )
    success = bool(np.asarray(ep.terminations)[-1]) and bool(np.asarray(infos.get("success", [True]))[-1])
    return Demonstration(Trajectory(states, actions, behavior, success), instructions[0])


def _from_lcil_files(source: str, files: list[Path]) -> Demos:
    episodes = []
    for f in files:
        try:
            trajectories = load_demonstrations(f)
        except DemonstrationFileError as e:
            raise DemosError(str(e)) from None
        for t in trajectories:
            if t.behavior not in BEHAVIORS:
                raise DemosError(f"{f}: a demonstration of behaviour {t.behavior!r}, not one of lcil's")
            episodes.append(Demonstration(t, None))
    if not episodes:
        raise DemosError(f"{source}: its demonstration files hold no demonstrations")
    return _demos(source, "lcil", episodes)


def _demos(source: str, kind: str, episodes: list[Demonstration]) -> Demos:
    h = hashlib.sha256()
    by_behavior: dict[str, list[Demonstration]] = {}
    for d in episodes:
        t = d.trajectory
        for part in (
            t.behavior.encode(),
            (d.instruction or "").encode(),
            np.ascontiguousarray(t.states).tobytes(),
            np.ascontiguousarray(t.actions).tobytes(),
        ):
            h.update(len(part).to_bytes(8, "little"))
            h.update(part)
        by_behavior.setdefault(t.behavior, []).append(d)
    return Demos(source, kind, by_behavior, h.hexdigest())


__all__ = ["ENV_ID", "Demonstration", "Demos", "DemosError", "load_checked_demos", "load_demos"]
