"""The thesis's algorithms and experiments: one record each, read by every table and the CLI.

Everything else (the trainer's validation, the model families, the freezer, the grid,
Table 8.1's rows and columns, figure colours, the order of report rows) reads these
records; adding an algorithm is one `Algorithm(...)` line here plus its model class.

| id | label | model family | conditioning | encoder frozen |
|---|---|---|---|---|
| `bc` | BC | bc | none | – |
| `cil` | CIL | cil | behaviour id | – |
| `elcil` | EL-CIL | elcil | sentence | – |
| `lcil` | L-CIL | lcil | sentence | – |
| `elcil-f` | EL-CIL f | elcil | sentence | after `freeze_after_epochs` epochs |
| `lcil-f` | L-CIL f | lcil | sentence | after `freeze_patience` rises of the test sentence loss |
| `st-cil` | ST-CIL | stcil | sentence (frozen pretrained encoder) | – (the encoder never trains) |
| `film-cil` | FiLM-CIL | film | sentence, by FiLM of the action network's hidden features | – |
| `lcil-wm` | L-CIL-wm | lcilwm | sentence (L-CIL plus a world-model auxiliary loss, §9.3.2) | – |

ST-CIL is not a learner of the thesis (`Algorithm.thesis` False): it is trainable
(`lcil train --algo st-cil`, optional extra `encoder`) but not in `ALGORITHM_IDS` (the
thesis's rows of Table 8.1) nor in `Experiment.algorithms`. A preset trains it beside the
thesis's learners on every experiment when it lists it in `Preset.beyond_thesis` (every
preset but `thesis`); the report shows it in rows of its own, marked as beyond the thesis,
with a cell in every column whose sentences it reads (`Column.fills`). FiLM-CIL (BabyAI's
conditioning) and L-CIL-wm (the world model the thesis only proposes) are beyond the thesis
too, trainable with `lcil train --algo` and shown in rows of their own wherever a preset's
`beyond_thesis` lists them.

Three experiments (Table 7.1; plus issue 15's `recombination` and `transfer`, `thesis` False: not a
column of Table 8.1 nor in the default grid), each tested with seen-word sentences (T) and with new-word
sentences (N, "Linguistic Generalisation"), give the six columns of Table 8.1.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

CONDITIONINGS = ("none", "behavior", "sentence")
FREEZE_RULES = (None, "epochs", "rises")


class UnknownAlgorithmError(KeyError):
    """An algorithm id that is not one of `ALGORITHMS`."""

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return str(self.args[0])


class UnknownExperimentError(KeyError):
    """An experiment id that is not one of `EXPERIMENTS`."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Algorithm:
    """One learner of the thesis, as the trainer, the report and the CLI know it."""

    id: str
    """As `lcil train --algo` spells it."""
    label: str
    """As the thesis prints it."""
    family: str
    """Model family (`lcil.models.MODELS`): "bc", "cil", "elcil", "lcil", "stcil", "film" or "lcilwm"."""
    conditioning: str
    """What the policy reads besides the state: "none", "behavior" (its id) or "sentence"."""
    freeze: str | None
    """Encoder freezing rule: None, "epochs" (after `freeze_after_epochs`) or "rises"
    (after `freeze_patience` consecutive rises of the monitored sentence loss)."""
    cost: float
    """Rough relative cost of one epoch per seed (measured on the quick preset); only used
    to start the longest runs first when several train at once."""
    color: str
    """Its colour in every figure."""
    thesis: bool = True
    """One of the thesis's learners (the rows of Table 8.1 and the grid)."""
    extra: str | None = None
    """The optional extra (`pip install 'lcil[...]'`) it needs, or None."""

    @property
    def uses_language(self) -> bool:
        """Its input is a sentence (only these have new-word columns and embeddings)."""
        return self.conditioning == "sentence"

    @property
    def decodes(self) -> bool:
        """It reconstructs the sentence (L-CIL's decoder: sentence loss and BLEU)."""
        return self.family in ("lcil", "lcilwm")

    @property
    def encodes_words(self) -> bool:
        """Its sentence code r is a GRU's over the word vectors (EL-CIL's family; not ST-CIL's
        pretrained encoder): what the auxiliary behaviour loss reads (`behavior_weight`)."""
        return self.family in ("elcil", "lcil", "film", "lcilwm")

    @property
    def models_world(self) -> bool:
        """It also predicts the next state (L-CIL-wm's world-model loss)."""
        return self.family == "lcilwm"


ALGORITHMS: Mapping[str, Algorithm] = {
    a.id: a
    for a in (
        Algorithm("bc", "BC", "bc", "none", None, 0.05, "#222222"),
        Algorithm("cil", "CIL", "cil", "behavior", None, 0.3, "#1f77b4"),
        Algorithm("elcil", "EL-CIL", "elcil", "sentence", None, 0.5, "#ff7f0e"),
        Algorithm("lcil", "L-CIL", "lcil", "sentence", None, 1.0, "#2ca02c"),
        Algorithm("elcil-f", "EL-CIL f", "elcil", "sentence", "epochs", 0.5, "#d62728"),
        Algorithm("lcil-f", "L-CIL f", "lcil", "sentence", "rises", 1.0, "#9467bd"),
        Algorithm("st-cil", "ST-CIL", "stcil", "sentence", None, 0.4, "#8c564b", thesis=False, extra="encoder"),
        Algorithm("film-cil", "FiLM-CIL", "film", "sentence", None, 0.6, "#e377c2", thesis=False),
        Algorithm("lcil-wm", "L-CIL-wm", "lcilwm", "sentence", None, 1.2, "#17becf", thesis=False),
    )
}
"""Every algorithm, the thesis's first in Table 8.1's row order."""

ALGORITHM_IDS: tuple[str, ...] = tuple(a.id for a in ALGORITHMS.values() if a.thesis)
"""The thesis's learners: the rows of Table 8.1, in its order."""

BEYOND_THESIS_IDS: tuple[str, ...] = tuple(a.id for a in ALGORITHMS.values() if not a.thesis)
"""The learners that are not the thesis's (a preset may train them beside it)."""


def get_algorithm(algo: str) -> Algorithm:
    """The record of `algo`; an unknown id lists the valid ones."""
    try:
        return ALGORITHMS[algo]
    except KeyError:
        raise UnknownAlgorithmError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}") from None


def labels() -> dict[str, str]:
    """{algorithm id: label}, for tables and legends."""
    return {a.id: a.label for a in ALGORITHMS.values()}


@dataclass(frozen=True)
class Experiment:
    """One experiment of Table 7.1 (a pair of columns of Table 8.1)."""

    id: str
    """As `lcil train --experiment` spells it."""
    label: str
    """Column label in Table 8.1 ("Multi", "Comp", "Amb")."""
    train_collection: str
    """Behaviour collection trained on ("multi" or "composite")."""
    test_collection: str | None
    """Collection of test-only behaviours (composite-ambiguous: "ambiguous"), or None."""
    thesis_epochs: int
    """Epochs at which the thesis reads the result (§8.1.4)."""
    algorithms: tuple[str, ...]
    """Algorithms the thesis ran on it."""
    thesis: bool = True
    """One of the thesis's experiments (Table 8.1's columns and the default grid)."""
    test_area: str = "ambiguous_area"
    """Where the test-only behaviour's trajectories are kept as test data: "ambiguous_area"
    (the map's, thesis §7.2.3) or "decisions" (near each of its decision points)."""
    studies: tuple[str, ...] = ()
    """What `lcil reproduce` measures and reports of it after training, in the report's order:
    names of modules of `lcil.experiments.studies` (or dotted paths of modules outside the
    package), each with a `STUDY`. A study decides itself whether a preset asks for it."""


THESIS_STUDIES: tuple[str, ...] = (
    "thesis_figures",
    "closed_loop",
    "dagger",
    "paraphrases",
    "ablation",
    "curves_beyond_thesis",
)
"""The studies of the thesis's experiments: Figs. 6–17, the closed loop with its DAgger rounds
and paraphrases, a preset's ablation, and the learning curves beyond the thesis."""

EXPERIMENTS: Mapping[str, Experiment] = {
    e.id: e
    for e in (
        Experiment(
            "multi-confusion", "Multi", "multi", None, 100, ("bc", "cil", "elcil", "lcil"), studies=THESIS_STUDIES
        ),
        Experiment("composite-confusion", "Comp", "composite", None, 100, ALGORITHM_IDS, studies=THESIS_STUDIES),
        Experiment("composite-ambiguous", "Amb", "composite", "ambiguous", 200, ALGORITHM_IDS, studies=THESIS_STUDIES),
        # Trained on three two-decision behaviours, tested on a fourth that
        # recombines their manoeuvres where the state cannot tell them apart (behaviors.toml).
        Experiment(
            "recombination",
            "Recomb",
            "recombination",
            "recombined",
            100,
            ALGORITHM_IDS + ("film-cil", "lcil-wm"),
            thesis=False,
            test_area="decisions",
            studies=("ambiguity", "recombination"),
        ),
        # A right turn trained at one junction, tested at another that the
        # training behaviours only go straight through (behaviors.toml).
        Experiment(
            "transfer",
            "Transfer",
            "transfer",
            "transferred",
            100,
            ALGORITHM_IDS + ("film-cil", "lcil-wm"),
            thesis=False,
            test_area="decisions",
            studies=("transfer",),
        ),
    )
}
"""Every experiment: the thesis's three first, in Table 8.1's column order."""

THESIS_EXPERIMENT_IDS: tuple[str, ...] = tuple(e.id for e in EXPERIMENTS.values() if e.thesis)
"""The thesis's experiments: Table 8.1's columns and the default grid."""

THESIS_EPOCHS: Mapping[str, int] = {e.id: e.thesis_epochs for e in EXPERIMENTS.values()}


def get_experiment(experiment: str) -> Experiment:
    """The record of `experiment`; an unknown id lists the valid ones."""
    try:
        return EXPERIMENTS[experiment]
    except KeyError:
        raise UnknownExperimentError(f"unknown experiment {experiment!r}; valid: {', '.join(EXPERIMENTS)}") from None


@dataclass(frozen=True)
class Column:
    """One column of Table 8.1: an experiment with one kind of test sentence."""

    experiment: str
    """Experiment id."""
    split: str
    """"test" (seen words, T) or "new_word" (Linguistic Generalisation, N)."""

    @property
    def label(self) -> str:
        """ "Multi", "Multi LG", ..."""
        base = EXPERIMENTS[self.experiment].label
        return base if self.split == "test" else f"{base} LG"

    def algorithms(self) -> tuple[str, ...]:
        """Rows the thesis fills in this column (new-word columns: language methods only)."""
        algos = EXPERIMENTS[self.experiment].algorithms
        if self.split == "new_word":
            return tuple(a for a in algos if ALGORITHMS[a].uses_language)
        return algos

    def fills(self, algo: str) -> bool:
        """Whether `algo` has a cell in this column: the thesis's learners where the thesis
        filled one; a learner beyond the thesis wherever it reads the column's sentences."""
        a = ALGORITHMS[algo]
        if a.thesis:
            return algo in self.algorithms()
        return self.split == "test" or a.uses_language


COLUMNS: tuple[Column, ...] = tuple(Column(e, s) for e in THESIS_EXPERIMENT_IDS for s in ("test", "new_word"))
"""The six columns of Table 8.1, in its order."""
