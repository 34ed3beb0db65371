"""# Unknown-word policies: what a trained policy does with a word it has no vector for

A learner conditioned on word vectors knows only its run's vocabulary (the grammar's
words). `rewrite(sentence, known, policy)` turns an instruction into tokens the learner
can read, and says what it changed:

| policy | what happens to a word outside `known` |
|---|---|
| `auto` (default) | `encoder` where the pretrained encoder is installed (and candidates given), else `spelling` |
| `refuse` | `OutOfVocabularyError`, naming the first such word (and, for a misspelling, the nearest spelling) |
| `drop` | removed; a sentence with no known word left is refused |
| `spelling` | a misspelling replaced by the known word of the closest spelling (`SPELLING_CUTOFF`), else removed |
| `vector` | replaced by the known word whose pretrained-encoder embedding (`lcil.lang.encoder`) is nearest (cosine) |
| `encoder` | the whole sentence replaced by the pretrained encoder's nearest candidate (the run's training sentences) |

A sentence whose words are all known is left alone by every policy. `vector` and
`encoder` need the optional `encoder` extra (`EncoderUnavailableError` says how to
install it). `spelling` respells only a misspelling, a word no English dictionary holds
(`pyspellchecker`'s English word list), as the known word of the closest spelling
(`difflib` ratio ≥ `SPELLING_CUTOFF`), and removes any other unknown word: "hang" and
"onto" are English words the learner does not know, so they are dropped rather than
turned into "an" and "to". A learner that reads text through the pretrained encoder
itself (ST-CIL) needs no policy: every word reaches its encoder.

```python
r = rewrite("please turn right onto krucza", known=words, policy="drop")
r.tokens    # ('turn', 'right', 'krucza')
r.changes   # (('please', None), ('onto', None))
r.describe()  # "dropped 'please', 'onto'"
```
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np

from lcil.lang import encoder as pretrained
from lcil.lang.encoder import SentenceEncoder, default_encoder
from lcil.lang.tokenizer import SPECIAL_TOKENS, tokenize
from lcil.lang.word2vec import OutOfVocabularyError

UNKNOWN_POLICIES: tuple[str, ...] = ("auto", "refuse", "drop", "spelling", "vector", "encoder")
"""Every unknown-word policy, default first."""

DEFAULT_POLICY = UNKNOWN_POLICIES[0]
"""What a policy, `lcil drive` and `lcil serve` use unless told otherwise."""

CONCRETE_POLICIES: tuple[str, ...] = UNKNOWN_POLICIES[1:]
"""The policies that say what to do with a word; `auto` picks one of them (`resolve_policy`)."""

SPELLING_CUTOFF = 0.6
"""`spelling`: the least `difflib.SequenceMatcher` ratio that counts as a misspelling."""


class UnknownPolicyError(ValueError):
    """A policy name that is not one of `UNKNOWN_POLICIES`."""


class NoKnownWordError(ValueError):
    """A sentence with no word the learner knows, once its unknown words were handled."""


@dataclass(frozen=True)
class Rewrite:
    """What an unknown-word policy made of one sentence."""

    sentence: str
    """the instruction as given"""
    tokens: tuple[str, ...]
    """what the learner reads"""
    changes: tuple[tuple[str, str | None], ...] = ()
    """(word, its replacement or None when dropped); `encoder`: (sentence, sentence)"""
    policy: str = "refuse"

    @property
    def text(self) -> str:
        """The tokens as one string (what `closed_loop` is given)."""
        return " ".join(self.tokens)

    @property
    def changed(self) -> bool:
        return bool(self.changes)

    def describe(self) -> str:
        """One line: "no words changed", "dropped 'please'", "'onto' → 'on'", ..."""
        if not self.changes:
            return "no words changed"
        if self.policy == "encoder":
            ((_, new),) = self.changes
            return f"sentence replaced by the nearest known one: {new!r}"
        dropped = [w for w, r in self.changes if r is None]
        moved = [f"{w!r} → {r!r}" for w, r in self.changes if r is not None]
        parts = (["dropped " + ", ".join(repr(w) for w in dropped)] if dropped else []) + moved
        return "; ".join(parts)


def check_policy(policy: str) -> str:
    """`policy` if it is one of `UNKNOWN_POLICIES`; `UnknownPolicyError` listing them if not."""
    if policy not in UNKNOWN_POLICIES:
        raise UnknownPolicyError(f"unknown unknown-word policy {policy!r}; valid: {', '.join(UNKNOWN_POLICIES)}")
    return policy


def resolve_policy(policy: str, *, have_candidates: bool = True) -> str:
    """The concrete policy `policy` stands for: `auto` is `encoder` where the pretrained
    encoder is installed and there are candidate sentences to choose from, else `spelling`."""
    if check_policy(policy) != "auto":
        return policy
    return "encoder" if have_candidates and pretrained.available() else "spelling"


@functools.cache
def _dictionary() -> Callable[[str], bool]:
    from spellchecker import SpellChecker  # lazily: it loads a 1.5 MB word list, needed only for an unknown word

    words = SpellChecker(language="en", distance=1).word_frequency
    return words.__contains__


def is_english_word(word: str) -> bool:
    """Whether an English dictionary (`pyspellchecker`'s) holds `word` (lower case)."""
    return _dictionary()(word.lower())


def nearest_spelling(word: str, known: Sequence[str], cutoff: float = SPELLING_CUTOFF) -> str | None:
    """The known word spelt most like `word` (ratio ≥ cutoff), or None — None as well for an
    English word, which is not a misspelling of another ("hang" is not "an")."""
    if is_english_word(word):
        return None
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=cutoff)
    return close[0] if close else None


def _encoder() -> SentenceEncoder:
    return default_encoder()


def rewrite(
    sentence: str,
    known: Collection[str],
    policy: str = DEFAULT_POLICY,
    *,
    candidates: Sequence[str] | Callable[[], Sequence[str]] | None = None,
    encoder: SentenceEncoder | None = None,
) -> Rewrite:
    """Apply `policy` to `sentence` against the vocabulary `known` (see the module docstring).

    `candidates`: the sentences `encoder` may choose from (or a function returning them,
    called only when needed). `encoder`: a `lcil.lang.encoder.SentenceEncoder` (default:
    the process's one, loaded when first needed).
    """
    check_policy(policy)
    if not isinstance(sentence, str):
        raise TypeError(f"a sentence must be a string, got {sentence!r}")
    vocab = [w for w in dict.fromkeys(known) if w not in SPECIAL_TOKENS]
    kset = set(vocab)
    tokens = tokenize(sentence)
    if not tokens:
        raise NoKnownWordError(f"sentence {sentence!r} has no words")
    unknown = [w for w in tokens if w not in kset]
    if not unknown:
        return Rewrite(sentence, tuple(tokens), (), policy)
    policy = resolve_policy(policy, have_candidates=candidates is not None)
    if policy == "refuse":
        raise OutOfVocabularyError(unknown[0], nearest_spelling(unknown[0], vocab), " of this learner")
    if policy == "encoder":
        pool = candidates() if callable(candidates) else candidates
        if not pool:
            raise ValueError("the 'encoder' unknown-word policy needs candidate sentences to choose from")
        pool = list(dict.fromkeys(pool))
        enc = encoder or _encoder()
        sims = enc.encode(pool) @ enc.encode([sentence])[0]
        best = pool[int(np.argmax(sims))]
        return Rewrite(sentence, tuple(tokenize(best)), ((sentence, best),), policy)
    if policy == "vector":
        enc = encoder or _encoder()
        table = enc.encode(vocab)
        queries = list(dict.fromkeys(unknown))
        near: dict[str, str | None] = {
            w: vocab[int(i)] for w, i in zip(queries, np.argmax(enc.encode(queries) @ table.T, axis=1))
        }
    elif policy == "spelling":
        near = {w: nearest_spelling(w, vocab) for w in dict.fromkeys(unknown)}
    else:  # drop
        near = dict.fromkeys(unknown)
    out = [w if w in kset else near[w] for w in tokens]
    changes = tuple((w, near[w]) for w in tokens if w not in kset)
    kept = tuple(w for w in out if w is not None)
    if not kept:
        raise NoKnownWordError(
            f"sentence {sentence!r} has no word this learner knows (unknown: {', '.join(repr(w) for w in unknown)})"
        )
    return Rewrite(sentence, kept, changes, policy)
