"""A world's runs from the commands a Warsaw user knows: `lcil train --world babyai` and
`lcil reproduce --preset babyai` (its grid, resumed, and its report)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.train.marker import REPORT_FOLDER, read_marker


def _plain(text: str) -> str:
    return " ".join(text.replace("│", " ").split())


def _fake_world_run(monkeypatch, module):
    """`train_in_world` in `module` replaced: records (level, config, folder) and judges 0.5."""
    seen = []

    def fake(world, config, folder):
        seen.append((world.level, config, str(folder)))
        return {"task": world.level, "mean": 0.5, "success": [0.5] * config.seeds}

    monkeypatch.setattr(module, "train_in_world", fake)
    return seen


def test_lcil_train_in_babyai_trains_the_world_run_of_the_level_learner_and_count(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    import lcil.cli.world_run as world_run

    seen = _fake_world_run(monkeypatch, world_run)
    args = ["train", "--world", "babyai", "--level", "BabyAI-GoToLocal-v0", "--algo", "lcil", "--demos", "10000"]
    result = CliRunner().invoke(app, [*args, "--seeds", "2", "--epochs", "7", "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    [(level, config, folder)] = seen
    assert level == "BabyAI-GoToLocal-v0" and folder == str(tmp_path / "run")
    assert (config.algo, config.demos, config.seeds, config.epochs) == ("lcil", 10000, 2, 7)
    assert config.eval_episodes == 512  # the papers' count, as `lcil world-train`'s
    assert "success 0.500 over 2 seeds" in result.output


@pytest.mark.parametrize(
    "extra,says",
    [
        (["--demos", "minari/warsaw"], "in babyai --demos counts the expert's episodes (e.g. 10000), not a file"),
        (["--experiment", "multi-confusion"], "--experiment: Warsaw's option, not a babyai run's"),
        (["--dagger", "2"], "--dagger: Warsaw's option, not a babyai run's"),
        (["--level", "BabyAI-NoSuchLevel-v0"], "NoSuchLevel"),
    ],
)
def test_a_warsaw_option_or_a_bad_count_in_babyai_is_a_usage_error(tmp_path, extra, says):
    pytest.importorskip("minigrid")
    result = CliRunner().invoke(
        app, ["train", "--world", "babyai", "--algo", "bc", *extra, "--out", str(tmp_path / "x")]
    )
    assert result.exit_code == 2, result.output
    assert says in _plain(result.output)
    assert not (tmp_path / "x").exists()


def test_a_warsaw_run_without_an_experiment_or_with_a_level_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(app, ["train", "--algo", "bc", "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "Invalid value for --experiment" in _plain(result.output)
    assert "multi-confusion, composite-confusion, composite-ambiguous" in _plain(result.output)
    args = ["train", "--algo", "bc", "--experiment", "multi-confusion", "--level", "BabyAI-GoToLocal-v0"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "x")])
    assert result.exit_code == 2 and "give it with --world babyai" in _plain(result.output)
    assert not (tmp_path / "x").exists()


def test_reproduce_trains_a_worlds_grid_writes_its_report_and_resumes(tmp_path, one_torch_thread):
    pytest.importorskip("minigrid")
    out = tmp_path / "grid"
    result = CliRunner().invoke(app, ["reproduce", "--preset", "babyai-smoke", "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    report = (out / "report.md").read_text()
    assert "| GoToRedBallGrey | BC | 20 | 2 |" in report and "| GoToRedBallGrey | EL-CIL | 20 | 2 |" in report
    assert "BabyAI 1.0 model (published)" in report  # the papers' numbers beside ours
    assert "`lcil reproduce --preset babyai-smoke --out " in report
    results = json.loads((out / "results.json").read_text())
    assert [r["run"] for r in results["runs"]] == ["GoToRedBallGrey-bc-d20", "GoToRedBallGrey-elcil-d20"]
    assert results["settings"] == {"seeds": 2, "epochs": 2, "eval_episodes": 16}
    assert all(len(r["success"]["success"]) == 2 and r["success"]["episodes"] == 16 for r in results["runs"])
    assert read_marker(out).kind == REPORT_FOLDER
    again = CliRunner().invoke(app, ["reproduce", "--preset", "babyai-smoke", "--out", str(out), "--jobs", "1"])
    assert again.exit_code == 0, again.output
    assert again.output.count("finished already") == 2
    assert json.loads((out / "results.json").read_text())["runs"] == results["runs"]


@pytest.mark.parametrize(
    "extra,option",
    [(["--device", "tpu"], "--device"), (["--dagger", "1"], "--dagger")],
)
def test_reproduce_of_a_worlds_grid_refuses_what_it_cannot_do(tmp_path, extra, option):
    result = CliRunner().invoke(app, ["reproduce", "--preset", "babyai", *extra, "--out", str(tmp_path / "x")])
    assert result.exit_code == 2, result.output
    assert f"Invalid value for {option}" in _plain(result.output)
    assert not (tmp_path / "x").exists()


def test_reproduce_of_a_worlds_grid_never_writes_into_a_foreign_folder(tmp_path):
    pytest.importorskip("minigrid")
    (tmp_path / "mine.txt").write_text("a user's file")
    result = CliRunner().invoke(app, ["reproduce", "--preset", "babyai-smoke", "--out", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]


def test_world_train_takes_a_grids_own_settings_unless_an_option_says_otherwise(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    import lcil.experiments.worlds as world_grid

    seen = _fake_world_run(monkeypatch, world_grid)
    result = CliRunner().invoke(app, ["world-train", "--preset", "babyai-smoke", "--out", str(tmp_path / "a")])
    assert result.exit_code == 0, result.output
    assert {(c.seeds, c.epochs, c.eval_episodes) for _, c, _ in seen} == {(2, 2, 16)}
    seen.clear()
    args = ["world-train", "--preset", "babyai-smoke", "--seeds", "1", "--out", str(tmp_path / "b")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert {(c.seeds, c.epochs) for _, c, _ in seen} == {(1, 2)}
    assert sorted(f.rsplit("/", 1)[-1] for _, _, f in seen) == ["GoToRedBallGrey-bc-d20", "GoToRedBallGrey-elcil-d20"]


def test_a_run_folder_holding_another_runs_demonstrations_is_an_error_not_a_traceback(tmp_path, one_torch_thread):
    pytest.importorskip("minigrid")
    run = ["world-train", "--algo", "bc", "--seeds", "1", "--epochs", "1", "--eval-episodes", "2"]
    first = CliRunner().invoke(app, [*run, "--demos", "3", "--out", str(tmp_path / "run")])
    assert first.exit_code == 0, first.output
    again = CliRunner().invoke(app, [*run, "--demos", "4", "--out", str(tmp_path / "run")])
    assert again.exit_code == 1 and again.exception is not None and isinstance(again.exception, SystemExit)
    assert "holds demonstrations drawn for" in again.output


def test_a_world_run_never_writes_into_a_warsaw_run_or_a_users_folder(tmp_path):
    pytest.importorskip("minigrid")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("a user's file")
    (tmp_path / "warsaw").mkdir()
    for name in ("lcil.json", "checkpoint.pt", "config.json"):
        (tmp_path / "warsaw" / name).write_text("{}")
    for folder in ("mine", "warsaw"):
        before = sorted(p.name for p in (tmp_path / folder).iterdir())
        args = ["train", "--world", "babyai", "--algo", "bc", "--out", str(tmp_path / folder)]
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 2 and "is not a world run's folder" in _plain(result.output), result.output
        assert sorted(p.name for p in (tmp_path / folder).iterdir()) == before
