"""Datasets D, T, N built from the real world and language modules (small sizes)."""

import re

import numpy as np
import pytest
import torch

from lcil.train.data import (
    DataConfig,
    DataConfigError,
    Dataset,
    DatasetFileError,
    build_dataset,
    load_or_build_dataset,
    sentence_table,
    state_normalization,
)


@pytest.fixture(scope="module")
def multi():
    return build_dataset(DataConfig("multi-confusion", trajectories=5, train_fraction=0.6, step_stride=3))


@pytest.fixture(scope="module")
def ambiguous():
    return build_dataset(DataConfig("composite-ambiguous", trajectories=5, train_fraction=0.6, step_stride=3))


def _trajectory_sentences(split):
    """Distinct sentence ids in order of appearance (one per trajectory)."""
    s = split.sentence.numpy()
    starts = np.r_[0, np.flatnonzero(np.diff(s)) + 1]
    return s[starts]


def test_multi_splits_pair_each_trajectory_with_its_own_sentence(multi):
    from lcil.lang import held_out_words, tokenize
    from lcil.world.behaviors import collection_behaviors

    assert multi.behaviors == [b.id for b in collection_behaviors("multi")] and multi.n_train_behaviors == 6
    assert list(multi.splits) == ["train", "test", "new_word"]
    held = set(held_out_words("multi"))
    for name, per_behavior in (("train", 3), ("test", 2), ("new_word", 2)):
        split = multi.splits[name]
        ids = _trajectory_sentences(split)
        assert len(ids) == len(set(ids)) == 6 * per_behavior  # one distinct sentence per trajectory
        for i in ids:
            words = set(tokenize(multi.sentences[i]))
            assert bool(words & held) == (name == "new_word")
            assert multi.sentence_behavior[i] == int(split.behavior[split.sentence == i][0])
    # T and N: the same states and actions, other sentences.
    t, n = multi.splits["test"], multi.splits["new_word"]
    assert torch.equal(t.states, n.states) and torch.equal(t.actions, n.actions)
    assert not set(t.sentence.tolist()) & set(n.sentence.tolist())
    assert not set(t.sentence.tolist()) & set(multi.splits["train"].sentence.tolist())
    assert multi.splits["train"].actions.abs().max() <= 1


def test_step_stride_and_trajectory_split_follow_the_demonstrations(multi):
    from lcil.world.expert import demonstrate

    b = multi.behaviors[1]
    trajs = demonstrate(b, 5, seed=0)
    expected = np.concatenate([t.states[::3] for t in trajs[:3]])
    train = multi.splits["train"]
    got = train.states[train.behavior == 1].numpy()
    np.testing.assert_array_equal(got, expected)


def test_ambiguous_test_sets_are_cut_to_the_ambiguous_area(ambiguous):
    from lcil.sim.mapfile import load_map

    assert ambiguous.behaviors[-1] == "ambiguous/second_left" and ambiguous.n_train_behaviors == 2
    assert list(ambiguous.splits) == ["train", "test", "new_word", "confusion_test", "confusion_new_word"]
    roadmap = load_map()
    for name in ("test", "new_word"):
        split = ambiguous.splits[name]
        assert len(split) > 0 and torch.all(split.behavior == 2)
        assert np.all(roadmap.in_ambiguous_area(split.states[:, :2].numpy()))
        # All five trajectories (none trained on), each with its own sentence.
        assert len(set(split.sentence.tolist())) == 5
    assert torch.all(ambiguous.splits["confusion_test"].behavior < 2)
    assert torch.all(ambiguous.splits["train"].behavior < 2)


def test_normalisation_maps_the_map_onto_unit_box(multi):
    from lcil.sim.mapfile import load_map

    xmin, ymin, xmax, ymax = load_map().bounds
    shift, scale = state_normalization((xmin, ymin, xmax, ymax))
    corners = (np.array([[xmin, ymin, -np.pi, 0.0], [xmax, ymax, np.pi, 20.0]]) - shift) / scale
    np.testing.assert_allclose(corners, [[-1, -1, -1, -1], [1, 1, 1, 1]])
    z = (multi.splits["train"].states.numpy() - shift) / scale
    assert np.all(np.abs(z) <= 1 + 1e-6)


def test_deterministic_save_load_and_cache(multi, tmp_path):
    cfg = DataConfig("multi-confusion", trajectories=5, train_fraction=0.6, step_stride=3)
    again = load_or_build_dataset(cfg, tmp_path)
    cached = load_or_build_dataset(cfg, tmp_path)  # read back from the cache file
    assert len(list(tmp_path.glob("dataset-*.pt"))) == 1
    for ds in (again, cached):
        assert ds.sentences == multi.sentences
        for k in multi.splits:
            assert torch.equal(ds.splits[k].states, multi.splits[k].states)
            assert torch.equal(ds.splits[k].sentence, multi.splits[k].sentence)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a dataset")
    with pytest.raises(DatasetFileError, match=re.escape("bad.pt")):
        Dataset.load(bad)


def test_sentence_table_pads_and_encodes_with_the_word_vectors(multi):
    from lcil.lang import WordVectors

    wv = WordVectors.train("multi")
    table = sentence_table(multi.tokens, list(wv.words), wv.vectors, lambda t: wv.encode(t))
    i = 3
    L = len(multi.tokens[i])
    assert int(table.lengths[i]) == L
    np.testing.assert_array_equal(table.vectors[i, :L].numpy(), wv.encode(multi.tokens[i]))
    assert torch.all(table.vectors[i, L:] == 0)
    assert [wv.words[j] for j in table.tokens[i, :L].tolist()] == multi.tokens[i]
    assert not table.decodable[list(wv.words).index("<sos>")]


def test_bad_sizes_are_refused():
    with pytest.raises(DataConfigError, match="train"):
        DataConfig("multi-confusion", trajectories=2, train_fraction=0.9)
    with pytest.raises(KeyError, match="valid: multi-confusion"):
        DataConfig("multi")
    # More trajectories than the grammar has distinct sentences: refused before any driving.
    with pytest.raises(ValueError, match="sentences"):
        build_dataset(DataConfig("multi-confusion", trajectories=100000))


def test_several_sentences_per_trajectory_take_turns_and_leave_the_test_splits_alone(multi):
    from lcil.lang import sentences

    k = 3
    more = build_dataset(
        DataConfig("multi-confusion", trajectories=5, train_fraction=0.6, step_stride=3, sentences_per_trajectory=k)
    )
    one, tr = multi.splits["train"], more.splits["train"]
    # The same samples; only the sentence each sample carries differs.
    assert torch.equal(one.states, tr.states) and torch.equal(one.behavior, tr.behavior)
    for name in ("test", "new_word"):
        a, b = multi.splits[name], more.splits[name]
        assert torch.equal(a.states, b.states)
        assert [multi.sentences[i] for i in a.sentence] == [more.sentences[i] for i in b.sentence]
    n_train = 3  # 5 trajectories × 0.6
    for bi, behavior in enumerate(more.train_behaviors):
        ids = tr.sentence[tr.behavior == bi].numpy()
        pool = sentences(behavior, "train", seed=0, n=n_train * k)
        assert {more.sentences[i] for i in ids} == set(pool)  # every one of the n × k sentences is used
        test_pool = set(sentences(behavior, "test", seed=0, n=2)) | set(sentences(behavior, "new_word", seed=0, n=2))
        assert not test_pool & set(pool)
    # Within a trajectory the k sentences follow each other sample by sample.
    first = tr.sentence[: k * 2].numpy()
    assert len(set(first[:k])) == k and list(first[:k]) == list(first[k : 2 * k])


def test_everyday_sentences_join_each_training_trajectorys_grammar_sentence_in_turn_and_never_a_test_split(multi):
    import tomllib
    from pathlib import Path

    import lcil
    from lcil.lang import tokenize

    every = build_dataset(
        DataConfig("multi-confusion", trajectories=5, train_fraction=0.6, step_stride=3, everyday_sentences=1)
    )
    with open(Path(lcil.__file__).parent / "scenarios" / "everyday_training.toml", "rb") as f:
        written = {b["id"]: b["sentences"] for b in tomllib.load(f)["behavior"]}
    one, tr = multi.splits["train"], every.splits["train"]
    assert torch.equal(one.states, tr.states) and torch.equal(one.behavior, tr.behavior)
    for name in ("test", "new_word"):  # the test splits are the grammar's alone
        a, b = multi.splits[name], every.splits[name]
        assert [multi.sentences[i] for i in a.sentence] == [every.sentences[i] for i in b.sentence]
    for bi, behavior in enumerate(every.train_behaviors):
        told = [every.sentences[i] for i in tr.sentence[tr.behavior == bi].numpy()]
        grammar = {multi.sentences[i] for i in one.sentence[one.behavior == bi].numpy()}
        # 3 training trajectories: each takes its grammar sentence and another of the everyday ones
        everyday = set(told) - grammar
        assert len(everyday) == 3 and everyday <= set(written[behavior])
        assert all(every.sentence_behavior[every.sentences.index(s)] == bi for s in everyday)
    first = [every.sentences[i] for i in tr.sentence[:4].numpy()]
    assert first[0] == first[2] != first[1] == first[3] and first[1] in written[every.train_behaviors[0]]
    assert all(tokenize(s) for s in first)
    other_seed = build_dataset(
        DataConfig("multi-confusion", trajectories=5, train_fraction=0.6, step_stride=3, everyday_sentences=1, seed=1)
    )
    first_behavior = set(written[every.train_behaviors[0]])
    assert set(other_seed.sentences) & first_behavior != set(every.sentences) & first_behavior  # its own ones


def test_a_faulty_everyday_sentence_file_is_refused_by_name(tmp_path):
    from lcil.train.data import load_everyday_sentences

    shipped = load_everyday_sentences()
    assert {b.split("/")[0] for b in shipped} == {"multi"} and all(len(set(v)) == 30 for v in shipped.values())
    held = tmp_path / "held.toml"
    held.write_text('[[behavior]]\nid = "multi/uturn_at_krucza"\nsentences = ["flip a U-ey here"]\n')
    with pytest.raises(DataConfigError, match="held-out word: \\['u-ey'\\]"):
        load_everyday_sentences(held)
    twice = tmp_path / "twice.toml"
    twice.write_text(
        '[[behavior]]\nid = "multi/uturn_at_krucza"\nsentences = ["Go on."]\n'
        '[[behavior]]\nid = "multi/left_at_krucza"\nsentences = ["go on"]\n'
    )
    with pytest.raises(DataConfigError, match="given to multi/uturn_at_krucza and to multi/left_at_krucza"):
        load_everyday_sentences(twice)


def test_sentences_per_trajectory_must_be_positive_and_within_the_grammar():
    with pytest.raises(DataConfigError, match="sentences_per_trajectory"):
        DataConfig("multi-confusion", trajectories=5, sentences_per_trajectory=0)
    with pytest.raises(DataConfigError, match="distinct train sentences, more than the grammar has"):
        build_dataset(
            DataConfig(
                "multi-confusion", trajectories=5, train_fraction=0.6, step_stride=50, sentences_per_trajectory=100_000
            )
        )
