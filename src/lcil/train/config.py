"""`TrainConfig`: every setting of one training run, validated; `make_config`: one from a preset.

A preset (`lcil.presets.PRESETS`, the one table) gives the overrides of `TrainConfig`'s
defaults in `preset.train`. The defaults are Table 6.1's sizes and rates with this package's
choices where it departs from the thesis (the `tuned` preset); the `thesis` preset sets every
setting of the thesis's record (`lcil.thesis`). `preset.epochs` gives the epochs per experiment.
Every field has its docstring (the string literal under it): `lcil train` makes one
option of each scalar field from it, so a new setting is one field with one docstring
(`TrainConfig.option_help` completes those whose valid values are the registry's).
A learner's declared defaults (`lcil.registry.Learner.defaults`) come between `TrainConfig`'s
defaults and the preset's values.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from lcil.device import DEVICES
from lcil.models import HEADINGS, INIT_SCHEMES, SENTENCE_LOSSES, STATE_INPUTS
from lcil.presets import Preset, UnknownPresetError, get_preset
from lcil.registry import ALGORITHMS, UnknownAlgorithmError, UnknownExperimentError, get_algorithm
from lcil.sim.features import OBSERVATIONS
from lcil.train.data import DataConfig, check_experiment
from lcil.train.seeded import SEED_DATA, independent_data_seed

LR_SCHEDULES: tuple[str, ...] = ("constant", "cosine")
"""Values of `TrainConfig.lr_schedule`."""


def epoch_lr(config: TrainConfig, epoch: int) -> float:
    """The learning rate of 1-based `epoch` under the config's schedule (a function of the epoch
    alone, so a resumed run continues on the same curve)."""
    if config.lr_schedule == "cosine":
        return config.lr * 0.5 * (1.0 + math.cos(math.pi * (epoch - 1) / config.epochs))
    return config.lr


class ConfigError(ValueError):
    """A training setting with an invalid value (the message names the field and the valid values).

    `field`: the `TrainConfig` field (or "preset") at fault, when known; the CLI names its option.
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class TrainConfig:
    """One training run: one algorithm, one experiment, `seeds` seeds trained together."""

    algo: str = "lcil"
    """The learner: the id of a registered one (`lcil.registry.ALGORITHMS`, `lcil train --help` lists them)."""
    experiment: str = "multi-confusion"
    """"multi-confusion", "composite-confusion" or "composite-ambiguous"."""
    seeds: int = 10
    """Number of seeds trained together (thesis: 10, 5 for BC)."""
    first_seed: int = 0
    """The seeds are first_seed, first_seed + 1, ...; seed k is the same network in any run."""
    epochs: int = 100
    """Passes over the training set (thesis: 100, 200 for composite-ambiguous)."""
    lr: float = 3e-5
    """Adam learning rate (Table 6.1)."""
    lr_schedule: str = "constant"
    """"constant" (Table 6.1) or "cosine": epoch e of E trains at lr · (1 + cos(π (e − 1) / E)) / 2,
    so a short run takes large steps first and settles at the end."""
    batch_size: int = 128
    """Samples per batch per seed (Table 6.1)."""
    betas: tuple[float, float] = (0.9, 0.999)
    """Adam's β1, β2 (Table 6.1)."""
    teacher_forcing: float = 0.5
    """L-CIL: probability that a decoder step is fed the true previous word (Table 6.1)."""
    sentence_loss: str = "mse"
    """L-CIL: "mse" on word vectors (eq. 6.4, nearest-word decoding) or "ce" on tokens."""
    sentence_weight: float = 1.0
    """L-CIL (and its variants): weight of the sentence loss in the total loss (thesis: 1, the plain sum)."""
    world_model_weight: float = 1.0
    """lcil-wm: weight of the world-model loss (the scaled next-state error, §9.3.2) in the total loss."""
    behavior_weight: float = 0.0
    """Learners with a word encoder (EL-CIL, L-CIL, their frozen variants, FiLM-CIL, L-CIL-wm) and ST-CIL adapter
    (beyond the thesis): weight of an auxiliary cross-entropy naming each training sentence's behaviour from its
    code r (a linear head per seed, used in training only); 0: off. Other learners ignore it, as they ignore
    teacher_forcing."""
    init: str = "default"
    """"default" (PyTorch's), "thesis" (N(0.1, std 0.01) weights, zero biases) or "thesis-variance"
    (N(0.1, std 0.1): Table 6.1's N(0.1, 0.01) with 0.01 the variance)."""
    heading: str = "sincos"
    """How θ enters the networks: "sincos" (sin θ, cos θ: continuous where a car heading north
    crosses θ = ±π) or "angle" (θ / π, the thesis's raw state, which jumps there)."""
    state_input: str = "normalized"
    """"normalized" (x, y by the map's bounds onto [−1, 1], θ / π, (v − 10) / 10) or "raw" (the
    simulator's pixels, radians and pixels per step, §7.1)."""
    observation: str = "state"
    """What the networks read of the car: "state" (the pose ⟨x, y, θ, v⟩, the thesis) or "ego" (the pose,
    the 8 road-edge beams and the lane under the car: lateral offset, heading error, distance to the next
    junction; no route knowledge, `lcil.sim.features`) or "local" (ego with x, y and θ read as 0: the road
    around the car, not where on the map it is; beyond the thesis: what carries a manoeuvre to another junction)."""
    hidden: int = 128
    """Feed-forward width (Table 6.1)."""
    gru_hidden: int = 32
    """GRU hidden size = sentence embedding size (Table 6.1)."""
    freeze_after_epochs: int = 20
    """elcil-f: epochs after which the encoder is frozen (thesis: 20)."""
    freeze_patience: int = 3
    """lcil-f: consecutive rises of the monitored sentence loss that freeze the encoder (thesis: 3)."""
    trajectories: int = 100
    """Demonstrations per behaviour (thesis: 100)."""
    train_fraction: float = 0.8
    """Share of a training behaviour's trajectories used for training (thesis: 0.8)."""
    step_stride: int = 1
    """Keep every k-th step of each trajectory (thesis: 1)."""
    data_seed: int = 0
    """Seed of the demonstrations, the sentence splits and the word vectors (with
    seed_data "independent", each seed's own are drawn from it and the seed)."""
    seed_data: str = "shared"
    """"independent": each seed is an independent run, with its own demonstrations, sentence
    splits and pairing and word vectors (thesis §8.1); "shared": every seed trains on the data
    of data_seed and differs in initialisation and batch order only."""
    expert: str = "smooth"
    """Who demonstrates and labels DAgger's states: "smooth" (lcil's continuous controller, slowing near every
    junction so that the approach does not tell the behaviours apart) or "thesis" (a state-dependent choice among
    a fixed set of 15 actions, slowing only where it turns, §7.2.1; `lcil.world.experts`)."""
    dart_noise: float = 0.0
    """DART (Laskey et al. 2017): the expert drives the training demonstrations with Gaussian noise of
    this standard deviation on both actions (in [-1, 1] units) and is recorded with its clean actions
    at the states it visits; test demonstrations stay clean (0: no noise, the thesis)."""
    sentences_per_trajectory: int = 1
    """Training sentences paired with each training trajectory, its samples taking them in turn (beyond the
    thesis: a behaviour is taught with that many times more paraphrases at the same number of samples; 1: the
    thesis)."""
    word_vector_corpus: str = "all"
    """word2vec corpus: "all" sentences of the collection, "seen" (all but those with a held-out
    word), "train" (the train split only) or "trained" (all but the test-only behaviours')."""
    everyday_sentences: int = 0
    """Everyday sentences per training trajectory, beside its grammar sentences (0: none, the thesis):
    `scenarios/everyday_training.toml`'s, in each data seed's own order, written by an annotator who never saw the
    shipped paraphrases (beyond the thesis; only a learner that reads text through the pretrained
    encoder, since their words are not all the grammar's)."""
    device: str = "auto"
    """"cpu", "cuda" or "auto" (cuda when available)."""
    demos: str = ""
    """Train on these demonstrations instead of generating them: a Minari dataset id or folder (lcil export
    --format minari; each episode's instruction is its sentence) or a folder of lcil world; "" generates them."""
    demos_sha256: str | None = None
    """SHA-256 of the demonstrations' content (`lcil.train.demos`), recorded when the run starts: a run is
    never resumed on changed demonstrations."""
    probe_every: int = 0
    """Closed-loop probe every k epochs (and at the last): success and following of every seed on
    `probe_episodes` episodes per behaviour, logged as probe_success, probe_following (0: off)."""
    probe_episodes: int = 4
    """Probe episodes per behaviour and seed (test sentences; the starts of `closed_loop`'s seed 0)."""

    @classmethod
    def option_help(cls) -> dict[str, str]:
        """Option help texts read from the registry when the command line is made: `--algo`
        lists every registered learner, a plugin's too."""
        thesis = [a for a in ALGORITHMS.values() if a.thesis]
        beyond = [a for a in ALGORITHMS.values() if not a.thesis]
        ids = ", ".join(a.id for a in thesis) + " (the thesis's)"
        if beyond:
            ids += ", or " + ", ".join(a.id for a in beyond)
        return {"algo": f"The learner: {ids}."}

    def __post_init__(self) -> None:
        try:
            get_algorithm(self.algo)
        except UnknownAlgorithmError as e:
            raise ConfigError(f"algo: {e}", "algo") from None
        try:
            check_experiment(self.experiment)
        except UnknownExperimentError as e:
            raise ConfigError(f"experiment: {e}", "experiment") from None
        for name, valid in (
            ("lr_schedule", LR_SCHEDULES),
            ("sentence_loss", SENTENCE_LOSSES),
            ("init", INIT_SCHEMES),
            ("heading", HEADINGS),
            ("state_input", STATE_INPUTS),
            ("observation", tuple(OBSERVATIONS)),
            ("device", DEVICES),
            ("seed_data", SEED_DATA),
        ):
            if getattr(self, name) not in valid:
                raise ConfigError(f"{name}: unknown value {getattr(self, name)!r}; valid: {', '.join(valid)}", name)
        for name in ("seeds", "epochs", "batch_size", "hidden", "gru_hidden", "freeze_patience", "probe_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}", name)
        if self.probe_every < 0:
            raise ConfigError(f"probe_every must be >= 0 (0: no probe), got {self.probe_every}", "probe_every")
        if self.batch_size < 2:
            raise ConfigError(f"batch_size must be >= 2 (batch norm), got {self.batch_size}", "batch_size")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ConfigError(f"lr must be > 0 and finite, got {self.lr}", "lr")
        if not (len(self.betas) == 2 and all(math.isfinite(b) and 0 <= b < 1 for b in self.betas)):
            raise ConfigError(f"betas must be two numbers in [0, 1), got {self.betas}", "betas")
        if not 0 <= self.teacher_forcing <= 1:
            raise ConfigError(f"teacher_forcing must be in [0, 1], got {self.teacher_forcing}", "teacher_forcing")
        for name in ("sentence_weight", "world_model_weight", "behavior_weight"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ConfigError(f"{name} must be >= 0 and finite, got {getattr(self, name)}", name)
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))
        if self.demos_sha256 is not None and not (self.demos and re.fullmatch(r"[0-9a-f]{64}", self.demos_sha256)):
            raise ConfigError(
                f"demos_sha256 must be the 64 hex digits of the demos' hash, with demos given; got "
                f"{self.demos_sha256!r} for demos {self.demos!r}",
                "demos_sha256",
            )
        if self.everyday_sentences and not get_algorithm(self.algo).reads_text:
            raise ConfigError(
                f"everyday_sentences: {self.algo} reads words through the grammar's vocabulary, and the everyday "
                "sentences' words are not all in it; only a learner that reads text through the pretrained encoder "
                f"({', '.join(a.id for a in ALGORITHMS.values() if a.reads_text)}) trains on them",
                "everyday_sentences",
            )
        self.data_config()  # validates the data sizes

    def data_config(self, seed: int | None = None) -> DataConfig:
        """The data of the run (shared data), or of its seed `seed` (independent data: drawn
        from `lcil.train.seeded.independent_data_seed`, word vectors included)."""
        own = self.seed_data == "independent" and seed is not None
        data_seed = independent_data_seed(self.data_seed, seed) if own and seed is not None else self.data_seed
        try:
            return DataConfig(
                experiment=self.experiment,
                trajectories=self.trajectories,
                train_fraction=self.train_fraction,
                step_stride=self.step_stride,
                seed=data_seed,
                word_vector_corpus=self.word_vector_corpus,
                dart_noise=self.dart_noise,
                expert=self.expert,
                sentences_per_trajectory=self.sentences_per_trajectory,
                everyday_sentences=self.everyday_sentences,
                # The "train" corpus is the train split of the sentence splits, which data_seed
                # draws: word2vec must see the dataset's own train sentences, no test ones.
                word_vector_seed=data_seed if (own or self.word_vector_corpus == "train") else 0,
            )
        except ValueError as e:
            raise ConfigError(str(e), _field_named(str(e))) from None

    def seed_data_seed(self, seed: int) -> int:
        """The data seed seed `seed` trains on (`data_seed` itself under shared data)."""
        return self.data_config(seed).seed

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.seeds))

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrainConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"unknown config field(s) {unknown}; valid: {', '.join(sorted(known))}")
        return cls(**d)


#: `DataConfig`'s field names → the `TrainConfig` fields that set them.
_DATA_FIELDS = {"seed": "data_seed"}


def _field_named(message: str) -> str | None:
    """The `TrainConfig` field a `DataConfig` error message is about (its messages name it first)."""
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    for word in message.replace("=", " ").replace(":", " ").split():
        word = _DATA_FIELDS.get(word, word)
        if word in known:
            return word
    return None


def _learner_defaults(algo: str, known: set[str]) -> dict[str, Any]:
    """The declared defaults of learner `algo` (none for an unknown id: `TrainConfig` names it)."""
    learner = ALGORITHMS.get(algo)
    if learner is None:
        return {}
    unknown = sorted(set(learner.defaults) - known)
    if unknown:
        raise ConfigError(f"learner {algo!r} declares defaults of unknown setting(s) {unknown}", "algo")
    return dict(learner.defaults)


def make_config(preset: str | Preset = "thesis", **overrides: Any) -> TrainConfig:
    """A `TrainConfig` from a preset (a name of `lcil.presets`, or a `Preset`) plus overrides
    (None values are ignored).

    The preset gives its `train` overrides (with those of the config's experiment) and its
    epochs for that experiment, over the learner's declared defaults (`Learner.defaults`).
    """
    try:
        p = preset if isinstance(preset, Preset) else get_preset(preset)
    except UnknownPresetError as e:
        raise ConfigError(f"preset: {e}", "preset") from None
    overrides = {k: v for k, v in overrides.items() if v is not None}
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ConfigError(f"unknown setting(s) {unknown}; valid: {', '.join(sorted(known))}")
    experiment = overrides.get("experiment", TrainConfig.experiment)
    values = {**_learner_defaults(overrides.get("algo", TrainConfig.algo), known), **p.train_for(experiment)}
    if experiment in p.epochs:  # an unknown experiment is TrainConfig's to reject, by name
        values["epochs"] = p.epochs_for(experiment)
    values.update(overrides)
    return TrainConfig(**values)


__all__ = ["LR_SCHEDULES", "ConfigError", "TrainConfig", "epoch_lr", "make_config"]
