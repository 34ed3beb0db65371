"""BLEU: eq. 8.1 for same-length pairs, Papineni corpus BLEU with brevity penalty."""

import math

import pytest

from lcil.metrics.bleu import corpus_bleu, sentence_bleu

REF = ["go", "straight", "past", "the", "junction", "with", "krucza", "street"]


def test_sentence_bleu_by_hand():
    assert sentence_bleu(REF, REF) == pytest.approx(1.0)
    hyp = list(REF)
    hyp[4] = "crossing"  # one substitution in 8 words
    # 1-grams 7/8, 2-grams 5/7, 3-grams 3/6, 4-grams 1/5 (the 4-grams avoiding index 4)
    expected = (7 / 8 * 5 / 7 * 3 / 6 * 1 / 5) ** 0.25
    assert sentence_bleu(REF, hyp) == pytest.approx(expected)


def test_sentence_bleu_zero_and_short_cases():
    assert sentence_bleu(["a", "b", "c", "d"], ["e", "f", "g", "h"]) == 0.0
    # no 4-gram match: eq. 8.1's product is 0
    assert sentence_bleu(["a", "b", "c", "d"], ["a", "b", "d", "c"]) == 0.0
    assert sentence_bleu(["go", "left"], ["go", "left"]) == pytest.approx(1.0)
    assert sentence_bleu(["go", "left"], ["go", "right"]) == 0.0  # no bigram match
    with pytest.raises(ValueError, match="same length"):
        sentence_bleu(["a", "b"], ["a"])
    with pytest.raises(ValueError):
        sentence_bleu([], [])


def test_sentence_bleu_clips_repeated_words():
    # "the the the the" against a reference with one "the": unigram precision 1/4
    assert sentence_bleu(["the", "x", "y", "z"], ["the"] * 4) == 0.0
    assert sentence_bleu(["the", "x"], ["the", "the"]) == 0.0


def test_corpus_bleu_identity_and_brevity_penalty():
    assert corpus_bleu([REF], [[REF]]) == pytest.approx(1.0)
    short = REF[:6]
    bp = math.exp(1 - len(REF) / len(short))
    assert corpus_bleu([short], [[REF]]) == pytest.approx(bp)
    # the closest reference length is used: a 6-word reference removes the penalty
    assert corpus_bleu([short], [[REF, short]]) == pytest.approx(1.0)


def test_corpus_bleu_pools_counts_over_the_corpus():
    h1, r1 = ["a", "b", "c", "d"], ["a", "b", "c", "d"]
    h2, r2 = ["e", "f", "g", "h"], ["e", "f", "x", "h"]
    # pooled: 1-grams (4+3)/8, 2-grams (3+1)/6, 3-grams (2+0)/4, 4-grams (1+0)/2;
    # equal lengths, so no brevity penalty
    expected = (7 / 8 * 4 / 6 * 2 / 4 * 1 / 2) ** 0.25
    assert corpus_bleu([h1, h2], [[r1], [r2]]) == pytest.approx(expected)


def test_corpus_bleu_multi_reference_and_smoothing():
    hyp = ["a", "b", "c", "d"]
    refs = [["a", "b", "x", "x"], ["x", "x", "c", "d"]]
    # 4-gram never matches: 0 without smoothing, > 0 with epsilon smoothing
    assert corpus_bleu([hyp], [refs]) == 0.0
    smoothed = corpus_bleu([hyp], [refs], smoothing="epsilon")
    expected = (4 / 4 * 2 / 3 * 0.1 / 2 * 0.1 / 1) ** 0.25
    assert smoothed == pytest.approx(expected)
    with pytest.raises(ValueError):
        corpus_bleu([hyp], [refs], smoothing="add-one")
    with pytest.raises(ValueError):
        corpus_bleu([hyp], [])


def test_corpus_bleu_shared_reference_list_counts_like_copies():
    hyps = [["a", "b", "c", "d"], ["a", "b", "c", "e"]]
    refs = [["a", "b", "c", "d"], ["z", "b", "c", "e"]]
    assert corpus_bleu(hyps, [refs, refs]) == pytest.approx(corpus_bleu(hyps, [list(refs), list(refs)]))
