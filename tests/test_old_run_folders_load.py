"""A legacy run folder, as lcil wrote them before run folders had a manifest
(tests/assets/legacy_run: `lcil train --algo lcil --experiment multi-confusion --preset smoke
--seeds 1 --epochs 1` at 7ad3369), still loads as a policy and resumes, with the numbers an
uninterrupted run gets."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from lcil import Policy
from lcil.models.cell import use_kernel
from lcil.train import RunDir, make_config, read_metrics, train
from lcil.train.data import Dataset

ASSET = Path(__file__).parent / "assets" / "legacy_run"


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_the_asset_is_small_and_complete():
    names = {p.name for p in ASSET.iterdir()}
    assert names == {
        "config.json",
        "dataset.pt",
        "vocab.pt",
        "word_vectors.npz",
        "metrics.jsonl",
        "checkpoint.pt",
        "done",
    }
    assert sum(p.stat().st_size for p in ASSET.iterdir()) < 1_000_000


def test_an_old_run_folder_loads_as_a_policy(tmp_path):
    run = shutil.copytree(ASSET, tmp_path / "old")
    assert RunDir(run).verify() is False  # no manifest: legacy, unverified, not an error
    policy = Policy.load(run)
    ds = Dataset.load(run / "dataset.pt")
    test = ds.splits["test"]
    a = policy.act(test.states[:5].numpy(), [ds.sentences[i] for i in test.sentence[:5].tolist()])
    assert a.shape == (5, 2) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    assert policy.seeds == [0] and policy.algo == "lcil"


@pytest.mark.slow  # resumes the old run and trains a fresh one to compare
def test_an_old_run_folder_resumes_as_if_never_interrupted(tmp_path):
    run = shutil.copytree(ASSET, tmp_path / "old")
    before = read_metrics(run)
    assert [(r["epoch"], r["seed"]) for r in before] == [(1, 0)]
    config = make_config("smoke", algo="lcil", experiment="multi-confusion", seeds=1, epochs=2)
    # The old code's GRU ran as torch operations; the compiled recurrences (lcil.models.cell) agree
    # with them to float rounding only (tests/models/test_sequence.py), so equality is the torch path's.
    with use_kernel(False):
        _resume_and_compare(config, run, before, tmp_path)


def _resume_and_compare(config, run, before, tmp_path):
    train(config, run, progress=False)  # no RunConfigMismatchError: the same config, more epochs
    after = read_metrics(run)
    assert after[:1] == before  # epoch 1 untouched, seconds included
    assert [(r["epoch"], r["seed"]) for r in after] == [(1, 0), (2, 0)]
    # `done` now also records the epochs per seed; the old folder is read unverified (no manifest)
    # until the resumed run writes its first manifest.
    assert json.loads(RunDir(run).done.read_text()) == {"epochs": 2, "seeds": {"0": 2}}
    assert RunDir(run).verify() is True
    # The new code, from scratch, gives the old code's epoch 1 and the resumed epoch 2: exactly on the
    # machine that wrote the asset, to float32 rounding on another CPU (its BLAS sums in another order;
    # measured on an AMD EPYC: 1e-5 relative), far below what any change of the computation moves.
    fresh = _strip(read_metrics(train(config, tmp_path / "fresh", progress=False)))
    resumed = _strip(after)
    assert [sorted(r) for r in fresh] == [sorted(r) for r in resumed]
    for f, r in zip(fresh, resumed):
        assert f == pytest.approx(r, rel=1e-3, abs=1e-6), (f, r)
