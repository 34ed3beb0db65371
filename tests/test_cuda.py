"""The CUDA path: a smoke run trained on the GPU and its policy acting there (skipped where
torch sees no GPU), and `--device cuda` without one refused as a usage error."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from lcil.cli import app
from lcil.policy import Policy
from lcil.train import make_config, read_metrics, train

gpu = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU")
no_gpu = pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA GPU is present")

TRAIN = ["train", "--algo", "lcil", "--experiment", "multi-confusion", "--preset", "smoke"]


@gpu
def test_smoke_run_trains_and_acts_on_cuda(tmp_path):
    config = make_config("smoke", algo="lcil", experiment="multi-confusion", device="cuda")
    run = train(config, tmp_path / "run", progress=False)
    rows = read_metrics(run)
    assert len(rows) == config.epochs * config.seeds and all(np.isfinite(r["test_mse"]) for r in rows)
    on_gpu = Policy.load(run, seed=0, device="cuda")
    assert next(on_gpu.model.parameters()).device.type == "cuda"
    on_cpu = Policy.load(run, seed=0, device="cpu")
    sentence = on_cpu.candidate_sentences()[0]
    states = np.array([[600.0, 400.0, 0.0, 0.0], [900.0, 700.0, 1.5, 20.0]], dtype=np.float32)
    a_gpu = on_gpu.act(states, [sentence] * 2)
    assert a_gpu.shape == (2, 2) and np.all(np.abs(a_gpu) <= 1.0)
    np.testing.assert_allclose(a_gpu, on_cpu.act(states, [sentence] * 2), atol=1e-4)  # one model, two devices


@gpu
def test_train_command_on_cuda(tmp_path):
    res = CliRunner().invoke(app, [*TRAIN, "--device", "cuda", "--out", str(tmp_path / "run"), "--quiet"])
    assert res.exit_code == 0, res.output
    assert res.output.splitlines() == [f"run: {tmp_path / 'run'}"]


@no_gpu
def test_train_on_cuda_without_a_gpu_is_a_usage_error(tmp_path):
    res = CliRunner().invoke(app, [*TRAIN, "--device", "cuda", "--out", str(tmp_path / "run")])
    assert res.exit_code == 2
    said = " ".join(res.output.replace("│", " ").split())  # the message as one line, out of its box
    assert "Invalid value for --device" in said and "'cuda' requested but torch sees no CUDA device" in said
    assert "Traceback" not in res.output
    assert not (tmp_path / "run").exists()  # nothing written


@gpu
def test_a_babyai_run_trains_and_is_judged_on_cuda(tmp_path):
    pytest.importorskip("minigrid")
    from lcil.worlds import WorldRunConfig, get_world, train_in_world

    world = get_world("babyai", level="BabyAI-GoToLocal-v0")
    config = WorldRunConfig(algo="lcil", demos=20, seeds=2, epochs=2, eval_episodes=8, batch_size=32, device="cuda")
    judged = train_in_world(world, config, tmp_path / "run")
    assert len(judged["success"]) == 2 and all(0.0 <= r <= 1.0 for r in judged["success"])
    saved = torch.load(tmp_path / "run" / "model.pt", map_location="cpu")
    assert all(v.device.type == "cpu" for v in saved["model"].values())  # loads on a machine without a GPU


@no_gpu
def test_a_babyai_run_on_cuda_without_a_gpu_is_a_usage_error(tmp_path):
    pytest.importorskip("minigrid")
    args = ["train", "--world", "babyai", "--algo", "bc", "--device", "cuda", "--out", str(tmp_path / "run")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2 and "cuda" in result.output
    assert not (tmp_path / "run").exists()
