"""Experiment tracking where researchers look: a run's metrics mirrored to TensorBoard and MLflow.

`TensorBoardMirror(run_dir).sync()` writes every row of the run's `metrics.jsonl` (one
per epoch and seed: losses, test errors, BLEU, and any closed-loop probe columns) as
scalars `<metric>` at step = epoch, one TensorBoard run per seed (`<run>/tensorboard/seed_<s>/`,
so that TensorBoard overlays the seeds), and the run's `config.json` as the text `config` in
each. `metrics.jsonl` stays the
source of truth: the mirror starts afresh from it each time it is opened (a resumed run
gets one consistent event log), and `sync()` adds the rows written since. `lcil train
--log tensorboard` calls it after every epoch. TensorBoard is an optional extra
(`pip install tensorboard`), loaded lazily.

`MlflowMirror(run_dir, uri=None)` does the same into a local MLflow store: one MLflow run
(named after the folder, tagged `lcil.run_dir` with its absolute path) in the experiment
"lcil", each metric `<metric>/seed_<s>` at step = epoch, every config field a parameter and
`config.json` an artifact. The store is an SQLite database, MLflow's recommended backend,
`sqlite:///<run>/mlruns/mlflow.db` (its artifacts beside it, `<run>/mlruns/artifacts/`), unless
`uri` names another local one: an `sqlite:` database, or a folder or `file:` URI for MLflow's
file store; nothing goes over the network. Opened again (a resumed run), it deletes that
folder's earlier MLflow run and logs a new one from `metrics.jsonl`. MLflow is an optional
extra (`pip install "lcil[mlflow]"`: `mlflow-skinny`, and SQLAlchemy and Alembic for the
SQLite store), loaded lazily. MLflow 3 refuses file stores unless
`MLFLOW_ALLOW_FILE_STORE` is true; the mirror sets it (unless set) for its own process when
asked for one.

`make_tracker("tensorboard,mlflow=DIR", run_dir)` gives the trackers `lcil train --log` asks for.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol
from urllib.parse import urlparse

from lcil.train.rundir import RunDir

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter

#: The trackers `lcil train --log` accepts.
TRACKERS = ("tensorboard", "mlflow")
_NOT_METRICS = ("epoch", "seed")
#: The MLflow experiment the runs are logged in, and the tag naming each one's run folder.
MLFLOW_EXPERIMENT = "lcil"
RUN_DIR_TAG = "lcil.run_dir"
#: The SQLite database of a run folder's own MLflow store, in `RunDir.mlflow` (`<run>/mlruns/`).
MLFLOW_DATABASE = "mlflow.db"


class TrackingError(ValueError):
    """A tracker that is unknown or whose package is missing."""


def new_rows(run: RunDir, written: set[tuple[int, int]]) -> Iterator[tuple[tuple[int, int], dict[str, float]]]:
    """((epoch, seed), {metric: value}) of each metrics row not in `written` (which it adds):
    the finite numbers of the row, booleans and nulls left out."""
    for row in run.read_metrics():
        key = (int(row["epoch"]), int(row.get("seed", 0)))
        if key in written:
            continue
        written.add(key)
        yield (
            key,
            {
                name: float(value)
                for name, value in row.items()
                if name not in _NOT_METRICS
                and isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
            },
        )


def _summary_writer() -> type[SummaryWriter]:
    try:
        from torch.utils.tensorboard import SummaryWriter  # lazily: needs the optional tensorboard package
    except ImportError as e:
        raise TrackingError("--log tensorboard needs tensorboard: pip install tensorboard") from e
    return SummaryWriter


class TensorBoardMirror:
    """Mirrors a run folder's metrics and config into TensorBoard event files, one run per seed."""

    def __init__(self, run_dir: str | os.PathLike[str]) -> None:
        self._writer_class = _summary_writer()  # fails here, before any training, if tensorboard is missing
        self.run = RunDir(run_dir)
        # opened at the first sync: the folder is then a run's (config.json written)
        self._writers: dict[int, SummaryWriter] | None = None
        self._written: set[tuple[int, int]] = set()

    @property
    def log_dir(self) -> Path:
        return self.run.tensorboard

    def seed_dir(self, seed: int) -> Path:
        """The TensorBoard run of one seed."""
        return self.run.tensorboard / f"seed_{seed}"

    def _writer(self, writers: dict[int, SummaryWriter], seed: int) -> SummaryWriter:
        if seed not in writers:
            writer = self._writer_class(log_dir=str(self.seed_dir(seed)))
            if self.run.config.exists():
                config = json.loads(self.run.config.read_text())
                writer.add_text("config", "```\n" + json.dumps(config, indent=2, sort_keys=True) + "\n```", 0)
            writers[seed] = writer
        return writers[seed]

    def sync(self, epoch: int | None = None) -> int:
        """Write the metric rows not yet mirrored (each seed's run with the config, once); returns how many.

        `epoch` is ignored: the signature of `lcil.train.train`'s `on_epoch_end` hooks."""
        if self._writers is None:
            shutil.rmtree(self.run.tensorboard, ignore_errors=True)  # rebuilt from metrics.jsonl
            self._writers = {}
        self.run.tensorboard.mkdir(parents=True, exist_ok=True)
        new = 0
        for (epoch, seed), values in new_rows(self.run, self._written):
            writer = self._writer(self._writers, seed)
            for name, value in values.items():
                writer.add_scalar(name, value, epoch)
            new += 1
        for writer in self._writers.values():
            writer.flush()
        return new

    def where(self) -> str:
        """How to look at it."""
        return f"tensorboard: tensorboard --logdir {self.log_dir}"

    def close(self) -> None:
        for writer in (self._writers or {}).values():
            writer.close()

    def __enter__(self) -> TensorBoardMirror:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _mlflow() -> tuple[Any, ModuleType]:
    """MLflow's client class and its entities module."""
    try:
        import mlflow.entities  # lazily: the optional mlflow extra
        from mlflow.tracking import MlflowClient  # lazily: the same
    except ImportError as e:
        raise TrackingError('--log mlflow needs MLflow: pip install "lcil[mlflow]" (mlflow-skinny)') from e
    return MlflowClient, mlflow.entities


def local_store_uri(target: str | os.PathLike[str]) -> str:
    """The MLflow tracking URI of a local store (a folder, `file:` or `sqlite:` URI); `TrackingError`
    for any other (a server, Databricks...): nothing is logged over the network."""
    target = os.fspath(target)
    scheme = urlparse(target).scheme
    if scheme in ("file", "sqlite"):
        return target
    if scheme and len(scheme) > 1:  # one letter: a Windows drive
        raise TrackingError(
            f"mlflow={target}: not a local store; give a folder, a file: URI or an sqlite: database "
            "(lcil logs nothing over the network)"
        )
    return Path(target).expanduser().resolve().as_uri()


class MlflowMirror:
    """Mirrors a run folder's metrics and config into one run of a local MLflow store."""

    def __init__(self, run_dir: str | os.PathLike[str], uri: str | None = None) -> None:
        client_class, self._entities = _mlflow()  # fails here, before any training, if MLflow is missing
        self.run = RunDir(run_dir)
        self.uri = local_store_uri(uri) if uri else self.default_uri(self.run)
        if self.uri.startswith("file:"):
            # MLflow 3 refuses file stores ("maintenance mode") without this opt-in; a user's own setting wins.
            os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
        self._client_class = client_class
        self._client: Any = None  # an `MlflowClient` once opened (MLflow ships no type information)
        self.run_id: str | None = None
        self._written: set[tuple[int, int]] = set()
        self._config_written = False

    @staticmethod
    def default_uri(run: RunDir) -> str:
        """The run folder's own store: an SQLite database in `<run>/mlruns/`."""
        return f"sqlite:///{(run.mlflow / MLFLOW_DATABASE).resolve()}"

    def _artifact_location(self) -> str | None:
        """Where a new experiment of an SQLite store keeps its artifacts: beside the database
        (MLflow's own default is `./mlruns` of the working directory). None: the store's default."""
        parsed = urlparse(self.uri)
        if parsed.scheme != "sqlite" or not parsed.path.strip("/"):
            return None
        database = Path(parsed.path[1:] if parsed.path.startswith("//") else parsed.path)
        return (database.parent / "artifacts").resolve().as_uri()

    def check(self) -> None:
        """`TrackingError` unless the store can be opened (before any training)."""
        if self._client is None:
            try:
                if self.uri == self.default_uri(self.run):
                    self.run.mlflow.mkdir(parents=True, exist_ok=True)
                client = self._client_class(tracking_uri=self.uri)
                experiment = client.get_experiment_by_name(MLFLOW_EXPERIMENT)
                self._experiment_id = (
                    experiment.experiment_id
                    if experiment
                    else client.create_experiment(MLFLOW_EXPERIMENT, artifact_location=self._artifact_location())
                )
            except Exception as e:  # MLflow's own errors: a store it refuses or cannot write
                raise TrackingError(
                    f"--log mlflow: the MLflow store {self.uri} is not usable ({type(e).__name__}: {e})"
                ) from None
            self._client = client

    def _open(self) -> Any:
        if self.run_id is None:
            self.check()
            client, folder = self._client, str(self.run.path.resolve())
            quote = "'" if "'" not in folder else '"'
            for old in client.search_runs([self._experiment_id], f"tags.`{RUN_DIR_TAG}` = {quote}{folder}{quote}"):
                client.delete_run(old.info.run_id)  # rebuilt from metrics.jsonl
            self.run_id = client.create_run(
                self._experiment_id, run_name=Path(folder).name, tags={RUN_DIR_TAG: folder}
            ).info.run_id
        return self._client

    def sync(self, epoch: int | None = None) -> int:
        """Log the metric rows not yet mirrored (and the config, once); returns how many.

        `epoch` is ignored: the signature of `lcil.train.train`'s `on_epoch_end` hooks."""
        try:
            return self._log()
        except TrackingError:
            raise
        except Exception as e:  # MLflow's own errors (a full disk, a store changed under it)
            raise TrackingError(f"--log mlflow: logging to {self.uri} failed ({type(e).__name__}: {e})") from None

    def _log(self) -> int:
        Metric, Param = self._entities.Metric, self._entities.Param
        client = self._open()
        if not self._config_written and self.run.config.exists():
            config = json.loads(self.run.config.read_text())
            params = [Param(k, json.dumps(v) if not isinstance(v, str) else v) for k, v in sorted(config.items())]
            for i in range(0, len(params), 100):  # MLflow's batch limit
                client.log_batch(self.run_id, params=params[i : i + 100])
            client.log_dict(self.run_id, config, "config.json")
            self._config_written = True
        now = int(time.time() * 1000)
        rows = list(new_rows(self.run, self._written))
        metrics = [
            Metric(f"{name}/seed_{seed}", value, now, epoch)
            for (epoch, seed), values in rows
            for name, value in values.items()
        ]
        for i in range(0, len(metrics), 1000):  # MLflow's batch limit
            client.log_batch(self.run_id, metrics=metrics[i : i + 1000])
        return len(rows)

    def where(self) -> str:
        """How to look at it."""
        env = "MLFLOW_ALLOW_FILE_STORE=true " if self.uri.startswith("file:") else ""
        return f"mlflow: run {self.run_id}; {env}mlflow ui --backend-store-uri {self.uri}"

    def close(self) -> None:
        if self.run_id is not None:
            self._client.set_terminated(self.run_id)

    def __enter__(self) -> MlflowMirror:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Tracker(Protocol):
    """What `Trackers` drives: a mirror of a run folder (`TensorBoardMirror`, `MlflowMirror`)."""

    def sync(self, epoch: int | None = None) -> int: ...

    def close(self) -> None: ...

    def where(self) -> str: ...


class Trackers:
    """The trackers of one `--log`: each synced and closed in turn."""

    def __init__(self, trackers: Iterable[Tracker]) -> None:
        self.trackers = list(trackers)

    def check(self) -> None:
        """`TrackingError` unless every store can be written (before any training)."""
        for t in self.trackers:
            getattr(t, "check", lambda: None)()

    def sync(self, epoch: int | None = None) -> None:
        for t in self.trackers:
            t.sync(epoch)

    def close(self) -> None:
        for t in self.trackers:
            t.close()

    def where(self) -> list[str]:
        return [t.where() for t in self.trackers]


def make_tracker(spec: str | None, run_dir: str | os.PathLike[str]) -> Trackers | None:
    """The trackers `--log spec` asks for (None: none): names joined by commas, `mlflow=STORE`
    for a store other than the run folder's; `TrackingError` for an unknown or missing one."""
    if spec is None:
        return None
    trackers: list[Tracker] = []
    seen: set[str] = set()
    for item in (part.strip() for part in spec.split(",")):
        name, _, target = item.partition("=")
        if name not in TRACKERS:
            raise TrackingError(f"unknown tracker {name!r}; trackers: {', '.join(TRACKERS)} (joined by commas)")
        if name in seen:
            raise TrackingError(f"tracker {name!r} given twice")
        seen.add(name)
        if name == "tensorboard":
            if target:
                raise TrackingError("tensorboard takes no store: it writes <out>/tensorboard/")
            trackers.append(TensorBoardMirror(run_dir))
        else:
            trackers.append(MlflowMirror(run_dir, target or None))
    return Trackers(trackers)


__all__ = [
    "MLFLOW_DATABASE",
    "MLFLOW_EXPERIMENT",
    "RUN_DIR_TAG",
    "TRACKERS",
    "MlflowMirror",
    "TensorBoardMirror",
    "Tracker",
    "Trackers",
    "TrackingError",
    "local_store_uri",
    "make_tracker",
    "new_rows",
]
