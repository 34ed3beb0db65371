"""`lcil reproduce`: resuming the grid, and the smoke preset end to end."""

import dataclasses
import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from lcil.cli import app
from lcil.experiments import grid, reproduce, run_grid
from lcil.experiments.closed_loop import reproduce_section
from lcil.experiments.parallel import parallel_map, run_jobs
from lcil.experiments.results import embedding_runs
from lcil.experiments.rollouts import rollout_plan
from lcil.experiments.studies.thesis_figures import figure_data, figure_jobs, thesis_runs
from lcil.metrics.intervals import wilson
from lcil.presets import get_preset
from lcil.train.rundir import RunDir


def _fake_train(calls):
    def train(config, run_dir):
        calls.append(run_dir.name)
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "config.json").write_text(json.dumps(config.to_dict()))
        # What a finished run holds: a row per epoch × seed, and `done` (no manifest: a legacy folder).
        rows = [{"epoch": e, "seed": s} for e in range(1, config.epochs + 1) for s in config.seed_list]
        (run_dir / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        (run_dir / "done").write_text(json.dumps({"epochs": config.epochs}))
        return run_dir

    return train


def test_resume_skips_finished_runs(tmp_path):
    preset = get_preset("smoke")
    calls = []
    first = run_grid(preset, tmp_path, train_fn=_fake_train(calls), log=None)
    n = len(grid(preset))
    assert len(calls) == n and len(set(calls)) == n  # one folder per run
    assert all(r.status == "trained" for r in first)

    calls.clear()
    again = run_grid(preset, tmp_path, train_fn=_fake_train(calls), log=None)
    assert calls == [] and all(r.status == "skipped (done)" for r in again)

    # An interrupted run (no done marker, metrics present) is handed back to the trainer.
    (first[0].dir / "done").unlink()
    run_grid(preset, tmp_path, train_fn=_fake_train(calls), log=None)
    assert calls == [first[0].dir.name]
    cfg = json.loads((first[0].dir / "config.json").read_text())
    assert cfg["algo"] == first[0].spec.algo and cfg["epochs"] == first[0].spec.epochs


def test_different_settings_never_share_a_folder(tmp_path):
    smoke = get_preset("smoke")
    calls = []
    run_grid(smoke, tmp_path, train_fn=_fake_train(calls), log=None)
    calls.clear()
    other = dataclasses.replace(smoke, train={**smoke.train, "lr": 5e-4})
    run_grid(other, tmp_path, train_fn=_fake_train(calls), log=None)
    assert len(calls) == len(grid(other))  # nothing reused
    calls.clear()
    run_grid(smoke.with_seeds(3), tmp_path, train_fn=_fake_train(calls), log=None)
    assert len(calls) == len(grid(smoke))
    # device changes where a run executes, not what it computes: same folders
    calls.clear()
    run_grid(smoke, tmp_path, device="cpu", train_fn=_fake_train(calls), log=None)
    assert calls == []


# --- the smoke preset, end to end (≈ 40 s on 2 cores) ---------------------------------

import matplotlib.image as mpimg  # noqa: E402

from lcil.registry import COLUMNS  # noqa: E402

FIGURES = [
    "fig06_map.png",
    "fig07_multi.png",
    "fig08_composite.png",
    "fig09_ambiguous.png",
    "fig10_ambiguous_frozen.png",
    "fig11_ambiguous_lg.png",
    "fig12_bleu.png",
    "fig13_tsne.png",
    "fig14_tsne_frozen.png",
    "fig15_rollouts_multi.png",
    "fig16_rollouts_composite.png",
    "fig17_rollouts_ambiguous.png",
]


# `smoke_report`, the smoke preset's report.md: tests/conftest.py (the kill tests compare with it)


def test_smoke_report_has_table_figures_and_findings(smoke_report):
    text = smoke_report.read_text()
    header = next(line for line in text.splitlines() if line.startswith("| ours |"))
    assert [c.strip() for c in header.strip("|").split("|")][1:] == [c.label for c in COLUMNS]
    assert "| thesis |" in text and "1.064*" in text
    for name in FIGURES:
        assert f"]({name})" in text, name
        img = mpimg.imread(smoke_report.parent / name)
        assert img.shape[0] > 300 and img.shape[1] > 300, name
    for finding in (
        "BC worst on Multi-confusion",
        "Conditional methods close",
        "CIL fails",
        "Freezing the encoder",
        "nearer the u-shape",
        "BLEU trends",
    ):
        assert finding in text
    assert "## Differences from the thesis" in text and "lr: 0.001 (thesis: 3e-05;" in text
    assert "Wall time of this invocation" in text
    # the recombination split's ambiguity check: one row per decision point of the recombined behaviour
    assert "## Recombination: a split the state cannot tell apart" in text
    assert text.count("| left_then_right | ") == 2 and "| swietokrzyska_krucza | left |" in text


def test_smoke_runs_record_config_and_are_not_retrained(smoke_report):
    out = smoke_report.parent
    preset = get_preset("smoke")
    calls = []
    records = run_grid(preset, out, train_fn=_fake_train(calls), log=None)
    assert calls == []
    for rec in records:
        cfg = json.loads((rec.dir / "config.json").read_text())
        assert cfg["algo"] == rec.spec.algo and cfg["experiment"] == rec.spec.train_experiment
        assert cfg["seeds"] == rec.spec.seeds and cfg["epochs"] == rec.spec.epochs


@pytest.mark.parametrize(
    "args,says",
    [
        (["--executor", "slurm"], "unknown executor 'slurm'; valid: pool, ray"),
        (["--address", "10.0.0.1:6379"], "--address needs --executor ray"),
    ],
)
def test_reproduce_refuses_a_bad_executor_as_a_usage_error(args, says, tmp_path):
    result = CliRunner().invoke(app, ["reproduce", "--preset", "smoke", "--out", str(tmp_path), *args])
    assert result.exit_code == 2
    assert says in " ".join(result.output.split())
    assert not (tmp_path / "runs").exists()


def test_closed_loop_section_is_the_same_on_one_or_two_processes(smoke_report, tmp_path):
    """DAgger rounds and evaluations of different runs in parallel change nothing; either way
    the log gets one progress line per job (an evaluation; a run's rounds, then its evaluation)."""
    preset = get_preset("smoke")
    records = run_grid(preset, smoke_report.parent, train_fn=_fake_train([]), log=None)  # finished: none retrained
    results = []
    for jobs in (1, 2):
        base = tmp_path / f"jobs{jobs}"
        copies = [dataclasses.replace(r, dir=base / "runs" / r.dir.name) for r in records]
        for r, c in zip(records, copies):
            shutil.copytree(r.dir, c.dir)
        lines = []
        reproduce_section(base, preset, copies, dagger_rounds=1, jobs=jobs, threads=1, log=lines.append)
        results.append((base / "closed_loop.json").read_bytes())
        assert all(RunDir(c.dir).dagger_round(1).is_done for c in copies)
        evaluated = len(json.loads(results[-1]))
        # the paraphrases, a stage of their own after the DAgger rounds whose last rounds they drive
        para = json.loads((base / "paraphrases.json").read_text())
        results.append((base / "paraphrases.json").read_bytes())
        measured = sum(len(run["policies"]) for run in para.values())
        assert measured > 0
        # a run's rounds and its last round's evaluation: one job
        assert _progress_counts(lines) == [evaluated, measured], lines
        assert sum("DAgger: 1 round(s) of" in line for line in lines) == len(copies)
    assert results[:2] == results[2:]  # byte for byte, closed loop and paraphrases
    assert any(v["dagger_round"] == 1 for v in json.loads(results[0]).values())


def _progress_counts(lines) -> list[int]:
    """The totals of the progress stages in `lines` (`[i/N] ...`), each checked to count 1..N in order."""
    import re

    stages: list[tuple[int, int]] = []  # (lines so far, total) per stage
    for line in lines:
        m = re.match(r"\[(\d+)/(\d+)\] ", line)
        assert m, f"not a progress line: {line!r}"
        i, n = int(m[1]), int(m[2])
        if i == 1:
            stages.append((0, n))
        assert stages and stages[-1] == (i - 1, n), f"out of order: {line!r}"
        stages[-1] = (i, n)
    assert all(done == n for done, n in stages), stages
    return [n for _, n in stages]


def _plain(value):
    """Nested plain data of results (arrays with their dtype), for a byte-for-byte comparison."""
    if isinstance(value, np.ndarray):
        return {"dtype": str(value.dtype), "shape": list(value.shape), "values": value.tolist()}
    if dataclasses.is_dataclass(value):
        return {k: _plain(v) for k, v in vars(value).items()}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def test_tsne_and_rollouts_are_the_same_on_one_or_two_processes(smoke_report):
    """The t-SNE of the language runs and the rollouts of Figs. 15–17 in worker processes
    give the data that one process gives, byte for byte; one progress line per job."""
    preset = get_preset("smoke")
    records = run_grid(preset, smoke_report.parent, train_fn=_fake_train([]), log=None)
    jobs = figure_jobs(preset, records)
    # the t-SNE of the thesis's language learners only (ST-CIL's rows stand beside them)
    assert len(jobs) == len(embedding_runs(thesis_runs(records))) + len(rollout_plan(preset, records)) == 4 + 8
    data, lines = {}, {}
    for n in (1, 2):
        lines[n] = []
        got = figure_data(jobs, run_jobs(jobs, "t-SNE and rollouts", lines[n].append, n, 1))
        emb, rolled = got.embeddings, got.rolled
        data[n] = json.dumps(_plain({"embeddings": emb, "rollouts": rolled}))
        assert set(emb.points) == {"elcil", "lcil", "elcil-f", "lcil-f"}
        assert rolled["multi"] and rolled["composite"] and len(rolled["ambiguous"]) == 6
    assert data[1] == data[2]
    assert _progress_counts(lines[1]) == _progress_counts(lines[2]) == [len(jobs)]
    assert sorted(line.split("] ", 1)[1].split(" (")[0] for line in lines[2]) == sorted(j.what for j in jobs)


def test_reproduce_quiet_prints_only_the_report_path(smoke_report, tmp_path):
    out = tmp_path / "again"
    shutil.copytree(smoke_report.parent, out)
    result = CliRunner().invoke(app, ["reproduce", "--preset", "smoke", "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.output.splitlines() == [f"report: {out / 'report.md'}"]


@pytest.mark.slow  # starts worker processes
def test_parallel_map_keeps_order_and_raises_a_jobs_error():
    calls = [((k, 10), {}) for k in (0, 3, 10, 7)]
    assert parallel_map(wilson, calls, jobs=2, cost=[0, 3, 10, 7]) == [wilson(*a) for a, _ in calls]
    with pytest.raises(ValueError, match="successes <= n"):
        parallel_map(wilson, [((1, 10), {}), ((11, 10), {})], jobs=2)


def test_a_second_reproduce_on_one_output_folder_is_refused(tmp_path):
    """One `lcil reproduce` per output folder: another process holding it makes this one stop
    at once, naming the holder, with nothing trained."""
    import subprocess
    import sys

    from lcil.experiments import reproduce
    from lcil.files import FolderLockedError

    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from lcil.files import FolderLock\n"
            f"with FolderLock({str(tmp_path)!r}):\n    print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderLockedError, match=f"pid {holder.pid}"):
            reproduce("smoke", tmp_path, log=None)
        assert not (tmp_path / "runs").exists()
    finally:
        holder.kill()
        holder.wait()


# --- beyond the thesis: ST-CIL's rows and the paraphrases ----------------------------------

from lcil import Policy  # noqa: E402
from lcil.evaluate.paraphrases import paraphrase_success  # noqa: E402
from lcil.lang import encoder  # noqa: E402
from lcil.lang.unknown import CONCRETE_POLICIES, DEFAULT_POLICY, resolve_policy  # noqa: E402
from lcil.report.table import fmt_value  # noqa: E402
from lcil.train import read_metrics  # noqa: E402

needs_encoder = pytest.mark.skipif(not encoder.available(), reason="the optional extra `encoder` is not installed")


def _row(text: str, header: str, label: str) -> list[str]:
    """The cells of the row `label` of the first table after the line starting with `header`."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == label:
            return cells[1:]
    raise AssertionError(f"no row {label!r} in the table under {header!r}")


def _final_mean(run_dir, metric: str, epoch: int) -> float:
    rows = [r for r in read_metrics(run_dir) if r["epoch"] == epoch]
    return sum(r[metric] for r in rows) / len(rows)


@needs_encoder
def test_smoke_report_shows_st_cil_beside_the_thesis_learners(smoke_report):
    text = smoke_report.read_text()
    out = smoke_report.parent
    cells = _row(text, "| ours |", "ST-CIL †")
    assert len(cells) == len(COLUMNS) and "–" not in cells and not any("**" in c for c in cells)
    # Its Multi cell is its run's own test MSE at Multi's read epoch (not someone else's).
    run = next((out / "runs").glob("multi-confusion__st-cil__*"))
    epoch = get_preset("smoke").epochs_for("multi-confusion")
    assert cells[0].startswith(fmt_value(_final_mean(run, "test_mse", epoch)))
    with pytest.raises(AssertionError):
        _row(text, "| thesis |", "ST-CIL †")  # the thesis's own table has no such row
    assert "not a learner of the thesis" in text and "](fig18_beyond_thesis.png)" in text
    # Closed loop: its rows in the summary, with seen-word and new-word columns.
    summary = _row(text, "| algorithm | Multi |", "ST-CIL")
    assert summary[0] != "–" and summary[1] != "–"
    cl = json.loads((out / "closed_loop.json").read_text())
    assert {"multi-confusion/ST-CIL", "composite-ambiguous/ST-CIL"} <= set(cl)


@needs_encoder
def test_smoke_paraphrase_section_is_what_a_direct_call_measures(smoke_report):
    out, preset = smoke_report.parent, get_preset("smoke")
    para = json.loads((out / "paraphrases.json").read_text())
    assert set(para) == {"EL-CIL", "L-CIL", "ST-CIL"}
    assert list(para["EL-CIL"]["policies"]) == list(CONCRETE_POLICIES)
    assert list(para["ST-CIL"]["policies"]) == ["as typed"]
    run = next((out / "runs").glob("multi-confusion__elcil__*"))
    direct = paraphrase_success(
        Policy.load_all(run, unknown="spelling"),
        episodes=preset.paraphrase_episodes,
        max_steps=preset.closed_loop_max_steps,
    )
    stored = para["EL-CIL"]["policies"]["spelling"]
    assert stored["successes_per_seed"] == direct.per_seed and stored["refused"] == direct.refused
    assert stored["episodes_per_seed"] == direct.episodes_per_seed
    text = smoke_report.read_text()
    assert "### Paraphrases: instructions in the user's own words" in text
    header = next(line for line in text.splitlines() if line.startswith("| learner | test sentences |"))
    assert [c.strip() for c in header.strip("|").split("|")] == [
        "learner",
        "test sentences",
        "new-word sentences",
        *CONCRETE_POLICIES,
        "as typed",
    ]
    row = _row(text, "| learner | test sentences |", "EL-CIL")
    assert row[2 + CONCRETE_POLICIES.index("spelling")].startswith(direct.rate.cell())
    st = _row(text, "| learner | test sentences |", "ST-CIL")  # reads any word: no policy
    assert st[2:-1] == ["–"] * len(CONCRETE_POLICIES) and st[-1] != "–"
    # Every policy side by side, following beside success; ST-CIL on its three kinds of sentence.
    lines = text.splitlines()
    top = next(i for i, line in enumerate(lines) if line.startswith("| learner | sentences | unknown-word policy |"))
    rows = []
    for line in lines[top + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    default = resolve_policy(DEFAULT_POLICY)
    el = {r[2].split(" ")[0]: r for r in rows if r[0] == "EL-CIL" and r[1] == "paraphrases"}
    assert list(el) == list(CONCRETE_POLICIES)
    assert el["spelling"][3] == direct.rate.cell() and el["spelling"][4] == direct.following.cell()
    assert el[default][2] == f"{default} (the default, `auto`)"
    assert [r[1:3] for r in rows if r[0] == "ST-CIL"] == [
        ["test sentences", "as typed"],
        ["new-word sentences", "as typed"],
        ["paraphrases", "as typed"],
    ]
    said = [line for line in lines[top:] if line.startswith("- EL-CIL: ")]  # the best policy, and the default's gap
    assert len(said) == 1 and f"the default (`auto` = `{default}`)" in said[0]


@pytest.mark.slow
def test_reproduce_without_the_encoder_skips_st_cil_with_a_line(smoke_report, tmp_path, monkeypatch):
    """The extra missing (pretended): no ST-CIL rows nor encoder policies, a line saying why."""
    out = tmp_path / "no_encoder"
    shutil.copytree(smoke_report.parent, out, ignore=shutil.ignore_patterns("*st-cil*"))
    monkeypatch.setattr(encoder, "available", lambda: False)
    text = reproduce("smoke", out, log=None).read_text()
    assert "ST-CIL skipped: it needs the optional extra `encoder`, which is not installed" in text
    assert "| ST-CIL" not in text
    assert "Unknown-word policies vector, encoder skipped" in text
    header = next(line for line in text.splitlines() if line.startswith("| learner | test sentences |"))
    assert [c.strip() for c in header.strip("|").split("|")][3:] == ["refuse", "drop", "spelling"]
    para = json.loads((out / "paraphrases.json").read_text())
    assert set(para) == {"EL-CIL", "L-CIL"}
    assert not list((out / "runs").glob("*st-cil*"))  # nothing trained for it either
