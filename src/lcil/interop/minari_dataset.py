"""The expert's demonstrations as a Minari dataset (`lcil export --format minari`).

`export_minari(dataset_id, behaviors=None, n=10, seed=0)` takes `n` demonstrations of
each chosen behaviour (default: every behaviour of `behaviors.toml`) from `lcil.world.expert.demonstrate(b, n, seed)`
— the same starts and actions as `lcil world --n n --seed seed` — and replays each
through `lcil/Warsaw-v0` under Minari's `DataCollector(record_infos=True)`, from the
demonstration's first state (`lcil.interop.replay`). So each episode holds
T + 1 observations (`state` and the `instruction`, a sentence of the behaviour's
grammar drawn by the episode's seed), the T expert actions, the env's rewards,
terminations (the last step: success) and `info` at every step; the dataset's
`recover_environment()` is `lcil/Warsaw-v0` with the same features.

Minari writes under `MINARI_DATASETS_PATH` (default `~/.minari/datasets`). Minari is an
optional extra (`pip install "minari[hdf5]"`), loaded lazily.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from lcil.interop.replay import replay
from lcil.world.behaviors import BEHAVIORS, get_behavior
from lcil.world.expert import Trajectory, demonstrate

if TYPE_CHECKING:  # Minari ships no type information: these read as Any
    from minari import MinariDataset
    from minari.data_collector import EpisodeBuffer

#: The dataset id `lcil export --format minari` writes when `--out` is not given.
DEFAULT_DATASET_ID = "lcil/warsaw-expert-v0"
ENV_ID = "lcil/Warsaw-v0"


class ExportError(ValueError):
    """The export cannot be written (the dataset exists, Minari is missing, a bad argument)."""


def load_minari() -> ModuleType:
    try:
        import minari  # lazily: an optional extra (pip install "minari[hdf5]")
    except ImportError as e:
        raise ExportError('the Minari export needs minari: pip install "minari[hdf5]"') from e
    return minari


def episode_seed(seed: int, k: int) -> int:
    """The reset seed of the k-th exported episode (it draws the episode's instruction)."""
    return int(seed) * 1_000_000 + int(k)


def export_minari(
    dataset_id: str = DEFAULT_DATASET_ID,
    behaviors: Sequence[str] | None = None,
    n: int = 10,
    seed: int = 0,
    features: str = "pose",
    overwrite: bool = False,
    log: Callable[[str], None] | None = None,
) -> MinariDataset:
    """Write the expert's demonstrations as the Minari dataset `dataset_id`; return it.

    `behaviors`: ids (default: every behaviour); `n` demonstrations of each; `features` the env's
    ("pose" or "beams"). An existing dataset of that id raises `ExportError` unless
    `overwrite`; then the new one replaces it once written whole (interrupted before, the old
    one is left as it was).
    """
    minari = load_minari()
    check_dataset_id(minari, dataset_id, overwrite)
    ids = list(BEHAVIORS) if behaviors is None else [get_behavior(b).id for b in behaviors]
    if not ids:
        raise ExportError("no behaviours to export")
    if int(n) < 1:
        raise ExportError(f"n must be >= 1, got {n}")
    if not isinstance(features, str):
        raise ExportError("features must be a name ('pose', 'beams' or 'ego'): the dataset records the env's arguments")
    env = gym.make(ENV_ID, features=features)
    try:

        def buffers() -> list[EpisodeBuffer]:
            made: list[EpisodeBuffer] = []
            for bid in ids:
                for traj in demonstrate(bid, int(n), int(seed)):
                    k = len(made)
                    made.append(_episode_buffer(minari, env, bid, traj, episode_seed(seed, k), k))
                if log is not None:
                    log(f"{bid:32s} {n:4d} episodes")
            return made

        return write_dataset(
            dataset_id,
            buffers,
            env=env,
            eval_env=env,
            algorithm_name="lcil expert (lcil.world.expert.demonstrate)",
            description=(
                f"{n} expert demonstrations of each of {len(ids)} behaviours of lcil/Warsaw-v0 (seed {seed}, "
                f"features {features!r}), each with a grammar sentence as its instruction."
            ),
        )
    finally:
        env.close()


def check_dataset_id(minari: ModuleType, dataset_id: str, overwrite: bool) -> None:
    """`ExportError` unless `dataset_id` is a Minari id that is free (or may be `overwrite`n)."""
    try:
        minari.dataset.minari_dataset.parse_dataset_id(dataset_id)
    except (ValueError, TypeError) as e:
        raise ExportError(f"not a Minari dataset id: {dataset_id!r} ({e})") from None
    final = minari.storage.get_dataset_path(dataset_id)
    if (final.exists() or dataset_id in minari.list_local_datasets()) and not overwrite:
        raise ExportError(
            f"Minari dataset {dataset_id!r} exists; delete it (minari delete {dataset_id}) "
            "or overwrite it (--overwrite)"
        )


def write_dataset(dataset_id: str, buffers: Callable[[], list[EpisodeBuffer]], **create: object) -> MinariDataset:
    """The episodes `buffers()` makes written as the Minari dataset `dataset_id` (checked by
    `check_dataset_id` first), `create` passed to `minari.create_dataset_from_buffers`; the dataset.

    The new dataset is written beside the old one (a hidden folder of Minari's root, which
    Minari's listing skips) and swapped in at the end: interrupted, the old one is whole."""
    minari = load_minari()
    final = minari.storage.get_dataset_path(dataset_id)
    staging = Path(tempfile.mkdtemp(prefix=".lcil-export-", dir=minari.storage.get_dataset_path()))
    try:
        made = buffers()
        with _datasets_root(staging), warnings.catch_warnings():
            # Minari's advice to give a code link and an e-mail: lcil has neither
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email)` is set to None")
            minari.create_dataset_from_buffers(dataset_id=dataset_id, buffer=made, author="lcil", **create)
        namespace = minari.dataset.minari_dataset.parse_dataset_id(dataset_id)[0]
        if namespace is not None and namespace not in minari.namespace.list_local_namespaces():
            minari.namespace.create_namespace(namespace)
        _swap_in(staging / dataset_id, final, staging / "replaced")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return minari.load_dataset(dataset_id)


@contextlib.contextmanager
def _datasets_root(path: Path) -> Iterator[None]:
    """Minari's datasets folder (`MINARI_DATASETS_PATH`) is `path` meanwhile."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def _swap_in(new: Path, final: Path, aside: Path) -> None:
    """Move the folder `new` to `final`; an old `final` goes to `aside` first (same disk), and
    comes back if the move is interrupted."""
    if final.exists():
        os.rename(final, aside)
    try:
        os.rename(new, final)
    except BaseException:
        if aside.exists() and not final.exists():
            os.rename(aside, final)
        raise


def _episode_buffer(
    minari: ModuleType, env: gym.Env, bid: str, traj: Trajectory, seed: int, episode_id: int
) -> EpisodeBuffer:
    """One demonstration replayed through the env, as Minari's EpisodeBuffer."""
    ep = replay(env, bid, traj, seed)
    return minari.data_collector.EpisodeBuffer(
        id=episode_id,
        seed=ep.seed,
        options=ep.options,
        observations={
            "state": np.stack([o["state"] for o in ep.observations]).astype(np.float32),
            "instruction": [o["instruction"] for o in ep.observations],
        },
        actions=ep.actions,
        rewards=ep.rewards,
        terminations=ep.terminations,
        truncations=ep.truncations,
        infos={k: [i[k] for i in ep.infos] for k in ep.infos[0]},
    )


__all__ = ["DEFAULT_DATASET_ID", "ExportError", "check_dataset_id", "episode_seed", "export_minari", "write_dataset"]
