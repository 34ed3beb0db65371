"""The unknown-word policies: each one's rewrite, what it reports, and its errors."""

from __future__ import annotations

import numpy as np
import pytest

from lcil.lang.unknown import (
    UNKNOWN_POLICIES,
    NoKnownWordError,
    UnknownPolicyError,
    nearest_spelling,
    rewrite,
)
from lcil.lang.word2vec import OutOfVocabularyError

KNOWN = ["turn", "right", "left", "at", "krucza", "street", "to", "go", "straight", "<unk>"]


def test_known_sentences_pass_every_policy_untouched():
    for p in UNKNOWN_POLICIES:
        r = rewrite("Turn right at Krucza street", KNOWN, p, candidates=["go straight"])
        assert r.tokens == ("turn", "right", "at", "krucza", "street") and not r.changed
        assert r.describe() == "no words changed"


def test_refuse_names_the_first_unknown_word_and_a_spelling():
    with pytest.raises(OutOfVocabularyError, match=r"'krutcha'.*did you mean 'krucza'"):
        rewrite("turn right at krutcha please", KNOWN, "refuse")


def test_drop_and_spelling_report_what_they_changed():
    r = rewrite("please turn right onto krutcha", KNOWN, "drop")
    assert r.tokens == ("turn", "right") and r.changes == (("please", None), ("onto", None), ("krutcha", None))
    assert r.describe() == "dropped 'please', 'onto', 'krutcha'"
    r = rewrite("please turn right onto krutcha", KNOWN, "spelling")
    assert r.tokens == ("turn", "right", "krucza")
    assert ("krutcha", "krucza") in r.changes and ("please", None) in r.changes and ("onto", None) in r.changes
    assert "'krutcha' → 'krucza'" in r.describe()
    assert nearest_spelling("stright", KNOWN) == "straight" and nearest_spelling("xyzzy", KNOWN) is None


def test_spelling_respells_misspellings_but_never_an_english_word():
    # difflib alone makes 'hang' 'an'-like and 'onto' 'to': both are words the learner does not know
    assert nearest_spelling("hang", KNOWN + ["an"]) is None and nearest_spelling("onto", KNOWN) is None
    assert nearest_spelling("strait", KNOWN) is None  # an English word, however close to 'straight'
    r = rewrite("hang a rigth onto krucza", KNOWN + ["an"], "spelling")
    assert r.tokens == ("right", "krucza") and ("hang", None) in r.changes and ("rigth", "right") in r.changes


def test_refuse_suggests_a_spelling_only_for_a_misspelling():
    with pytest.raises(OutOfVocabularyError) as e:
        rewrite("hang right", KNOWN + ["an"], "refuse")
    assert e.value.word == "hang" and e.value.suggestion is None


def test_auto_is_the_encoder_where_installed_and_spelling_without_it(monkeypatch):
    from lcil.lang import encoder

    enc = _Letters()
    monkeypatch.setattr(encoder, "available", lambda: True)
    r = rewrite("go strait", KNOWN, candidates=["go straight", "turn left"], encoder=enc)
    assert r.policy == "encoder" and r.tokens == ("go", "straight")
    r = rewrite("go stright", KNOWN, encoder=enc)  # no candidate sentences: nothing for the encoder to pick
    assert r.policy == "spelling" and r.tokens == ("go", "straight")
    monkeypatch.setattr(encoder, "available", lambda: False)
    r = rewrite("please go stright", KNOWN, candidates=["go straight"])
    assert r.policy == "spelling" and r.tokens == ("go", "straight") and ("please", None) in r.changes


def test_a_sentence_left_without_words_is_refused_and_bad_names_are_listed():
    with pytest.raises(NoKnownWordError, match="no word this learner knows"):
        rewrite("please hurry", KNOWN, "drop")
    with pytest.raises(NoKnownWordError, match="has no words"):
        rewrite("?!", KNOWN, "drop")
    with pytest.raises(UnknownPolicyError, match="valid: auto, refuse, drop, spelling, vector, encoder"):
        rewrite("turn", KNOWN, "guess")
    with pytest.raises(ValueError, match="candidate sentences"):
        rewrite("turn around", KNOWN, "encoder", candidates=[])


class _Letters:
    """A stand-in encoder: bag of letters, so tests of the policies need no extra."""

    def encode(self, texts):
        out = np.zeros((len(texts), 26), np.float32)
        for i, t in enumerate(texts):
            for c in t:
                if "a" <= c <= "z":
                    out[i, ord(c) - 97] += 1
            out[i] /= max(1e-9, float(np.linalg.norm(out[i])))
        return out


def test_vector_and_encoder_policies_use_the_encoder():
    r = rewrite("turn rihgt at krucza", KNOWN, "vector", encoder=_Letters())
    assert r.tokens == ("turn", "right", "at", "krucza") and r.changes == (("rihgt", "right"),)
    r = rewrite("go strait", KNOWN, "encoder", candidates=["turn left", "go straight"], encoder=_Letters())
    assert r.tokens == ("go", "straight") and r.changes == (("go strait", "go straight"),)
    assert "nearest known one: 'go straight'" in r.describe()
