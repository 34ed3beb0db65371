"""The `lcil` command.

Each subcommand parses its options here and calls one function of the package; the work
itself lives in the modules (this file holds no logic of its own).
"""

from __future__ import annotations

import contextlib
import errno
import functools
import operator
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import typer

import lcil
from lcil.cli.options import config_options, option_name
from lcil.cli.world_run import train_world_run, world_grid
from lcil.dagger import DaggerConfig, DaggerConfigError
from lcil.dagger import dagger as run_dagger
from lcil.device import DeviceError, check_threads, resolve_device, torch_threads
from lcil.drive.animate import write_gif, write_still
from lcil.drive.episode import Drive
from lcil.drive.episode import drive as drive_sentence
from lcil.drive.intent import StartError
from lcil.drive.server import DriveApp, make_server
from lcil.drive.steps import MAX_INSTRUCTIONS, StepDrive, StepError, instructions_from
from lcil.evaluate.probe import probe_hooks
from lcil.experiments import reproduce as _reproduce
from lcil.experiments.ray_grid import RayExecutor, RayMissingError
from lcil.experiments.report_folder import check_out_dir
from lcil.experiments.worlds import reproduce_world_grid
from lcil.files import DiskFullError, FolderLockedError
from lcil.interop.minari_babyai import export_babyai_minari
from lcil.interop.minari_dataset import DEFAULT_DATASET_ID, ExportError, export_minari
from lcil.interop.tracking import Trackers, TrackingError, make_tracker
from lcil.lang import GrammarError
from lcil.lang.encoder import EncoderUnavailableError
from lcil.lang.stats import lang_stats_report
from lcil.lang.unknown import DEFAULT_POLICY, NoKnownWordError, UnknownPolicyError, check_policy
from lcil.lang.word2vec import OutOfVocabularyError
from lcil.policy import Policy, SeedNotInRunError
from lcil.presets import UnknownPresetError, get_preset
from lcil.processes import restore_interrupt
from lcil.sim.features import BUILTIN_FEATURES
from lcil.train import (
    CheckpointError,
    ConfigError,
    NotARunDirError,
    RunConfigMismatchError,
    RunDir,
    TrainConfig,
    TrainingDivergedError,
    make_config,
    train,
)
from lcil.train.data import EXPERIMENTS, experiment_behaviors
from lcil.train.demos import Demos, DemosError, load_demos
from lcil.world.behaviors import UnknownBehaviorError
from lcil.world.demonstrations import write_world
from lcil.worlds import WORLDS, WorldError, WorldUnavailableError
from lcil.worlds.grids import GRIDS as WORLD_GRIDS

#: Errors of a run that the user can act on: one line naming the problem, exit 1, no traceback.
RUN_ERRORS = (
    RunConfigMismatchError,
    CheckpointError,
    NotARunDirError,
    FolderLockedError,
    TrainingDivergedError,
    DiskFullError,
    DaggerConfigError,
    WorldError,  # a world run's folder that holds another run's demonstrations
)

#: What the filesystem says of a path lcil may not write: said as such, not as a traceback.
UNWRITABLE = (errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR, errno.EISDIR)

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Language-conditional imitation learning on a Monicar-style car in central Warsaw.",
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"lcil {lcil.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Language-conditional imitation learning on a Monicar-style car in central Warsaw."""
    restore_interrupt()  # Ctrl-C stops every command, even one started with SIGINT ignored (`lcil ... &`)


@app.command()
def reproduce(
    preset: str = typer.Option(
        "quick",
        help="quick (default; its wall time on 2 CPU cores is in the README), thesis (as written), "
        "tuned (thesis sizes, our choices), "
        "drive (quick's sizes with the driving levers, and their ablation table), generalise "
        "(quick plus the recombination and transfer splits for every learner), chains (the chain benchmark "
        "of learners trained on step instructions, alone), smoke, or a BabyAI grid "
        f"({', '.join(WORLD_GRIDS)}: the extra babyai; its runs and report beside the BabyAI papers).",
    ),
    out: str = typer.Option(None, help="Output folder (default runs/<preset>); re-running resumes."),
    device: str = typer.Option("auto", help="cpu, cuda or auto."),
    seeds: int = typer.Option(None, min=1, help="Override the preset's seeds per algorithm (BC gets half)."),
    jobs: int = typer.Option(None, min=1, help="Training runs at once (default: one per CPU core; 1 on a GPU)."),
    dagger: int = typer.Option(
        None, min=0, help="DAgger rounds on every run, reported beside the plain runs (default: the preset's, 0)."
    ),
    executor: str = typer.Option(
        "pool", help="Where the runs train: pool (this machine's processes) or ray (a Ray cluster; the `ray` extra)."
    ),
    address: str = typer.Option(None, help="--executor ray: the cluster's address (default: start a local one)."),
    quiet: bool = typer.Option(
        False, "--quiet", "-q", help="No progress (bars or lines): only errors and the final path."
    ),
) -> None:
    """Train the preset's grid, run its studies (the thesis's figures, the closed loop with DAgger and the
    paraphrases, the ablation, the recombination and transfer splits) and write report.md with Table 8.1,
    chapter 8's findings and Figures 6–18 (ST-CIL beside the thesis's learners)."""
    if executor not in ("pool", "ray"):
        raise typer.BadParameter(f"unknown executor {executor!r}; valid: pool, ray", param_hint="--executor")
    if address is not None and executor != "ray":
        raise typer.BadParameter("--address needs --executor ray", param_hint="--address")

    if preset in WORLD_GRIDS:  # another world's grid: its runs and its own report
        _reproduce_world_grid(preset, out, device=device, seeds=seeds, jobs=jobs, dagger=dagger, quiet=quiet)
        return
    try:
        get_preset(preset)
    except UnknownPresetError as e:
        raise typer.BadParameter(str(e), param_hint="--preset") from None
    _check_device(device)
    _check_out(out)
    check_writable(out if out is not None else Path("runs") / preset)
    if out is not None:
        try:
            check_out_dir(out)
        except NotARunDirError as e:
            raise typer.BadParameter(str(e), param_hint="--out") from None
    runner = ray_executor(executor, address)
    with run_errors(), runner or contextlib.nullcontext():  # the executor's cluster shut down on every exit
        path = _reproduce(
            preset=preset,
            out=out,
            device=device,
            seeds=seeds,
            jobs=jobs,
            dagger=dagger,
            executor=runner,
            **({"log": None} if quiet else {}),
        )
    typer.echo(f"report: {path}")


def _reproduce_world_grid(
    name: str, out: str | None, *, device: str, seeds: int | None, jobs: int | None, dagger: int | None, quiet: bool
) -> None:
    """`lcil reproduce --preset babyai`: the world's grid trained (resuming), its report written."""
    _check_device(device)
    if dagger:
        raise typer.BadParameter("a world's grid has no DAgger rounds; leave --dagger out", param_hint="--dagger")
    grid = world_grid(name, "--preset")
    _check_out(out)
    folder = Path(out) if out is not None else Path("runs") / name
    check_writable(folder)
    try:
        check_out_dir(folder)
    except NotARunDirError as e:
        raise typer.BadParameter(str(e), param_hint="--out") from None
    with run_errors():
        path = reproduce_world_grid(
            grid, folder, seeds=seeds, jobs=jobs, device=device, log=None if quiet else typer.echo
        )
    typer.echo(f"report: {path}")


def _check_device(device: str) -> None:
    try:
        resolve_device(device)
    except DeviceError as e:
        raise typer.BadParameter(str(e), param_hint="--device") from None


def _check_out(out: str | None) -> None:
    if out is not None and not out.strip():
        raise typer.BadParameter("an empty folder name; give the folder to write (e.g. runs/demo)", param_hint="--out")
    if out is not None:
        check_writable(out)


def check_writable(out: str | os.PathLike[str], option: str = "--out") -> None:
    """A usage error unless `out` can be written (or created) by this process: its nearest
    existing folder is a folder, and one it may write in (not a read-only filesystem)."""
    path = Path(out).expanduser()
    near = path
    while not os.path.lexists(near) and near.parent != near:
        near = near.parent
    if near != path and not near.is_dir():
        raise typer.BadParameter(f"{path} cannot be created: {near} is a file, not a folder", param_hint=option)
    folder = near if near.is_dir() else near.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise typer.BadParameter(
            f"{path} cannot be written: {folder} is read-only or not writable by this user", param_hint=option
        )


def ray_executor(executor: str, address: str | None) -> RayExecutor | None:
    """`--executor ray [--address]`'s executor (None: the process pool); Ray missing is a usage error."""
    if executor != "ray":
        return None
    try:
        return RayExecutor(address)
    except RayMissingError as e:
        raise typer.BadParameter(str(e), param_hint="--executor") from None


@contextlib.contextmanager
def run_errors() -> Iterator[None]:
    """`RUN_ERRORS` as `error: <message>` on stderr and exit 1 (an interrupt as exit 130)."""
    try:
        yield
    except RUN_ERRORS as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from None
    except OSError as e:
        if e.errno not in UNWRITABLE:
            raise
        typer.echo(f"error: cannot write {e.filename or 'a file'}: {e.strerror or e}", err=True)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        typer.echo("interrupted: run the same command again to resume", err=True)
        sys.stdout.flush()
        sys.stderr.flush()
        # Finished work is on disk (atomic writes) and the worker pools have stopped their
        # workers; exit now instead of waiting at interpreter exit for a pool's feeder and
        # manager threads, which can block on a pipe that no (terminated) worker reads.
        os._exit(130)


@app.command("train")
@config_options(TrainConfig, required=("algo",))
def train_command(
    settings: dict,
    out: str = typer.Option(..., help="Run folder (config, metrics, checkpoint); re-running it resumes."),
    world: str = typer.Option(
        "warsaw",
        help=f"The world: {', '.join(WORLDS)}. A babyai run (the optional extra babyai) takes --level, "
        "--demos as a count of the bot's episodes, and the learner, seeds, epochs, lr, data seed and device; "
        "`lcil world-train --help` has every option of a world's run.",
    ),
    level: str = typer.Option(None, help="babyai: the level, e.g. BabyAI-GoToLocal-v0 (default GoToRedBallGrey)."),
    preset: str = typer.Option(
        None,
        help="quick (default: minutes on a CPU), thesis (as written: hours), tuned "
        "(thesis sizes, our choices) or smoke (seconds); every option left out takes the preset's value.",
    ),
    threads: int = typer.Option(
        None,
        help="torch CPU threads (default: $OMP_NUM_THREADS, else 1, as `lcil reproduce`: "
        "these small models lose time to a second thread's synchronisation).",
    ),
    dagger: int = typer.Option(0, help="DAgger rounds after the ordinary training (0: none)."),
    log: str = typer.Option(
        None,
        "--log",
        help="Also mirror every epoch's metrics and the config to: tensorboard "
        "(<out>/tensorboard/, one run per seed), mlflow (a local SQLite store, <out>/mlruns/mlflow.db, or "
        "mlflow=STORE: an sqlite: URI, or a folder for MLflow's file store), or both "
        "(tensorboard,mlflow); metrics.jsonl stays the record.",
    ),
    quiet: bool = typer.Option(
        False, "--quiet", "-q", help="No progress (bars or lines): only errors and the final path."
    ),
) -> None:
    """Train one algorithm on one experiment, all its seeds at once (see README, "Training"); with
    --world babyai, on one BabyAI level from the bot's demonstrations, judged by the level's own success."""
    if world != "warsaw":
        with run_errors():
            _train_in_another_world(world, level, settings, out, preset=preset, dagger=dagger, log=log)
        return
    if level is not None:
        raise typer.BadParameter("--level is a BabyAI level: give it with --world babyai", param_hint="--level")
    if "experiment" not in settings:
        raise typer.BadParameter(
            f"a Warsaw run needs an experiment: {', '.join(EXPERIMENTS)}", param_hint="--experiment"
        )
    tracker = _tracker(log, out)
    demos = _demos(settings)
    try:
        config = make_config(preset or "quick", **settings)
    except ConfigError as e:
        raise _bad_value(e) from None
    if demos is not None:
        _check_demos(demos, config)
    try:
        check_threads(threads)
    except DeviceError as e:
        raise typer.BadParameter(str(e), param_hint="--threads") from None
    try:
        DaggerConfig(rounds=dagger)
    except DaggerConfigError as e:
        raise typer.BadParameter(str(e), param_hint="--dagger") from None
    _check_out(out)
    try:
        if tracker is not None:  # its store may live in the folder: the folder is lcil's before the store is made
            RunDir(out).claim()
        else:
            RunDir(out).check_usable()
    except NotARunDirError as e:
        raise typer.BadParameter(str(e), param_hint="--out") from None
    if tracker is not None:
        try:
            tracker.check()
        except TrackingError as e:
            raise typer.BadParameter(str(e), param_hint="--log") from None
    # The whole command's process, DAgger's rollouts included.
    with torch_threads(threads), run_errors():
        try:
            extra: dict[str, Any] = {"on_epoch_end": [tracker.sync]} if tracker is not None else {}
            if config.probe_every:  # the closed-loop probe drives the policy: a hook from the layer above train
                extra["eval_hooks"] = probe_hooks(config)
            shown = {"log": None, "progress": False} if quiet else {"log": typer.echo}
            path = run_dagger(config, out, rounds=dagger, **shown) if dagger else train(config, out, **shown, **extra)
        except ConfigError as e:  # e.g. --device cuda without a GPU
            raise _bad_value(e) from None
        except DemosError as e:  # e.g. changed since the run in --out started
            raise typer.BadParameter(str(e), param_hint="--demos") from None
        except TrackingError as e:  # a store that failed while the run trained
            raise typer.BadParameter(str(e), param_hint="--log") from None
    if tracker is not None:
        try:
            tracker.sync()  # a run that was already done, or DAgger's, mirrored whole
            tracker.close()
        except TrackingError as e:  # e.g. a store MLflow refuses
            raise typer.BadParameter(str(e), param_hint="--log") from None
        for line in tracker.where():
            typer.echo(line)
    typer.echo(f"run: {path}")
    if not quiet:
        typer.echo(final_test_error(RunDir(path)))


WORLD_RUN_SETTINGS = ("algo", "demos", "seeds", "epochs", "lr", "data_seed", "device")
"""The options of `lcil train` a run in another world than Warsaw takes (with `--level`)."""


def _train_in_another_world(
    world: str, level: str | None, settings: dict, out: str, *, preset: str | None, dagger: int, log: str | None
) -> None:
    """`lcil train --world babyai ...`: the run `lcil world-train` trains, from `lcil train`'s options."""
    if world not in WORLDS:
        raise typer.BadParameter(f"unknown world {world!r}; worlds: {', '.join(WORLDS)}", param_hint="--world")
    warsaw_only = [k for k in settings if k not in WORLD_RUN_SETTINGS]
    warsaw_only += [name for name, given in (("preset", preset), ("dagger", dagger), ("log", log)) if given]
    if warsaw_only:
        shown = ", ".join(option_name(k) for k in warsaw_only)
        raise typer.BadParameter(
            f"{shown}: Warsaw's option{'s' if len(warsaw_only) > 1 else ''}, not a {world} run's; a {world} run "
            f"takes --level and {', '.join(option_name(k) for k in WORLD_RUN_SETTINGS)} "
            f"(`lcil world-train --help` has the rest; its grids: `lcil reproduce --preset {world}`)",
            param_hint="--world",
        )
    raw = settings.get("demos", "1000")
    try:
        demos = int(raw)
    except ValueError:
        raise typer.BadParameter(
            f"in {world} --demos counts the expert's episodes (e.g. 10000), not a file: got {raw!r}",
            param_hint="--demos",
        ) from None
    train_world_run(
        world=world,
        level=level or "BabyAI-GoToRedBallGrey-v0",
        algo=settings["algo"],
        demos=demos,
        out=out,
        seeds=settings.get("seeds", 3),
        epochs=settings.get("epochs", 20),
        lr=settings.get("lr", 1e-3),
        data_seed=settings.get("data_seed", 0),
        device=settings.get("device", "auto"),
    )


def _demos(settings: dict) -> Demos | None:
    """`--demos`' demonstrations (None without it), read once here so that bad ones are a usage
    error before anything is written; `--trajectories` left out takes all of them (the fewest
    any behaviour of the experiment has)."""
    if not settings.get("demos"):
        return None
    try:
        demos = load_demos(settings["demos"])
        if "trajectories" not in settings and settings["experiment"] in EXPERIMENTS:  # else make_config names it
            behaviors: list[str] = functools.reduce(operator.iadd, experiment_behaviors(settings["experiment"]), [])
            demos.check_covers(behaviors, 2)  # one to train on, one to test on
            settings["trajectories"] = min(demos.count(b) for b in behaviors)
    except DemosError as e:
        raise typer.BadParameter(str(e), param_hint="--demos") from None
    return demos


def _check_demos(demos: Demos, config: TrainConfig) -> None:
    train_ids, test_ids = experiment_behaviors(config.experiment)
    try:
        demos.check_covers(train_ids + test_ids, config.trajectories)
    except DemosError as e:
        raise typer.BadParameter(str(e), param_hint="--demos") from None
    behaviors = train_ids + test_ids
    typer.echo(
        f"demos: {demos.source} ({demos.kind}): {config.trajectories} episodes of each of the {len(behaviors)} "
        f"behaviours of {config.experiment}, sha256 {demos.sha256[:12]}"
    )


def _tracker(name: str | None, out: str) -> Trackers | None:
    """`--log`'s tracker (None without one); a usage error for an unknown or missing one."""
    if name is None:
        return None

    try:
        return make_tracker(name, out)
    except TrackingError as e:
        raise typer.BadParameter(str(e), param_hint="--log") from None


def final_test_error(run: RunDir) -> str:
    """`test_mse at epoch 50 (mean of 5 seeds): 0.0123`, from the run's last epoch."""
    rows = run.read_metrics()
    if not rows:
        return f"no epochs trained: {run.metrics} is missing or empty"
    last = max(r["epoch"] for r in rows)
    values = [r.get("test_mse") for r in rows if r["epoch"] == last]
    finite = [v for v in values if isinstance(v, (int, float))]  # metrics.jsonl writes a non-finite one as null
    if len(finite) < len(values):
        return f"test_mse at epoch {last}: not finite for {len(values) - len(finite)} of {len(values)} seeds"
    return f"test_mse at epoch {last} (mean of {len(values)} seeds): {sum(finite) / len(finite):.4f}"


def _bad_value(e: ConfigError) -> typer.BadParameter:
    """A usage error (exit 2) naming the option of the setting at fault."""
    return typer.BadParameter(str(e), param_hint=option_name(e.field) if e.field else None)


@app.command("lang-stats")
def lang_stats(
    json: bool = typer.Option(False, "--json", help="Print the statistics as JSON."),
    seed: int = typer.Option(0, min=0, help="Sentence-split seed of the BLEU statistic."),
    grammar: str = typer.Option(None, help="Grammar file (default: the shipped warsaw.bnf)."),
) -> None:
    """Print the instruction language's statistics beside the thesis's (§7.2.2, §9.2)."""

    try:
        text = lang_stats_report(as_json=json, seed=seed, grammar=grammar)
    except GrammarError as e:
        raise typer.BadParameter(str(e), param_hint="--grammar") from None
    typer.echo(text)


@app.command()
def world(
    out: str = typer.Option(..., help="Output folder: <collection>/<name>.npz per behaviour, and map.png."),
    n: int = typer.Option(100, min=1, help="Demonstrations per behaviour (the thesis: 100)."),
    seed: int = typer.Option(0, min=0, help="Seed of the starts; the same seed gives the same files."),
    quiet: bool = typer.Option(
        False, "--quiet", "-q", help="No progress (bars or lines): only errors and the final path."
    ),
) -> None:
    """Generate the demonstration set (17 behaviours × n: the thesis's 9, the recombination and transfer splits' 8)
    and draw the map with the expert's routes."""

    _check_out(out)
    summary = write_world(out, n=n, seed=seed, log=None if quiet else typer.echo)
    if quiet:
        typer.echo(f"map: {summary['map']}")


@app.command("export")
def export_command(
    format: str = typer.Option("minari", "--format", help="Output format: minari (a Minari dataset)."),
    out: str = typer.Option(
        "lcil/warsaw-expert-v0",
        "--out",
        help="The Minari dataset id to write, e.g. lcil/warsaw-expert-v0 (under MINARI_DATASETS_PATH; "
        "--world babyai: lcil/babyai-<level>-v0 by default).",
    ),
    behavior: list[str] = typer.Option(
        None,
        "--behavior",
        help="A behaviour id to export (repeat it); default: all 17 (the thesis's 9, the "
        "recombination and transfer splits' 8).",
    ),
    n: int = typer.Option(10, min=1, help="Demonstrations per behaviour."),
    seed: int = typer.Option(0, min=0, help="Seed of the starts (as lcil world) and of the instructions."),
    features: str = typer.Option(
        "pose",
        help="The env's observation features: pose, beams or ego (the pose, "
        "the beams and the lane under the car: what --observation ego learners read).",
    ),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing dataset of that id."),
    world: str = typer.Option(
        "warsaw", help="warsaw (the expert's routes) or babyai (the bot's solved episodes of --level; extra babyai)."
    ),
    level: str = typer.Option(None, help="babyai: the level, e.g. BabyAI-GoToLocal-v0 (default GoToRedBallGrey)."),
) -> None:
    """Write the expert's demonstrations, with their instructions, as a dataset for other tools (Minari)."""

    if format != "minari":
        raise typer.BadParameter(f"unknown format {format!r}; formats: minari", param_hint="--format")
    if world != "warsaw":
        out, dataset = _export_world(
            world, level, out, n=n, seed=seed, overwrite=overwrite, behavior=behavior, features=features
        )
    else:
        dataset = _export_warsaw(out, level, n=n, seed=seed, overwrite=overwrite, behavior=behavior, features=features)
    typer.echo(
        f"minari dataset {out}: {dataset.total_episodes} episodes, {dataset.total_steps} steps "
        f"(minari.load_dataset({out!r}))"
    )


def _export_warsaw(
    out: str, level: str | None, *, n: int, seed: int, overwrite: bool, behavior: list[str], features: str
) -> Any:
    """`lcil export`: the Warsaw expert's demonstrations of the chosen behaviours; the dataset."""
    if level is not None:
        raise typer.BadParameter("--level is a BabyAI level: give it with --world babyai", param_hint="--level")
    if features not in BUILTIN_FEATURES:
        raise typer.BadParameter(
            f"unknown features {features!r}; features: {', '.join(BUILTIN_FEATURES)}", param_hint="--features"
        )
    try:
        return export_minari(
            out, behaviors=behavior or None, n=n, seed=seed, features=features, overwrite=overwrite, log=typer.echo
        )
    except UnknownBehaviorError as e:
        raise typer.BadParameter(str(e), param_hint="--behavior") from None
    except ExportError as e:
        raise typer.BadParameter(str(e), param_hint="--out") from None


def _export_world(
    world: str, level: str | None, out: str, *, n: int, seed: int, overwrite: bool, behavior: list[str], features: str
) -> tuple[str, Any]:
    """`lcil export --world babyai`: the bot's episodes of a level, the very ones its runs train on;
    the dataset's id (the level's by default) and the dataset."""
    if world != "babyai":
        raise typer.BadParameter(f"unknown world {world!r}; worlds: {', '.join(WORLDS)}", param_hint="--world")
    if behavior or features != "pose":
        raise typer.BadParameter(
            "--behavior and --features are Warsaw's; a BabyAI export takes --level", param_hint="--world"
        )
    if out == DEFAULT_DATASET_ID:
        out = f"lcil/babyai-{(level or 'BabyAI-GoToRedBallGrey-v0').removeprefix('BabyAI-').lower()}"
    try:
        level_id = level or "BabyAI-GoToRedBallGrey-v0"
        return out, export_babyai_minari(out, level_id, n=n, seed=seed, overwrite=overwrite, log=typer.echo)
    except WorldUnavailableError as e:
        raise typer.BadParameter(str(e), param_hint="--world") from None
    except WorldError as e:
        raise typer.BadParameter(str(e), param_hint="--level") from None
    except ExportError as e:
        raise typer.BadParameter(str(e), param_hint="--out") from None


# --- driving from a sentence -----------------------------------------------------------------


def _load_policy(run: str, seed: int, unknown: str) -> Policy:
    """The run's policy of one seed, or a usage error naming what is wrong."""

    try:
        check_policy(unknown)
    except UnknownPolicyError as e:
        raise typer.BadParameter(str(e), param_hint="--unknown") from None
    if not RunDir(run).checkpoint.exists():
        raise typer.BadParameter(f"{run} is not a trained run folder (no {RunDir.CHECKPOINT})", param_hint="--run")
    try:
        return Policy.load(run, seed=seed, unknown=unknown)
    except SeedNotInRunError as e:
        raise typer.BadParameter(str(e), param_hint="--seed") from None
    except CheckpointError as e:
        raise typer.BadParameter(str(e), param_hint="--run") from None


def _stdin_instructions() -> str:
    """Standard input, at most a little more than `MAX_INSTRUCTIONS` long lines of it."""
    if sys.stdin.isatty():
        typer.echo("type the instructions, one per line; end with Ctrl-D", err=True)
    return sys.stdin.read(1000 * (MAX_INSTRUCTIONS + 1))


@app.command()
def drive(
    sentences: list[str] = typer.Argument(
        None,
        metavar="SENTENCE",
        help="The instruction, in your own words; several step instructions are given one at a "
        "time, the next when the car completes the step before. None or '-': one per line on "
        "standard input.",
    ),
    run: str = typer.Option(..., help="A trained run folder (lcil train --out)."),
    seed: int = typer.Option(0, help="Which of the run's seeds drives; also draws the start."),
    start: str = typer.Option(
        None,
        help="Start on this lane (its entry, e.g. alley_east:W) or at 'x,y,θ' "
        "(px, px, radians); default: drawn from the behaviour's start distribution. With several "
        "instructions a lane only; default: a lane drawn with --seed whose route the steps allow.",
    ),
    out: str = typer.Option("drive.gif", help="The animation (GIF); a PNG still of the path is written beside it."),
    unknown: str = typer.Option(
        DEFAULT_POLICY,
        help="Unknown words: auto (encoder where the pretrained encoder is installed, else "
        "spelling), refuse (name the word), drop, spelling (respell misspellings, drop other "
        "words), vector (nearest word by the pretrained encoder), encoder (nearest known "
        "sentence by it). Every changed word is printed.",
    ),
    behavior: str = typer.Option(
        None, help="Judge against this behaviour id instead of the one the sentence is read as."
    ),
) -> None:
    """Drive a trained policy from a sentence (or several, turn by turn); write a GIF and a still, print the verdict."""

    try:
        given = instructions_from(sentences, None if sentences and sentences != ["-"] else _stdin_instructions())
    except StepError as e:
        raise typer.BadParameter(str(e), param_hint="SENTENCE") from None
    for path in (Path(out), Path(out).with_suffix(".png")):
        if path.is_dir():
            raise typer.BadParameter(
                f"{path} is a folder; --out names the animation's file (e.g. {Path(out) / 'drive.gif'})",
                param_hint="--out",
            )
        check_writable(path)
    if len(given) > 1 and behavior is not None:
        raise typer.BadParameter(
            "several instructions are judged step by step, not as a behaviour", param_hint="--behavior"
        )
    policy = _load_policy(run, seed, unknown)
    result: Drive | StepDrive
    try:
        if len(given) == 1:
            result = drive_sentence(policy, given[0], seed=seed, start=start, behavior=behavior)
        else:
            result = StepDrive(policy, given, seed=seed, start=start).run()
    except OutOfVocabularyError as e:
        hint = f"; did you mean {e.suggestion!r}?" if e.suggestion else ""
        raise typer.BadParameter(
            f"word {e.word!r} is not in this run's vocabulary{hint} Pass --unknown drop, spelling, "
            "vector or encoder to drive it anyway.",
            param_hint="SENTENCE",
        ) from None
    except NoKnownWordError as e:
        raise typer.BadParameter(str(e), param_hint="SENTENCE") from None
    except StartError as e:
        raise typer.BadParameter(str(e), param_hint="--start") from None
    except StepError as e:
        raise typer.BadParameter(str(e), param_hint="SENTENCE") from None
    except UnknownBehaviorError as e:
        raise typer.BadParameter(str(e), param_hint="--behavior") from None
    except EncoderUnavailableError as e:
        raise typer.BadParameter(str(e), param_hint="--unknown") from None
    except ValueError as e:  # e.g. an instruction with no words
        raise typer.BadParameter(str(e), param_hint="SENTENCE") from None
    try:
        gif = write_gif(result, out)
        still = write_still(result, Path(out).with_suffix(".png"))
    except OSError as e:
        if e.errno not in UNWRITABLE:
            raise
        raise typer.BadParameter(f"cannot write {e.filename or out}: {e.strerror or e}", param_hint="--out") from None
    typer.echo(result.describe())
    typer.echo(f"animation: {gif} ({result.steps if isinstance(result, Drive) else result.steps_driven} steps)")
    typer.echo(f"still: {still}")


@app.command()
def serve(
    run: str = typer.Option(..., help="A trained run folder (lcil train --out)."),
    seed: int = typer.Option(0, help="Which of the run's seeds drives; also draws the starts."),
    unknown: str = typer.Option(
        DEFAULT_POLICY, help="Unknown words: auto, refuse, drop, spelling, vector or encoder (as lcil drive)."
    ),
    host: str = typer.Option("127.0.0.1", help="Address to listen on (default: this machine only)."),
    port: int = typer.Option(8765, min=0, max=65535, help="Port (0: any free one)."),
) -> None:
    """A local web page: type an instruction (or, turn by turn, the next step while it drives), watch the car."""

    policy = _load_policy(run, seed, unknown)
    try:
        server = make_server(DriveApp(policy, run, seed), host, port)
    except OSError as e:
        raise typer.BadParameter(f"cannot listen on {host}:{port} ({e.strerror or e})", param_hint="--port") from None
    host_name, port_number = server.server_address[:2]
    shown = host_name.decode() if isinstance(host_name, bytes) else host_name
    typer.echo(f"serving {run} on http://{shown}:{port_number}/ (Ctrl-C stops)")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
