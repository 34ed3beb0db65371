"""(state, sentence, action) datasets D, T and N of each experiment (thesis §6.1, §7.2.3).

For every behaviour the experiment trains on, `trajectories` expert demonstrations are
split `train_fraction` / rest into training and test trajectories; each training
trajectory is paired with one distinct *train* sentence of its behaviour, each test
trajectory with one distinct *test* sentence (set T) and, again, with one distinct
*new-word* sentence (set N: the same states, only the words change). Every step of a
trajectory (or every `step_stride`-th) becomes one sample carrying its trajectory's
sentence. Beyond the thesis, a training trajectory may carry several, its samples taking them
in turn: `sentences_per_trajectory` of the grammar's and `everyday_sentences` of the everyday
ones (`scenarios/everyday_training.toml`, a person's phrasings, for the learners that read
text through the pretrained encoder).

What each experiment trains on (D), what its `test` (T) and `new_word` (N) sets hold, and
what else it is evaluated on:

- `multi-confusion`: the multi behaviours; their test trajectories.
- `composite-confusion`: the composite behaviours; their test trajectories.
- `composite-ambiguous`: the composite behaviours; the ambiguous behaviour, all its
  trajectories, cut to the ambiguous area; also `confusion_test`, `confusion_new_word`:
  composite-confusion's T and N, so one run serves both composite experiments.
- `recombination`: the recombination behaviours; the recombined behaviour, all its
  trajectories, cut to within `DECISION_RADIUS` of its decision points; also
  `confusion_test`, `confusion_new_word`: the training behaviours' own T and N.
- `transfer`: the transfer behaviours; the transferred behaviour, the same way; the same.
- `steps`: random routes, each drive cut at its decision points and each piece paired with
  its step instruction; T and N drive other routes. Built by `lcil.train.step_data` (the
  trainer's `build_experiment_dataset`), not here; its word vectors are the step grammar's.

The ambiguous behaviour has no training data, so all of its `trajectories`
trajectories are test data (§7.2.3: T_ambiguous ∪ D_ambiguous), kept only where the map
marks the ambiguous area. Its T pairs them with its *train then test* sentence pools
(80 + 20 = 100 distinct sentences, none ever trained on, since the behaviour is not).
Its N pairs the same trajectories with as many distinct new-word sentences (the language
module draws 100 instead of its default 20; the first 20 are the default ones): T and N
then hold exactly the same states, so their difference measures the words alone.

Demonstrations brought in (`lcil train --demos`, `lcil.train.demos`) replace the expert's:
the first `trajectories` episodes of each behaviour, in the source's order, split the same
way; an episode recorded with an instruction (a Minari export) keeps it as its sentence in
D and T, while N pairs T's states with the grammar's new-word sentences as usual.

Behaviour indices: the training behaviours first (in the world's file order), then the
test-only ones; CIL maps any index past the training behaviours to its unused slot. A
test-only behaviour told as a training one (`Behavior.instructed_as`: the transferred right
turn, whose sentences are the training right turn's) is stored under that behaviour's index,
so CIL's offline test reads that behaviour's one-hot code, as its closed loop does.

## Input normalisation

`state_normalization(bounds)` is a fixed affine map, saved with the model:
x and y from the map's bounds onto [−1, 1], θ / π, and (v − 10) / 10 for v ∈ [0, 20]
pixels per step (the networks then replace θ / π by sin θ, cos θ unless `heading="angle"`;
see `lcil.models.base`). Actions are already in [−1, 1] and are not rescaled.
"""

from __future__ import annotations

import hashlib
import json
import math
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcil import lang
from lcil.files import atomic_torch_save
from lcil.lang.steps import step_config
from lcil.lang.tokenizer import PAD_TOKEN, SOS_TOKEN, UNK_TOKEN
from lcil.lang.word2vec import WordVectors
from lcil.models.base import SentenceTable
from lcil.registry import EXPERIMENTS as REGISTERED_EXPERIMENTS
from lcil.registry import UnknownExperimentError, get_experiment  # noqa: F401 (UnknownExperimentError: its old address)
from lcil.sim.mapfile import load_map, shipped_path
from lcil.sim.road import RoadMap
from lcil.train.demos import Demonstration, Demos
from lcil.train.samples import SampleSet, SplitBuilder
from lcil.world.behaviors import collection_behaviors, get_behavior, load_behavior_sentences
from lcil.world.dart import DartNoiseError, check_noise, demonstrate_dart
from lcil.world.expert import demonstrate
from lcil.world.experts import UnknownExpertError, expert_type

#: Experiment → (collection trained on, collection of test-only behaviours or None), read
#: from the registry's experiment records.
EXPERIMENTS: dict[str, tuple[str, str | None]] = {
    e.id: (e.train_collection, e.test_collection) for e in REGISTERED_EXPERIMENTS.values()
}
#: The experiment of turn-by-turn data (`lcil.train.step_data`): random routes, not behaviours.
STEP_EXPERIMENT = "steps"
#: Language collection (word vectors, vocabulary) of each training collection.
LANGUAGE_COLLECTION = {
    "multi": "multi",
    "composite": "composite",
    "recombination": "recombination",
    "transfer": "transfer",
    "steps": "steps",
}
WORD_VECTOR_CORPORA = ("all", "train", "seen", "trained")
MAX_SPEED = 20.0  # px / step, the simulator's speed limit
DATASET_FORMAT = 1
#: Vocabulary rows a decoder output is never read as (zero or mean vectors, not words).
NEVER_DECODED = frozenset({PAD_TOKEN, SOS_TOKEN, UNK_TOKEN})


class DataConfigError(ValueError):
    """Dataset sizes that cannot be built (too many trajectories for the sentence pools...)."""


class DatasetFileError(ValueError):
    """A cached dataset file that cannot be read."""


def check_experiment(experiment: str) -> str:
    """`experiment` if the registry knows it; `UnknownExperimentError` (listing the valid ids) if not."""
    return get_experiment(experiment).id


@dataclass(frozen=True)
class DataConfig:
    """How one experiment's dataset is built (sizes are small in the quick and smoke presets)."""

    experiment: str = "multi-confusion"
    """"multi-confusion", "composite-confusion" or "composite-ambiguous"."""
    trajectories: int = 100
    """Demonstrations per behaviour (thesis: 100)."""
    train_fraction: float = 0.8
    """Share of a training behaviour's trajectories in D (thesis: 80 of 100)."""
    step_stride: int = 1
    """Keep every k-th step of each trajectory (1: every step, as the thesis)."""
    seed: int = 0
    """Seed of the demonstrations' starts and of the sentence splits."""
    word_vector_corpus: str = "all"
    """word2vec corpus: "all" generated sentences of the collection, "seen" (all but those with a
    held-out word), "train" (the train split only) or "trained" (all but the test-only behaviours')."""
    word_vector_seed: int = 0
    """word2vec seed."""
    dart_noise: float = 0.0
    """DART (`lcil.world.dart`): the training trajectories are driven with this action noise and
    labelled with the expert's clean actions; the test trajectories stay clean (0: no noise)."""
    sentences_per_trajectory: int = 1
    """Training sentences paired with each training trajectory, its samples taking them in turn
    (1: one sentence per trajectory, the thesis; test and new-word trajectories keep one)."""
    expert: str = "smooth"
    """Who demonstrates: a name of `lcil.world.experts.EXPERTS`."""
    everyday_sentences: int = 0
    """Everyday sentences paired with each training trajectory of a behaviour that has them
    (`scenarios/everyday_training.toml`, taken in turn in an order drawn from `seed`), beside its
    grammar sentences (0: none)."""

    def __post_init__(self) -> None:
        check_experiment(self.experiment)
        if self.trajectories < 2:
            raise DataConfigError(f"trajectories must be >= 2, got {self.trajectories}")
        if not 0 < self.train_fraction < 1:
            raise DataConfigError(f"train_fraction must be in (0, 1), got {self.train_fraction}")
        n_train = self.n_train
        if n_train < 1 or n_train >= self.trajectories:
            raise DataConfigError(
                f"trajectories={self.trajectories} with train_fraction={self.train_fraction} leaves "
                f"{n_train} train and {self.trajectories - n_train} test trajectories; both must be >= 1"
            )
        if self.step_stride < 1:
            raise DataConfigError(f"step_stride must be >= 1, got {self.step_stride}")
        if self.sentences_per_trajectory < 1:
            raise DataConfigError(f"sentences_per_trajectory must be >= 1, got {self.sentences_per_trajectory}")
        if self.everyday_sentences < 0:
            raise DataConfigError(f"everyday_sentences must be >= 0, got {self.everyday_sentences}")
        try:
            check_noise(self.dart_noise)
            expert_type(self.expert)
        except (DartNoiseError, UnknownExpertError) as e:
            raise DataConfigError(str(e)) from None
        if self.experiment == STEP_EXPERIMENT:
            # What the route expert's step drives do not have (yet): several sentences per
            # piece, another expert, a corpus that leaves sentences out.
            for name, only in (
                ("sentences_per_trajectory", 1),
                ("expert", "smooth"),
                ("word_vector_corpus", "all"),
                ("everyday_sentences", 0),
            ):
                if getattr(self, name) != only:
                    raise DataConfigError(
                        f"{name}={getattr(self, name)!r}: the {STEP_EXPERIMENT} experiment's data takes only {only!r}"
                    )
        if self.word_vector_corpus not in WORD_VECTOR_CORPORA:
            raise DataConfigError(
                f"unknown word_vector_corpus {self.word_vector_corpus!r}; valid: {', '.join(WORD_VECTOR_CORPORA)}"
            )

    @property
    def n_train(self) -> int:
        return int(round(self.trajectories * self.train_fraction))

    @property
    def collection(self) -> str:
        """Language collection of the experiment ("multi" or "composite")."""
        return LANGUAGE_COLLECTION[EXPERIMENTS[self.experiment][0]]


@dataclass
class Dataset:
    """D, T, N (and, for composite-ambiguous, the composite T and N) of one experiment."""

    experiment: str
    collection: str
    """Language collection ("multi" or "composite")."""
    behaviors: list[str]
    """Behaviour ids: the training ones first, then the test-only ones."""
    n_train_behaviors: int
    sentences: list[str]
    """Every distinct sentence of any split."""
    tokens: list[list[str]]
    """`sentences`, tokenized."""
    sentence_behavior: list[int]
    """Behaviour index of each sentence."""
    splits: dict[str, SampleSet]
    """"train" (D), "test" (T), "new_word" (N), and for composite-ambiguous "confusion_test",
    "confusion_new_word"."""
    state_shift: tuple[float, ...]
    state_scale: tuple[float, ...]
    config: dict[str, Any] = field(default_factory=dict)
    """The `DataConfig` it was built from."""

    @property
    def train_behaviors(self) -> list[str]:
        return self.behaviors[: self.n_train_behaviors]

    @property
    def eval_splits(self) -> list[str]:
        return [k for k in self.splits if k != "train"]

    def sentence_training_behaviors(self) -> torch.Tensor:
        """(n_sentences,) int64: each sentence's training-behaviour index, −1 for a test-only behaviour's."""
        b = torch.tensor(self.sentence_behavior, dtype=torch.int64)
        return torch.where(b < self.n_train_behaviors, b, torch.full_like(b, -1))

    def save(self, path: str | Path) -> None:
        """Write atomically (temp file in the same folder, then rename)."""
        blob = {
            "format": DATASET_FORMAT,
            **{
                k: getattr(self, k)
                for k in (
                    "experiment",
                    "collection",
                    "behaviors",
                    "n_train_behaviors",
                    "sentences",
                    "tokens",
                    "sentence_behavior",
                    "config",
                )
            },
            "state_shift": list(self.state_shift),
            "state_scale": list(self.state_scale),
            "splits": {k: asdict(v) for k, v in self.splits.items()},
        }
        atomic_torch_save(blob, path)

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        try:
            blob = torch.load(path, weights_only=True, map_location="cpu")
            if blob.get("format") != DATASET_FORMAT:
                raise DatasetFileError(f"{path}: dataset format {blob.get('format')!r}, expected {DATASET_FORMAT}")
            splits = {k: SampleSet(**v) for k, v in blob.pop("splits").items()}
            blob.pop("format")
            blob["state_shift"] = tuple(blob["state_shift"])
            blob["state_scale"] = tuple(blob["state_scale"])
            return cls(splits=splits, **blob)
        except DatasetFileError:
            raise
        except Exception as e:  # truncated, garbage, wrong keys
            raise DatasetFileError(f"{path}: not a readable lcil dataset ({type(e).__name__}: {e})") from e


def state_normalization(bounds: tuple[float, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(shift, scale) with `(state − shift) / scale` in about [−1, 1] per component.

    `bounds` = (xmin, ymin, xmax, ymax) of the map in pixels.
    """
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    shift = ((xmin + xmax) / 2, (ymin + ymax) / 2, 0.0, MAX_SPEED / 2)
    scale = ((xmax - xmin) / 2, (ymax - ymin) / 2, math.pi, MAX_SPEED / 2)
    return shift, scale


EVERYDAY_SENTENCES = "everyday_training.toml"
"""The shipped everyday training sentences (`DataConfig.everyday_sentences`)."""


def load_everyday_sentences(path: str | Path | None = None) -> dict[str, list[str]]:
    """{behaviour id: its everyday training sentences}; `DataConfigError` where one sentence is
    given to two behaviours, or one uses a held-out word (the new-word test would read it)."""
    found = load_behavior_sentences(shipped_path(EVERYDAY_SENTENCES) if path is None else Path(path), "sentences")
    owner: dict[tuple[str, ...], str] = {}
    for b, sentences in found.items():
        held_out = set(lang.held_out_words(get_behavior(b).collection))
        for s in sentences:
            tokens = tuple(lang.tokenize(s))
            if owner.setdefault(tokens, b) != b:
                raise DataConfigError(f"everyday sentence {s!r} is given to {owner[tokens]} and to {b}")
            if held := sorted(held_out & set(tokens)):
                raise DataConfigError(f"everyday sentence {s!r} of {b} uses a held-out word: {held}")
    return found


def _everyday_order(n: int, seed: int, behavior: str) -> list[int]:
    """A permutation of a behaviour's `n` everyday sentences, drawn from the data seed."""
    return [int(i) for i in np.random.default_rng([seed, zlib.crc32(behavior.encode())]).permutation(n)]


def _pool(lang: Any, behavior: str, split: str, n: int, seed: int) -> list[str]:
    try:
        pool = list(lang.sentences(behavior, split, seed=seed, n=n))
    except lang.NotEnoughSentencesError as e:  # the grammar's own message, said as the data's size problem
        raise DataConfigError(
            f"{behavior}: the data need {n} distinct {split} sentences, more than the grammar has ({e})"
        ) from None
    if len(pool) < n or len(set(pool)) < n:
        raise DataConfigError(
            f"{behavior}: {n} trajectories need {n} distinct {split} sentences, the grammar gave {len(set(pool))}"
        )
    return pool[:n]


#: px around each decision point of a test-only behaviour kept as its test data (test_area
#: "decisions"): the junction box (100 px) and about 300 px of approach and exit.
DECISION_RADIUS = 400.0


def _test_area(area: str, behavior: str, xy: np.ndarray, roadmap: RoadMap) -> np.ndarray:
    """(n,) bool: the states of a test-only behaviour's trajectory kept as test data."""
    if area == "ambiguous_area":
        return np.asarray(roadmap.in_ambiguous_area(xy), dtype=bool)
    centres = np.array([roadmap.junctions[d.at].at for d in get_behavior(behavior).decisions])
    return np.abs(xy[:, None, :] - centres[None]).max(axis=2).min(axis=1) <= DECISION_RADIUS


def experiment_behaviors(experiment: str) -> tuple[list[str], list[str]]:
    """(behaviour ids trained on, test-only behaviour ids) of an experiment, in the world's file order."""
    train_coll, test_coll = EXPERIMENTS[experiment]
    return (
        [b.id for b in collection_behaviors(train_coll)],
        [b.id for b in collection_behaviors(test_coll)] if test_coll else [],
    )


def _demonstrations(config: DataConfig, behavior: str, demos: Demos | None) -> list[Demonstration]:
    """The behaviour's `trajectories` demonstrations: brought in (`demos`), else generated by the expert."""
    if demos is not None:
        return demos.take(behavior, config.trajectories)
    return [
        Demonstration(t, None)
        for t in demonstrate(behavior, config.trajectories, seed=config.seed, expert=expert_type(config.expert))
    ]


def build_dataset(config: DataConfig, demos: Demos | None = None) -> Dataset:
    """Demonstrations + sentence splits → D, T, N (see the module docstring).

    `demos` (`lcil.train.demos.load_demos`): train on these demonstrations instead of the
    expert's, the first `trajectories` of each behaviour; an episode recorded with an
    instruction keeps it as its sentence in D and T (N still pairs its states with the
    grammar's new-word sentences), one without is paired with the grammar's pools as usual.
    """
    if config.experiment == STEP_EXPERIMENT:
        raise DataConfigError(f"the {STEP_EXPERIMENT} experiment's data is built by lcil.train.step_data")
    train_ids, test_ids = experiment_behaviors(config.experiment)
    behaviors = train_ids + test_ids
    roadmap = load_map()
    n_tr, n_te = config.n_train, config.trajectories - config.n_train
    build = SplitBuilder(config.step_stride)
    # Composite-ambiguous: the composite T/N are evaluated too, under confusion_* names.
    prefix = "confusion_" if test_ids else ""
    if demos is not None:  # every behaviour there, before any sentence is drawn
        demos.check_covers(behaviors, config.trajectories)
    # Sentences first: a size the grammar cannot serve fails before any demonstration runs.
    k = config.sentences_per_trajectory
    pools = {
        b: {s: _pool(lang, b, s, n, config.seed) for s, n in (("train", n_tr * k), ("test", n_te), ("new_word", n_te))}
        for b in train_ids
    }
    everyday = load_everyday_sentences() if config.everyday_sentences else {}
    for b in test_ids:
        n = config.trajectories
        seen = _pool(lang, b, "train", n_tr, config.seed) + _pool(lang, b, "test", n_te, config.seed)
        if len(set(seen)) < n:
            raise DataConfigError(f"{b}: its train and test sentence pools overlap; use at most 100 trajectories")
        pools[b] = {"test": seen, "new_word": _pool(lang, b, "new_word", n, config.seed)}
    for i, b in enumerate(train_ids):
        trajs = _demonstrations(config, b, demos)
        # DART: the same starts driven with noise, clean labels; the test trajectories stay clean.
        # (all `trajectories` starts are drawn: the start stream's first n_tr draws are not the same starts)
        train_trajs = (
            [
                Demonstration(t, None)
                for t in demonstrate_dart(
                    b, config.trajectories, seed=config.seed, noise=config.dart_noise, expert=expert_type(config.expert)
                )
            ]
            if config.dart_noise and demos is None
            else trajs
        )
        # Each data seed takes the everyday sentences in its own order: seeds then see different ones.
        own = [everyday[b][m] for m in _everyday_order(len(everyday.get(b, [])), config.seed, b)]
        e = config.everyday_sentences if own else 0
        for j, d in enumerate(train_trajs[:n_tr]):
            paired = pools[b]["train"][j * k : (j + 1) * k] + [own[(j * e + m) % len(own)] for m in range(e)]
            build.add("train", d.trajectory.states, d.trajectory.actions, d.instruction or paired, i)
        for j, d in enumerate(trajs[n_tr:]):
            tr = d.trajectory
            build.add(prefix + "test", tr.states, tr.actions, d.instruction or pools[b]["test"][j], i)
            build.add(prefix + "new_word", tr.states, tr.actions, pools[b]["new_word"][j], i)
    for i, b in enumerate(test_ids, start=len(train_ids)):
        told = get_behavior(b).instructed_as
        i = train_ids.index(told) if told in train_ids else i  # CIL's code: the behaviour it is told as
        for j, d in enumerate(_demonstrations(config, b, demos)):
            tr = d.trajectory
            keep = _test_area(get_experiment(config.experiment).test_area, b, tr.states[:, :2], roadmap)
            build.add("test", tr.states, tr.actions, d.instruction or pools[b]["test"][j], i, keep)
            build.add("new_word", tr.states, tr.actions, pools[b]["new_word"][j], i, keep)
    if demos is not None:
        build.check_one_behavior_per_sentence(behaviors, demos.source)
    splits = build.splits()
    order = ["train", "test", "new_word", "confusion_test", "confusion_new_word"]
    splits = {k: splits[k] for k in order if k in splits}
    for name, s in splits.items():
        if len(s) == 0:
            raise DataConfigError(f"{config.experiment}: split {name!r} is empty (ambiguous area not visited?)")
    shift, scale = state_normalization(roadmap.bounds)
    return Dataset(
        experiment=config.experiment,
        collection=config.collection,
        behaviors=behaviors,
        n_train_behaviors=len(train_ids),
        sentences=build.sentences,
        tokens=[lang.tokenize(s) for s in build.sentences],
        sentence_behavior=build.sentence_behavior,
        splits=splits,
        state_shift=shift,
        state_scale=scale,
        config={**asdict(config), **({"demos": demos.source, "demos_sha256": demos.sha256} if demos else {})},
    )


def load_or_build_dataset(
    config: DataConfig,
    cache_dir: str | Path | None = None,
    demos: Demos | None = None,
    build: Callable[[DataConfig, Demos | None], Dataset] = build_dataset,
) -> Dataset:
    """`build(config, demos)` (`build_dataset`; the trainer's builds the turn-by-turn data of
    the steps experiment too), cached in `cache_dir` (if given) under a hash of the config (and
    of the demonstrations' content, `demos.sha256`, when brought in).

    The key covers the `DataConfig` only: clear the cache after editing the map, the
    behaviours, the expert, the grammar or the everyday sentences.
    """
    if cache_dir is None:
        return build(config, demos)
    fields = asdict(config)
    later = (("dart_noise", 0.0), ("sentences_per_trajectory", 1), ("expert", "smooth"), ("everyday_sentences", 0))
    for name, default in later:
        if fields[name] == default:  # settings added later: at their defaults the key (and cached files) stay as before
            del fields[name]
    key = [DATASET_FORMAT, fields] + ([demos.sha256] if demos is not None else [])
    blob = json.dumps(key, sort_keys=True).encode()
    path = Path(cache_dir) / f"dataset-{config.experiment}-{hashlib.sha256(blob).hexdigest()[:12]}.pt"
    if path.exists():
        return Dataset.load(path)
    dataset = build(config, demos)
    path.parent.mkdir(parents=True, exist_ok=True)
    dataset.save(path)
    return dataset


def train_word_vectors(config: DataConfig, cache_dir: str | Path | None = None) -> WordVectors:
    """word2vec of the experiment's language collection (`lcil.lang.WordVectors`), cached on disk if asked."""
    language = step_config() if config.experiment == STEP_EXPERIMENT else None  # the step grammar's word lists
    return WordVectors.train(
        config.collection,
        corpus=config.word_vector_corpus,
        seed=config.word_vector_seed,
        cache_dir=cache_dir,
        language=language,
    )


def sentence_table(
    tokens: list[list[str]],
    words: list[str],
    vectors: np.ndarray,
    encode: Callable[[list[str]], np.ndarray] | None = None,
) -> SentenceTable:
    """Pad the sentences' word vectors once: `(n, L_max, dim)`, lengths, token ids.

    `words`/`vectors`: the vocabulary and its `(V, dim)` vectors. `encode(tokens) -> (L, dim)`
    turns one sentence into vectors (default: look the words up, KeyError for a missing
    one); pass `WordVectors.encode` to get its out-of-vocabulary handling. A token with no
    vocabulary index (an `<unk>` vector) gets the index of `<unk>` if the vocabulary has it,
    else 0 (only the "ce" sentence loss reads token ids).
    """
    index = {w: i for i, w in enumerate(words)}
    vectors = np.asarray(vectors, dtype=np.float32)
    if encode is None:
        encode = lambda toks: vectors[[index[w] for w in toks]]  # noqa: E731
    n = len(tokens)
    lengths = [len(t) for t in tokens]
    if n and min(lengths) == 0:
        raise ValueError(f"sentence {lengths.index(0)} has no words")
    L = max(lengths, default=1)
    dim = vectors.shape[1]
    padded = np.zeros((n, L, dim), np.float32)
    ids = np.zeros((n, L), np.int64)
    fallback = index.get("<unk>", 0)
    for i, toks in enumerate(tokens):
        padded[i, : len(toks)] = np.asarray(encode(toks), dtype=np.float32)
        ids[i, : len(toks)] = [index.get(w, fallback) for w in toks]
    return SentenceTable(
        vectors=torch.from_numpy(padded),
        lengths=torch.tensor(lengths, dtype=torch.int64),
        tokens=torch.from_numpy(ids),
        embedding=torch.from_numpy(vectors.copy()),
        words=list(words),
        decodable=torch.tensor([w not in NEVER_DECODED for w in words]),
    )


def synthetic_dataset(
    experiment: str = "multi-confusion",
    n_behaviors: int = 3,
    samples_per_trajectory: int = 20,
    trajectories: int = 10,
    train_fraction: float = 0.8,
    sentence_length: tuple[int, int] = (4, 9),
    vocab: int = 12,
    word_dim: int = 8,
    seed: int = 0,
) -> tuple[Dataset, list[str], np.ndarray]:
    """A small random dataset of the real layout (tests, benchmarks): (dataset, words, vectors).

    Each behaviour's actions are a fixed smooth function of the state, different per
    behaviour, so conditioning matters; each trajectory gets its own random sentence over a
    per-behaviour word pool, so sentences identify behaviours.
    """
    rng = np.random.default_rng(seed)
    words = [f"w{i}" for i in range(vocab)]
    vectors = rng.normal(size=(vocab, word_dim)).astype(np.float32)
    W = rng.normal(size=(n_behaviors, 4, 2))
    bounds = (0.0, 0.0, 1000.0, 1000.0)
    shift, scale = state_normalization(bounds)
    build = SplitBuilder(1)
    n_tr = int(round(trajectories * train_fraction))
    for b in range(n_behaviors):
        pool = [w for i, w in enumerate(words) if i % n_behaviors == b] or words
        for j in range(trajectories):
            s = rng.uniform(0, 1, size=(samples_per_trajectory, 4)) * [1000, 1000, 2 * np.pi, 20] - [0, 0, np.pi, 0]
            z = (s - shift) / scale
            a = np.tanh(z @ W[b]).astype(np.float32)
            k = int(rng.integers(sentence_length[0], sentence_length[1] + 1))
            # Random words of the behaviour's pool, then j written in base len(pool) with
            # pool words, so that (almost always) each trajectory has its own sentence.
            tail = [pool[int(d, 36) % len(pool)] for d in np.base_repr(j, len(pool))]
            sent = " ".join(list(rng.choice(pool, size=k)) + tail)
            if j < n_tr:
                build.add("train", s.astype(np.float32), a, sent, b)
            else:
                build.add("test", s.astype(np.float32), a, sent, b)
                build.add("new_word", s.astype(np.float32), a, sent + " " + pool[0], b)
    sentences = build.sentences
    ds = Dataset(
        experiment=experiment,
        collection="synthetic",
        behaviors=[f"synthetic/b{b}" for b in range(n_behaviors)],
        n_train_behaviors=n_behaviors,
        sentences=sentences,
        tokens=[s.split() for s in sentences],
        sentence_behavior=build.sentence_behavior,
        splits=build.splits(),
        state_shift=shift,
        state_scale=scale,
        config={"synthetic": True, "seed": seed},
    )
    return ds, words, vectors
