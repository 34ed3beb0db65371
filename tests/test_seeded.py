"""Independent seeds (`TrainConfig.seed_data`, `lcil.train.seeded`): each seed its own data, batched."""

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import lcil
from lcil.cli import app
from lcil.evaluate.suite import RunRef, evaluate_run
from lcil.lang import sentences
from lcil.models import ModelSpec, build_model
from lcil.train import (
    RunDir,
    RunDirIntegrityError,
    TrainConfig,
    load_checkpoint,
    make_config,
    make_optimizer,
    read_metrics,
    train,
)
from lcil.train.data import sentence_table, synthetic_dataset
from lcil.train.seeded import _seed_tensors, held_step, independent_data_seed

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _smoke(tmp_path, name, seed_data, algo="lcil", **kw):
    cfg = make_config(
        "smoke", algo=algo, experiment="multi-confusion", seeds=kw.pop("seeds", 2), seed_data=seed_data, **kw
    )
    return train(cfg, tmp_path / name, progress=False)


def _seed_files(run, seeds):
    """Each seed's (dataset, vocabulary, word vectors) as its run folder holds them."""
    rd = RunDir(run)
    homes = [rd.seed_data(s, i == 0) for i, s in enumerate(seeds)]
    return [(h.load_dataset(), h.load_vocab(), h.load_word_vectors()) for h in homes]


def _train_pairs(dataset):
    """(first state, sentence) of each training trajectory: the demonstrations and their pairing."""
    tr = dataset.splits["train"]
    change = np.r_[True, (tr.sentence[1:] != tr.sentence[:-1]).numpy()]
    return [(tuple(tr.states[i].tolist()), dataset.sentences[int(tr.sentence[i])]) for i in np.flatnonzero(change)]


@pytest.fixture(scope="module")
def independent(tmp_path_factory):
    return _smoke(tmp_path_factory.mktemp("ind"), "run", "independent")


def test_two_seeds_of_an_independent_run_have_their_own_data(independent):
    (d0, v0, w0), (d1, v1, w1) = _seed_files(independent, [0, 1])
    p0, p1 = _train_pairs(d0), _train_pairs(d1)
    assert {s for s, _ in p0}.isdisjoint({s for s, _ in p1})  # other demonstrations (starts)
    assert {x for _, x in p0} != {x for _, x in p1}  # other sentence splits and pairing
    assert set(v0[0]) == set(v1[0]) and not np.allclose(w0.encode(["left"]), w1.encode(["left"]))  # other word vectors
    assert d0.config["seed"] == independent_data_seed(0, 0) and d1.config["seed"] == independent_data_seed(0, 1)
    assert w1.meta["seed"] == independent_data_seed(0, 1)


@pytest.mark.slow  # trains a smoke run
def test_a_shared_data_run_gives_every_seed_the_same_data(tmp_path):
    run = _smoke(tmp_path, "shared", "shared")
    assert not (run / RunDir.SEED_DATA).exists()
    policy = lcil.Policy.load_all(run)
    assert policy.seed_vectors is None and policy.data_seeds == [0, 0]
    assert RunDir(run).load_dataset().config["seed"] == 0
    e = policy.embed(["turn left at krucza street"])
    assert not np.allclose(e[0], e[1])  # the seeds still differ (initialisation, batch order)


def test_a_policy_of_seed_1_reads_seed_1s_word_vectors(independent):
    (_, _, w0), (_, _, w1) = _seed_files(independent, [0, 1])
    one = lcil.Policy.load(independent, seed=1)
    assert one.data_seeds == [independent_data_seed(0, 1)]
    vectors, wv = one.seed_vectors[0]
    assert np.array_equal(wv.vectors, w1.vectors)
    words = ["turn", "left", "krucza"]
    assert np.array_equal(vectors[[one.words.index(w) for w in words]], w1.encode(words))
    assert not np.allclose(vectors[[one.words.index(w) for w in words]], w0.encode(words))
    both = lcil.Policy.load_all(independent)
    sents = ["turn left at krucza street", "take the second exit at the roundabout"]
    assert np.allclose(both.embed(sents)[1], one.embed(sents), atol=1e-6)
    assert both.decode(sents)[1] == one.decode(sents)
    # seed 1 read with seed 0's vectors is another input: the rows really are its own
    one.seed_vectors = [both.seed_vectors[0]]
    assert not np.allclose(both.embed(sents)[1], one.embed(sents), atol=1e-4)


@pytest.mark.slow  # trains two smoke runs
def test_same_seed_same_numbers_and_a_seeds_data_do_not_depend_on_its_neighbours(tmp_path, independent):
    again = _smoke(tmp_path, "again", "independent")
    strip = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
    assert strip(read_metrics(again)) == strip(read_metrics(independent))
    alone = _smoke(tmp_path, "alone", "independent", seeds=1, first_seed=1)
    ((d_alone, v_alone, _),) = _seed_files(alone, [1])
    _, (d1, v1, _) = _seed_files(independent, [0, 1])
    assert _train_pairs(d_alone) == _train_pairs(d1) and np.array_equal(v_alone[1], v1[1])


@pytest.mark.parametrize("algo", ["cil", "lcil"])
def test_seeds_of_unequal_data_train_as_they_would_alone(tmp_path, algo):
    """Seed 1 has 18 batches an epoch, seed 0 12: held through the 6 batches past its end, seed 0
    is itself trained alone, as seed 1 is. Adam's betas are 0.5 here: its one step count per
    tensor counts a held seed's held steps, which moves only its bias correction (1 − β^t),
    1 to within 1e-4 from the 13th step with betas of 0.5 (with Table 6.1's, a drift of
    about 1 % in MSE after 3 epochs of this extreme imbalance; at quick scale a seed lags by
    at most one step in 70)."""
    data = [
        synthetic_dataset(n_behaviors=3, trajectories=5, samples_per_trajectory=n, seed=s)
        for s, n in ((0, 16), (1, 24))
    ]
    cfg = {
        "algo": algo,
        "epochs": 3,
        "lr": 1e-3,
        "batch_size": 16,
        "trajectories": 5,
        "device": "cpu",
        "seed_data": "independent",
        "betas": (0.5, 0.5),
    }
    together = train(TrainConfig(seeds=2, **cfg), tmp_path / "all", data=data, progress=False)
    rows_all = read_metrics(together)
    params_all = load_checkpoint(together / "checkpoint.pt")["model"]
    for s in range(2):
        alone = train(TrainConfig(seeds=1, first_seed=s, **cfg), tmp_path / f"s{s}", data=[data[s]], progress=False)
        for a, b in zip(read_metrics(alone), [r for r in rows_all if r["seed"] == s], strict=True):
            for k in a:
                if k != "seconds":
                    assert a[k] == pytest.approx(b[k], rel=1e-3, abs=1e-5), (s, k)
        for k, v in load_checkpoint(alone / "checkpoint.pt")["model"].items():
            if not k.startswith("state_") and v.dim() and v.shape[0] == 1:
                assert torch.allclose(v[0], params_all[k][s], atol=1e-4), (s, k)


def test_a_held_seed_leaves_the_step_as_it_entered():
    data, words, vectors = synthetic_dataset()
    table = sentence_table(data.tokens, words, vectors)
    model = build_model(ModelSpec(algo="lcil", n_seeds=3, vocab_size=len(words))).initialize([0, 1, 2], "default")
    opt = make_optimizer(model, TrainConfig())
    tr = data.splits["train"]
    idx = torch.arange(32).expand(3, -1)

    def step(held):
        with held_step(model, opt, held):
            loss, _ = model.batch_loss(tr.states[idx], tr.actions[idx], tr.sentence[idx], table, None)
            opt.zero_grad()
            loss.sum().backward()
            opt.step()

    step(None)  # Adam's moments exist
    tensors = lambda: [t.detach().clone() for t in _seed_tensors(model, opt)]  # noqa: E731
    before = tensors()
    step(torch.tensor([1]))
    after = tensors()
    assert all(torch.equal(a[1], b[1]) for a, b in zip(before, after))
    assert not all(torch.equal(a[0], b[0]) for a, b in zip(before, after))  # the others did step


def test_one_dataset_for_an_independent_run_is_refused(tmp_path):
    with pytest.raises(lcil.train.ConfigError, match=r"one .dataset, words, vectors. per seed"):
        train(
            TrainConfig(seeds=2, epochs=1, seed_data="independent"),
            tmp_path / "r",
            data=synthetic_dataset(),
            progress=False,
        )


@pytest.mark.slow  # trains a smoke run
def test_a_changed_seed_data_file_is_caught_on_resume(tmp_path):
    run = _smoke(tmp_path, "run", "independent", algo="cil")
    path = RunDir(run).seed_data(1, False).dataset
    path.write_bytes(path.read_bytes()[:-10])
    cfg = make_config("smoke", algo="cil", experiment="multi-confusion", seeds=2, seed_data="independent", epochs=3)
    with pytest.raises(RunDirIntegrityError, match="seed-1"):
        train(cfg, run, progress=False)


def test_the_closed_loop_suite_tells_each_seed_its_own_test_sentences(independent):
    ev = evaluate_run(RunRef("lcil", "multi-confusion", independent), 2, 0, max_steps=5, keep_trajectories=False)
    b = ev.behaviors[0]
    told = ev.episodes[b].result.instructions
    assert len(told) == 2 and told[0] != told[1]
    for k, row in enumerate(told):
        pool = sentences(b, "test", seed=independent_data_seed(0, k))
        assert row[0] == pool[0]


def test_bad_seed_data_is_a_usage_error(tmp_path):
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--algo",
            "cil",
            "--experiment",
            "multi-confusion",
            "--preset",
            "smoke",
            "--seed-data",
            "both",
            "--out",
            str(tmp_path / "r"),
        ],
    )
    assert res.exit_code == 2 and "seed_data" in res.output.replace("-", "_") and "independent" in res.output
    assert not json.dumps(res.output).count("Traceback")
