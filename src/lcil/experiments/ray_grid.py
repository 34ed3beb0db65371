"""# The grid on a Ray cluster: each training run a Ray task, the run folders kept by the driver

`lcil reproduce --executor ray [--address ADDR]` hands every run that is not done to a Ray
cluster instead of the local process pool. No shared filesystem is assumed:

- the driver's machine is the only one that holds run folders. A small actor pinned to the
  driver's node (`_FolderKeeper`) reads and writes them there, every file atomically;
- a task starts by fetching what the driver holds of its run (nothing, or a checkpoint from
  an earlier attempt), trains in a scratch folder on its own node, and after every epoch
  sends the files that changed back to the driver (the checkpoint, the metrics...) and waits
  until they are written;
- when a worker node dies, Ray retries its tasks elsewhere (`max_retries`); the retried
  task fetches the driver's copy again and resumes from its last checkpoint. The trainer
  resumes bit for bit, so the numbers equal an uninterrupted run's (and the process pool's).

Each task declares its resources: `threads` CPUs, and one GPU when the runs train on
cuda. Ray is the optional extra `ray`.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from lcil.device import torch_threads
from lcil.evaluate.probe import probe_hooks
from lcil.files import LOCK_NAME, atomic_write_bytes, is_temp_name
from lcil.train import TrainConfig, train
from lcil.train.rundir import RunDir


def _read_folder(path: Path) -> dict[str, bytes]:
    """Every file of a run directly in `path` (a run folder is flat), by name: not its
    lock, which belongs to one machine, nor the temp files of a write under way."""
    if not path.is_dir():
        return {}
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())
            if p.is_file() and p.name != LOCK_NAME and not is_temp_name(p.name)}


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _write_folder(path: Path, files: dict[str, bytes]) -> None:
    """Write `files` into `path` atomically one by one, the `done` marker last (a folder
    interrupted half-way is never taken for finished)."""
    path.mkdir(parents=True, exist_ok=True)
    for name in sorted(files, key=lambda n: n == RunDir.DONE):
        if Path(name).name != name:
            raise ValueError(f"run-folder file name {name!r} is not a plain name")
        atomic_write_bytes(path / name, files[name])


class _FolderKeeper:
    """The driver-side owner of the run folders (a Ray actor on the driver's node): it holds
    each run folder's writer lock from a task's first fetch until the run is done."""

    def __init__(self) -> None:
        self.last_node: dict[str, str] = {}
        self.locks: dict[str, object] = {}

    def fetch(self, run_dir: str) -> dict[str, bytes]:
        if run_dir not in self.locks:  # a retried task fetches again: the lock is held already
            lock = RunDir(run_dir).lock()
            lock.__enter__()
            self.locks[run_dir] = lock
        return _read_folder(Path(run_dir))

    def store(self, run_dir: str, files: dict[str, bytes], node_id: str) -> int:
        _write_folder(Path(run_dir), files)
        self.last_node[run_dir] = node_id
        if RunDir.DONE in files and run_dir in self.locks:
            self.locks.pop(run_dir).__exit__(None, None, None)
        return len(files)

    def node_of(self, run_dir: str) -> str | None:
        """The node that last sent files of `run_dir` (tests kill it)."""
        return self.last_node.get(run_dir)


def _train_task(config: dict, run_dir: str, threads: int, keeper) -> str:
    """One training run on whichever node Ray chose; returns the node's id."""
    import ray  # lazily: the optional extra, present on every node of a Ray cluster

    node_id = ray.get_runtime_context().get_node_id()
    held = ray.get(keeper.fetch.remote(run_dir))
    sent = {name: _digest(data) for name, data in held.items()}
    with tempfile.TemporaryDirectory(prefix="lcil-ray-") as tmp:
        scratch = Path(tmp) / Path(run_dir).name
        _write_folder(scratch, held)

        def send_changes(_epoch: int | None = None) -> None:
            now = _read_folder(scratch)
            changed = {n: d for n, d in now.items() if sent.get(n) != _digest(d)}
            if changed:
                ray.get(keeper.store.remote(run_dir, changed, node_id))  # written before training goes on
                sent.update({n: _digest(d) for n, d in changed.items()})

        with torch_threads(threads):
            cfg = TrainConfig.from_dict(config)
            train(cfg, scratch, on_epoch_end=[send_changes], progress=False, eval_hooks=probe_hooks(cfg))
        send_changes()  # the `done` marker and anything written after the last epoch
    return node_id


class RayMissingError(ImportError):
    """`--executor ray` without Ray installed."""


class RayExecutor:
    """Trains runs as Ray tasks (see the module docstring).

    `address`: a running cluster ("auto", "ray://host:10001", "host:6379"); None starts
    (or joins, if this process already did `ray.init`) a local one. `max_retries`: how
    often a task lost with its node is retried.
    """

    def __init__(self, address: str | None = None, max_retries: int = 3) -> None:
        try:
            import ray  # noqa: F401  lazily: the optional extra `ray`
        except ImportError:
            raise RayMissingError('--executor ray needs Ray: pip install "lcil[ray]"') from None
        self.address = address
        self.max_retries = max_retries
        self.keeper = None

    def _connect(self):
        import ray  # lazily: the optional extra `ray`

        if not ray.is_initialized():
            ray.init(address=self.address, log_to_driver=False, include_dashboard=False)
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy  # lazily: part of ray

        here = ray.get_runtime_context().get_node_id()
        keeper_cls = ray.remote(num_cpus=0)(_FolderKeeper)
        self.keeper = keeper_cls.options(scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False)).remote()
        return ray

    def train_all(self, runs: Sequence[tuple[TrainConfig, Path]], threads: int,
                  say: Callable[[str], None] = lambda s: None) -> list[str]:
        """Train every (config, run folder) on the cluster, in the order given (longest
        first is the caller's choice); returns the node id each run finished on."""
        ray = self._connect()
        gpus = 1 if any(c.device == "cuda" for c, _ in runs) else 0
        task = ray.remote(_train_task).options(num_cpus=threads, num_gpus=gpus, max_retries=self.max_retries,
                                               retry_exceptions=False)
        refs = {task.remote(c.to_dict(), os.fspath(d), threads, self.keeper): d for c, d in runs}
        nodes: dict[Any, str] = {}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            nodes[ready[0]] = ray.get(ready[0])  # raises the task's own error, if it failed
            say(f"finished {refs[ready[0]].name} on node {nodes[ready[0]][:8]} ({len(nodes)}/{len(refs)})")
        return [nodes[r] for r in refs]

    def node_of(self, run_dir: Path) -> str | None:
        """The node that last sent files of `run_dir`, None before any did."""
        import ray  # lazily: the optional extra `ray`

        return ray.get(self.keeper.node_of.remote(os.fspath(run_dir)))
