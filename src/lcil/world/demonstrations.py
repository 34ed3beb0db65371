"""Demonstration files and the `lcil world` job (thesis §7.2.1).

* `save_demonstrations(path, trajectories)` / `load_demonstrations(path)`: a list of
  `lcil.world.expert.Trajectory` as one compressed .npz, written atomically.
* `write_world(out_dir, n, seed)`: what `lcil world` writes: n demonstrations of every
  behaviour (`lcil.world.expert.demonstrate`), one file per behaviour at
  `demonstration_file(out_dir, id)`, and `map.png` (`lcil.viz.map.plot_routes`).
"""

from __future__ import annotations

import os
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lcil.files import atomic_path
from lcil.progress import Progress
from lcil.viz.map import plot_routes
from lcil.world.behaviors import BEHAVIORS
from lcil.world.expert import Trajectory, demonstrate


def save_demonstrations(path: str | os.PathLike, trajectories: Sequence[Trajectory], **meta: object) -> Path:
    """Write trajectories to one compressed .npz, atomically (temp file + os.replace).

    Arrays: `states` (ΣT, 4) and `actions` (ΣT, 2) float32 concatenated, `offsets`
    (n + 1,) int64 (trajectory i is rows offsets[i]:offsets[i+1]), `behavior` (n,) str,
    `success` (n,) bool, plus any scalar `meta` (e.g. seed).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lengths = [len(t) for t in trajectories]
    arrays = {
        "states": np.concatenate([t.states for t in trajectories]) if trajectories else np.zeros((0, 4), np.float32),
        "actions": np.concatenate([t.actions for t in trajectories]) if trajectories else np.zeros((0, 2), np.float32),
        "offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        "behavior": np.array([t.behavior for t in trajectories], dtype=str),
        "success": np.array([t.success for t in trajectories], dtype=bool),
    }
    for k, v in meta.items():
        arrays[f"meta_{k}"] = np.asarray(v)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        # numpy's stub reads a dict unpacked into **kwds as possibly its `allow_pickle` (a bool)
        np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
    return path


class DemonstrationFileError(ValueError):
    """A demonstrations file that cannot be read (the message names the file)."""


def load_demonstrations(path: str | os.PathLike) -> list[Trajectory]:
    """Read a file written by `save_demonstrations`; `DemonstrationFileError` if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            states, actions, off = z["states"], z["actions"], z["offsets"]
            beh, ok = z["behavior"], z["success"]
            return [
                Trajectory(
                    states[off[i] : off[i + 1]].copy(), actions[off[i] : off[i + 1]].copy(), str(beh[i]), bool(ok[i])
                )
                for i in range(len(beh))
            ]
    except (OSError, ValueError, KeyError, IndexError, zipfile.BadZipFile, EOFError) as e:
        raise DemonstrationFileError(f"{path}: not a readable demonstrations file ({type(e).__name__}: {e})") from None


def demonstration_file(out_dir: str | os.PathLike, behavior_id: str) -> Path:
    """Where `write_world` puts a behaviour's file: `<out>/<collection>/<name>.npz`."""
    return Path(out_dir) / f"{behavior_id}.npz"


def write_world(
    out_dir: str | os.PathLike,
    n: int = 100,
    seed: int = 0,
    plot: bool = True,
    per_behavior_plot: int = 5,
    log: Callable[[str], None] | None = None,
) -> dict:
    """The thesis's demonstration set (every behaviour × n) as .npz files, plus `map.png`.

    Returns a summary: per behaviour id, the file, the number of trajectories and their
    mean / min / max length (steps); `seconds` the generation time; `map` the figure.
    `log` (e.g. print) gets one line per behaviour (a progress bar instead on a terminal:
    `lcil.progress.Progress`) and one per written figure; None: silent.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"behaviors": {}}
    shown: dict[str, list[Trajectory]] = {}
    generated: dict[str, list[Trajectory]] = {}
    seconds = 0.0
    with Progress(len(BEHAVIORS), "demonstrations", unit="behaviour", log=log) as progress:
        for bid in BEHAVIORS:
            t0 = time.perf_counter()
            trajs = generated[bid] = demonstrate(bid, n, seed)
            seconds += time.perf_counter() - t0
            f = save_demonstrations(demonstration_file(out, bid), trajs, seed=seed)
            lengths = np.array([len(t) for t in trajs])
            r = summary["behaviors"][bid] = {
                "file": str(f),
                "n": len(trajs),
                "mean_length": float(lengths.mean()) if len(trajs) else 0.0,
                "min_length": int(lengths.min()) if len(trajs) else 0,
                "max_length": int(lengths.max()) if len(trajs) else 0,
            }
            shown[bid] = trajs[:per_behavior_plot]
            progress.step(
                f"{bid:32s} {r['n']:4d} trajectories, length mean {r['mean_length']:6.1f} "
                f"[{r['min_length']}, {r['max_length']}] steps -> {f}"
            )
    summary["seconds"] = seconds
    if log is not None:
        log(f"generated {sum(len(t) for t in generated.values())} trajectories in {summary['seconds']:.2f} s")
    if plot:
        summary["map"] = str(plot_routes(shown, out / "map.png"))
        if log is not None:
            log(f"map: {summary['map']}")
    return summary
