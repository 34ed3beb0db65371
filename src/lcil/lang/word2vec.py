"""# Word vectors (word2vec, size 8)

`WordVectors.train(collection)` fits gensim's Word2Vec (CBOW, vector size 8, thesis
Table 6.1) on a collection's sentences and keeps the result as a plain float32 matrix.

## Corpus setting

- `corpus="all"` (default): every distinct sentence the collection's grammars generate,
  held-out words included. The language model is unsupervised and held-out words need a
  vector; no *policy* ever trains on a held-out word (design.md, "Language"). When the
  collection has more than `Word2VecConfig.max_sentences` sentences (composite: about
  740 000) a uniform random sample of that many distinct sentences stands in for it
  (seeded), topped up with one sentence for any word the sample missed, so every word of
  the collection gets a vector. The multi collection (about 38 000) is used whole.
- `corpus="train"`: only the `train` split of the collection's trained behaviours (the
  ambiguous behaviour is never trained on, so it is left out). Held-out words then have
  no vector: they are out of vocabulary. (Multi: 480 sentences, too few for word2vec's
  vectors to move far from their initialisation.)
- `corpus="seen"`: as "all", without every sentence that contains a held-out word: a
  full-sized corpus in which the held-out words never occur (they are out of vocabulary).
- `corpus="trained"`: as "all", without the sentences of the collection's test-only
  behaviours (`TEST_ONLY_PREFIXES`: the ambiguous one, the recombined and transferred
  ones): nothing a learner is tested on as an unseen behaviour shapes the vectors it
  reads. A word only those behaviours use has no vector (out of vocabulary).

## Determinism

One worker, `seed` passed to gensim (which seeds its initial vectors, negative sampling
and down-sampling from it), a stable `hashfxn` (CRC-32, not Python's salted `hash`), and a
corpus in a seeded order: two trainings with the same arguments give bit-identical
vectors, whatever `PYTHONHASHSEED` is.

## Special tokens

- `<eos>` is a real token appended to every corpus sentence, so it has a trained vector
  (a decoder can learn where a sentence ends).
- `<sos>` and `<pad>` are zero vectors (the decoder's first input; padding).
- `<unk>` is the mean of the word vectors, used only where the caller asks for it
  (`unk="vector"`); by default an out-of-vocabulary word raises
  `OutOfVocabularyError`, which names the word and the nearest known spelling.

`nearest(vectors)` decodes by Euclidean distance to the words and `<eos>` (thesis
§8.1.5); the zero-vector specials and `<unk>` are never decoded.
"""

from __future__ import annotations

import difflib
import functools
import json
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lcil.files import atomic_path
from lcil.lang.grammar import PAD, load_grammar
from lcil.lang.splits import LanguageConfig, held_out_words, split_indices
from lcil.lang.tokenizer import EOS_TOKEN, PAD_TOKEN, SOS_TOKEN, SPECIAL_TOKENS, UNK_TOKEN, tokenize

CORPORA = ("all", "train", "seen", "trained")
_FORMAT = "lcil-word-vectors-1"


class OutOfVocabularyError(KeyError):
    """A word with no vector. `.word` is the word, `.suggestion` the closest known
    spelling (or None)."""

    def __init__(self, word: str, suggestion: str | None, context: str = ""):
        self.word = word
        self.suggestion = suggestion
        msg = f"word {word!r} is not in the vocabulary{context}"
        if suggestion:
            msg += f"; did you mean {suggestion!r}?"
        msg += " (pass unk='vector' to map unknown words to the <unk> vector)"
        super().__init__(msg)

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0])


class WordVectorsFileError(ValueError):
    """A word-vector file that is missing, corrupt or of another format."""


@dataclass(frozen=True)
class Word2VecConfig:
    """gensim Word2Vec settings (defaults: thesis Table 6.1 size, gensim's others)."""

    vector_size: int = 8
    """Dimension of a word vector (thesis Table 6.1: 8)."""
    window: int = 5
    """Context window, words each side (gensim default)."""
    epochs: int = 5
    """Passes over the corpus (gensim default)."""
    sg: int = 0
    """0 = CBOW, 1 = skip-gram (gensim default CBOW; the thesis does not say)."""
    negative: int = 5
    """Negative samples per word (gensim default)."""
    max_sentences: int = 50_000
    """Largest corpus fed to gensim; a bigger collection is sampled uniformly (about 1.5 s
    of training on one core at 50 000)."""


def _stable_hash(text: str) -> int:
    """PYTHONHASHSEED-independent hash for gensim's `hashfxn`."""
    return zlib.crc32(text.encode("utf-8"))


@dataclass(frozen=True, eq=False)
class WordVectors:
    """Word → 8-d vector table with special tokens. Build with `train` or `load`."""

    words: tuple[str, ...]
    """Token of each row: the special tokens (`SPECIAL_TOKENS` order) then the words."""
    vectors: np.ndarray
    """(V, dim) float32, read-only."""
    meta: dict[str, Any] = field(default_factory=dict)
    """How the vectors were made (collection, corpus, seed, settings, gensim version)."""

    def __post_init__(self) -> None:
        vec = np.ascontiguousarray(self.vectors, dtype=np.float32)
        vec.setflags(write=False)
        object.__setattr__(self, "vectors", vec)
        if tuple(self.words[: len(SPECIAL_TOKENS)]) != SPECIAL_TOKENS:
            raise ValueError(f"words must start with the special tokens {SPECIAL_TOKENS}")
        if vec.shape[0] != len(self.words):
            raise ValueError(f"{len(self.words)} words but {vec.shape[0]} vectors")

    # -- construction ---------------------------------------------------------------
    @classmethod
    def train(
        cls,
        collection: str,
        corpus: str = "all",
        seed: int = 0,
        config: Word2VecConfig | None = None,
        language: LanguageConfig | None = None,
        cache_dir: str | Path | None = None,
    ) -> WordVectors:
        """Train word vectors on a language collection ("multi" or "composite").

        Cached per process; with `cache_dir`, also on disk (a `.npz` per setting, keyed by
        the grammar file's content), so later processes load instead of training.
        """
        if corpus not in CORPORA:
            raise ValueError(f"unknown corpus {corpus!r}; corpora: {', '.join(CORPORA)}")
        cfg = config or Word2VecConfig()
        lang = language or LanguageConfig()
        g = load_grammar(lang.grammar)
        g.collection_behaviors(collection)  # validates the name
        key = json.dumps(
            [collection, corpus, int(seed), asdict(cfg), _lang_key(lang), g.digest], sort_keys=True, default=str
        )
        if cache_dir is not None:
            path = Path(cache_dir) / f"w2v-{collection}-{corpus}-{seed}-{zlib.crc32(key.encode()):08x}.npz"
            if path.exists():
                wv = cls.load(path)
                if wv.meta.get("key") == key:
                    return wv
            wv = _train_cached(key, collection, corpus, int(seed), cfg, lang)
            wv.save(path)
            return wv
        return _train_cached(key, collection, corpus, int(seed), cfg, lang)

    @classmethod
    def load(cls, path: str | Path) -> WordVectors:
        """Read a file written by `save` (no pickle: arrays and a JSON header)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta_json"]).decode("utf-8"))
                vectors = z["vectors"]
            if not isinstance(meta, dict):
                raise ValueError("its header is not a JSON object")
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise WordVectorsFileError(f"{path}: not a word-vector file ({type(e).__name__}: {e})") from None
        if meta.get("format") != _FORMAT:
            raise WordVectorsFileError(f"{path}: format {meta.get('format')!r}, expected {_FORMAT!r}")
        words = meta.pop("words", None)
        if (
            not isinstance(words, list)
            or not all(isinstance(w, str) for w in words)
            or vectors.ndim != 2
            or len(words) != len(vectors)
        ):
            raise WordVectorsFileError(f"{path}: its words and its vectors of shape {vectors.shape} do not match")
        return cls(words=tuple(words), vectors=vectors, meta=meta)

    def save(self, path: str | Path) -> None:
        """Write `.npz` (vectors + a JSON header with the words), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = dict(self.meta, format=_FORMAT, words=list(self.words))
        meta = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)
        # a file object: np.savez would append ".npz" to a name
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, vectors=self.vectors, meta_json=meta)

    # -- look-up --------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.vectors.shape[1])

    @functools.cached_property
    def index(self) -> dict[str, int]:
        """Token → row of `vectors`."""
        return {w: i for i, w in enumerate(self.words)}

    def __contains__(self, word: str) -> bool:
        return word in self.index

    def __len__(self) -> int:
        return len(self.words)

    def _oov(self, word: str) -> OutOfVocabularyError:
        real = [w for w in self.words if w not in SPECIAL_TOKENS]
        close = difflib.get_close_matches(word, real, n=1, cutoff=0.6)
        coll = self.meta.get("collection")
        context = f" of the {coll} word vectors" if coll else ""
        if word in self.meta.get("held_out", []):
            context += " (a held-out word: these vectors were trained on train sentences only)"
        return OutOfVocabularyError(word, close[0] if close else None, context)

    def ids(self, tokens: str | Sequence[str], unk: str = "error", eos: bool = False) -> np.ndarray:
        """Tokens (or a sentence, tokenized) → (L,) int64 rows of `vectors`.

        `unk="error"` raises `OutOfVocabularyError` for an unknown word; `unk="vector"`
        maps it to `<unk>`. `eos=True` appends `<eos>`."""
        if unk not in ("error", "vector"):
            raise ValueError(f"unk must be 'error' or 'vector', got {unk!r}")
        toks = tokenize(tokens) if isinstance(tokens, str) else [str(t).lower() for t in tokens]
        if eos:
            toks = toks + [EOS_TOKEN]
        index = self.index
        out = np.empty(len(toks), dtype=np.int64)
        for i, t in enumerate(toks):
            j = index.get(t)
            if j is None:
                if unk == "error":
                    raise self._oov(t)
                j = index[UNK_TOKEN]
            out[i] = j
        return out

    def encode(self, tokens: str | Sequence[str], unk: str = "error", eos: bool = False) -> np.ndarray:
        """Tokens (or a sentence) → (L, dim) float32 word vectors (see `ids`)."""
        vectors: np.ndarray = self.vectors[self.ids(tokens, unk=unk, eos=eos)]
        return vectors

    @functools.cached_property
    def _decodable(self) -> np.ndarray:
        return np.array(
            [i for i, w in enumerate(self.words) if w not in (PAD_TOKEN, SOS_TOKEN, UNK_TOKEN)], dtype=np.int64
        )

    def nearest_ids(self, vectors: np.ndarray) -> np.ndarray:
        """(..., dim) vectors → (...) rows of the nearest word or `<eos>` (Euclidean)."""
        v = np.asarray(vectors, dtype=np.float32)
        if v.shape[-1] != self.dim:
            raise ValueError(f"expected vectors of size {self.dim}, got shape {v.shape}")
        cand = self.vectors[self._decodable]  # (C, dim)
        flat = v.reshape(-1, self.dim)
        d2 = ((flat[:, None, :] - cand[None, :, :]) ** 2).sum(-1)
        ids: np.ndarray = self._decodable[d2.argmin(axis=1)].reshape(v.shape[:-1])
        return ids

    def nearest(self, vectors: np.ndarray) -> list[str]:
        """(L, dim) vectors → the nearest word (or `<eos>`) of each, by Euclidean
        distance: how the thesis decodes L-CIL's reconstructions (§8.1.5)."""
        return [self.words[i] for i in np.ravel(self.nearest_ids(vectors))]


def _lang_key(lang: LanguageConfig) -> list[object]:
    return [
        lang.grammar,
        lang.n_train,
        lang.n_test,
        lang.n_new_word,
        sorted((k, v if isinstance(v, int) else list(v)) for k, v in lang.held_out.items()),
    ]


_CACHE: dict[str, WordVectors] = {}


def _train_cached(
    key: str, collection: str, corpus: str, seed: int, cfg: Word2VecConfig, lang: LanguageConfig
) -> WordVectors:
    wv = _CACHE.get(key)
    if wv is None:
        wv = _train(collection, corpus, seed, cfg, lang)
        wv.meta["key"] = key
        _CACHE[key] = wv
    return wv


#: Id prefixes of the test-only behaviours (their collections are never trained on):
#: the thesis's ambiguous one and those of the recombination and transfer splits.
TEST_ONLY_PREFIXES = ("ambiguous/", "recombined/", "transferred/")


def corpus_sentences(
    collection: str,
    corpus: str = "all",
    seed: int = 0,
    max_sentences: int = Word2VecConfig.max_sentences,
    language: LanguageConfig | None = None,
) -> list[list[str]]:
    """The token lists word2vec trains on (without `<eos>`), in training order."""
    lang = language or LanguageConfig()
    g = load_grammar(lang.grammar)
    behaviors = g.collection_behaviors(collection)
    rng = np.random.default_rng([int(seed), zlib.crc32(f"word2vec/{collection}".encode())])
    words = np.array(g.words, dtype=object)
    if corpus == "train":
        rows: list[np.ndarray] = []
        for b in behaviors:
            if b.startswith(TEST_ONLY_PREFIXES):  # never trained on (thesis §7.2.3)
                continue
            behavior_keys = g.language(b).keys
            rows.extend(behavior_keys[split_indices(b, seed, lang)["train"]])
        rows = [rows[i] for i in rng.permutation(len(rows))]
        return [words[r[r != PAD]].tolist() for r in rows]
    if corpus == "trained":
        behaviors = [b for b in behaviors if not b.startswith(TEST_ONLY_PREFIXES)]
    keys = [g.language(b).keys for b in behaviors]
    if corpus == "seen":  # drop every sentence with a held-out word in it
        held = [g.word_ids[w] for w in held_out_words(collection, lang)]
        keys = [k[~np.isin(k, held).any(axis=1)] for k in keys]
    sizes = np.array([len(k) for k in keys])
    total = int(sizes.sum())
    chosen = rng.permutation(total)[: min(max_sentences, total)]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    out: list[list[str]] = []
    seen: set[str] = set()
    which = np.searchsorted(offsets, chosen, side="right") - 1
    for i, b in zip(chosen.tolist(), which.tolist()):
        row = keys[b][i - offsets[b]]
        toks = words[row[row != PAD]].tolist()
        seen.update(toks)
        out.append(toks)
    # top up: one sentence for each word the sample missed (first in enumeration order)
    excluded = set(held_out_words(collection, lang)) if corpus == "seen" else set()
    for w in g.vocabulary(behaviors):
        if w in seen or w in excluded:
            continue
        wid = g.word_ids[w]
        for k in keys:
            hit = np.flatnonzero((k == wid).any(axis=1))
            if hit.size:
                toks = words[k[hit[0]][k[hit[0]] != PAD]].tolist()
                seen.update(toks)
                out.append(toks)
                break
    return out


def _train(collection: str, corpus: str, seed: int, cfg: Word2VecConfig, lang: LanguageConfig) -> WordVectors:
    # gensim loaded lazily: a second or more of import, needed only when vectors are trained
    import gensim
    from gensim.models import Word2Vec

    g = load_grammar(lang.grammar)
    sents = corpus_sentences(collection, corpus, seed, cfg.max_sentences, lang)
    model = Word2Vec(
        sentences=[s + [EOS_TOKEN] for s in sents],
        vector_size=cfg.vector_size,
        window=cfg.window,
        epochs=cfg.epochs,
        sg=cfg.sg,
        negative=cfg.negative,
        min_count=1,
        workers=1,
        seed=int(seed),
        hashfxn=_stable_hash,
    )
    present = {w for s in sents for w in s}
    vocab = [w for w in g.vocabulary(g.collection_behaviors(collection)) if w in present]
    word_vecs = np.stack([model.wv[w] for w in vocab]).astype(np.float32)
    specials = np.zeros((len(SPECIAL_TOKENS), cfg.vector_size), dtype=np.float32)
    specials[SPECIAL_TOKENS.index(EOS_TOKEN)] = model.wv[EOS_TOKEN]
    specials[SPECIAL_TOKENS.index(UNK_TOKEN)] = word_vecs.mean(axis=0)
    meta = {
        "collection": collection,
        "corpus": corpus,
        "seed": int(seed),
        "corpus_sentences": len(sents),
        "config": asdict(cfg),
        "held_out": held_out_words(collection, lang),
        "gensim": gensim.__version__,
        "grammar_digest": g.digest,
    }
    return WordVectors(words=SPECIAL_TOKENS + tuple(vocab), vectors=np.concatenate([specials, word_vecs]), meta=meta)
