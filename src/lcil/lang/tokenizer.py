"""# Tokenizer

`tokenize(text)` turns an instruction into the word tokens the models see:

- **lower case**;
- **Polish letters folded to ASCII** (`Marszałkowska`, `Świętokrzyska` → `marszalkowska`,
  `swietokrzyska`), since the grammar and thesis spell the street names without them;
- **punctuation dropped**: a comma, full stop, "!", "?", ";", ":" or quote is a separator,
  never a token. Table 7.2 punctuates alike sentences differently ("Once you reach the
  crossing with Krucza street, do a left turn" but "When you reach the roundabout leave
  it ..."), so a comma token would make two wordings of one instruction differ by
  punctuation style alone; the thesis's vocabulary (89 words in six categories) and its
  sentence lengths count words only. Sentences are therefore *identified* by their
  tokens: two strings that tokenize alike are the same sentence;
- a hyphen or apostrophe **inside** a word is kept (`u-turn`, `u-ey`).

Decoder special tokens (`SPECIAL_TOKENS`, in id order): `<pad>` (batch padding),
`<sos>` (first decoder input), `<eos>` (end of sentence), `<unk>` (an out-of-vocabulary
word, only where the caller asks for it; see `WordVectors.encode`).
"""

from __future__ import annotations

import re
import unicodedata

PAD_TOKEN = "<pad>"
SOS_TOKEN = "<sos>"
EOS_TOKEN = "<eos>"
UNK_TOKEN = "<unk>"
SPECIAL_TOKENS = (PAD_TOKEN, SOS_TOKEN, EOS_TOKEN, UNK_TOKEN)

_TOKEN_RE = re.compile(r"[a-z0-9]+(?:[-'][a-z0-9]+)*")
_FOLD = str.maketrans({"ł": "l", "Ł": "l", "ø": "o", "ß": "ss"})  # letters NFKD keeps whole


def normalize(text: str) -> str:
    """Lower case, diacritics folded to ASCII (keeps punctuation)."""
    text = unicodedata.normalize("NFKD", text.translate(_FOLD))
    return "".join(c for c in text if not unicodedata.combining(c)).lower()


def tokenize(text: str) -> list[str]:
    """Instruction text → list of lower-case word tokens (punctuation dropped)."""
    return _TOKEN_RE.findall(normalize(text))


def detokenize(tokens: list[str]) -> str:
    """Tokens → text (special tokens dropped): the inverse of `tokenize` up to case and
    punctuation."""
    return " ".join(t for t in tokens if t not in SPECIAL_TOKENS)
