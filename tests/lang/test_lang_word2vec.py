"""Word vectors: shape, determinism, corpora, specials, out-of-vocabulary, save/load."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from lcil import lang
from lcil.lang.word2vec import _train, corpus_sentences


@pytest.fixture(scope="session")
def multi():
    return lang.WordVectors.train("multi")


@pytest.fixture(scope="session")
def composite_train():
    return lang.WordVectors.train("composite", corpus="train")


def test_shape_and_vocabulary(multi):
    assert multi.dim == 8
    assert multi.vectors.shape == (len(multi.words), 8) and multi.vectors.dtype == np.float32
    assert multi.words[:4] == lang.SPECIAL_TOKENS
    assert set(multi.words[4:]) == set(lang.collection_vocabulary("multi"))
    for w in lang.held_out_words("multi"):  # corpus "all": held-out words have vectors
        assert w in multi


def test_two_trainings_are_identical():
    cfg = lang.Word2VecConfig(max_sentences=5000)
    a = _train("composite", "all", 7, cfg, lang.LanguageConfig())
    b = _train("composite", "all", 7, cfg, lang.LanguageConfig())
    c = _train("composite", "all", 8, cfg, lang.LanguageConfig())
    assert a.words == b.words
    assert np.array_equal(a.vectors, b.vectors)
    assert not np.array_equal(a.vectors, c.vectors)


def test_independent_of_pythonhashseed():
    code = (
        "from lcil.lang.word2vec import _train, Word2VecConfig; from lcil.lang import "
        "LanguageConfig; import sys; v = _train('multi', 'all', 3, "
        "Word2VecConfig(max_sentences=3000), LanguageConfig()).vectors; "
        "sys.stdout.write(v.tobytes().hex())"
    )
    outs = [
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env={"PYTHONHASHSEED": h, "PATH": ""},
            check=True,
        ).stdout
        for h in ("0", "12345")
    ]
    assert outs[0] == outs[1] and len(outs[0]) > 0


def test_corpus_all_covers_every_word_and_is_sampled():
    sents = corpus_sentences("composite", "all", seed=0, max_sentences=2000)
    words = {w for s in sents for w in s}
    assert words == set(lang.collection_vocabulary("composite"))
    assert 2000 <= len(sents) <= 2000 + len(words)
    assert len(corpus_sentences("multi", "all", seed=0, max_sentences=10**6)) == lang.count_sentences("multi")


def test_corpus_train_has_no_held_out_word(composite_train):
    held = lang.held_out_words("composite")
    for w in held:
        assert w not in composite_train
    sents = corpus_sentences("composite", "train", seed=0)
    assert len(sents) == 2 * 80  # the ambiguous behaviour is never trained on
    with pytest.raises(lang.OutOfVocabularyError) as e:
        composite_train.encode(f"go {held[-1]}")
    assert "held-out" in str(e.value)


def test_specials(multi):
    v = dict(zip(multi.words, multi.vectors))
    assert not v["<pad>"].any() and not v["<sos>"].any()
    assert v["<eos>"].any()
    np.testing.assert_allclose(v["<unk>"], multi.vectors[4:].mean(axis=0), rtol=1e-6)


def test_encode_ids_and_nearest_roundtrip(multi):
    s = "Do a u-turn and go straight"
    x = multi.encode(s, eos=True)
    assert x.shape == (7, 8) and x.dtype == np.float32
    assert multi.nearest(x) == lang.tokenize(s) + ["<eos>"]
    ids = multi.ids(lang.tokenize(s))
    assert [multi.words[i] for i in ids] == lang.tokenize(s)
    # a perturbed vector still decodes to its word; specials other than <eos> never decode
    assert multi.nearest(x + 1e-4) == lang.tokenize(s) + ["<eos>"]
    assert multi.nearest(np.zeros((1, 8))) != ["<pad>"]


def test_out_of_vocabulary(multi):
    with pytest.raises(lang.OutOfVocabularyError) as e:
        multi.encode("turn right at the rotondo")
    err = e.value
    assert isinstance(err, KeyError) and err.word == "rotondo" and err.suggestion == "rotonda"
    assert "'rotondo'" in str(err) and "rotonda" in str(err) and "unk='vector'" in str(err)
    x = multi.encode("turn right at the rotondo", unk="vector")
    np.testing.assert_array_equal(x[-1], multi.vectors[multi.index["<unk>"]])
    with pytest.raises(ValueError, match="unk"):
        multi.encode("go", unk="ignore")


def test_save_load_roundtrip(multi, tmp_path):
    path = tmp_path / "word_vectors"
    multi.save(path)
    back = lang.WordVectors.load(path)
    assert back.words == multi.words
    assert np.array_equal(back.vectors, multi.vectors)
    assert back.meta["collection"] == "multi"
    (tmp_path / "junk").write_bytes(b"not a zip")
    with pytest.raises(lang.WordVectorsFileError, match="junk"):
        lang.WordVectors.load(tmp_path / "junk")


def test_cache_dir(tmp_path):
    cfg = lang.Word2VecConfig(max_sentences=2000)
    a = lang.WordVectors.train("multi", seed=5, config=cfg, cache_dir=tmp_path)
    files = list(tmp_path.glob("w2v-multi-all-5-*.npz"))
    assert len(files) == 1
    b = lang.WordVectors.train("multi", seed=5, config=cfg, cache_dir=tmp_path)
    assert np.array_equal(a.vectors, b.vectors)


def test_bad_corpus():
    with pytest.raises(ValueError, match="corpus"):
        lang.WordVectors.train("multi", corpus="everything")


def test_the_trained_corpus_holds_no_sentence_only_a_test_only_behaviour_says():
    from lcil.lang.grammar import load_grammar
    from lcil.lang.word2vec import TEST_ONLY_PREFIXES

    g = load_grammar()
    behaviours = g.collection_behaviors("recombination")
    test_only = [b for b in behaviours if b.startswith(TEST_ONLY_PREFIXES)]
    assert test_only and len(test_only) < len(behaviours)

    def said_by(bids):
        return {" ".join(g.key_words(row)) for b in bids for row in g.language(b).keys}

    only_test = said_by(test_only) - said_by([b for b in behaviours if b not in test_only])
    every = {" ".join(s) for s in corpus_sentences("recombination", "all", 0)}
    trained = {" ".join(s) for s in corpus_sentences("recombination", "trained", 0)}
    assert only_test & every  # the default corpus has them: the option changes something
    assert not only_test & trained
    assert {w for s in trained for w in s.split()} == {w for s in every for w in s.split()}  # every word kept
