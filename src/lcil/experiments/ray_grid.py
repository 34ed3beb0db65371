"""# The grid on a Ray cluster: training runs, DAgger rounds and evaluations as Ray tasks

`lcil reproduce --executor ray [--address ADDR]` hands every run that is not done, then
every run's DAgger rounds and every closed-loop evaluation, to a Ray cluster instead of
the local process pool (t-SNE and rollouts stay in the pool). No shared filesystem is
assumed:

- the driver's machine is the only one that holds run folders. A small actor pinned to the
  driver's node (`_FolderKeeper`) reads and writes them there, every file atomically;
- a task starts by fetching what the driver holds of its run (nothing, or a checkpoint from
  an earlier attempt; for DAgger the finished run with the rounds trained so far), trains
  in a scratch folder on its own node, and after every epoch sends the files that changed
  back to the driver (the checkpoint, the metrics...) and waits until they are written;
- an evaluation fetches the run folder, drives it in a scratch copy, and its result (the
  episodes) travels back to the driver, which writes `closed_loop.json`;
- when a worker node dies, Ray retries its tasks elsewhere (`max_retries`); the retried
  task fetches the driver's copy again and resumes from its last checkpoint. The trainer
  resumes bit for bit, so the numbers equal an uninterrupted run's (and the process pool's).

Each task declares its resources: `threads` CPUs, and one GPU when the runs train on
cuda (evaluations drive on the CPU). Tasks are submitted costliest first. Ray is the
optional extra `ray`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import signal
import tempfile
import threading
from collections.abc import Callable, Sequence
from pathlib import Path, PurePosixPath
from typing import Any

from lcil.dagger import DaggerConfig, dagger
from lcil.device import torch_threads
from lcil.evaluate.probe import probe_hooks
from lcil.evaluate.suite import RunEval, RunRef, evaluate_run
from lcil.files import LOCK_NAME, FolderLock, atomic_write_bytes, is_temp_name
from lcil.processes import Reaper, children
from lcil.train import TrainConfig, train
from lcil.train.rundir import RunDir


def _read_folder(path: Path, tree: bool = False) -> dict[str, bytes]:
    """Every file of a run directly in `path` (a run folder is flat), by name; `tree`: every
    file below it too (a run with its DAgger rounds), by relative path. Never a lock, which
    belongs to one machine, nor the temp files of a write under way."""
    if not path.is_dir():
        return {}
    found = sorted(path.rglob("*") if tree else path.iterdir())
    return {
        p.relative_to(path).as_posix(): p.read_bytes()
        for p in found
        if p.is_file() and p.name != LOCK_NAME and not is_temp_name(p.name)
    }


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _write_folder(path: Path, files: dict[str, bytes]) -> None:
    """Write `files` (relative paths inside `path`) atomically one by one, every `done`
    marker last (a folder interrupted half-way is never taken for finished)."""
    for name in files:
        parts = PurePosixPath(name).parts
        if not parts or PurePosixPath(name).is_absolute() or any(p in ("..", ".") for p in parts):
            raise ValueError(f"run-folder file name {name!r} is not a plain name or a path inside the folder")
    path.mkdir(parents=True, exist_ok=True)
    for name in sorted(files, key=lambda n: PurePosixPath(n).name == RunDir.DONE):
        target = path.joinpath(*PurePosixPath(name).parts)
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(target, files[name])


class _FolderKeeper:
    """The driver-side owner of the run folders (a Ray actor on the driver's node): it holds
    each run folder's writer lock from a task's first fetch until the run is done (training:
    its `done` marker arrives; DAgger: the driver releases it)."""

    def __init__(self) -> None:
        self.last_node: dict[str, str] = {}
        self.locks: dict[str, FolderLock] = {}

    def fetch(self, run_dir: str, tree: bool = False, lock: bool = True) -> dict[str, bytes]:
        if lock and run_dir not in self.locks:  # a retried task fetches again: the lock is held already
            held = RunDir(run_dir).lock()
            held.__enter__()
            self.locks[run_dir] = held
        return _read_folder(Path(run_dir), tree)

    def store(self, run_dir: str, files: dict[str, bytes], node_id: str) -> int:
        _write_folder(Path(run_dir), files)
        self.last_node[run_dir] = node_id
        if RunDir.DONE in files:
            self.release(run_dir)
        return len(files)

    def release(self, run_dir: str) -> None:
        if run_dir in self.locks:
            self.locks.pop(run_dir).__exit__(None, None, None)

    def node_of(self, run_dir: str) -> str | None:
        """The node that last sent files of `run_dir` (tests kill it)."""
        return self.last_node.get(run_dir)


class _Mirror:
    """A task's scratch copy of a driver-held run folder: `sync()` sends the files that
    changed since the fetch (or the last sync) and waits until the driver wrote them."""

    def __init__(
        self, ray: Any, keeper: Any, run_dir: str, scratch: Path, tree: bool = False, lock: bool = True
    ) -> None:
        self.ray, self.keeper, self.run_dir, self.scratch, self.tree = ray, keeper, run_dir, scratch, tree
        self.node_id = ray.get_runtime_context().get_node_id()
        held = ray.get(keeper.fetch.remote(run_dir, tree, lock))
        _write_folder(scratch, held)
        self.sent = {name: _digest(data) for name, data in held.items()}

    def sync(self, _epoch: int | None = None) -> None:
        now = _read_folder(self.scratch, self.tree)
        changed = {n: d for n, d in now.items() if self.sent.get(n) != _digest(d)}
        if changed:
            self.ray.get(self.keeper.store.remote(self.run_dir, changed, self.node_id))  # written before going on
            self.sent.update({n: _digest(d) for n, d in changed.items()})


def _train_task(config: dict[str, Any], run_dir: str, threads: int, keeper: Any) -> str:
    """One training run on whichever node Ray chose; returns the node's id."""
    import ray  # lazily: the optional extra, present on every node of a Ray cluster

    with tempfile.TemporaryDirectory(prefix="lcil-ray-") as tmp:
        mirror = _Mirror(ray, keeper, run_dir, Path(tmp) / Path(run_dir).name)
        with torch_threads(threads):
            cfg = TrainConfig.from_dict(config)
            train(cfg, mirror.scratch, on_epoch_end=[mirror.sync], progress=False, eval_hooks=probe_hooks(cfg))
        mirror.sync()  # the `done` marker and anything written after the last epoch
    return mirror.node_id


def _dagger_task(config: dict[str, Any], run_dir: str, dagger_config: dict[str, Any], threads: int, keeper: Any) -> str:
    """A finished run's DAgger rounds (resuming what the driver holds of them); returns the
    last round's folder relative to the run's."""
    import ray  # lazily: the optional extra, present on every node of a Ray cluster

    with tempfile.TemporaryDirectory(prefix="lcil-ray-") as tmp:
        mirror = _Mirror(ray, keeper, run_dir, Path(tmp) / Path(run_dir).name, tree=True)
        with torch_threads(threads):
            last = dagger(
                TrainConfig.from_dict(config),
                mirror.scratch,
                dagger_config=DaggerConfig(**dagger_config),
                progress=False,
                on_epoch_end=[mirror.sync],
            )
        mirror.sync()  # the last round's `done` and the DAgger summary
        return Path(last).relative_to(mirror.scratch).as_posix()


def _evaluate_task(
    ref: RunRef, n_episodes: int, seed: int, max_steps: int | None, threads: int, keeper: Any
) -> RunEval:
    """The closed-loop evaluation of one run (a scratch copy of its folder); the result names
    the driver's folder."""
    import ray  # lazily: the optional extra, present on every node of a Ray cluster

    with torch_threads(threads):
        if ref.dir is None:  # the expert's row
            return evaluate_run(ref, n_episodes, seed, max_steps=max_steps)
        with tempfile.TemporaryDirectory(prefix="lcil-ray-") as tmp:
            mirror = _Mirror(ray, keeper, os.fspath(ref.dir), Path(tmp) / ref.dir.name, lock=False)
            ev = evaluate_run(dataclasses.replace(ref, dir=mirror.scratch), n_episodes, seed, max_steps=max_steps)
    ev.ref = ref
    return ev


class RayMissingError(ImportError):
    """`--executor ray` without Ray installed."""


class RayExecutor:
    """Trains runs as Ray tasks (see the module docstring).

    `address`: a running cluster ("auto" for the one `ray start` made here, "ray://host:10001",
    "host:6379"); None starts a local one of its own (or joins, if this process already did
    `ray.init`), never a cluster that something else left running on this machine. `max_retries`: how
    often a task lost with its node is retried.

    Use it as a context manager (or call `close`): on leaving, on an error or an interrupt
    too, the cluster it started is shut down. A local cluster it started also dies with
    this process however it dies (`lcil.processes.Reaper`).
    """

    def __init__(self, address: str | None = None, max_retries: int = 3) -> None:
        try:
            import ray  # noqa: F401  lazily: the optional extra `ray`
        except ImportError:
            raise RayMissingError('--executor ray needs Ray: pip install "lcil[ray]"') from None
        self.address = address
        self.max_retries = max_retries
        self.keeper: Any = None
        """the `_FolderKeeper` actor, once connected"""
        self.reaper: Reaper | None = None
        """the watchdog of the local cluster this executor started (None: it started none)"""
        self.started = False
        """whether this executor started the cluster it runs on (and so shuts it down)"""

    def _connect(self) -> Any:
        import ray  # lazily: the optional extra `ray`

        if not ray.is_initialized():
            before = set(children(os.getpid()))
            terminate = signal.getsignal(signal.SIGTERM)
            ray.init(address=self.address or "local", log_to_driver=False, include_dashboard=False)
            self.started = True
            if self.address is None:
                if terminate is not None and threading.current_thread() is threading.main_thread():
                    # Ray's SIGTERM handler tears its node down and exits through an abort; SIGTERM
                    # ends lcil as without Ray, and the reaper below kills what the cluster leaves.
                    signal.signal(signal.SIGTERM, terminate)
                # Ray fate-shares the processes it starts here with this one, but not the agents
                # its raylet starts: killed (SIGKILL) or exiting without `close`, this process
                # would leave them running, adopted by init.
                self.reaper = Reaper.start(set(children(os.getpid())) - before)
        if self.keeper is None:
            from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy  # lazily: part of ray

            here = ray.get_runtime_context().get_node_id()
            keeper_cls = ray.remote(num_cpus=0)(_FolderKeeper)
            self.keeper = keeper_cls.options(
                scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False)
            ).remote()
        return ray

    def close(self) -> None:
        """Shut down the cluster this executor started (a cluster it joined is left running);
        what the local one leaves is killed."""
        if self.started:
            import ray  # lazily: the optional extra `ray`

            ray.shutdown()
            self.started, self.keeper = False, None
        if self.reaper is not None:
            self.reaper.reap()
            self.reaper = None

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(
        self,
        ray: Any,
        task: Any,
        calls: Sequence[tuple[Any, ...]],
        cost: Sequence[float] | None,
        on_done: Callable[[int, Any], None],
    ) -> list[Any]:
        """`task.remote(*call, keeper)` for every call, costliest first; results in the calls'
        order, `on_done(i, result)` as each arrives (a task's own error is raised here)."""
        order = sorted(range(len(calls)), key=lambda i: -(cost[i] if cost is not None else 0.0))
        refs = {task.remote(*calls[i], self.keeper): i for i in order}
        results: list[Any] = [None] * len(calls)
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            i = refs[ready[0]]
            results[i] = ray.get(ready[0])
            on_done(i, results[i])
        return results

    def _task(self, ray: Any, fn: Callable[..., Any], threads: int, gpus: int = 0) -> Any:
        return ray.remote(fn).options(
            num_cpus=threads, num_gpus=gpus, max_retries=self.max_retries, retry_exceptions=False
        )

    def train_all(
        self, runs: Sequence[tuple[TrainConfig, Path]], threads: int, say: Callable[[str], None] = lambda s: None
    ) -> list[str]:
        """Train every (config, run folder) on the cluster, in the order given (longest
        first is the caller's choice); returns the node id each run finished on."""
        ray = self._connect()
        gpus = 1 if any(c.device == "cuda" for c, _ in runs) else 0
        calls = [(c.to_dict(), os.fspath(d), threads) for c, d in runs]
        cost = [float(len(runs) - i) for i in range(len(runs))]  # the order given

        done = []

        def finished(i: int, node: str) -> None:
            done.append(i)
            say(f"finished {runs[i][1].name} on node {node[:8]} ({len(done)}/{len(runs)})")

        return self._run(ray, self._task(ray, _train_task, threads, gpus), calls, cost, finished)

    def dagger_all(
        self,
        runs: Sequence[tuple[TrainConfig, Path]],
        dagger_config: DaggerConfig,
        threads: int,
        cost: Sequence[float] | None = None,
        on_done: Callable[[int, Path], None] = lambda i, last: None,
    ) -> list[Path]:
        """`lcil.dagger.dagger` of every finished (config, run folder) on the cluster,
        costliest first; returns each run's last round folder (on the driver)."""
        ray = self._connect()
        gpus = 1 if any(c.device == "cuda" for c, _ in runs) else 0
        calls = [(c.to_dict(), os.fspath(d), dataclasses.asdict(dagger_config), threads) for c, d in runs]

        def finished(i: int, last: str) -> None:
            ray.get(self.keeper.release.remote(os.fspath(runs[i][1])))
            on_done(i, Path(runs[i][1]) / last)

        lasts = self._run(ray, self._task(ray, _dagger_task, threads, gpus), calls, cost, finished)
        return [Path(d) / last for (_, d), last in zip(runs, lasts)]

    def evaluate_all(
        self,
        refs: Sequence[RunRef],
        n_episodes: int,
        seed: int,
        max_steps: int | None,
        threads: int,
        cost: Sequence[float] | None = None,
        on_done: Callable[[int, RunEval], None] = lambda i, ev: None,
    ) -> list[RunEval]:
        """`lcil.evaluate.suite.evaluate_run` of every run on the cluster, costliest first."""
        ray = self._connect()
        calls = [(ref, n_episodes, seed, max_steps, threads) for ref in refs]
        return self._run(ray, self._task(ray, _evaluate_task, threads), calls, cost, on_done)

    def node_of(self, run_dir: Path) -> str | None:
        """The node that last sent files of `run_dir`, None before any did."""
        import ray  # lazily: the optional extra `ray`

        node: str | None = ray.get(self.keeper.node_of.remote(os.fspath(run_dir)))
        return node
