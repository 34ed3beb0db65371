"""The run folder is trusted only for what it proves: one writer, a config-stamped
checkpoint, divergence as an error, strict-JSON metrics, a usable folder after a failed start,
stale temp files removed, a full disk named, parse errors wrapped."""

import errno
import json
import math
import os
import pickle
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import lcil.files as files_module
from faults import flip, smoke_config
from lcil import Policy
from lcil.cli.commands import app
from lcil.experiments import run_grid
from lcil.files import DiskFullError, FolderLock, FolderLockedError, atomic_write_text
from lcil.lang.grammar import GrammarError, parse_grammar
from lcil.lang.word2vec import WordVectors, WordVectorsFileError
from lcil.presets import get_preset
from lcil.train import (
    NotARunDirError,
    RunConfigMismatchError,
    RunDir,
    RunDirIntegrityError,
    TrainConfig,
    TrainingDivergedError,
    read_metrics,
    train,
)
from lcil.train.data import synthetic_dataset
from lcil.train.loop import check_finite

pytestmark = pytest.mark.usefixtures("one_torch_thread")
ASSET = Path(__file__).parent.parent / "assets" / "legacy_run"
SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture(scope="module")
def data():
    return synthetic_dataset(n_behaviors=3, trajectories=5, samples_per_trajectory=16)


def _cfg(**kw):
    base = {
        "algo": "bc",
        "seeds": 2,
        "epochs": 2,
        "lr": 1e-3,
        "batch_size": 32,
        "trajectories": 5,
        "train_fraction": 0.8,
        "device": "cpu",
    }
    base.update(kw)
    return TrainConfig(**base)


def _plain(text: str) -> str:
    return " ".join(text.replace("│", " ").replace("╭", " ").replace("╰", " ").split())


# --- one writer ---------------------------------------------------------------


#: A run folder's lock (`RunDir.lock`) as another process takes it: through `lcil.files`, which
#: imports no torch, so that the other process starts in a second, not in several.
OTHER_LOCK = 'FolderLock({folder!r}, "run folder")'


def _hold_lock(folder: Path) -> subprocess.Popen:
    """Another process that holds the folder's lock until its stdin closes."""
    code = textwrap.dedent(f"""
        import sys
        from lcil.files import FolderLock
        with {OTHER_LOCK.format(folder=str(folder))}:
            print("held", flush=True)
            sys.stdin.read()
    """)
    p = subprocess.Popen(
        [sys.executable, "-c", code],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    assert p.stdout.readline().strip() == "held"
    return p


def test_a_second_writer_is_refused_at_once_naming_the_holder(tmp_path, data):
    run = tmp_path / "run"
    holder = _hold_lock(run)
    try:
        with pytest.raises(FolderLockedError) as e:
            train(_cfg(lr=2e-3), run, data=data, progress=False)
        assert f"pid {holder.pid}" in str(e.value) and "host" in str(e.value) and "command" in str(e.value)
        assert not (run / "config.json").exists()  # the refused writer wrote nothing
        result = CliRunner().invoke(
            app, ["train", "--algo", "bc", "--experiment", "multi-confusion", "--preset", "smoke", "--out", str(run)]
        )
        assert result.exit_code == 1 and f"pid {holder.pid}" in _plain(result.output)
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    train(_cfg(lr=2e-3), run, data=data, progress=False)  # the lock died with its holder
    assert RunDir(run).is_done


def test_a_training_run_holds_its_folders_lock(tmp_path, data):
    run = tmp_path / "run"
    probe = f"from lcil.files import FolderLock\nwith {OTHER_LOCK.format(folder=str(run))}: pass"
    seen = []

    def try_to_lock(epoch):
        r = subprocess.run(
            [sys.executable, "-c", probe], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": SRC}
        )
        seen.append((r.returncode, "FolderLockedError" in r.stderr and f"pid {os.getpid()}" in r.stderr))

    train(_cfg(epochs=1), run, data=data, progress=False, on_epoch_end=[try_to_lock])
    assert seen == [(1, True)]


def _other_process_can_lock(folder: Path) -> bool:
    """Whether another process can take `folder`'s lock now (it exits 1 on FolderLockedError)."""
    probe = f"from lcil.files import FolderLock\nwith {OTHER_LOCK.format(folder=str(folder))}: pass"
    r = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": SRC}
    )
    assert r.returncode in (0, 1), r.stderr
    assert (r.returncode == 1) == ("FolderLockedError" in r.stderr), r.stderr
    return r.returncode == 0


def test_the_lock_is_reentrant_in_one_process(tmp_path):
    with FolderLock(tmp_path):
        with FolderLock(tmp_path):  # the same process takes it again without blocking on itself
            assert not _other_process_can_lock(tmp_path)
        # the inner block's exit leaves the outer one holding it
        assert not _other_process_can_lock(tmp_path)
    assert _other_process_can_lock(tmp_path)  # the outer block's exit releases it
    with FolderLock(tmp_path):  # released: taken again
        assert not _other_process_can_lock(tmp_path)


def test_a_checkpoint_of_another_config_is_never_resumed(tmp_path, data):
    a = train(_cfg(epochs=1, lr=1e-3), tmp_path / "a", data=data, progress=False)
    with pytest.raises(TrainingDivergedError):  # b: started (config, data), no epoch kept
        train(_cfg(epochs=2, lr=1e30), tmp_path / "b", data=data, progress=False)
    b = tmp_path / "b"
    shutil.copy(a / "checkpoint.pt", b / "checkpoint.pt")
    # the manifest sees the copy
    with pytest.raises(RunDirIntegrityError, match=re.escape("checkpoint.pt: not in manifest.json")):
        train(_cfg(epochs=2, lr=1e30), b, data=data, progress=False)
    (b / "manifest.json").unlink()  # a legacy folder (no marker recording a manifest either): the
    (b / RunDir.MARKER).unlink()  # checkpoint's own config hash still refuses it
    with pytest.raises(RunConfigMismatchError, match=re.escape("lr: checkpoint has 0.001, asked 1e")):
        train(_cfg(epochs=2, lr=1e30), b, data=data, progress=False)
    assert not (b / "done").exists()


# --- divergence -----------------------------------------------------------------


def test_divergence_stops_training_with_the_epoch_and_seeds(tmp_path, data):
    with pytest.raises(TrainingDivergedError) as e:
        train(_cfg(lr=1e30), tmp_path, data=data, progress=False)
    assert e.value.epoch == 1 and e.value.seeds == [0, 1] and "epoch 1" in str(e.value)
    assert not (tmp_path / "done").exists() and not (tmp_path / "metrics.jsonl").exists()


def test_a_later_epochs_divergence_names_that_epoch_and_seed(tmp_path):
    check_finite(2, [0, 1], {"train_loss": [0.1, 0.2]}, tmp_path)
    with pytest.raises(TrainingDivergedError) as e:
        check_finite(3, [4, 5], {"train_loss": [0.1, math.inf], "train_action": [0.1, 0.2]}, tmp_path)
    assert (e.value.epoch, e.value.seeds) == (3, [5]) and "epochs 1–2 are kept" in str(e.value)


def test_the_cli_refuses_a_diverging_run_without_a_traceback(tmp_path):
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
            "--seeds",
            "1",
            "--epochs",
            "1",
            "--lr",
            "1e30",
            "--out",
            str(tmp_path / "r"),
        ],
    )
    assert result.exit_code == 1 and "training diverged at epoch 1" in _plain(result.output)
    assert not (tmp_path / "r" / "done").exists()


def test_metrics_are_strict_json_even_with_non_finite_values(tmp_path):
    rd = RunDir(tmp_path)
    rd.write_metrics([{"epoch": 1, "seed": 0, "test_mse": math.nan, "test_bleu": math.inf, "train_loss": 0.5}])

    def refuse(token):
        raise ValueError(token)

    row = json.loads(rd.metrics.read_text(), parse_constant=refuse)
    assert row == {"epoch": 1, "seed": 0, "test_mse": None, "test_bleu": None, "train_loss": 0.5}


# --- done and the metrics ----------------------------------------------------------


def test_done_records_epochs_per_seed_and_metrics_are_checked_complete(tmp_path, data):
    run = train(_cfg(), tmp_path / "run", data=data, progress=False)
    assert json.loads((run / "done").read_text()) == {"epochs": 2, "seeds": {"0": 2, "1": 2}}
    legacy = shutil.copytree(run, tmp_path / "legacy")
    (legacy / "manifest.json").unlink()  # a folder from before the manifest (and the marker)
    (legacy / RunDir.MARKER).unlink()
    lines = (legacy / "metrics.jsonl").read_text().splitlines()
    (legacy / "metrics.jsonl").write_text("\n".join(lines[:2]) + "\n")  # epoch 1 only: "as if it were the last"
    with pytest.raises(RunDirIntegrityError, match=r"metrics.jsonl: incomplete for epochs 1–2 × seeds \[0, 1\]"):
        read_metrics(legacy)
    (legacy / "metrics.jsonl").write_text("")
    with pytest.raises(RunDirIntegrityError, match="incomplete"):
        read_metrics(legacy)


def test_a_resume_with_lost_metrics_lines_is_refused(tmp_path, data):
    run = train(_cfg(epochs=2), tmp_path / "run", data=data, progress=False)
    (run / "manifest.json").unlink()  # legacy (no manifest, no marker): only the completeness check stands
    (run / RunDir.MARKER).unlink()
    (run / "done").unlink()
    lines = (run / "metrics.jsonl").read_text().splitlines()
    (run / "metrics.jsonl").write_text("\n".join(lines[2:]) + "\n")  # epoch 1's rows lost
    with pytest.raises(RunDirIntegrityError, match=r"lacks 2 \(epoch, seed\) row"):
        train(_cfg(epochs=3), run, data=data, progress=False)
    assert not (run / "done").exists()


# --- the folder: a failed start, foreign files, temp files, a full disk ------------


def test_a_failed_start_does_not_block_the_corrected_command(tmp_path, data):
    with pytest.raises(TrainingDivergedError):
        train(_cfg(lr=1e30), tmp_path, data=data, progress=False)
    assert (tmp_path / "config.json").exists()
    train(_cfg(lr=1e-3), tmp_path, data=data, progress=False)  # another lr: accepted, nothing was trained
    assert RunDir(tmp_path).is_done and json.loads((tmp_path / "config.json").read_text())["lr"] == 1e-3


def test_a_failed_device_check_writes_nothing(tmp_path, data, monkeypatch):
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
            "--device",
            "tpu",
            "--out",
            str(tmp_path / "r"),
        ],
    )
    assert result.exit_code == 2 and not (tmp_path / "r").exists()


def test_a_foreign_folder_is_never_written_into(tmp_path, data):
    (tmp_path / "thesis.tex").write_text("mine")
    with pytest.raises(NotARunDirError, match=re.escape("thesis.tex")):
        train(_cfg(), tmp_path, data=data, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]
    result = CliRunner().invoke(
        app, ["train", "--algo", "bc", "--experiment", "multi-confusion", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2 and "not an lcil run folder" in _plain(result.output)


def test_stale_temp_files_are_removed_on_the_next_start(tmp_path, data):
    run = train(_cfg(epochs=1), tmp_path, data=data, progress=False)
    stale = run / ".checkpoint.pt.x1y2z3.tmp.pt"
    stale.write_bytes(b"half a checkpoint")
    train(_cfg(epochs=2), run, data=data, progress=False)
    assert not stale.exists() and not [p for p in run.iterdir() if p.name.startswith(".")]


def test_a_full_disk_is_said_as_such(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    atomic_write_text(target, "old")

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files_module.Path, "write_text", full)
    with pytest.raises(DiskFullError, match="no space left on the disk"):
        atomic_write_text(target, "new")
    monkeypatch.undo()
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_parse_errors_of_the_packages_files_are_its_own_errors(tmp_path):
    bad = tmp_path / "wv.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(WordVectorsFileError):
        WordVectors.load(bad)
    run = shutil.copytree(ASSET, tmp_path / "old")
    (run / "done").write_text("{not json")
    with pytest.raises(RunDirIntegrityError, match="done"):
        read_metrics(run)
    (run / "done").write_text('{"epochs": 1}')
    (run / "metrics.jsonl").write_text('{"seed": 0}\n')  # a KeyError inside
    with pytest.raises(RunDirIntegrityError, match="line 1"):
        read_metrics(run)


# --- usage errors --------------------------------------------------------------------


@pytest.mark.parametrize(
    "args,option",
    [
        (["reproduce", "--seeds", "0"], "--seeds"),
        (["reproduce", "--preset", "xyz"], "--preset"),
        (["reproduce", "--device", "tpu"], "--device"),
        (["reproduce", "--jobs", "-2"], "--jobs"),
        (["reproduce", "--dagger", "-1"], "--dagger"),
        (["reproduce", "--out", ""], "--out"),
        (["train", "--algo", "bc", "--experiment", "multi-confusion", "--dagger", "-1", "--out", "x"], "--dagger"),
        (["train", "--algo", "bc", "--experiment", "multi-confusion", "--out", ""], "--out"),
        (["world", "--seed", "-1", "--out", "x"], "--seed"),
        (["lang-stats", "--seed", "-1"], "--seed"),
    ],
)
def test_every_bad_option_is_a_usage_error(tmp_path, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)  # no traceback
    assert option in _plain(result.output)
    assert list(tmp_path.iterdir()) == []  # a refused command leaves nothing behind


def test_reproduce_refuses_a_foreign_out_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    result = CliRunner().invoke(app, ["reproduce", "--preset", "smoke", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "notes.txt" in _plain(result.output)


# --- the language and the policy ------------------------------------------------------


def test_an_empty_grammar_and_an_empty_sentence_are_refused(tmp_path):
    with pytest.raises(GrammarError, match="no %behavior"):
        parse_grammar("", "empty.bnf")
    with pytest.raises(GrammarError, match=r"eps\.bnf:1: behaviour b: .* can derive a sentence of no words"):
        parse_grammar("%behavior b multi <s>\n<s> ::= ε\n", "eps.bnf")  # ε only
    with pytest.raises(GrammarError, match="no words"):
        parse_grammar("%category verbs go\n%behavior b multi <s>\n<s> ::= ε | 'go'\n", "eps.bnf")
    (tmp_path / "empty.bnf").write_text("")
    result = CliRunner().invoke(app, ["lang-stats", "--grammar", str(tmp_path / "empty.bnf")])
    assert result.exit_code == 2 and "no %behavior" in _plain(result.output)


def test_policy_acts_on_an_empty_batch_and_refuses_non_finite_states():
    policy = Policy.load(ASSET)  # L-CIL
    assert policy.act(np.zeros((0, 4), np.float32), []).shape == (0, 2)
    assert Policy.load_all(ASSET).act(np.zeros((0, 4), np.float32), []).shape == (1, 0, 2)
    states = np.zeros((2, 4), np.float32)
    states[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"row\(s\) \[1\]"):
        policy.act(states, ["turn right at krucza street and drive straight"] * 2)


def test_a_deleted_manifest_does_not_turn_the_integrity_checks_off(tmp_path, pristine):
    """Flipped bytes in the checkpoint, and the manifest that would catch them deleted: the
    folder's marker recorded a manifest, so its loss is itself an integrity error."""
    run = shutil.copytree(pristine["finished"], tmp_path / "run", ignore=shutil.ignore_patterns("lock"))
    (run / "manifest.json").unlink()
    flip(run / "checkpoint.pt")
    with pytest.raises(RunDirIntegrityError, match=r"manifest\.json: missing, though lcil\.json records"):
        Policy.load(run)
    with pytest.raises(RunDirIntegrityError, match=r"manifest\.json: missing"):
        train(smoke_config(), run, progress=False)
    assert (run / "done").exists() and not (run / "manifest.json").exists()  # refused: nothing rewritten


def test_the_smoke_run_folder_files_are_all_covered_by_the_manifest(tmp_path, pristine):
    m = json.loads((pristine["finished"] / "manifest.json").read_text())
    assert set(m["files"]) == set(RunDir.TRACKED) - {RunDir.SENTENCE_EMBEDDINGS} and "pending" not in m  # not ST-CIL
    assert smoke_config().epochs == 2


def test_a_full_disk_seen_by_torch_is_said_as_such(tmp_path, monkeypatch):
    target = tmp_path / "checkpoint.pt"

    def torch_full(*a, **k):
        raise RuntimeError("[enforce fail at inline_container.cc] PytorchStreamWriter failed writing file data/0")

    class Usage:
        free = 0

    monkeypatch.setattr(files_module.shutil, "disk_usage", lambda path: Usage)
    with pytest.raises(DiskFullError, match="no space left"), files_module.atomic_path(target) as tmp:
        torch_full(tmp)
    assert list(tmp_path.iterdir()) == []


def test_reproduce_retrains_a_run_whose_files_fail_their_check(tmp_path):
    calls = []

    def fake_train(config, run_dir):
        calls.append(run_dir.name)
        rd = RunDir(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        rd.check_config(config)
        rd.write_metrics([{"epoch": e, "seed": s} for e in range(1, config.epochs + 1) for s in config.seed_list])
        rd.mark_done(config.epochs, config.seed_list)

    preset = get_preset("smoke")
    records = run_grid(preset, tmp_path, train_fn=fake_train, log=None)
    broken = records[3].dir
    (broken / "metrics.jsonl").write_text((broken / "metrics.jsonl").read_text()[:40])
    calls.clear()
    said = []
    again = run_grid(preset, tmp_path, train_fn=fake_train, log=said.append)
    assert calls == [broken.name] and again[3].status == "trained"
    assert any("failed its integrity check" in s and "metrics.jsonl" in s for s in said)
    assert RunDir(broken).verify() and read_metrics(broken)


def test_an_edited_word_vector_file_is_checked_against_the_vocabulary_even_in_a_legacy_folder(tmp_path):
    run = shutil.copytree(ASSET, tmp_path / "old")  # no manifest
    with np.load(run / "word_vectors.npz", allow_pickle=False) as z:
        arrays = {k: z[k].copy() for k in z.files}
    arrays["vectors"][3] *= -1.0
    with open(run / "word_vectors.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(RunDirIntegrityError, match=r"word_vectors\.npz: its words or vectors differ from .*vocab\.pt"):
        Policy.load(run)


def test_run_errors_survive_the_trip_from_a_worker_process():
    e = pickle.loads(pickle.dumps(TrainingDivergedError("diverged at epoch 3", 3, [1])))
    assert (str(e), e.epoch, e.seeds) == ("diverged at epoch 3", 3, [1])
    assert str(pickle.loads(pickle.dumps(FolderLockedError("in use by pid 1")))) == "in use by pid 1"


def test_an_unreadable_dagger_summary_or_demonstrations_file_is_a_named_error(tmp_path):
    """The package's own error types wrap the parsing errors of its files (DAgger's summary,
    a demonstrations file), naming the file."""
    from lcil.dagger import dagger
    from lcil.train import RunDirIntegrityError, make_config
    from lcil.world.demonstrations import DemonstrationFileError, load_demonstrations

    run = tmp_path / "run"
    shutil.copytree(ASSET, run)
    (run / "dagger.json").write_text("{not json")
    config = make_config("smoke", algo="lcil", experiment="multi-confusion", seeds=1, epochs=1)
    with pytest.raises(RunDirIntegrityError, match=re.escape("dagger.json: unreadable DAgger summary")):
        dagger(config, run, rounds=1)
    assert not (run / "dagger_1").exists()
    bad = tmp_path / "left.npz"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(DemonstrationFileError, match=re.escape("left.npz: not a readable demonstrations file")):
        load_demonstrations(bad)
