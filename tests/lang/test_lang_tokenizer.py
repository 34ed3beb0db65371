"""Tokenizer: lower case, punctuation dropped, hyphens kept, Polish letters folded."""

from lcil import lang


def test_lower_case_and_punctuation():
    assert lang.tokenize("Once you reach the crossing with Krucza street, do a left turn.") == [
        "once",
        "you",
        "reach",
        "the",
        "crossing",
        "with",
        "krucza",
        "street",
        "do",
        "a",
        "left",
        "turn",
    ]
    assert lang.tokenize("Do a U-ey!  Now?") == ["do", "a", "u-ey", "now"]
    assert lang.tokenize("a,b") == ["a", "b"]


def test_polish_letters_fold_to_the_grammar_spelling():
    assert lang.tokenize("Marszałkowska, Świętokrzyska") == ["marszalkowska", "swietokrzyska"]


def test_idempotent_on_its_own_output():
    s = lang.sentences("composite/u_shape", "train")[0]
    t = lang.tokenize(s)
    assert lang.tokenize(" ".join(t)) == t
    assert lang.detokenize(t + [lang.EOS_TOKEN]) == " ".join(t)


def test_special_tokens():
    assert lang.SPECIAL_TOKENS == ("<pad>", "<sos>", "<eos>", "<unk>")
    assert lang.tokenize("<eos>") == ["eos"]  # text never produces a special token
