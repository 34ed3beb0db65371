"""The pieces a parsed grammar is made of: its symbols, rules, behaviours and the errors a
grammar file can raise; plus `Language`, the enumerated sentences of one behaviour.

Plain records; `lcil.lang.grammar` parses a file into them and enumerates languages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class GrammarError(ValueError):
    """A malformed grammar file; the message names the file and line."""


class MissingGrammarError(KeyError):
    """A behaviour id with no grammar; the message lists the ids that have one."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0])


class UnknownCollectionError(KeyError):
    """A language collection other than those the grammar declares."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Terminal:
    surface: str
    """Spelling shown in sentences (case kept), or ',' for a comma."""


@dataclass(frozen=True)
class NonTerminal:
    name: str
    line: int
    """Line of the file where the symbol is used (for error messages)."""


Symbol = Terminal | NonTerminal


@dataclass(frozen=True)
class Rule:
    name: str
    alternatives: tuple[tuple[Symbol, ...], ...]
    line: int


@dataclass(frozen=True)
class BehaviorGrammar:
    id: str
    collection: str
    """Language collection ("multi" or "composite"; the ambiguous behaviour is composite)."""
    start: str
    line: int


@dataclass(frozen=True)
class Language:
    """The distinct sentences of one behaviour, in a fixed (sorted by key) order."""

    display: np.ndarray
    """(n, L) uint16 surface ids with comma flags, PAD-padded: how each sentence is shown."""
    keys: np.ndarray
    """(n, K) uint16 word ids, PAD-padded: what the tokenizer sees (sentence identity)."""
    lengths: np.ndarray
    """(n,) int32 number of words of each sentence."""
    derivations: int
    """Number of derivations (≥ n; larger when the grammar is ambiguous)."""

    def __len__(self) -> int:
        return int(self.keys.shape[0])
