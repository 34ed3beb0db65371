"""The results tables of the README and the site are what the results files give."""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _render() -> ModuleType:
    spec = importlib.util.spec_from_file_location("render_results", ROOT / "docs" / "render_results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_results"] = module
    spec.loader.exec_module(module)
    return module


render = _render()


def test_every_page_shows_what_the_results_files_give() -> None:
    stale = [str(s.page.relative_to(ROOT)) for s in render.stale_pages()]
    assert not stale, f"tables differ from the results files (run python docs/render_results.py): {stale}"


def test_the_pages_quote_every_results_file() -> None:
    text = "\n".join(p.read_text(encoding="utf-8") for p in render.pages())
    for spec in ("earlier ", "report ", "bench sim", "bench train", "bench grid", "thesis settings"):
        assert f"<!-- results: {spec}" in text, spec
    tables = {t["id"] for t in render._load(render.RESULTS / "earlier_readme.json")["tables"]}
    unquoted = sorted(t for t in tables if f"<!-- results: earlier {t} -->" not in text)
    assert not unquoted, f"tables of earlier_readme.json no page shows: {unquoted}"


def test_a_hand_edited_number_is_found(tmp_path: Path) -> None:
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs", ignore=shutil.ignore_patterns("*.py", "*.json", "*.png"))
    page = tmp_path / "docs" / "thesis.md"
    text = page.read_text(encoding="utf-8")
    assert "| BC | 0.062* |" in text
    page.write_text(text.replace("| BC | 0.062* |", "| BC | 0.061* |", 1), encoding="utf-8")
    assert [s.page for s in render.stale_pages(tmp_path)] == [page]


def test_an_unknown_table_is_named() -> None:
    with pytest.raises(render.ResultsError, match="no-such-table"):
        render.render_page("<!-- results: earlier no-such-table -->\n<!-- /results -->\n")


def test_a_grid_in_training_shows_every_runs_epochs_and_only_its_finished_runs_closed_loop() -> None:
    cells = {"per_seed": [0.5, 0.7], "k": 6, "n": 10}
    done = {"algo": "cil", "experiment": "multi-confusion", "seeds": 2, "epochs": 100, "epochs_done": 100}
    done |= {"done": True, "epoch_seconds": 7200.0, "last_epoch": {"test_mse": [0.5, 0.5]}}
    multi = {"success": cells, "following": cells, "mse": {"per_seed": [0.02, 0.04]}}
    done |= {"closed_loop": {"Multi": {"test": multi}}}
    training = {"algo": "lcil", "experiment": "composite-ambiguous", "seeds": 10, "epochs": 200, "epochs_done": 3}
    training |= {"done": False, "epoch_seconds": 900.0}
    doc = {"runs": [done, training], "runs_done": 1, "command": "lcil reproduce", "grid_code_commit": "abc"}
    doc |= {"closed_loop_episodes_per_behavior_and_seed": 50, "collected_by": "x", "machine": "m", "date": "d"}
    text = render._grid_progress_tables(doc | {"load_avg_1min": 2.0})
    assert "| CIL | `multi-confusion` | 2 | 100 of 100 (done) | 2.0 |" in text
    assert "| L-CIL | `composite-ambiguous` | 10 | 3 of 200 | 0.2 |" in text
    # two seeds, 50 % and 70 %: t(0.975, 1) = 12.706 times the standard error 0.1; Wilson of 6 of 10: 31–83 %
    cell = "60 ± 127 (pooled 31–83)"
    assert f"| CIL | `multi-confusion` | Multi | test | {cell} | {cell} | 0.0300 ± 0.1271 |" in text
    assert "L-CIL | `composite-ambiguous` | Amb" not in text and text.count("| L-CIL |") == 1
