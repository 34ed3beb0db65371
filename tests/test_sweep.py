"""`lcil sweep`: the search space per algorithm, pruning, the best trial as `lcil train` flags,
resuming after a SIGKILL, and bad input as usage errors."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

optuna = pytest.importorskip("optuna")

from lcil.cli import app  # noqa: E402
from lcil.experiments import sweep as sweep_module  # noqa: E402
from lcil.experiments.ray_grid import RayExecutor  # noqa: E402
from lcil.experiments.sweep import Objective, SweepConfig, SweepError, objective_named, run_sweep, search_space  # noqa: E402
from lcil.train import RunDir, TrainConfig  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")
SMOKE = ["--experiment", "multi-confusion", "--preset", "smoke"]


def _plain(text: str) -> str:
    """CLI output without rich's boxes and line wrapping."""
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", text).split())


def _names(algo):
    return {d.name for d in search_space(algo)}


def test_the_search_space_is_what_each_algorithm_reads():
    assert _names("bc") == {"lr", "hidden"}
    assert _names("elcil") == {"lr", "hidden", "gru_hidden"}
    assert _names("lcil") == {"lr", "hidden", "gru_hidden", "teacher_forcing", "sentence_weight"}
    assert _names("elcil-f") == _names("elcil") | {"freeze_after_epochs"}
    assert _names("lcil-f") == _names("lcil") | {"freeze_patience"}
    assert _names("lcil-wm") == _names("lcil") | {"world_model_weight"}
    for d in search_space("lcil-wm"):  # every searched value is one TrainConfig accepts
        value = d.choices[0] if d.kind == "choice" else type(d.low)(d.low) if d.kind != "int" else int(d.low)
        TrainConfig(algo="lcil-wm", **{d.name: value})


def test_the_objective_is_a_metric_column_averaged_over_seeds():
    rows = [
        {"epoch": 1, "seed": 0, "test_mse": 0.4, "probe_success": 0.5},
        {"epoch": 1, "seed": 1, "test_mse": 0.2, "probe_success": 0.0},
        {"epoch": 2, "seed": 0, "test_mse": 0.1, "probe_success": 1.0},
    ]
    assert Objective().epoch_values(rows) == pytest.approx({1: 0.3, 2: 0.1})
    probe = objective_named("probe_success")
    assert probe.direction == "maximize" and probe.epoch_values(rows) == pytest.approx({1: 0.25, 2: 1.0})
    assert objective_named("new_word_mse").direction == "minimize"
    nan = [{"epoch": 1, "seed": 0, "test_mse": None}, {"epoch": 1, "seed": 1, "test_mse": 0.2}]
    assert np.isnan(Objective().epoch_values(nan)[1])  # a seed that diverged spoils its epoch
    with pytest.raises(SweepError, match="'nope' is not a metric of this run; its metrics: probe_success, test_mse"):
        Objective("nope").epoch_values(rows)


def test_a_probe_objective_skips_the_epochs_the_probe_did_not_run():
    rows = [
        {"epoch": 1, "seed": 0, "test_mse": 0.4},
        {"epoch": 1, "seed": 1, "test_mse": 0.2},
        {"epoch": 2, "seed": 0, "test_mse": 0.1, "probe_train_success": 0.5},
        {"epoch": 2, "seed": 1, "test_mse": 0.3, "probe_train_success": 1.0},
    ]
    probe = objective_named("probe_train_success")
    assert probe.direction == "maximize" and probe.epoch_values(rows) == pytest.approx({2: 0.75})
    assert probe.epoch_values(rows[:2]) == {}  # not probed yet: nothing to report
    with pytest.raises(SweepError, match="'confusion_test_mse' is not a metric of this run"):
        Objective("confusion_test_mse").epoch_values(rows)  # any other column must be in every row


def test_the_probe_settings_reach_every_trial_and_the_study_identity(tmp_path):
    plain = SweepConfig(algo="lcil", experiment="recombination", trials=2, out=tmp_path / "a", preset="smoke")
    probed = SweepConfig(
        algo="lcil",
        experiment="recombination",
        trials=2,
        out=tmp_path / "b",
        preset="smoke",
        probe_every=10,
        probe_episodes=5,
        objective=objective_named("probe_train_success"),
    )
    assert (plain.base_config().probe_every, probed.base_config().probe_every) == (0, 10)
    assert probed.base_config(lr=1e-4).probe_episodes == 5
    assert "probe_every" not in plain.identity() and probed.identity()["probe_every"] == 10


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    cfg = SweepConfig(algo="elcil", experiment="multi-confusion", trials=3, out=out, preset="smoke", epochs=2, seeds=2)
    lines = []
    return cfg, run_sweep(cfg, say=lines.append), lines


@pytest.mark.slow
def test_every_trial_reports_each_epoch_and_keeps_its_run(finished_sweep):
    cfg, result, lines = finished_sweep
    study = optuna.load_study(study_name="lcil-sweep", storage=f"sqlite:///{cfg.out / 'study.db'}")
    trials = study.get_trials()
    assert result.finished == 3 and len(trials) == 3 and len(lines) == 3
    for t in trials:
        assert t.state == optuna.trial.TrialState.COMPLETE  # too few trials for the median rule to start
        run = cfg.out / t.user_attrs["run"]
        rows = RunDir(run).read_metrics()
        per_epoch = {e: sum(r["test_mse"] for r in rows if r["epoch"] == e) / 2 for e in (1, 2)}
        assert t.intermediate_values == pytest.approx(per_epoch)
        assert t.value == pytest.approx(per_epoch[2])
        assert TrainConfig.from_dict(json.loads((run / "config.json").read_text())).to_dict() == t.user_attrs["config"]
    assert result.best_value == min(t.value for t in trials)


@pytest.mark.slow
def test_the_best_trial_prints_as_flags_lcil_train_takes(finished_sweep, tmp_path):
    cfg, result, _ = finished_sweep
    res = CliRunner().invoke(
        app,
        ["sweep", "--algo", "elcil", *SMOKE, "--trials", "3", "--out", str(cfg.out), "--epochs", "2", "--seeds", "2"],
    )
    assert res.exit_code == 0, res.output
    (line,) = [ln for ln in res.output.splitlines() if ln.startswith("train it: ")]
    argv = shlex.split(line.removeprefix("train it: "))
    assert argv[:2] == ["lcil", "train"] and argv[-2:] == ["--out", "RUN_FOLDER"]
    assert "--lr" in argv  # the searched settings are there, not only the fixed ones
    run = tmp_path / "best"
    trained = CliRunner().invoke(app, [*argv[1:-1], str(run)])
    assert trained.exit_code == 0, trained.output
    assert json.loads((run / "config.json").read_text()) == result.best_config.to_dict()
    # The same numbers as the trial's own run (same config, same seeds).
    ours = [r["test_mse"] for r in RunDir(run).read_metrics()]
    theirs = [r["test_mse"] for r in RunDir(result.best_run).read_metrics()]
    assert ours == theirs


@pytest.mark.slow  # an Optuna study of two trainings
def test_pruned_trials_stop_early_and_count_as_finished(tmp_path, monkeypatch):
    monkeypatch.setattr(
        sweep_module, "make_pruner", lambda cfg, optuna: optuna.pruners.ThresholdPruner(upper=0.0, n_warmup_steps=2)
    )
    cfg = SweepConfig(
        algo="bc", experiment="multi-confusion", trials=2, out=tmp_path / "s", preset="smoke", epochs=4, seeds=2
    )
    result = run_sweep(cfg)
    study = optuna.load_study(study_name="lcil-sweep", storage=f"sqlite:///{cfg.out / 'study.db'}")
    assert result.finished == 2 and result.best_config is None
    for t in study.get_trials():
        assert t.state == optuna.trial.TrialState.PRUNED
        assert sorted(t.intermediate_values) == [1, 2]  # prunable from its second epoch on, as the median rule
        rd = RunDir(cfg.out / t.user_attrs["run"])
        assert not rd.is_done and {r["epoch"] for r in rd.read_metrics()} == {1, 2}


@pytest.mark.parametrize(
    "args,option,message",
    [
        (["--algo", "dagger", *SMOKE, "--trials", "2"], "--algo", "unknown algorithm 'dagger'"),
        (["--algo", "lcil", *SMOKE, "--trials", "0"], "--trials", "must be >= 1"),
        (
            ["--algo", "lcil", "--experiment", "nope", "--preset", "smoke", "--trials", "2"],
            "--experiment",
            "unknown experiment",
        ),
        (
            ["--algo", "lcil", "--experiment", "multi-confusion", "--preset", "huge", "--trials", "2"],
            "--preset",
            "unknown preset",
        ),
        (["--algo", "lcil", *SMOKE, "--trials", "2", "--direction", "up"], "--direction", "unknown direction"),
        (
            ["--algo", "lcil", *SMOKE, "--trials", "2", "--objective", "probe_train_success"],
            "--probe-every",
            "'probe_train_success' is the closed-loop probe's: it needs --probe-every K",
        ),
    ],
)
def test_bad_input_is_a_usage_error(args, option, message, tmp_path):
    res = CliRunner().invoke(app, ["sweep", *args, "--out", str(tmp_path / "s")])
    assert res.exit_code == 2, res.output
    assert option in res.output and message in _plain(res.output), res.output
    assert not (tmp_path / "s").exists()


def test_without_optuna_it_is_a_usage_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "optuna", None)  # import optuna now raises ImportError
    res = CliRunner().invoke(app, ["sweep", "--algo", "lcil", *SMOKE, "--trials", "2", "--out", str(tmp_path / "s")])
    assert res.exit_code == 2 and 'lcil sweep needs Optuna: pip install "lcil[optuna]"' in _plain(res.output), (
        res.output
    )


@pytest.mark.slow
def test_a_folder_of_another_sweep_is_refused(finished_sweep):
    cfg, _, _ = finished_sweep
    res = CliRunner().invoke(
        app, ["sweep", "--algo", "bc", *SMOKE, "--trials", "3", "--out", str(cfg.out), "--epochs", "2", "--seeds", "2"]
    )
    assert res.exit_code == 2 and "holds another sweep (algo: folder has 'elcil', asked 'bc')" in _plain(res.output), (
        res.output
    )


def _study_state(db: Path) -> tuple[int, list]:
    study = optuna.load_study(study_name="lcil-sweep", storage=f"sqlite:///{db}")
    trials = study.get_trials(deepcopy=False)
    done = sum(t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED) for t in trials)
    return done, trials


#: `lcil sweep` with the second trial held (asleep) once it has checkpointed 2 of its epochs, so
#: the test kills it mid-trial however loaded the machine is, instead of racing its training.
_HELD_SWEEP = """
import pathlib, sys, time
from lcil.cli import app
from lcil.train.rundir import RunDir
marker, runs, save = pathlib.Path(sys.argv[1]), [], RunDir.save_checkpoint
def save_then_hold(self, state, metrics=None):
    save(self, state, metrics)
    if self.path not in runs:
        runs.append(self.path)
    if len(runs) >= 2 and metrics and max(r["epoch"] for r in metrics) >= 2:
        marker.write_text(self.path.name)
        time.sleep(3600)
RunDir.save_checkpoint = save_then_hold
app(args=sys.argv[2:], prog_name="lcil")
"""


@pytest.mark.slow
def test_a_killed_sweep_resumes_to_its_trials(tmp_path):
    out = tmp_path / "s"
    db = out / "study.db"
    marker = tmp_path / "held"
    args = ["sweep", "--algo", "elcil", *SMOKE, "--trials", "3", "--out", str(out), "--epochs", "6", "--seeds", "2"]
    cmd = [sys.executable, "-m", "lcil", *args]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", _HELD_SWEEP, str(marker), *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 600
    while not marker.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    held = marker.exists()
    proc.kill()  # SIGKILL: no handler of the sweep runs
    _, err = proc.communicate()
    assert held, f"the second trial never checkpointed 2 epochs (exit {proc.returncode}): {err[-2000:]}"
    done, trials = _study_state(db)
    assert done == 1
    (killed_run,) = [t for t in trials if t.state == optuna.trial.TrialState.RUNNING]
    assert Path(killed_run.user_attrs["run"]).name == marker.read_text()
    rd = RunDir(out / killed_run.user_attrs["run"])
    before = rd.metrics.read_text()
    assert {r["epoch"] for r in rd.read_metrics()} == {1, 2}

    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert f"trial {killed_run.number} was interrupted" in rerun.stdout
    done, trials = _study_state(db)
    assert done == 3
    states = {t.number: t.state for t in trials}
    assert states[killed_run.number] == optuna.trial.TrialState.FAIL
    finished = [t for t in trials if t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)]
    assert len({json.dumps(t.params, sort_keys=True) for t in finished}) == 3  # no finished trial's settings again
    (retry,) = [t for t in trials if t.number > killed_run.number and t.params == killed_run.params]
    assert retry.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    assert retry.user_attrs["run"] == killed_run.user_attrs["run"]
    # The retried trial resumed the run folder: its earlier epochs are the killed run's rows.
    after = RunDir(out / retry.user_attrs["run"]).metrics.read_text()
    assert after.startswith(before) and len(after) > len(before)


@pytest.mark.slow
def test_the_sweep_runs_on_the_ray_executor(tmp_path):
    ray = pytest.importorskip("ray")
    # "local": a cluster of its own, never one another test (or `ray start`) left on this machine
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        cfg = SweepConfig(
            algo="bc",
            experiment="multi-confusion",
            trials=3,
            out=tmp_path / "s",
            preset="smoke",
            epochs=2,
            seeds=2,
            parallel=2,
        )
        lines = []
        result = run_sweep(cfg, say=lines.append, executor=RayExecutor())
    finally:
        ray.shutdown()
    done, trials = _study_state(cfg.out / "study.db")
    assert done == 3 and len(trials) == 3  # a batch of 2, then one of the 1 left
    for t in trials:
        assert t.state == optuna.trial.TrialState.COMPLETE and sorted(t.intermediate_values) == [1, 2]
        assert RunDir(cfg.out / t.user_attrs["run"]).is_done
    assert result.best_config is not None


@pytest.mark.slow
def test_the_freezing_rule_itself_can_be_searched(tmp_path):
    assert sweep_module.freezing_variants("lcil") == ["lcil", "lcil-f"]
    assert sweep_module.freezing_variants("elcil-f") == ["elcil", "elcil-f"]
    assert sweep_module.freezing_variants("lcil-wm") == ["lcil-wm"]
    cfg = SweepConfig(
        algo="elcil",
        experiment="multi-confusion",
        trials=4,
        out=tmp_path / "s",
        preset="smoke",
        epochs=3,
        seeds=2,
        search_freezing=True,
        prune=False,
    )
    run_sweep(cfg)
    _, trials = _study_state(cfg.out / "study.db")
    assert {t.params["algo"] for t in trials} == {"elcil", "elcil-f"}  # both drawn (sampler seed 0)
    for t in trials:
        config = t.user_attrs["config"]
        assert config["algo"] == t.params["algo"]
        # The rule's own setting is searched exactly when the variant drawn has that rule.
        assert ("freeze_after_epochs" in t.params) == (t.params["algo"] == "elcil-f")
        if t.params["algo"] == "elcil-f":
            assert (
                1 <= config["freeze_after_epochs"] <= 2
                and "frozen" in RunDir(cfg.out / t.user_attrs["run"]).read_metrics()[0]
            )
