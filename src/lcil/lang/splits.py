"""# Sentence splits: train, test and new-word sentences per behaviour

Thesis §6.1 and §7.2.3: each behaviour gets 80 training sentences, 20 test sentences
and 20 **new-word** test sentences, all distinct and in no two splits. For each language
collection, 5 object words or adjectives are *held out*: new-word sentences contain at
least one of them; train and test sentences contain none.

## How a split is drawn (exact, uniform, deterministic)

The behaviour's distinct sentences (`Grammar.language`, an exact enumeration in a fixed
order) are divided into *seen* sentences (no held-out word) and *new-word* sentences
(at least one). With `rng = numpy.random.default_rng([seed, crc32(behaviour id)])`
(a stable hash: no dependence on `PYTHONHASHSEED`) we draw one permutation of the seen
sentences and one of the new-word sentences:

- `test`     = seen permutation[:n_test]
- `train`    = seen permutation[n_test : n_test + n_train]
- `new_word` = new-word permutation[:n_new_word]

Every split is a uniform sample without replacement of its pool; test comes first so
that asking for more (or fewer) training sentences never changes the test sentences.
The ambiguous behaviour gets the same three splits; it has no training data, so
callers use its `train` sentences as extra test sentences (thesis §7.2.3).
"""

from __future__ import annotations

import functools
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from lcil.lang.grammar import PAD, Grammar, Language, load_grammar

SPLITS = ("train", "test", "new_word")


class UnknownSplitError(ValueError):
    """A split name other than train / test / new_word."""


class HeldOutWordError(ValueError):
    """A held-out word that is not an object word or adjective of the collection."""


class NotEnoughSentencesError(ValueError):
    """A behaviour has fewer sentences than the split sizes ask for."""


@dataclass(frozen=True)
class LanguageConfig:
    """Settings of the instruction language (grammar, held-out words, split sizes)."""

    grammar: str | None = None
    """Path of a grammar file; None = the shipped `lang/grammars/warsaw.bnf`."""
    n_train: int = 80
    """Training sentences per behaviour (thesis: 80)."""
    n_test: int = 20
    """Test sentences per behaviour, seen words only (thesis: 20)."""
    n_new_word: int = 20
    """New-word test sentences per behaviour (thesis: 20)."""
    held_out: Mapping[str, Sequence[str] | int] = field(default_factory=dict)
    """Per collection: the held-out words, or an int k = the first k words of the
    grammar file's `%held_out` list. A collection not named keeps the file's list (5)."""

    def size(self, split: str) -> int:
        return {"train": self.n_train, "test": self.n_test, "new_word": self.n_new_word}[split]


DEFAULT_CONFIG = LanguageConfig()

HELD_OUT_CATEGORIES = ("object", "adjective")
"""Categories a held-out word may come from (thesis: object words or adjectives), where
the grammar declares them."""


def _config(config: LanguageConfig | None) -> LanguageConfig:
    return DEFAULT_CONFIG if config is None else config


def _grammar(config: LanguageConfig) -> Grammar:
    return load_grammar(config.grammar)


def held_out_words(collection: str, config: LanguageConfig | None = None) -> list[str]:
    """The held-out words of a language collection ("multi" or "composite")."""
    cfg = _config(config)
    g = _grammar(cfg)
    g.collection_behaviors(collection)  # validates the collection name
    default = list(g.held_out.get(collection, ()))
    chosen = cfg.held_out.get(collection, default)
    if isinstance(chosen, int):
        if not 0 <= chosen <= len(default):
            raise HeldOutWordError(
                f"held_out[{collection!r}] = {chosen}: the grammar lists {len(default)} "
                f"held-out words for {collection} ({', '.join(default)})"
            )
        words = default[:chosen]
    elif isinstance(chosen, str):
        raise HeldOutWordError(f"held_out[{collection!r}] must be a list of words or an int, got the string {chosen!r}")
    else:
        words = [str(w).lower() for w in chosen]
    vocab = set(g.vocabulary(g.collection_behaviors(collection)))
    for w in words:
        if w not in vocab:
            raise HeldOutWordError(f"held-out word {w!r} is not in the {collection} vocabulary")
        restricted = any(c in g.categories for c in HELD_OUT_CATEGORIES)
        if restricted and g.category_of[w] not in HELD_OUT_CATEGORIES:
            raise HeldOutWordError(
                f"held-out word {w!r} is a {g.category_of[w]} word; held-out words must be "
                f"{' or '.join(HELD_OUT_CATEGORIES)} words"
            )
    return words


def count_sentences(collection: str, config: LanguageConfig | None = None) -> int:
    """Exact number of distinct sentences of a collection ("composite" includes the
    ambiguous behaviour). Behaviours never share a sentence (tested), so this is the sum."""
    g = _grammar(_config(config))
    return sum(len(g.language(b)) for b in g.collection_behaviors(collection))


@functools.lru_cache(maxsize=64)
def _pools(
    digest: str, path: str | None, behavior: str, held: tuple[str, ...]
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(seen indices, new-word indices) of a behaviour's sentences; cached."""
    g = load_grammar(path)
    lang = g.language(behavior)
    lut = np.zeros(PAD + 1, dtype=bool)
    for w in held:
        lut[g.word_ids[w]] = True
    has_new = lut[lang.keys].any(axis=1)
    return np.flatnonzero(~has_new), np.flatnonzero(has_new)


def _rng(seed: int, behavior: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(behavior.encode())])


def split_indices(behavior: str, seed: int = 0, config: LanguageConfig | None = None) -> dict[str, np.ndarray]:
    """Indices into `Grammar.language(behavior)` of the three splits."""
    cfg = _config(config)
    g = _grammar(cfg)
    coll = g.behavior(behavior).collection
    held = tuple(held_out_words(coll, cfg))
    seen, new = _pools(g.digest, cfg.grammar, behavior, held)
    need_seen = cfg.n_train + cfg.n_test
    if len(seen) < need_seen or len(new) < cfg.n_new_word:
        raise NotEnoughSentencesError(
            f"behaviour {behavior}: {len(seen)} sentences without held-out words (need "
            f"{need_seen} for train + test) and {len(new)} with one (need {cfg.n_new_word})"
        )
    rng = _rng(seed, behavior)
    seen_perm = seen[rng.permutation(len(seen))[:need_seen]]
    new_perm = new[rng.permutation(len(new))[: cfg.n_new_word]]
    return {
        "test": seen_perm[: cfg.n_test],
        "train": seen_perm[cfg.n_test : need_seen],
        "new_word": new_perm,
    }


def splits(behavior: str, seed: int = 0, config: LanguageConfig | None = None) -> dict[str, list[str]]:
    """All three splits of a behaviour at once: {"train": [...], "test": [...],
    "new_word": [...]}."""
    cfg = _config(config)
    g = _grammar(cfg)
    lang = g.language(behavior)
    return {k: [g.render(lang.display[i]) for i in idx] for k, idx in split_indices(behavior, seed, cfg).items()}


def sentences(
    behavior: str, split: str, seed: int = 0, n: int | None = None, config: LanguageConfig | None = None
) -> list[str]:
    """The sentences of one split of a behaviour.

    `split` is "train", "test" or "new_word"; `n` overrides that split's size from
    `config` (default 80 / 20 / 20). Sentences read like Table 7.2 ("Go straight, turn
    left to Swietokrzyska street, ..."); `tokenize` gives what the models see.
    """
    if split not in SPLITS:
        raise UnknownSplitError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}")
    cfg = _config(config)
    if n is not None:
        if split == "train":
            cfg = replace(cfg, n_train=int(n))
        elif split == "test":
            cfg = replace(cfg, n_test=int(n))
        else:
            cfg = replace(cfg, n_new_word=int(n))
    return splits(behavior, seed, cfg)[split]


def all_sentences(behavior: str, config: LanguageConfig | None = None) -> Language:
    """The exact set of a behaviour's distinct sentences (see `Grammar.language`)."""
    return _grammar(_config(config)).language(behavior)
