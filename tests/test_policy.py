"""lcil.Policy: loading one seed or all, acting like the trainer evaluates, bad checkpoints, OOV."""

import os
import pickle

import numpy as np
import pytest
import torch

from lcil.lang.word2vec import OutOfVocabularyError
from lcil.policy import CheckpointError, Policy, SeedNotInRunError
from lcil.train import TrainConfig, read_metrics, train
from lcil.train.data import synthetic_dataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def data():
    return synthetic_dataset(n_behaviors=3, trajectories=5, samples_per_trajectory=16)


def _run(tmp_path_factory, data, algo):
    cfg = TrainConfig(algo=algo, seeds=3, epochs=1, lr=1e-3, batch_size=32, trajectories=5, device="cpu")
    return train(cfg, tmp_path_factory.mktemp(algo), data=data, progress=False)


@pytest.fixture(scope="module")
def lcil_run(tmp_path_factory, data):
    return _run(tmp_path_factory, data, "lcil")


@pytest.fixture(scope="module")
def cil_run(tmp_path_factory, data):
    return _run(tmp_path_factory, data, "cil")


def test_one_seed_equals_its_slice_of_all_and_matches_the_trainer(lcil_run, data):
    ds = data[0]
    test = ds.splits["test"]
    sentences = [ds.sentences[i] for i in test.sentence.tolist()]
    everyone = Policy.load_all(lcil_run)
    all_actions = everyone.act(test.states.numpy(), sentences)
    assert all_actions.shape == (3, len(test), 2) and all_actions.dtype == np.float32
    assert np.all(np.abs(all_actions) <= 1)
    rows = read_metrics(lcil_run)
    for s in range(3):
        one = Policy.load(lcil_run, seed=s).act(test.states.numpy(), sentences)
        assert one.shape == (len(test), 2)
        np.testing.assert_allclose(one, all_actions[s], atol=1e-6)
        mse = float(np.mean((one - test.actions.numpy()) ** 2))
        assert mse == pytest.approx(next(r["test_mse"] for r in rows if r["seed"] == s), abs=1e-6)


def test_embed_and_decode(lcil_run, data):
    ds = data[0]
    p = Policy.load(lcil_run, seed=0)
    r = p.embed(ds.sentences[:4])
    assert r.shape == (4, 32)
    assert Policy.load_all(lcil_run).embed(ds.sentences[:4]).shape == (3, 4, 32)
    decoded = p.decode(ds.sentences[:2])
    assert [len(d) for d in decoded] == [len(ds.tokens[0]), len(ds.tokens[1])]
    assert all(w in p.words for d in decoded for w in d)


def test_out_of_vocabulary_word_names_the_word(lcil_run):
    p = Policy.load(lcil_run, unknown="refuse")
    with pytest.raises(OutOfVocabularyError, match="zebra"):
        p.act(np.zeros((1, 4)), ["w0 zebra w1"])
    with pytest.raises(ValueError, match="sentences"):
        p.act(np.zeros((2, 4)), ["w0"])


def test_cil_unseen_behaviour_acts_with_the_unused_slot(cil_run):
    p = Policy.load(cil_run, seed=0)
    states = np.tile([[500.0, 500.0, 0.1, 5.0]], (3, 1))
    a = p.act(states, ["synthetic/b0", "synthetic/b1", "synthetic/b2"])
    assert a.shape == (3, 2) and not np.allclose(a[0], a[1])
    # A behaviour the run never trained on: the unused slot, not one of the trained codes.
    slots = p._behavior_slots(["synthetic/b0", "synthetic/b2", "ambiguous/second_left"]).tolist()
    assert slots[0] == 0 and slots[1] == 2 and slots[2] == 3


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_bad_checkpoints_get_a_clear_error(lcil_run, tmp_path):
    blob = (lcil_run / "checkpoint.pt").read_bytes()
    for name, content in [("truncated", blob[: len(blob) // 2]), ("garbage", os.urandom(4096)), ("empty", b"")]:
        d = tmp_path / name
        d.mkdir()
        (d / "checkpoint.pt").write_bytes(content)
        with pytest.raises(CheckpointError, match="checkpoint"):
            Policy.load(d)

    # A pickle that would run code: weights-only loading refuses it.
    class Evil:
        def __reduce__(self):
            return (os.system, ("echo pwned",))

    d = tmp_path / "evil"
    d.mkdir()
    (d / "checkpoint.pt").write_bytes(pickle.dumps(Evil()))
    with pytest.raises(CheckpointError):
        Policy.load(d)

    # A valid file of the wrong shape: incompatible.
    d = tmp_path / "incompatible"
    d.mkdir()
    ckpt = torch.load(lcil_run / "checkpoint.pt", weights_only=True)
    ckpt["spec"]["hidden"] = 64
    torch.save(ckpt, d / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="does not fit"):
        Policy.load(d)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        Policy.load(tmp_path / "nowhere")


def test_unknown_seed(lcil_run):
    with pytest.raises(SeedNotInRunError, match=r"seeds: \[0, 1, 2\]"):
        Policy.load(lcil_run, seed=7)


def test_bc_ignores_sentences(tmp_path_factory, data):
    run = _run(tmp_path_factory, data, "bc")
    p = Policy.load(run, seed=2)
    s = data[0].splits["test"].states.numpy()[:5]
    assert np.array_equal(p.act(s), p.act(s, ["anything"] * 5))


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """`lcil train ... --preset smoke` on the real world and language, as a user runs it."""
    from typer.testing import CliRunner

    from lcil.cli import app

    out = tmp_path_factory.mktemp("smoke")
    args = [
        "train",
        "--algo",
        "lcil",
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
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return out


def test_cli_smoke_run_acts_and_resumes(smoke_run):
    from typer.testing import CliRunner

    from lcil.cli import app
    from lcil.lang import sentences
    from lcil.train.data import Dataset

    assert (smoke_run / "done").exists()
    rows = read_metrics(smoke_run)
    assert [(r["epoch"], r["seed"]) for r in rows] == [(1, 0), (1, 1), (2, 0), (2, 1)]
    ds = Dataset.load(smoke_run / "dataset.pt")
    test = ds.splits["test"]
    policy = Policy.load(smoke_run)
    a = policy.act(test.states[:7].numpy(), [ds.sentences[i] for i in test.sentence[:7].tolist()])
    assert a.shape == (7, 2) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    # Any sentence of the grammar works, not only the dataset's.
    fresh = sentences("multi/uturn_at_krucza", "test", seed=5)[:3]
    assert policy.act(np.zeros((3, 4)) + [1500, 1600, 0, 5], fresh).shape == (3, 2)
    policy.unknown = "refuse"
    with pytest.raises(OutOfVocabularyError, match="skateboard"):
        policy.act(np.zeros((1, 4)), ["turn left at the skateboard"])
    # Same folder again: finished, nothing retrained; another setting: refused, exit 1.
    again = CliRunner().invoke(
        app,
        [
            "train",
            "--algo",
            "lcil",
            "--experiment",
            "multi-confusion",
            "--preset",
            "smoke",
            "--seeds",
            "2",
            "--out",
            str(smoke_run),
            "--device",
            "cpu",
        ],
    )
    assert again.exit_code == 0 and read_metrics(smoke_run) == rows
    other = CliRunner().invoke(
        app,
        [
            "train",
            "--algo",
            "lcil",
            "--experiment",
            "multi-confusion",
            "--preset",
            "smoke",
            "--seeds",
            "2",
            "--lr",
            "0.5",
            "--out",
            str(smoke_run),
        ],
    )
    assert other.exit_code == 1 and "different config" in other.output


def test_cli_rejects_bad_values(tmp_path):
    from typer.testing import CliRunner

    from lcil.cli import app

    for flag, value, valid in (
        ("--algo", "gail", "lcil-f"),
        ("--experiment", "multi", "composite-ambiguous"),
        ("--preset", "huge", "quick"),
        ("--device", "tpu", "cuda"),
    ):
        args = {"--algo": "bc", "--experiment": "multi-confusion", "--preset": "smoke", "--device": "cpu"}
        args[flag] = value
        result = CliRunner().invoke(
            app, ["train", "--out", str(tmp_path / "x")] + [x for kv in args.items() for x in kv]
        )
        assert result.exit_code == 2, result.output
        assert value in result.output and valid in result.output
