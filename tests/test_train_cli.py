"""`lcil train`: its options are TrainConfig's fields, their help is the fields' docstrings,
an option left out is the preset's value, a bad value is a usage error naming the option."""

import dataclasses
import re
import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

import lcil
import lcil.cli.commands
from lcil.cli import app
from lcil.cli.options import field_docs, option_name, scalar_fields
from lcil.registry import ALGORITHMS
from lcil.train import RunDir, TrainConfig

OLD_OPTIONS = (
    "--algo",
    "--experiment",
    "--out",
    "--preset",
    "--seeds",
    "--epochs",
    "--lr",
    "--trajectories",
    "--device",
    "--threads",
    "--dagger",
)


def _train_command():
    return typer.main.get_command(app).commands["train"]


def _plain(text: str) -> str:
    """Help text without the boxes and the line wrapping."""
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", text).split())


def test_every_field_has_a_docstring():
    assert set(field_docs(TrainConfig)) == {f.name for f in dataclasses.fields(TrainConfig)}
    assert field_docs(TrainConfig)["batch_size"] == "Samples per batch per seed (Table 6.1)."


def test_the_options_are_the_config_fields():
    params = {opt: p for p in _train_command().params for opt in p.opts}
    for opt in OLD_OPTIONS:
        assert opt in params, opt
    fields = dict(scalar_fields(TrainConfig))
    assert "betas" not in fields  # a tuple: config-only
    docs = {**field_docs(TrainConfig), **TrainConfig.option_help()}
    for name in fields:
        assert params[option_name(name)].help == docs[name]
    assert all(algo in params["--algo"].help for algo in ALGORITHMS)  # read from the registry
    assert {"--batch-size", "--sentence-loss", "--teacher-forcing", "--word-vector-corpus"} <= set(params)
    assert params["--preset"].default is None and "quick (default" in params["--preset"].help  # Warsaw's
    assert params["--dagger"].default == 0
    # --experiment is Warsaw's: a run there refuses to start without it, one in BabyAI takes a level instead
    assert params["--algo"].required and not params["--experiment"].required and params["--out"].required
    help_text = _plain(CliRunner().invoke(app, ["train", "--help"]).output)
    assert "--batch-size" in help_text and "Samples per batch per seed (Table 6.1)." in help_text


def test_left_out_options_take_the_presets_values(tmp_path, monkeypatch):
    got = {}

    def fake_train(config, out, log=None):
        got["config"], got["out"], got["log"] = config, out, log
        return out

    monkeypatch.setattr(lcil.cli.commands, "train", fake_train)
    result = CliRunner().invoke(
        app,
        [
            "train",
            "--algo",
            "lcil",
            "--experiment",
            "composite-ambiguous",
            "--preset",
            "smoke",
            "--batch-size",
            "64",
            "--sentence-loss",
            "ce",
            "--out",
            str(tmp_path),
        ],
    )
    assert result.exit_code == 0, result.output
    c = got["config"]
    assert (c.batch_size, c.sentence_loss) == (64, "ce")  # given
    assert (c.epochs, c.trajectories, c.step_stride, c.lr) == (3, 4, 10, 1e-3)  # the smoke preset's
    assert (c.seeds, c.hidden, c.device) == (10, 128, "auto")  # TrainConfig's defaults
    assert got["log"] is not None  # one line per epoch where no bar is shown
    assert "no epochs trained" in result.output  # the fake trained nothing, and the command says so


@pytest.mark.parametrize(
    "option,value,says",
    [
        ("--algo", "gail", "valid: bc"),
        ("--experiment", "multi", "valid: multi-confusion"),
        ("--preset", "huge", "thesis, tuned, quick, drive, generalise, smoke"),
        ("--lr", "0", "lr must be > 0"),
        ("--batch-size", "1", "batch_size must be >= 2"),
        ("--teacher-forcing", "2", "teacher_forcing must be in [0, 1]"),
        ("--sentence-loss", "l1", "valid: mse, ce"),
        ("--device", "tpu", "valid: cpu, cuda, auto"),
        ("--trajectories", "1", "trajectories must be >= 2"),
        ("--behavior-weight", "-1", "behavior_weight must be >= 0"),
        ("--sentences-per-trajectory", "0", "sentences_per_trajectory must be >= 1"),
        ("--word-vector-corpus", "web", "valid: all, train"),
        ("--threads", "0", "threads must be >= 1"),
        ("--dagger", "-1", "rounds must be >= 0"),
        ("--world", "babyai", "--experiment, --preset: Warsaw's options, not a babyai run's"),
        ("--world", "mars", "worlds: warsaw, babyai"),
    ],
)
def test_a_bad_value_is_a_usage_error_naming_its_option(tmp_path, option, value, says):
    args = {"--algo": "bc", "--experiment": "multi-confusion", "--preset": "smoke", "--out": str(tmp_path / "x")}
    args[option] = value
    result = CliRunner().invoke(app, ["train"] + [x for kv in args.items() for x in kv])
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)  # no traceback
    text = _plain(result.output)
    assert f"Invalid value for {option}" in text and says in text and value in text
    assert not (tmp_path / "x").exists()  # refused before anything is written


@pytest.mark.slow  # `lcil train` in a child process
def test_train_through_a_pipe_prints_one_line_per_epoch_and_the_final_error(tmp_path):
    """Unattended (a log file, nohup, a cluster job): no bar, but a line per epoch."""
    out = tmp_path / "run"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "lcil.cli",
            "train",
            "--algo",
            "cil",
            "--experiment",
            "multi-confusion",
            "--preset",
            "smoke",
            "--seeds",
            "2",
            "--epochs",
            "3",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    epochs = [line for line in lines if line.startswith("epoch ")]
    assert [line.split()[1] for line in epochs] == ["1/3", "2/3", "3/3"]
    assert all("train_loss" in line and "test_mse" in line and "s left" in line for line in epochs)
    rows = RunDir(out).read_metrics()
    final = sum(r["test_mse"] for r in rows if r["epoch"] == 3) / 2
    assert lines[-1] == f"test_mse at epoch 3 (mean of 2 seeds): {final:.4f}"
    assert f"test_mse {final:.4f}" in epochs[-1]


def test_version_and_python_dash_m():
    assert CliRunner().invoke(app, ["--version"]).output.strip() == f"lcil {lcil.__version__}"
    res = subprocess.run([sys.executable, "-m", "lcil", "--version"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == f"lcil {lcil.__version__}", res.stderr
