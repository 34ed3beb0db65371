"""DAgger: aggregation, expert labels, training sentences only, warm start, resume."""

import json

import numpy as np
import pytest
import torch

from lcil.dagger import DaggerConfig, DaggerConfigError, collect, dagger, dagger_runs
from lcil.train import RunDir


def round_dir(out, k):
    """Round k's folder (round 0 is the run itself), as `RunDir` names it."""
    return out if k == 0 else RunDir(out).dagger_round(k).path


@pytest.fixture(scope="module")
def dagger_run(tmp_path_factory):
    from lcil.train import make_config

    root = tmp_path_factory.mktemp("dagger")
    cfg = make_config("smoke", algo="bc", experiment="multi-confusion", seeds=2, device="cpu")
    # Episodes long enough for a smoke-trained learner to drift off the demonstrated states, short
    # enough to keep the test fast.
    last = dagger(
        cfg, root / "bc", rounds=2, dagger_config=DaggerConfig(max_steps=400), progress=False, cache_dir=root / "cache"
    )
    return cfg, root / "bc", last


def _train(path):
    from lcil.train.data import Dataset

    return Dataset.load(path / "dataset.pt")


def test_rounds_aggregate_expert_labelled_states(dagger_run):
    from lcil.world.expert import Expert

    _cfg, out, last = dagger_run
    assert last == round_dir(out, 2) and dagger_runs(out) == [out, round_dir(out, 1), last]
    assert last == out / "dagger_2" and (out / "dagger.json").exists()  # the file names of old run folders
    d0, d1, d2 = (_train(p) for p in dagger_runs(out))
    for a, b in ((d0, d1), (d1, d2)):
        ta, tb = a.splits["train"], b.splits["train"]
        assert len(tb) > len(ta)
        torch.testing.assert_close(tb.states[: len(ta)], ta.states)  # D grows, nothing is dropped
        for name in ("test", "new_word"):  # the offline test sets stay the same
            torch.testing.assert_close(b.splits[name].states, a.splits[name].states)
    new = slice(len(d0.splits["train"]), len(d1.splits["train"]))
    tr = d1.splits["train"]
    states, actions = tr.states[new].numpy(), tr.actions[new].numpy()
    behavior, sentence = tr.behavior[new].numpy(), tr.sentence[new].numpy()
    train_rows = set(d0.splits["train"].sentence.tolist())
    assert set(sentence.tolist()) <= train_rows  # never a test or new-word sentence
    for i, b in enumerate(d0.train_behaviors):
        m = behavior == i
        assert m.any()
        e = Expert(b)
        np.testing.assert_allclose(actions[m], e.act(states[m]), atol=1e-6)  # the expert's labels
        assert all(d0.sentence_behavior[r] == i for r in set(sentence[m].tolist()))
        _, lat, _ = e.path.project(states[m, :2].astype(np.float64))
        assert np.abs(lat).max() <= DaggerConfig().max_label_offset
    summary = json.loads((out / "dagger.json").read_text())
    assert [r["round"] for r in summary["rounds"]] == [0, 1, 2]
    assert summary["rounds"][1]["added"]["total"] == len(d1.splits["train"]) - len(d0.splits["train"])


def test_the_learner_visits_states_the_expert_never_shows(dagger_run):
    # The point of DAgger: a smoke-trained learner drifts; its states reach farther from
    # the path than any demonstration does.
    from lcil.world.expert import Expert

    _, out, _ = dagger_run
    d0, d1 = _train(out), _train(round_dir(out, 1))
    n0 = len(d0.splits["train"])
    far = []
    for part in (slice(0, n0), slice(n0, None)):
        tr = d1.splits["train"]
        off = []
        for i, b in enumerate(d0.train_behaviors):
            m = tr.behavior[part].numpy() == i
            _, lat, _ = Expert(b).path.project(tr.states[part].numpy()[m, :2].astype(np.float64))
            off.append(np.abs(lat).max())
        far.append(max(off))
    assert far[1] > far[0]


def test_warm_start_continues_the_previous_round(dagger_run):
    from lcil.train import read_metrics

    cfg, out, _ = dagger_run
    per_round = max(1, cfg.epochs // 2)
    for k in (1, 2):
        rows = read_metrics(round_dir(out, k))
        assert max(r["epoch"] for r in rows) == cfg.epochs + k * per_round
        prev = read_metrics(round_dir(out, k - 1))
        assert [r for r in rows if r["epoch"] <= cfg.epochs + (k - 1) * per_round] == prev


def test_finished_rounds_are_skipped_and_collection_is_deterministic(dagger_run):
    from lcil import Policy

    cfg, out, last = dagger_run
    before = (last / "checkpoint.pt").stat().st_mtime_ns
    assert dagger(cfg, out, rounds=2, dagger_config=DaggerConfig(max_steps=400), progress=False) == last
    assert (last / "checkpoint.pt").stat().st_mtime_ns == before
    with pytest.raises(DaggerConfigError, match="max_label_offset"):
        dagger(cfg, out, rounds=2, dagger_config=DaggerConfig(max_steps=150, max_label_offset=50.0))
    policy = Policy.load_all(out)
    a, _ = collect(policy, _train(out), 1, seed=0, round_index=1, max_steps=60)
    b, _ = collect(policy, _train(out), 1, seed=0, round_index=1, max_steps=60)
    torch.testing.assert_close(a.states, b.states)
    torch.testing.assert_close(a.actions, b.actions)


def test_bad_settings_are_named():
    with pytest.raises(DaggerConfigError, match="rounds"):
        DaggerConfig(rounds=-1)
    with pytest.raises(DaggerConfigError, match="max_label_offset"):
        DaggerConfig(max_label_offset=0)


@pytest.mark.parametrize("experiment", ["composite-ambiguous", "recombination"])
def test_rounds_on_an_experiment_with_a_test_only_behaviour_never_aggregate_its_states(tmp_path, experiment):
    """The ambiguous (recombined) behaviour is never trained on (§7.2.3): a DAgger round drives
    the learner on the training behaviours only, so it adds none of the test-only behaviour's
    states, labels or sentences, and its offline test set stays as it was."""
    from lcil.train import make_config
    from lcil.world.expert import Expert

    cfg = make_config("smoke", algo="bc", experiment=experiment, seeds=2, device="cpu")
    last = dagger(
        cfg, tmp_path / "bc", rounds=1, dagger_config=DaggerConfig(max_steps=200), progress=False, cache_dir=tmp_path
    )
    d0, d1 = _train(tmp_path / "bc"), _train(last)
    test_only = d0.behaviors[d0.n_train_behaviors :]
    assert test_only and all(b.split("/", 1)[0] in ("ambiguous", "recombined") for b in test_only)
    new = slice(len(d0.splits["train"]), len(d1.splits["train"]))
    tr = d1.splits["train"]
    behavior, sentence = tr.behavior[new].numpy(), tr.sentence[new].numpy()
    assert behavior.size > 0  # the round added states, of the training behaviours alone
    assert set(behavior.tolist()) == set(range(d0.n_train_behaviors))
    assert all(d0.sentence_behavior[r] < d0.n_train_behaviors for r in set(sentence.tolist()))
    # the added states are labelled by their own behaviour's expert, never by the test-only one's
    states, actions = tr.states[new].numpy(), tr.actions[new].numpy()
    for i, b in enumerate(d0.train_behaviors):
        m = behavior == i
        np.testing.assert_allclose(actions[m], Expert(b).act(states[m]), atol=1e-6)
    summary = json.loads((tmp_path / "bc" / "dagger.json").read_text())
    assert not set(summary["rounds"][1]["added"]) & set(test_only)
    torch.testing.assert_close(d1.splits["test"].states, d0.splits["test"].states)
