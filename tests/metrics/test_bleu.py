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


def _grammar_pairs():
    """Same-length (reference, decoded) pairs from the grammar's sentences: each composite test
    sentence against a copy with some of its words replaced by the words of another sentence."""
    from lcil.lang import sentences
    from lcil.lang.tokenizer import tokenize

    refs = [tokenize(s) for s in sentences("composite/u_shape", "test", seed=0, n=20)]
    others = [tokenize(s) for s in sentences("composite/second_right", "test", seed=0, n=20)]
    pairs = []
    for i, (r, o) in enumerate(zip(refs, others)):
        hyp = [o[j % len(o)] if j % (2 + i % 5) == i % 2 else w for j, w in enumerate(r)]
        pairs.append((r, hyp))
    return pairs


def test_eq_8_1_matches_sacrebleu_on_same_length_sentences():
    sacrebleu = pytest.importorskip("sacrebleu")  # the dev extra installs it
    scored = 0
    for ref, hyp in _grammar_pairs():
        ref_s = sacrebleu.sentence_bleu(
            " ".join(hyp), [" ".join(ref)], smooth_method="none", tokenize="none", use_effective_order=True
        )
        assert sentence_bleu(ref, hyp) == pytest.approx(ref_s.score / 100, abs=1e-9), (ref, hyp)
        scored += sentence_bleu(ref, hyp) > 0
    assert scored >= 10  # the pairs are not all zeros, where any two implementations agree


def test_corpus_bleu_matches_sacrebleu_on_the_grammars_sentences():
    sacrebleu = pytest.importorskip("sacrebleu")
    from lcil.lang import sentences
    from lcil.lang.tokenizer import tokenize

    hyps = [tokenize(s) for s in sentences("ambiguous/second_left", "test", seed=0, n=20)]
    refs = [tokenize(s) for s in sentences("composite/u_shape", "test", seed=0, n=5)]
    ours = corpus_bleu(hyps, [refs] * len(hyps))
    streams = [[" ".join(r)] * len(hyps) for r in refs]
    theirs = sacrebleu.corpus_bleu(
        [" ".join(h) for h in hyps], streams, smooth_method="none", tokenize="none", force=True
    )
    assert 0 < ours < 1 and ours == pytest.approx(theirs.score / 100, abs=1e-9)
    # one reference each, of other lengths than their hypotheses: the brevity penalty is exercised too
    one = [[refs[i % len(refs)]] for i in range(len(hyps))]
    theirs1 = sacrebleu.corpus_bleu(
        [" ".join(h) for h in hyps], [[" ".join(r[0]) for r in one]], smooth_method="none", tokenize="none", force=True
    )
    assert corpus_bleu(hyps, one) == pytest.approx(theirs1.score / 100, abs=1e-9)
