"""The BabyAI grids of `lcil reproduce --preset` and `lcil world-train --preset`, the collector of
their folders and the table the report and the worlds guide render from them beside the papers'
numbers."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.report.worlds import (
    WorldRunsError,
    autoencoder_table,
    collect_world_runs,
    to_99,
    world_runs_table,
)
from lcil.worlds import WorldError
from lcil.worlds.babyai import PUBLISHED
from lcil.worlds.grids import WorldRun, get_grid

ROOT = Path(__file__).resolve().parents[2]


def _script(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


collector = _script("collect_world_runs", ROOT / "benchmarks" / "collect_world_runs.py")


def test_the_babyai_grid_is_four_levels_by_five_learners_and_bcs_demonstration_sweep():
    grid = get_grid("babyai")
    at_1000 = {(r.level, r.algo) for r in grid if r.demos == 1000}
    assert len({lv for lv, _ in at_1000}) == 4 and len(at_1000) == 20
    assert {a for _, a in at_1000} == {"bc", "elcil", "lcil", "film-cil", "st-cil"}
    sweep = sorted(r.demos for r in grid if r.level == "BabyAI-GoToRedBallGrey-v0" and r.algo == "bc")
    assert sweep == [250, 500, 1000, 2000]
    assert len({r.folder for r in grid}) == len(grid)
    assert grid.runs[0].folder == "GoToRedBallGrey-bc-d1000"
    assert (grid.seeds, grid.epochs, grid.eval_episodes) == (3, 20, 512)  # the table's runs were made so


def test_the_held_out_word_grid_leaves_a_colour_then_an_object_type_out_of_gotolocal_for_every_learner():
    grid = get_grid("babyai-words")
    assert {r.level for r in grid} == {"BabyAI-GoToLocal-v0"} and {r.demos for r in grid} == {1000}
    assert sorted({r.held_out_words for r in grid}) == [("box",), ("purple",)]
    assert len(grid) == 10 and {r.algo for r in grid} == {"bc", "elcil", "lcil", "film-cil", "st-cil"}
    assert WorldRun("BabyAI-GoToLocal-v0", "elcil", 1000, ("purple",)).folder == "GoToLocal-elcil-d1000-without-purple"


def test_an_unknown_grid_is_named():
    with pytest.raises(WorldError, match="no-such-grid"):
        get_grid("no-such-grid")


def test_a_grid_whose_folders_are_finished_trains_nothing(tmp_path):
    pytest.importorskip("minigrid")
    for run in get_grid("babyai"):
        (tmp_path / run.folder).mkdir()
        (tmp_path / run.folder / "success.json").write_text("{}")
    res = CliRunner().invoke(app, ["world-train", "--preset", "babyai", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert res.output.count("finished already") == len(get_grid("babyai"))
    assert not any((tmp_path / run.folder / "model.pt").exists() for run in get_grid("babyai"))


def test_a_preset_with_a_learner_is_a_usage_error(tmp_path):
    res = CliRunner().invoke(app, ["world-train", "--preset", "babyai", "--algo", "bc", "--out", str(tmp_path / "g")])
    assert res.exit_code == 2 and "--algo" in res.output


def _run(folder: Path, algo: str, demos: int, success: list[float], task: str = "BabyAI-GoToLocal-v0") -> Path:
    folder.mkdir(parents=True)
    config = {"algo": algo, "demos": demos, "epochs": 20, "lr": 0.001, "batch_size": 128, "source": "minigrid 3.2.0"}
    (folder / "config.json").write_text(json.dumps(config))
    (folder / "success.json").write_text(json.dumps({"task": task, "episodes": 512, "success": success}))
    return folder


def test_the_collector_lets_a_run_folder_replace_an_included_row_and_copies_the_published_numbers(tmp_path):
    older = collect_world_runs([_run(tmp_path / "a", "bc", 1000, [0.1, 0.2])])
    (tmp_path / "older.json").write_text(json.dumps(older))
    newer = _run(tmp_path / "b", "bc", 1000, [0.3, 0.4])
    other = _run(tmp_path / "c", "bc", 500, [0.05, 0.1])
    (tmp_path / "published.json").write_text(json.dumps({"numbers": [], "sources": {}}))
    got = collect_world_runs([newer, other], [tmp_path / "older.json"], tmp_path / "published.json")
    assert [r["success"]["success"] for r in got["runs"]] == [[0.3, 0.4], [0.05, 0.1]]
    assert got["published"] == {"numbers": [], "sources": {}}


def test_the_results_file_records_its_command_commit_machine_and_load(tmp_path):
    run = _run(tmp_path / "a", "bc", 1000, [0.1, 0.2])
    assert collector.main([str(run), "--out", str(tmp_path / "out.json")]) == 0
    got = json.loads((tmp_path / "out.json").read_text())
    assert got["command"] == f"python benchmarks/collect_world_runs.py {run} --out {tmp_path / 'out.json'}"
    assert len(got["commit"]) >= 7 and got["machine"].endswith("cores")
    assert len(got["load_average"]) == 3


def test_the_collector_refuses_an_unfinished_folder_by_name(tmp_path):
    (tmp_path / "half").mkdir()
    with pytest.raises(WorldRunsError, match="half"):
        collect_world_runs([tmp_path / "half"])


def test_demonstrations_to_99_percent_is_the_smallest_count_whose_mean_reaches_it():
    rows = [
        {"config": {"demos": n}, "success": {"success": s}}
        for n, s in [(250, [0.9, 0.92]), (500, [0.99, 0.995]), (1000, [1.0, 0.98])]
    ]
    assert to_99(rows) == "500 (of 250, 500, 1,000)"
    assert to_99(rows[:1]) == "not reached up to 250"


def test_the_table_sets_the_papers_numbers_beside_ours_and_says_what_it_did_not_find(tmp_path):
    runs = collect_world_runs([_run(tmp_path / "a", "lcil", 1000, [0.5, 0.6, 0.55])])
    runs["published"] = {
        "sources": {"babyai-1.0": {"paper": "Chevalier-Boisvert et al.", "version": "arXiv:1810.08272v4"}},
        "numbers": [
            {"level": "GoToLocal", "learner": "BabyAI 1.0 model", "quantity": "demos_to_99", "low": 148500,
             "high": 193200, "source": "babyai-1.0", "table": "sample efficiency (Table 3)"},
        ],
    }  # fmt: skip
    text = world_runs_table(runs)
    assert "| GoToLocal | L-CIL | 1,000 | 3 | 55.0 [" in text
    assert "| GoToLocal | BabyAI 1.0 model (published) | 1,000,000 | – | not found | – | 148,500–193,200 |" in text
    assert "not reached up to 1,000" in text


def test_the_table_marks_each_published_number_checked_in_the_papers_text_or_not(tmp_path):
    runs = collect_world_runs([_run(tmp_path / "a", "lcil", 1000, [0.5, 0.6, 0.55])])
    runs["published"] = {
        "sources": {"babyai-1.1": {"paper": "Hui et al.", "version": "arXiv:2007.12770"}},
        "numbers": [
            {"level": "GoToLocal", "learner": "BabyAI 1.1 model", "quantity": "success", "value": 1.0,
             "source": "babyai-1.1", "table": "Table 4 (1 M demonstrations)", "checked_against_paper": True},
            {"level": "GoToLocal", "learner": "BabyAI 1.0 model", "quantity": "success", "value": 0.998,
             "source": "babyai-1.1", "table": "Table 4 (1 M demonstrations)", "checked_against_paper": False},
        ],
    }  # fmt: skip
    text = world_runs_table(runs)
    rows = {x.split(" | ")[1]: x.split(" | ")[-1] for x in text.splitlines() if "(published)" in x}
    assert rows["BabyAI 1.1 model (published)"] == "[1.1] Table 4 (checked in the paper's text) |"
    assert rows["BabyAI 1.0 model (published)"] == "[1.1] Table 4 (unchecked) |"
    assert "Of the file's 2 published numbers, 1 were found in the paper's own text" in text


def test_every_published_number_names_its_paper_version_and_table_and_a_checked_one_quotes_the_paper():
    published = json.loads(PUBLISHED.read_text())
    numbers = published["numbers"]
    assert numbers
    for n in numbers:
        assert n["source"] in published["sources"], n
        assert n["version"] == published["sources"][n["source"]]["version"], n
        assert n["table"] and isinstance(n["checked_against_paper"], bool), n
        if n["checked_against_paper"]:
            assert n["paper_text"].count("'") >= 2, n  # the passage itself, quoted
            assert f"{100 * n['value']:g}%" in n["paper_text"], n
        else:
            assert n["transcription"] in published["transcriptions"], n


def test_st_cil_without_the_encoder_extra_is_a_usage_error_naming_it(tmp_path, monkeypatch):
    import lcil.cli.world_run as world_run

    monkeypatch.setattr(world_run, "encoder_available", lambda: False)
    res = CliRunner().invoke(app, ["world-train", "--algo", "st-cil", "--out", str(tmp_path / "run")])
    assert res.exit_code == 2, res.output
    assert "lcil[encoder]" in res.output and not (tmp_path / "run").exists()


def test_a_held_out_word_run_shows_the_levels_own_episodes_then_each_split(tmp_path):
    run = _run(tmp_path / "a", "elcil", 1000, [0.5, 0.6])
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "held_out_words": ["purple"]}))
    success = json.loads((run / "success.json").read_text())
    splits = {
        "BabyAI-GoToLocal-v0 seen-words": {"success": [0.7, 0.8]},
        "BabyAI-GoToLocal-v0 new-words": {"success": [0.1, 0.2]},
    }
    (run / "success.json").write_text(json.dumps({**success, "splits": splits}))
    plain = _run(tmp_path / "b", "elcil", 1000, [0.4, 0.45])
    text = world_runs_table(collect_world_runs([plain, run]))
    lines = [x for x in text.splitlines() if x.startswith("| GoToLocal | EL-CIL")]
    assert [x.split(" | ")[1] for x in lines] == [
        "EL-CIL",
        "EL-CIL, purple held out",
        "EL-CIL, purple held out: seen-words episodes",
        "EL-CIL, purple held out: new-words episodes",
    ]
    assert lines[3].split(" | ")[4].startswith("15.0 [")


def test_the_auto_encoder_table_sets_l_cil_beside_el_cil_per_level_and_held_out_word_split(tmp_path):
    el = _run(tmp_path / "el", "elcil", 1000, [0.4, 0.5, 0.6])
    lc = _run(tmp_path / "l", "lcil", 1000, [0.6, 0.7, 0.8])
    bc = _run(tmp_path / "bc", "bc", 1000, [0.1, 0.2, 0.3])
    held = []
    for algo, new_words in (("elcil", [0.10, 0.11, 0.12]), ("lcil", [0.30, 0.31, 0.32])):
        run = _run(tmp_path / f"{algo}-purple", algo, 1000, [0.5, 0.5, 0.6])
        config = json.loads((run / "config.json").read_text())
        (run / "config.json").write_text(json.dumps({**config, "held_out_words": ["purple"]}))
        success = json.loads((run / "success.json").read_text())
        splits = {"BabyAI-GoToLocal-v0 new-words": {"success": new_words}}
        (run / "success.json").write_text(json.dumps({**success, "splits": splits}))
        held.append(run)
    text = autoencoder_table(collect_world_runs([el, lc, bc, *held]))
    rows = [x.split(" | ") for x in text.splitlines() if x.startswith("| GoToLocal")]
    assert [r[1] for r in rows] == ["the level's own", "the level's own, purple held out", "new-words, purple held out"]
    assert [r[5] for r in rows] == ["+20.0", "+0.0", "+20.0"]
    assert rows[0][2].startswith("20.0 [") and rows[2][2] == "–"  # BC ran on the level's own protocol only
    assert rows[2][3].startswith("11.0 [") and rows[2][4].startswith("31.0 [")
    assert "Over these 3 comparisons L-CIL's mean is above EL-CIL's in 2;" in text
    # the first: t = 0.2 / sqrt(2 * 0.01 / 3) = 2.45 on 4 degrees of freedom, p = 0.070
    assert rows[0][6] == "0.070 |"
    assert "at p < 0.05 in 1 (1 with L-CIL above, 0 below)" in text


def test_the_held_out_word_grid_gives_each_run_a_world_without_its_words(tmp_path, monkeypatch):
    pytest.importorskip("minigrid")
    import lcil.experiments.worlds as world_grid

    seen = []

    def fake_train(world, config, folder):
        seen.append((world.level, world.held_out_words, config.algo, folder.name))
        return {"mean": 0.5}

    monkeypatch.setattr(world_grid, "train_in_world", fake_train)
    res = CliRunner().invoke(app, ["world-train", "--preset", "babyai-words", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert seen == [(r.level, r.held_out_words, r.algo, r.folder) for r in get_grid("babyai-words")]
