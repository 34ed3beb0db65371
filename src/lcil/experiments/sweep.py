"""`lcil sweep`: the hyper-parameter search the thesis skipped (§9.3), with Optuna.

One study searches the settings of one algorithm on one experiment: learning rate, widths,
teacher forcing, sentence-loss weight, the freezing rule's setting (and the world-model
weight of `lcil-wm`), each only where the algorithm reads it (`SEARCH_SPACE`, filtered by
`lcil.experiments.deviations.reads`); with `search_freezing` also the freezing rule itself,
as the choice between the algorithm and its frozen variant (`lcil` ↔ `lcil-f`). Every trial is
an ordinary training run of `lcil.train` in `OUT/runs/<experiment>__<algo>__<config hash>`
(kept: its metrics, its checkpoint, its policy), so a trial is exactly `lcil train` with the flags `train_flags`
gives.

The objective (`Objective`) is a metric column of the run, averaged over its seeds at each
epoch: by default the test action MSE (`test_mse`, minimised), or any other column the
trainer writes — a closed-loop probe's, when the trainer has one — in its direction. Each
epoch's value is reported to Optuna, whose median pruner stops the trials that are behind
the others at the same epoch; a trial's value is its last epoch's.

## Resuming

The study lives in `OUT/study.db` (SQLite) and the sweep holds `OUT`'s lock while it runs.
Killed, it leaves trials marked running; the next `lcil sweep` on the same folder marks
them failed and enqueues their settings again, so each retried trial resumes its run
folder from the last checkpoint (the trainer resumes bit for bit); it then goes on until
the study has `trials` finished (complete or pruned) trials in all. A trial whose training
diverges is pruned, the trainer's message kept as its `diverged` attribute. The sampler
(TPE) draws trial n's settings from a generator seeded by (`seed`, n) and from the study's
trials so far: an uninterrupted sweep is deterministic, and a resumed one draws for its new
trials what an uninterrupted one would for their numbers, never again the first trials'
settings (a sampler seeded once, started afresh on resuming, would).

A study file that is not a readable Optuna study (truncated, overwritten, flipped bytes)
is refused naming it (`StudyFileError`); moving it away starts the sweep over, and the runs
under `OUT/runs` are not trained again where a new trial draws their settings.

## Ray

With `executor` (`lcil sweep --executor ray`, a `lcil.experiments.ray_grid.RayExecutor`)
the trials train `parallel` at a time as Ray tasks; their epochs reach the study after each
batch, so there pruning informs the study but stops no task.
"""

from __future__ import annotations

import contextlib
import math
import shlex
import sqlite3
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from lcil.evaluate.probe import probe_hooks
from lcil.experiments.deviations import reads
from lcil.experiments.grid import config_hash
from lcil.files import FolderLock
from lcil.presets import UnknownPresetError, get_preset
from lcil.registry import ALGORITHMS, UnknownAlgorithmError, UnknownExperimentError, get_algorithm, get_experiment
from lcil.train import PROBE_METRICS, ConfigError, TrainConfig, TrainingDivergedError, make_config, train
from lcil.train.rundir import RunDir

STUDY_FILE = "study.db"
STUDY_NAME = "lcil-sweep"
DIRECTIONS = ("minimize", "maximize")


class SweepError(ValueError):
    """A sweep that cannot run as asked; `option` names the `lcil sweep` option at fault."""

    def __init__(self, message: str, option: str | None = None) -> None:
        super().__init__(message)
        self.option = option


class StudyFileError(SweepError):
    """The study file of a sweep folder is damaged (not an SQLite database lcil can read as
    an Optuna study): its path, what is wrong and how to start over."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(
            f"the study file {path} is damaged ({problem}), so this sweep cannot resume from it; "
            f"to start the sweep over, move it away (or delete it: rm {shlex.quote(str(path))}) and "
            f"run the same command again (runs already trained under {path.parent / 'runs'} are not trained again)",
            "--out",
        )
        self.path = path


class OptunaMissingError(ImportError):
    """`lcil sweep` without Optuna installed."""


def require_optuna() -> Any:
    try:
        import optuna  # lazily: the optional extra `optuna`
    except ImportError:
        raise OptunaMissingError('lcil sweep needs Optuna: pip install "lcil[optuna]"') from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


@dataclass(frozen=True)
class Dimension:
    """One searched `TrainConfig` field and its range."""

    name: str
    """The `TrainConfig` field."""
    kind: str
    """"log" (float, log-uniform), "float" (uniform), "int" or "choice"."""
    low: float = 0.0
    high: float = 0.0
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: Any, epochs: int) -> Any:
        if self.kind == "choice":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            # A rule counted in epochs cannot wait past the run (freeze_after_epochs).
            high = (
                min(int(self.high), max(int(self.low), epochs - 1))
                if self.name == "freeze_after_epochs"
                else int(self.high)
            )
            return trial.suggest_int(self.name, int(self.low), high)
        return trial.suggest_float(self.name, self.low, self.high, log=self.kind == "log")


#: Every setting a sweep may search, with its range; an algorithm gets those it reads.
SEARCH_SPACE: tuple[Dimension, ...] = (
    Dimension("lr", "log", 1e-5, 1e-2),
    Dimension("hidden", "choice", choices=(64, 128, 256)),
    Dimension("gru_hidden", "choice", choices=(16, 32, 64)),
    Dimension("teacher_forcing", "float", 0.0, 1.0),
    Dimension("sentence_weight", "log", 0.1, 10.0),
    Dimension("world_model_weight", "log", 0.1, 10.0),
    Dimension("freeze_after_epochs", "int", 1, 100),
    Dimension("freeze_patience", "int", 1, 6),
)


def search_space(algo: str) -> list[Dimension]:
    """The dimensions of `SEARCH_SPACE` that a run of `algo` reads."""
    return [d for d in SEARCH_SPACE if reads(algo, d.name)]


def freezing_variants(algo: str) -> list[str]:
    """The registry's algorithms that are `algo` under another freezing rule: the same model
    family and conditioning (lcil ↔ lcil-f, elcil ↔ elcil-f), in the registry's order."""
    a = get_algorithm(algo)
    return [b.id for b in ALGORITHMS.values() if b.family == a.family and b.conditioning == a.conditioning]


@dataclass(frozen=True)
class Objective:
    """What a trial is scored by: a metric column, averaged over seeds at each epoch."""

    metric: str = "test_mse"
    """A column of the run's metrics (`lcil.train.METRICS`, or one an evaluation hook adds)."""
    direction: str = "minimize"

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise SweepError(f"unknown direction {self.direction!r}; valid: {', '.join(DIRECTIONS)}", "--direction")

    def epoch_values(self, rows: Sequence[Mapping[str, Any]]) -> dict[int, float]:
        """{epoch: the seeds' mean of the metric} over a run's metric rows. A probe column
        (`PROBE_METRICS`) is written on the probed epochs only: the other epochs are left out."""
        by_epoch: dict[int, list[float]] = {}
        for r in rows:
            if self.metric not in r and self.metric in PROBE_METRICS:
                continue
            if self.metric not in r:
                known = ", ".join(sorted(k for k in r if k not in ("epoch", "seed")))
                raise SweepError(
                    f"objective {self.metric!r} is not a metric of this run; its metrics: {known}", "--objective"
                )
            value = r[self.metric]  # a non-finite metric is written as null
            by_epoch.setdefault(int(r["epoch"]), []).append(float("nan") if value is None else float(value))
        return {e: float(np.mean(v)) for e, v in sorted(by_epoch.items())}


def objective_named(metric: str, direction: str = "auto") -> Objective:
    """The objective of a metric column; "auto": errors and losses (`*_mse`, `*_loss`) are
    minimised, anything else (success, following, BLEU) maximised."""
    if direction == "auto":
        direction = "minimize" if metric.endswith(("_mse", "_loss")) else "maximize"
    return Objective(metric, direction)


@dataclass(frozen=True)
class SweepConfig:
    """One sweep: an algorithm × experiment, `trials` finished trials, under `out`."""

    algo: str
    experiment: str
    trials: int
    out: Path
    preset: str = "quick"
    """The preset every trial starts from (`lcil train --preset`)."""
    objective: Objective = Objective()
    seeds: int | None = None
    """Seeds per trial (None: the preset's)."""
    epochs: int | None = None
    """Epochs per trial (None: the preset's for the experiment)."""
    device: str | None = None
    threads: int | None = 1
    seed: int = 0
    """Seed of the sampler."""
    prune: bool = True
    startup_trials: int = 3
    """Trials sampled at random and never pruned before TPE and the pruner start."""
    parallel: int = 1
    """With an executor: trials trained at once."""
    probe_every: int = 0
    """The closed-loop probe every k epochs and at the last (`TrainConfig.probe_every`; 0: off):
    what makes its columns (`PROBE_METRICS`) an objective."""
    probe_episodes: int | None = None
    """Probe episodes per behaviour and seed (None: `TrainConfig`'s)."""
    search_freezing: bool = False
    """Also search the freezing rule itself: `algo` or one of its `freezing_variants` (an
    `algo` parameter of the trials; the rule's own setting follows the variant drawn)."""

    def __post_init__(self) -> None:
        try:
            get_algorithm(self.algo)
        except UnknownAlgorithmError as e:
            raise SweepError(str(e), "--algo") from None
        try:
            get_experiment(self.experiment)
        except UnknownExperimentError as e:
            raise SweepError(str(e), "--experiment") from None
        try:
            get_preset(self.preset)
        except UnknownPresetError as e:
            raise SweepError(str(e), "--preset") from None
        for name in ("trials", "parallel"):
            if getattr(self, name) < 1:
                raise SweepError(f"{name} must be >= 1, got {getattr(self, name)}", option_of(name))
        self.base_config()  # the fixed settings are valid ones
        if self.objective.metric in PROBE_METRICS and not self.base_config().probe_every:
            raise SweepError(
                f"objective {self.objective.metric!r} is the closed-loop probe's: it needs --probe-every K (> 0)",
                "--probe-every",
            )

    def base_config(self, **params: Any) -> TrainConfig:
        """The preset's config of the run with `params` (`algo` among them, or the sweep's):
        what a trial trains."""
        fixed = {
            "algo": self.algo,
            "seeds": self.seeds,
            "epochs": self.epochs,
            "device": self.device,
            "probe_every": self.probe_every or None,
            "probe_episodes": self.probe_episodes,
        }
        try:
            return make_config(self.preset, experiment=self.experiment, **{**fixed, **params})
        except ConfigError as e:
            raise SweepError(str(e), option_of(e.field) if e.field else None) from None

    def identity(self) -> dict[str, Any]:
        """What a study folder is a sweep of (a rerun must ask the same)."""
        return {
            "algo": self.algo,
            "experiment": self.experiment,
            "preset": self.preset,
            "objective": self.objective.metric,
            "direction": self.objective.direction,
            "seeds": self.seeds,
            "epochs": self.epochs,
            "search_freezing": self.search_freezing,
            # only when probed, so that an unprobed study's folder keeps its identity
            **({"probe_every": self.probe_every, "probe_episodes": self.probe_episodes} if self.probe_every else {}),
        }

    def algorithms(self) -> list[str]:
        """The algorithms its trials train."""
        return freezing_variants(self.algo) if self.search_freezing else [self.algo]


def option_of(name: str) -> str:
    """The `lcil train` / `lcil sweep` option of a setting: `batch_size` → `--batch-size`."""
    return "--" + name.replace("_", "-")


def train_flags(config: TrainConfig, preset: str) -> list[str]:
    """`lcil train` arguments giving exactly `config`: algo, experiment, preset, and every
    setting where `config` differs from the preset's (floats as they round-trip)."""
    base = make_config(preset, algo=config.algo, experiment=config.experiment)
    out = ["--algo", config.algo, "--experiment", config.experiment, "--preset", preset]
    for f in fields(TrainConfig):
        if f.name in ("algo", "experiment"):
            continue
        v = getattr(config, f.name)
        if v != getattr(base, f.name):
            if not isinstance(v, (str, int, float)):
                raise SweepError(f"{f.name} = {v!r} has no lcil train option")
            out += [option_of(f.name), repr(v) if isinstance(v, float) else str(v)]
    return out


@dataclass
class SweepResult:
    """The study's state at the end of a sweep."""

    finished: int
    """Complete or pruned trials."""
    best_number: int | None
    best_value: float | None
    best_config: TrainConfig | None
    best_run: Path | None
    preset: str

    @property
    def flags(self) -> list[str]:
        return [] if self.best_config is None else train_flags(self.best_config, self.preset)

    def command(self) -> str:
        return shlex.join(["lcil", "train", *self.flags])


def _finished(study: Any, optuna: Any) -> int:
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=states))


def make_pruner(cfg: SweepConfig, optuna: Any) -> Any:
    """The median rule once `startup_trials` trials are finished, from each trial's second epoch."""
    if not cfg.prune:
        return optuna.pruners.NopPruner()
    return optuna.pruners.MedianPruner(
        n_startup_trials=cfg.startup_trials, n_warmup_steps=2
    )  # steps are epochs, from 1


_SQLITE_HEADER = b"SQLite format 3\x00"
_OPTUNA_TABLES = {"studies", "trials", "trial_params", "trial_values"}


def study_file_problem(path: Path) -> str | None:
    """What makes `path` unreadable as an Optuna study file (None: nothing; no file is fine)."""
    if not path.exists():
        return None
    with path.open("rb") as f:
        head = f.read(len(_SQLITE_HEADER))
    if not head:
        return "it is empty"
    if head != _SQLITE_HEADER:
        return "it is not an SQLite database"
    try:
        with contextlib.closing(sqlite3.connect(path)) as db:
            check = [row[0] for row in db.execute("PRAGMA quick_check")]
            tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.Error as e:
        return f"SQLite: {e}"
    if check != ["ok"]:
        return f"SQLite: {'; '.join(check[:3])}"
    if tables and not tables >= _OPTUNA_TABLES:
        return "it holds no Optuna study"
    return None


def _trial_seeded_sampler(cfg: SweepConfig, optuna: Any) -> Any:
    """TPE whose draws for trial n come from a generator seeded by (`cfg.seed`, n)."""

    class TrialSeededTPE(optuna.samplers.BaseSampler):
        def __init__(self) -> None:
            self._by_trial: dict[int, Any] = {}

        def _of(self, trial: Any) -> Any:
            if trial.number not in self._by_trial:
                seed = int(np.random.SeedSequence([cfg.seed, trial.number]).generate_state(1)[0])
                self._by_trial[trial.number] = optuna.samplers.TPESampler(
                    seed=seed, n_startup_trials=cfg.startup_trials
                )
            return self._by_trial[trial.number]

        def infer_relative_search_space(self, study: Any, trial: Any) -> Any:
            return self._of(trial).infer_relative_search_space(study, trial)

        def sample_relative(self, study: Any, trial: Any, search_space: Any) -> Any:
            return self._of(trial).sample_relative(study, trial, search_space)

        def sample_independent(self, study: Any, trial: Any, param_name: str, param_distribution: Any) -> Any:
            return self._of(trial).sample_independent(study, trial, param_name, param_distribution)

        def before_trial(self, study: Any, trial: Any) -> None:
            self._of(trial).before_trial(study, trial)

        def after_trial(self, study: Any, trial: Any, state: Any, values: Any) -> None:
            self._of(trial).after_trial(study, trial, state, values)
            self._by_trial.pop(trial.number, None)

    return TrialSeededTPE()


def _open_study(cfg: SweepConfig, optuna: Any) -> Any:
    cfg.out.mkdir(parents=True, exist_ok=True)
    path = cfg.out / STUDY_FILE
    problem = study_file_problem(path)
    if problem is not None:
        raise StudyFileError(path, problem)
    from sqlalchemy.exc import SQLAlchemyError  # lazily: Optuna's storage layer

    try:
        storage = optuna.storages.RDBStorage(f"sqlite:///{path.resolve()}")
        study = optuna.create_study(
            storage=storage,
            study_name=STUDY_NAME,
            direction=cfg.objective.direction,
            sampler=_trial_seeded_sampler(cfg, optuna),
            pruner=make_pruner(cfg, optuna),
            load_if_exists=True,
        )
    except (SQLAlchemyError, sqlite3.Error) as e:  # damage the quick check did not see
        raise StudyFileError(path, f"{type(e).__name__}: {str(e).splitlines()[0]}") from None
    held = study.user_attrs.get("sweep")
    if held is None:
        study.set_user_attr("sweep", cfg.identity())
    elif held != cfg.identity():
        diff = "; ".join(
            f"{k}: folder has {held.get(k)!r}, asked {v!r}" for k, v in cfg.identity().items() if held.get(k) != v
        )
        raise SweepError(f"{cfg.out} holds another sweep ({diff}); use another --out folder", "--out")
    return study, storage


def _retry_interrupted(study: Any, storage: Any, optuna: Any, say: Callable[[str], None]) -> None:
    """Trials left running by a killed sweep: failed, and their settings enqueued again."""
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)  # the id storages take
        study.enqueue_trial(t.params)
        say(f"trial {t.number} was interrupted: retrying its settings (its run folder resumes)")


class _Reporter:
    """Reports a trial's epochs to Optuna once each, from its run's metrics; prunes if asked."""

    def __init__(self, trial: Any, run_dir: Path, objective: Objective, prune: bool, optuna: Any) -> None:
        self.trial, self.run_dir, self.objective, self.prune, self.optuna = trial, run_dir, objective, prune, optuna
        self.reported: dict[int, float] = {}
        # A non-finite epoch value counts as the worst one (Optuna would fail a trial told NaN).
        self.worst = float("inf") if objective.direction == "minimize" else float("-inf")

    def __call__(self, _epoch: int | None = None) -> None:
        values = self.objective.epoch_values(RunDir(self.run_dir).read_metrics())
        for epoch, value in values.items():
            if epoch not in self.reported:
                value = value if math.isfinite(value) else self.worst
                self.trial.report(value, epoch)
                self.reported[epoch] = value
                if self.prune and self.trial.should_prune():
                    raise self.optuna.TrialPruned(f"pruned at epoch {epoch}")

    @property
    def last(self) -> float | None:
        return self.reported[max(self.reported)] if self.reported else None


def _describe(params: Mapping[str, Any]) -> str:
    return " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def _ask(study: Any, cfg: SweepConfig) -> tuple[Any, dict[str, Any], TrainConfig, Path]:
    """A new trial with its settings, config and run folder (recorded on the trial)."""
    trial = study.ask()
    epochs = cfg.base_config().epochs
    variants = cfg.algorithms()
    algo = trial.suggest_categorical("algo", variants) if len(variants) > 1 else cfg.algo
    params = {d.name: d.suggest(trial, epochs) for d in search_space(algo)}
    if algo != cfg.algo:
        params = {"algo": algo, **params}
    config = cfg.base_config(**params)
    run_dir = cfg.out / "runs" / f"{cfg.experiment}__{algo}__{config_hash(config)}"
    trial.set_user_attr("config", config.to_dict())
    trial.set_user_attr("run", str(run_dir.relative_to(cfg.out)))
    return trial, params, config, run_dir


def _tell(
    study: Any,
    trial: Any,
    reporter: _Reporter,
    optuna: Any,
    say: Callable[[str], None],
    params: dict[str, Any],
    pruned: str | None = None,
) -> None:
    state = optuna.trial.TrialState
    if pruned is not None or reporter.last is None:
        study.tell(trial, state=state.PRUNED)
        say(f"trial {trial.number}: {_describe(params)} → {pruned or 'no epoch'}")
        return
    study.tell(trial, reporter.last)
    say(f"trial {trial.number}: {_describe(params)} → {reporter.objective.metric} {reporter.last:.4g}")


def _train_one(cfg: SweepConfig, study: Any, optuna: Any, say: Callable[[str], None]) -> None:
    trial, params, config, run_dir = _ask(study, cfg)
    reporter = _Reporter(trial, run_dir, cfg.objective, cfg.prune, optuna)
    try:
        if RunDir(run_dir).metrics.exists():  # a retried (or repeated) trial: its epochs so far
            reporter()
        # with `probe_every` the closed-loop probe's columns can be the objective (`--objective probe_success`)
        train(
            config,
            run_dir,
            on_epoch_end=[reporter],
            threads=cfg.threads,
            progress=False,
            cache_dir=cfg.out / "cache",
            eval_hooks=probe_hooks(config),
        )
        reporter()  # a run that was done already reports here
    except optuna.TrialPruned as e:
        _tell(study, trial, reporter, optuna, say, params, pruned=str(e))
        return
    except TrainingDivergedError as e:
        trial.set_user_attr("diverged", str(e))
        _tell(study, trial, reporter, optuna, say, params, pruned=f"diverged at epoch {e.epoch}")
        return
    except Exception:  # a fault of the sweep itself (not an interrupt: that trial is retried)
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise
    _tell(study, trial, reporter, optuna, say, params)


def _train_batch(cfg: SweepConfig, study: Any, optuna: Any, executor: Any, n: int, say: Callable[[str], None]) -> None:
    batch = [_ask(study, cfg) for _ in range(n)]
    with contextlib.suppress(TrainingDivergedError):  # told below: a run without all its epochs is pruned
        executor.train_all([(config, run_dir) for _, _, config, run_dir in batch], cfg.threads or 1, say=say)
    for trial, params, _config, run_dir in batch:
        reporter = _Reporter(trial, run_dir, cfg.objective, False, optuna)
        reporter()
        complete = RunDir(run_dir).is_done
        _tell(study, trial, reporter, optuna, say, params, None if complete else "did not finish")


def run_sweep(cfg: SweepConfig, say: Callable[[str], None] = lambda s: None, executor: Any = None) -> SweepResult:
    """Run (or resume) the sweep of `cfg` until `cfg.trials` trials are finished.

    `SweepError` for a folder holding another sweep or an objective the runs do not write;
    `OptunaMissingError` without Optuna; `lcil.files.FolderLockedError` if another process
    sweeps in `cfg.out`."""
    optuna = require_optuna()
    with FolderLock(cfg.out, "sweep"):
        study, storage = _open_study(cfg, optuna)
        _retry_interrupted(study, storage, optuna, say)
        while (done := _finished(study, optuna)) < cfg.trials:
            if executor is None:
                _train_one(cfg, study, optuna, say)
            else:
                _train_batch(cfg, study, optuna, executor, min(cfg.parallel, cfg.trials - done), say)
        return _result(cfg, study, optuna)


def _result(cfg: SweepConfig, study: Any, optuna: Any) -> SweepResult:
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        return SweepResult(_finished(study, optuna), None, None, None, None, cfg.preset)
    best = study.best_trial
    return SweepResult(
        _finished(study, optuna),
        best.number,
        best.value,
        TrainConfig.from_dict(best.user_attrs["config"]),
        cfg.out / best.user_attrs["run"],
        cfg.preset,
    )


__all__ = [
    "DIRECTIONS",
    "SEARCH_SPACE",
    "Dimension",
    "Objective",
    "OptunaMissingError",
    "StudyFileError",
    "SweepConfig",
    "SweepError",
    "SweepResult",
    "freezing_variants",
    "objective_named",
    "require_optuna",
    "run_sweep",
    "search_space",
    "train_flags",
]
