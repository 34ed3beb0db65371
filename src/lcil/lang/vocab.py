"""# Vocabulary

The main vocabulary is every word of the grammar file, each declared in one category
(`%category`, thesis §7.2.2: object words, adjectives, proper-name parts, navigational
words, place words, prepositions; the shipped grammar adds `function` for the pronoun
'you' and the conjunctions, and its header says which word goes where and why). A
collection's *sub-vocabulary* is the words its behaviours' grammars can produce.
"""

from __future__ import annotations

from lcil.lang.grammar import load_grammar
from lcil.lang.splits import LanguageConfig
from lcil.lang.tokenizer import tokenize


def collection_vocabulary(collection: str | None = None, config: LanguageConfig | None = None) -> list[str]:
    """Words of a collection's grammars (None = the main vocabulary), in file order."""
    g = load_grammar((config or LanguageConfig()).grammar)
    if collection is None:
        return list(g.words)
    return g.vocabulary(g.collection_behaviors(collection))


def vocabulary_by_category(collection: str | None = None, config: LanguageConfig | None = None) -> dict[str, list[str]]:
    """Category → its words in the collection (None = main vocabulary)."""
    g = load_grammar((config or LanguageConfig()).grammar)
    words = set(collection_vocabulary(collection, config))
    return {c: [w for w in ws if w in words] for c, ws in g.categories.items()}


def generates(behavior: str, sentence: str | list[str], config: LanguageConfig | None = None) -> bool:
    """Whether a behaviour's grammar produces the sentence (compared as tokens)."""
    g = load_grammar((config or LanguageConfig()).grammar)
    tokens = tokenize(sentence) if isinstance(sentence, str) else list(sentence)
    return g.generates(behavior, tokens)
