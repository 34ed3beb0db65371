"""`lcil train --log tensorboard`: every per-epoch metric of metrics.jsonl and the config,
read back from the written event files."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.train.rundir import RunDir

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _events(run: RunDir, seed: int) -> EventAccumulator:
    """One seed's TensorBoard run: its own folder, so that TensorBoard overlays the seeds."""
    acc = EventAccumulator(str(run.tensorboard / f"seed_{seed}"), size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return acc


def _train(out, *extra):
    args = [
        "train",
        "--algo",
        "bc",
        "--experiment",
        "multi-confusion",
        "--preset",
        "smoke",
        "--seeds",
        "2",
        "--out",
        str(out),
        "--device",
        "cpu",
        "--log",
        "tensorboard",
        *extra,
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return RunDir(out)


@pytest.mark.slow  # TensorBoard, and a training run resumed
def test_every_metric_and_the_config_are_mirrored_and_a_resumed_run_gets_one_log(tmp_path):
    out = tmp_path / "run"
    _train(out, "--epochs", "1")
    run = _train(out, "--epochs", "2")  # resumes: epoch 2 only, the log rebuilt from metrics.jsonl
    rows = run.read_metrics()
    assert sorted({r["epoch"] for r in rows}) == [1, 2]
    assert sorted(p.name for p in run.tensorboard.iterdir()) == ["seed_0", "seed_1"]
    config = json.loads(run.config.read_text())
    for seed in (0, 1):
        acc = _events(run, seed)
        assert [e.step for e in acc.Scalars("train_loss")] == [1, 2]
        tags = set(acc.Tags()["scalars"])
        expected = set()
        for row in (r for r in rows if r["seed"] == seed):
            for name, value in row.items():
                if name in ("epoch", "seed"):
                    continue
                expected.add(name)
                [event] = [e for e in acc.Scalars(name) if e.step == row["epoch"]]
                assert event.value == pytest.approx(value, rel=1e-6)
        assert tags == expected
        text = acc.Tensors("config/text_summary")[0].tensor_proto.string_val[0].decode()
        assert f'"algo": "{config["algo"]}"' in text and f'"epochs": {config["epochs"]}' in text
    # the seeds' runs hold their own numbers
    first, second = (_events(run, s).Scalars("train_loss")[0].value for s in (0, 1))
    assert first != second


def test_an_unknown_tracker_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(
        app,
        [
            "train",
            "--algo",
            "bc",
            "--experiment",
            "multi-confusion",
            "--preset",
            "smoke",
            "--out",
            str(tmp_path / "r"),
            "--log",
            "wandb",
        ],
    )
    assert result.exit_code == 2 and "unknown tracker 'wandb'" in result.output and not (tmp_path / "r").exists()
