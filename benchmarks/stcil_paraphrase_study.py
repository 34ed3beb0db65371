"""Which change to ST-CIL adapter's reading would carry to everyday phrasings? A proxy, chosen without the paraphrases.

Run: `OMP_NUM_THREADS=1 .venv/bin/python benchmarks/stcil_paraphrase_study.py [--seeds 3]
[--paraphrases VARIANT,...]`. Writes `benchmarks/results/stcil_paraphrase_study.json`.

The proxy trains only a sentence → behaviour classifier (ST-CIL adapter's sentence path:
384 → Linear 128 → ReLU → Linear 32 → tanh, then a behaviour head) on the Multi behaviours'
training sentences, as many as the quick preset pairs with its trajectories (16 × 8 = 128
per behaviour, split seed = classifier seed), and reads its accuracy on sentences the
grammar can make but training never saw:

- `test`: the behaviour's seen-word test sentences (20 per behaviour);
- `new_word`: sentences with a held-out word (100 per behaviour): synonyms the encoder must
  bring in by itself, the nearest thing the grammar has to an everyday word;
- `template`: a split of the grammar by template: for seed s, each behaviour's s-th top-level
  alternative (modulo their number) is held out of training (its sentences are replaced by
  others of the same behaviour) and up to 100 of its sentences are read: a phrasing the
  classifier has never seen.

The variants are chosen on `new_word` and `template` alone. The shipped paraphrases are
the test set: they are read only for the variants named by `--paraphrases` (and the
baseline beside them), after the choice, and every variant read on them is in the results.

Variants (each written for English sentences in general, none from the paraphrases):
`base` (ST-CIL adapter's reading), `linear` (ST-CIL's one linear map), `more` (1024 of the
grammar's training sentences per behaviour instead of 128), `word_dropout` (each training
sentence also read with words dropped, p 0.15, three copies), `input_dropout` (dropout 0.2
on the embedding and weight decay), `mean_max` (mean and max pooling of the encoder's last
layer), `finetune_last` (the encoder's last transformer layer trained with the head, lr
2e-5), and combinations.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import nn

from lcil import lang
from lcil.evaluate.paraphrases import load_paraphrases
from lcil.lang.encoder import SentenceEncoder
from lcil.lang.grammar import Rule, _enumerate, load_grammar

RESULTS = Path(__file__).parent / "results" / "stcil_paraphrase_study.json"
N_TRAIN = 128
N_MORE = 1024
N_TEST = 20
N_VAL = 100


def _commit() -> str:
    git = ["git", "rev-parse", "--short", "HEAD"]
    return subprocess.run(git, capture_output=True, text=True, cwd=Path(__file__).parent).stdout.strip()


def behaviors() -> list[str]:
    return load_grammar().collection_behaviors("multi")


def template_of(behavior: str) -> dict[str, int]:
    """Sentence → index of the top-level alternative of the behaviour's start rule that makes it (first one wins)."""
    g = load_grammar()
    start = g.behavior(behavior).start
    out: dict[str, int] = {}
    for a, alt in enumerate(g.rules[start].alternatives):
        g2 = dataclasses.replace(g, rules={**g.rules, "__ALT": Rule("__ALT", (alt,), 0)})
        for row in _enumerate(g2, "__ALT", {}):
            out.setdefault(g.render(row), a)
    return out


@functools.cache
def _seen(behavior: str) -> list[str]:
    """Every sentence of the behaviour without a held-out word, in the grammar's order."""
    held = set(lang.held_out_words("multi"))
    g = load_grammar()
    rows = g.language(behavior).display
    return [s for s in (g.render(r) for r in rows) if not held & set(lang.tokenize(s))]


@dataclasses.dataclass
class Split:
    train: list[tuple[str, int]]
    more: list[tuple[str, int]]
    val: dict[str, list[tuple[str, int]]]


def make_split(seed: int) -> Split:
    rng = np.random.default_rng(seed)
    train, more, test, new, templ_train, templ_val = [], [], [], [], [], []
    for i, b in enumerate(behaviors()):
        tr = lang.sentences(b, "train", seed=seed, n=N_MORE)
        train += [(s, i) for s in tr[:N_TRAIN]]
        more += [(s, i) for s in tr]
        test += [(s, i) for s in lang.sentences(b, "test", seed=seed, n=N_TEST)]
        new += [(s, i) for s in lang.sentences(b, "new_word", seed=seed, n=N_VAL)]
        tmpl = template_of(b)
        held = seed % (max(tmpl.values()) + 1)
        test_set = set(lang.sentences(b, "test", seed=seed, n=N_TEST))
        keep = [s for s in tr if tmpl.get(s, -1) != held][:N_TRAIN]
        templ_train += [(s, i) for s in keep]
        seen_pool = set(_seen(b)) | test_set
        pool = sorted(s for s, a in tmpl.items() if a == held and s in seen_pool)
        pick = rng.permutation(len(pool))[:N_VAL]
        templ_val += [(pool[j], i) for j in pick]
    return Split(train, more, {"test": test, "new_word": new, "template": templ_val, "_template_train": templ_train})


def word_dropout(
    sentences: list[tuple[str, int]], rng: np.random.Generator, p: float = 0.15, copies: int = 3
) -> list[tuple[str, int]]:
    out = list(sentences)
    for s, y in sentences:
        words = s.split()
        for _ in range(copies):
            keep = [w for w in words if rng.random() >= p] or words[:1]
            out.append((" ".join(keep), y))
    return out


class Reader:
    """The encoder's token states below its last layer, cached, so that the last layer can train cheaply."""

    def __init__(self) -> None:
        self.enc = SentenceEncoder()
        self.bert = self.enc.model[0].auto_model
        self.tok = self.enc.model.tokenizer

    def frozen(self, texts: list[str]) -> torch.Tensor:
        return torch.from_numpy(self.enc.encode(texts))

    def below_last(self, texts: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
        b = self.tok(texts, padding=True, return_tensors="pt")
        with torch.no_grad():
            hs = []
            for at in range(0, len(texts), 256):
                sl = {k: v[at : at + 256] for k, v in b.items()}
                hs.append(self.bert(**sl, output_hidden_states=True).hidden_states[-2])
        return torch.cat(hs), b["attention_mask"]

    def mean_max(self, texts: list[str]) -> torch.Tensor:
        h, m = self.below_last(texts)
        with torch.no_grad():
            y = self.last_layer(self.bert.encoder.layer[-1], h, m)
        mask = m[..., None].float()
        mean = nn.functional.normalize((y * mask).sum(1) / mask.sum(1), dim=-1)
        mx = nn.functional.normalize(y.masked_fill(mask == 0, -1e4).max(1).values, dim=-1)
        return torch.cat([mean, mx], -1)

    @staticmethod
    def last_layer(layer: nn.Module, h: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
        ext = (1.0 - m[:, None, None, :].float()) * torch.finfo(torch.float32).min
        y = layer(h, attention_mask=ext)
        return y[0] if isinstance(y, tuple) else y


def head(dim: int, n: int, linear: bool = False, dropout: float = 0.0) -> nn.Module:
    if linear:
        return nn.Sequential(nn.Dropout(dropout), nn.Linear(dim, 32), nn.Tanh(), nn.Linear(32, n))
    return nn.Sequential(
        nn.Dropout(dropout), nn.Linear(dim, 128), nn.ReLU(), nn.Linear(128, 32), nn.Tanh(), nn.Linear(32, n)
    )


def train_frozen(x: torch.Tensor, y: torch.Tensor, n: int, seed: int, **kw) -> Callable[[torch.Tensor], torch.Tensor]:
    torch.manual_seed(seed)
    wd = kw.pop("weight_decay", 0.0)
    net = head(x.shape[1], n, **kw)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=wd)
    g = torch.Generator().manual_seed(seed)
    for _ in range(60):
        for idx in torch.randperm(len(x), generator=g).split(128):
            opt.zero_grad()
            nn.functional.cross_entropy(net(x[idx]), y[idx]).backward()
            opt.step()
    net.eval()
    return lambda z: net(z).argmax(-1)


def train_finetune(
    reader: Reader, texts: list[str], y: torch.Tensor, n: int, seed: int, epochs: int = 20
) -> Callable[[list[str]], torch.Tensor]:
    """The encoder's last layer (a copy) and the head trained together on the behaviour labels."""
    return finetune_last_layer(reader, texts, y, n, seed, epochs)[1]


def finetune_last_layer(
    reader: Reader, texts: list[str], y: torch.Tensor, n: int, seed: int, epochs: int = 20
) -> tuple[nn.Module, Callable[[list[str]], torch.Tensor]]:
    """(the trained copy of the encoder's last layer, the classifier's prediction)."""
    import copy

    torch.manual_seed(seed)
    layer = copy.deepcopy(reader.bert.encoder.layer[-1])
    net = head(384, n)
    h, m = reader.below_last(texts)
    opt = torch.optim.Adam([{"params": layer.parameters(), "lr": 2e-5}, {"params": net.parameters(), "lr": 1e-3}])

    def embed(hh: torch.Tensor, mm: torch.Tensor) -> torch.Tensor:
        out = Reader.last_layer(layer, hh, mm)
        mask = mm[..., None].float()
        return nn.functional.normalize((out * mask).sum(1) / mask.sum(1), dim=-1)

    g = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        layer.train()
        net.train()
        for idx in torch.randperm(len(texts), generator=g).split(64):
            opt.zero_grad()
            nn.functional.cross_entropy(net(embed(h[idx], m[idx])), y[idx]).backward()
            opt.step()
    layer.eval()
    net.eval()

    def predict(val_texts: list[str]) -> torch.Tensor:
        hh, mm = reader.below_last(val_texts)
        with torch.no_grad():
            return net(embed(hh, mm)).argmax(-1)

    return layer, predict


VARIANTS = ("base", "linear", "more", "word_dropout", "input_dropout", "mean_max", "finetune_last", "more+word_dropout")


def run_variant(name: str, reader: Reader, split: Split, seed: int, extra_val: dict) -> dict[str, float]:
    n = len(behaviors())
    vals = {**split.val, **extra_val}
    accs: dict[str, float] = {}

    def score(pred: Callable[[list[str]], torch.Tensor], key: str, pairs: list[tuple[str, int]]) -> None:
        with torch.no_grad():
            p = pred([s for s, _ in pairs])
        accs[key] = float((p == torch.tensor([y for _, y in pairs])).float().mean())

    rng = np.random.default_rng(seed)
    for key, pairs in vals.items():
        if key.startswith("_"):
            continue
        train = split.val["_template_train"] if key == "template" else split.train
        if "more" in name:
            train = split.more if key != "template" else _more_template(split, split.val["_template_train"], seed)
        if "word_dropout" in name:
            train = word_dropout(train, rng)
        texts = [s for s, _ in train]
        y = torch.tensor([b for _, b in train])
        if name == "finetune_last":
            pred = train_finetune(reader, texts, y, n, seed)
        elif name == "mean_max":
            clf = train_frozen(reader.mean_max(texts), y, n, seed)
            pred = lambda t, clf=clf: clf(reader.mean_max(t))  # noqa: E731
        else:
            kw: dict = {"linear": name == "linear"}
            if name == "input_dropout":
                kw.update(dropout=0.2, weight_decay=1e-4)
            clf = train_frozen(reader.frozen(texts), y, n, seed, **kw)
            pred = lambda t, clf=clf: clf(reader.frozen(t))  # noqa: E731
        score(pred, key, pairs)
    return accs


_MORE_TEMPLATE: dict[int, list[tuple[str, int]]] = {}


def _more_template(split: Split, few: list[tuple[str, int]], seed: int) -> list[tuple[str, int]]:
    """`more`'s training set with the held-out template left out (N_MORE per behaviour at most)."""
    if seed not in _MORE_TEMPLATE:
        out = []
        for i, b in enumerate(behaviors()):
            tmpl = template_of(b)
            held = seed % (max(tmpl.values()) + 1)
            test_set = set(lang.sentences(b, "test", seed=seed, n=N_TEST))
            pool = [s for s in lang.sentences(b, "train", seed=seed, n=N_MORE) if s not in test_set]
            pool += [s for s in _seen(b) if s not in test_set and s not in set(pool)]
            out += [(s, i) for s in [s for s in pool if tmpl.get(s, -1) != held][:N_MORE]]
        _MORE_TEMPLATE[seed] = out
    return _MORE_TEMPLATE[seed]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--paraphrases", default="", help="variants also read on the shipped paraphrases (after choosing)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    variants = [v for v in args.variants.split(",") if v]
    on_para = [v for v in args.paraphrases.split(",") if v]
    bad = [v for v in variants + on_para if v not in VARIANTS]
    if bad:
        raise SystemExit(f"unknown variant(s) {bad}; valid: {', '.join(VARIANTS)}")
    names = behaviors()
    para = load_paraphrases()
    para_pairs = [(s, names.index(b)) for b, ss in para.items() if b in names for s in ss]
    prev = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    out: dict = {
        "command": "benchmarks/stcil_paraphrase_study.py "
        + f"--seeds {args.seeds} --variants {','.join(variants)} --paraphrases {','.join(on_para)}",
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "torch": torch.__version__},
        "load_avg_1min_start": os.getloadavg()[0],
        "seeds": args.seeds,
        "proxy": "behaviour classifier accuracy on sentences never trained on",
        "variants": prev.get("variants", {}),
        "runs": [*prev.get("runs", []), None],
    }
    reader = Reader()
    for v in variants:
        per_seed: dict[str, list[float]] = {}
        for seed in range(args.seeds):
            split = make_split(seed)
            extra = {"paraphrases": para_pairs} if v in on_para else {}
            for k, a in run_variant(v, reader, split, seed, extra).items():
                per_seed.setdefault(k, []).append(a)
        row = {k: {"per_seed": a, "mean": float(np.mean(a))} for k, a in per_seed.items()}
        out["variants"][v] = row
        print(f"{v:20s} " + "  ".join(f"{k} {r['mean']:.3f}" for k, r in row.items()), flush=True)
        out["load_avg_1min_end"] = os.getloadavg()[0]
        out["runs"][-1] = {k: out[k] for k in ("command", "commit", "date", "load_avg_1min_start", "load_avg_1min_end")}
        RESULTS.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
