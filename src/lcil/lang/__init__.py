"""# lcil.lang — the instruction language

Grammar, vocabulary, held-out words, sentence splits, tokenizer and word vectors of the
thesis's §7.2.2 (Grammar 1, Table 7.2). Importing this package loads no torch and no
gensim (gensim loads when word vectors are trained).

```python
from lcil import lang
lang.sentences("multi/uturn_at_krucza", "train", seed=0)   # 80 sentences
lang.held_out_words("multi")                                # 5 words
lang.count_sentences("composite")                           # exact, incl. ambiguous
wv = lang.WordVectors.train("multi")                        # word2vec, size 8
wv.encode("Do a u-turn and go straight")                    # (6, 8) float32
```
"""

from lcil.lang.grammar import (
    Grammar,
    GrammarError,
    MissingGrammarError,
    UnknownCollectionError,
    load_grammar,
)
from lcil.lang.splits import (
    SPLITS,
    HeldOutWordError,
    LanguageConfig,
    NotEnoughSentencesError,
    UnknownSplitError,
    all_sentences,
    count_sentences,
    held_out_words,
    sentences,
    splits,
)
from lcil.lang.tokenizer import (
    EOS_TOKEN,
    PAD_TOKEN,
    SOS_TOKEN,
    SPECIAL_TOKENS,
    UNK_TOKEN,
    detokenize,
    tokenize,
)
from lcil.lang.vocab import collection_vocabulary, generates, vocabulary_by_category
from lcil.lang.word2vec import (
    OutOfVocabularyError,
    Word2VecConfig,
    WordVectors,
    WordVectorsFileError,
)

__all__ = [
    "EOS_TOKEN",
    "PAD_TOKEN",
    "SOS_TOKEN",
    "SPECIAL_TOKENS",
    "SPLITS",
    "UNK_TOKEN",
    "Grammar",
    "GrammarError",
    "HeldOutWordError",
    "LanguageConfig",
    "MissingGrammarError",
    "NotEnoughSentencesError",
    "OutOfVocabularyError",
    "UnknownCollectionError",
    "UnknownSplitError",
    "Word2VecConfig",
    "WordVectors",
    "WordVectorsFileError",
    "all_sentences",
    "collection_vocabulary",
    "count_sentences",
    "detokenize",
    "generates",
    "held_out_words",
    "load_grammar",
    "sentences",
    "splits",
    "tokenize",
    "vocabulary_by_category",
]
