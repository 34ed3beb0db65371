"""Publishing a long grid's finished runs while it trains (`benchmarks/thesis_grid_progress.py`):
what it publishes of a run is the report's own closed loop and the run's own files."""

import json
import runpy
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
progress = runpy.run_path(str(ROOT / "benchmarks" / "thesis_grid_progress.py"))


def _files(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_finished_grid_publishes_every_run_with_the_closed_loop_its_report_measured(smoke_report, tmp_path):
    grid_out = smoke_report.parent
    before = _files(grid_out)
    doc = progress["collect"](grid_out, "smoke", tmp_path, "abc1234")
    assert _files(grid_out) == before  # the grid folder is only read
    assert doc["runs_done"] == len(doc["runs"]) > 0
    report = json.loads((grid_out / "closed_loop.json").read_text())
    for row in doc["runs"]:
        assert row["done"] and row["epochs_done"] == row["epochs"] and row["epoch_seconds"] > 0
        ours = json.loads((tmp_path / "closed_loop" / f"{row['run']}.json").read_text())["runs"]
        for key, run in ours.items():
            assert run["behaviors"] == report[key]["behaviors"], key
        assert set(row["closed_loop"]) and all("success" in k["test"] for k in row["closed_loop"].values())
        kept, source = tmp_path / "runs" / row["run"], grid_out / "runs" / row["run"]
        assert (kept / "metrics.jsonl").read_bytes() == (source / "metrics.jsonl").read_bytes()
        last = [json.loads(x) for x in (source / "metrics.jsonl").read_text().splitlines()][-row["seeds"] :]
        assert row["last_epoch"]["test_mse"] == [x["test_mse"] for x in last]
        if row["experiment"] == "multi-confusion":  # its one column's error is the test split's
            assert row["closed_loop"]["Multi"]["test"]["mse"]["per_seed"] == [x["test_mse"] for x in last]


def test_an_unfinished_run_is_counted_not_published_and_a_kept_closed_loop_is_read_not_rerun(smoke_report, tmp_path):
    grid_out = tmp_path / "grid"
    shutil.copytree(smoke_report.parent / "runs", grid_out / "runs")
    first = progress["collect"](grid_out, "smoke", tmp_path / "results", "abc1234")
    kept = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results" / "closed_loop").iterdir()}
    unfinished = first["runs"][0]["run"]
    (grid_out / "runs" / unfinished / "done").unlink()
    again = progress["collect"](grid_out, "smoke", tmp_path / "results2", "abc1234")
    row = next(r for r in again["runs"] if r["run"] == unfinished)
    assert not row["done"] and "closed_loop" not in row and "last_epoch" not in row
    assert not (tmp_path / "results2" / "runs" / unfinished).exists()
    assert again["runs_done"] == first["runs_done"] - 1
    progress["collect"](grid_out, "smoke", tmp_path / "results", "abc1234")
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "results" / "closed_loop").iterdir()} == kept
