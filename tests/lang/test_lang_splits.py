"""Sentence splits: sizes, disjointness, held-out words, determinism, uniformity."""

from __future__ import annotations

import numpy as np
import pytest

from lcil import lang
from lcil.lang.grammar import load_grammar

BEHAVIORS = list(load_grammar().behaviors)


@pytest.fixture(scope="session")
def all_splits():
    return {(b, seed): lang.splits(b, seed) for b in BEHAVIORS for seed in (0, 1)}


@pytest.mark.parametrize("behavior", BEHAVIORS)
def test_sizes_distinct_and_disjoint(all_splits, behavior):
    s = all_splits[behavior, 0]
    assert {k: len(v) for k, v in s.items()} == {"train": 80, "test": 20, "new_word": 20}
    keys = {k: [tuple(lang.tokenize(x)) for x in v] for k, v in s.items()}
    everything = [t for v in keys.values() for t in v]
    assert len(set(everything)) == 120  # distinct as token sequences, so as sentences


@pytest.mark.parametrize("behavior", BEHAVIORS)
def test_held_out_words_only_in_new_word_sentences(all_splits, behavior):
    coll = load_grammar().behavior(behavior).collection
    held = set(lang.held_out_words(coll))
    assert len(held) == 5
    for seed in (0, 1):
        s = all_splits[behavior, seed]
        for x in s["train"] + s["test"]:
            assert not held & set(lang.tokenize(x)), x
        for x in s["new_word"]:
            assert held & set(lang.tokenize(x)), x
            assert lang.generates(behavior, x)


def test_deterministic_and_seed_dependent(all_splits):
    b = "composite/u_shape"
    assert lang.sentences(b, "train", seed=0) == all_splits[b, 0]["train"]
    assert lang.sentences(b, "train", seed=0) == lang.sentences(b, "train", seed=0)
    assert all_splits[b, 0]["train"] != all_splits[b, 1]["train"]
    # behaviours get independent draws even with the same seed
    assert all_splits["multi/right_at_krucza", 0]["train"][0] != all_splits["multi/left_at_krucza", 0]["train"][0]


def test_sentences_are_stable_in_a_fresh_process():
    import subprocess
    import sys

    code = "from lcil import lang; print(repr(lang.sentences('multi/uturn_at_krucza', 'test', seed=3)))"
    out = [
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env={"PYTHONHASHSEED": h, "PATH": ""},
            check=True,
        ).stdout
        for h in ("1", "2")
    ]
    assert out[0] == out[1] == repr(lang.sentences("multi/uturn_at_krucza", "test", seed=3)) + "\n"


def test_n_overrides_one_split_and_test_stays_put():
    b = "multi/roundabout_first_exit"
    test = lang.sentences(b, "test")
    big_train = lang.sentences(b, "train", n=500)
    assert len(big_train) == 500 and len(set(big_train)) == 500
    assert big_train[:80] == lang.sentences(b, "train")
    assert not set(big_train) & set(test)
    cfg = lang.LanguageConfig(n_train=10, n_test=5, n_new_word=3)
    assert [len(lang.sentences(b, s, config=cfg)) for s in lang.SPLITS] == [10, 5, 3]


def test_held_out_words_are_configurable():
    cfg = lang.LanguageConfig(held_out={"multi": 2, "composite": ["rotary", "ahead"]})
    assert lang.held_out_words("multi", cfg) == lang.held_out_words("multi")[:2]
    assert lang.held_out_words("composite", cfg) == ["rotary", "ahead"]
    for x in lang.sentences("composite/u_shape", "train", config=cfg):
        assert not {"rotary", "ahead"} & set(lang.tokenize(x))
    for x in lang.sentences("composite/u_shape", "new_word", config=cfg):
        assert {"rotary", "ahead"} & set(lang.tokenize(x))
    with pytest.raises(lang.HeldOutWordError, match="navigation"):
        lang.held_out_words("multi", lang.LanguageConfig(held_out={"multi": ["go"]}))
    with pytest.raises(lang.HeldOutWordError, match="not in the multi vocabulary"):
        lang.held_out_words("multi", lang.LanguageConfig(held_out={"multi": ["marszalek"]}))
    with pytest.raises(lang.HeldOutWordError):
        lang.held_out_words("multi", lang.LanguageConfig(held_out={"multi": 9}))


def test_bad_split_and_too_many_sentences():
    with pytest.raises(lang.UnknownSplitError, match="new_word"):
        lang.sentences("multi/uturn_at_krucza", "validation")
    with pytest.raises(lang.NotEnoughSentencesError, match="ambiguous/second_left"):
        lang.sentences("ambiguous/second_left", "new_word", n=10**6)


def test_split_is_a_uniform_sample():
    # Each seen sentence of a small behaviour lands in `test` with probability
    # n_test / n_seen; over many seeds the per-sentence frequency must agree with it
    # (chi-square on the counts; a sampler biased to low indices fails).
    from lcil.lang.splits import split_indices

    b = "multi/roundabout_first_exit"
    cfg = lang.LanguageConfig(n_train=0, n_test=200, n_new_word=0)
    counts = np.zeros(len(lang.all_sentences(b)), dtype=np.int64)
    seeds = 400
    for seed in range(seeds):
        counts[split_indices(b, seed, cfg)["test"]] += 1
    seen = counts > 0
    n_seen = int(seen.sum())
    expected = seeds * 200 / n_seen
    chi2 = float(((counts[seen] - expected) ** 2 / expected).sum())
    # chi-square with n_seen - 1 dof: mean n_seen - 1, sd sqrt(2 (n_seen - 1))
    assert abs(chi2 - (n_seen - 1)) < 5 * np.sqrt(2 * (n_seen - 1))
    # and low and high indices are drawn alike
    idx = np.flatnonzero(seen)
    half = len(idx) // 2
    assert abs(counts[idx[:half]].mean() - counts[idx[half:]].mean()) < 0.05 * expected
