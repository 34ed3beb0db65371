"""A learner from outside the package (examples/custom_learner, one file): found through its
distribution's entry point, listed by `lcil train --help`, trained by `lcil train --algo`,
driven in the closed loop and given a row of the report's table."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lcil import Policy, discover_learners, registry
from lcil.cli import app
from lcil.evaluate import closed_loop
from lcil.metrics.stats import mark_beside, mark_column
from lcil.registry import ALGORITHMS, get_algorithm
from lcil.report.figures import algorithm_colors
from lcil.report.table import table_markdown
from lcil.train import TrainConfig, make_config, read_metrics
from lcil.world.behaviors import collection_behaviors

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "custom_learner"


def _entry_points_txt() -> str:
    """The example's `[project.entry-points]`, as an installed distribution records them."""
    groups = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]["entry-points"]
    return "".join(f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n" for g, eps in groups.items())


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """The example as `pip install` leaves it: its module and its distribution's metadata (with
    the entry points of its pyproject.toml) on the path; the registry restored afterwards."""
    site = tmp_path / "site"
    info = site / "lcil_bow_cil-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: lcil-bow-cil\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(_entry_points_txt())
    len(ALGORITHMS)  # the package's own learners loaded before the copy below
    monkeypatch.setattr(ALGORITHMS, "_learners", dict(ALGORITHMS._learners))
    monkeypatch.syspath_prepend(str(EXAMPLE))
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "bow_cil", raising=False)
    yield site
    sys.modules.pop("bow_cil", None)


def test_its_entry_point_registers_it_beyond_the_thesis(installed):
    assert "bow-cil" not in ALGORITHMS
    assert discover_learners() == ["bow-cil"]
    record = get_algorithm("bow-cil")
    assert (record.label, record.family, record.thesis, record.uses_language) == ("BoW-CIL", "bow-cil", False, True)
    assert "bow-cil" in registry.BEYOND_THESIS_IDS and "bow-cil" not in registry.ALGORITHM_IDS
    assert list(ALGORITHMS)[-1] == "bow-cil"  # its rows after the package's learners
    assert discover_learners() == []  # found once
    assert "bow-cil" in TrainConfig.option_help()["algo"]
    # its declared defaults, under the preset's values and the caller's
    assert make_config("smoke", algo="bow-cil").gru_hidden == 16
    assert make_config("smoke", algo="bow-cil", gru_hidden=8).gru_hidden == 8
    assert make_config("smoke", algo="lcil").gru_hidden == TrainConfig.gru_hidden


def test_lcil_train_help_lists_it(installed):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(installed), str(EXAMPLE)])}
    env["COLUMNS"] = "250"  # one line per option's help
    res = subprocess.run(
        [sys.executable, "-m", "lcil", "train", "--help"], env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr
    (line,) = [ln for ln in res.stdout.splitlines() if "--algo" in ln]
    assert "lcil-wm" in line and "bow-cil" in line


def test_it_trains_drives_and_gets_a_report_row(installed, tmp_path, one_torch_thread):
    discover_learners()
    out = tmp_path / "run"
    args = ["train", "--algo", "bow-cil", "--experiment", "multi-confusion", "--preset", "smoke"]
    result = CliRunner().invoke(app, [*args, "--seeds", "2", "--epochs", "2", "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    rows = read_metrics(out)
    assert sorted((r["epoch"], r["seed"]) for r in rows) == [(1, 0), (1, 1), (2, 0), (2, 1)]
    assert all(np.isfinite(r["train_loss"]) and np.isfinite(r["new_word_mse"]) for r in rows)
    assert {k for k in rows[0] if k.startswith("train_")} == {"train_loss", "train_action_loss"}

    policy = Policy.load(out, seed=1)
    assert (policy.algo, type(policy.model).__name__, policy.model.spec.gru_hidden) == ("bow-cil", "BagOfWordsCIL", 16)
    behavior = collection_behaviors("multi")[0]
    (outcomes,) = closed_loop(policy, behavior, 2, seed=0, max_steps=40).outcomes
    assert len(outcomes) == 2 and all(1 <= o.steps <= 40 for o in outcomes)

    test_mse = [r["test_mse"] for r in rows if r["epoch"] == 2]
    others = {"bc": [0.05, 0.06]}
    marked = {"Multi": {**mark_column(others), **mark_beside(others, {"bow-cil": test_mse})}}
    table = table_markdown(marked, ["Multi"], ["bc"], beside=["bow-cil"])
    assert table.splitlines()[-1].startswith("| BoW-CIL ")
    assert algorithm_colors()["bow-cil"] == "#bcbd22"
