"""# Reading the finished runs: Table 8.1's numbers, the curves, BLEU and sentence embeddings

`read_offline` gives the curves and final values of every column of Table 8.1 and the
BLEU curves of Fig. 12, from each run's logged metrics; `read_embeddings` embeds the test
sentences with every seed of the language runs (t-SNE of Figs. 13–14, and the distances
of the ambiguous-embedding finding).
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lcil.experiments.grid import RunSpec
from lcil.experiments.runner import RunRecord
from lcil.lang import sentences, tokenize
from lcil.metrics.tsne import centroid_distances, tsne_2d
from lcil.policy import Policy
from lcil.registry import ALGORITHMS, COLUMNS, Column, get_algorithm
from lcil.train import read_metrics
from lcil.train.data import Dataset
from lcil.train.rundir import RunDir


def metric_curves(run_dir: Path, metric: str, epochs: int | None = None) -> np.ndarray:
    """(seeds, epochs) array of one metric of a run's logged metrics (seeds ascending).

    A missing metric raises `KeyError` naming the run and the metrics it has.
    """
    rows = read_metrics(run_dir)
    if rows and metric not in rows[0]:
        raise KeyError(f"{run_dir.name}: no metric {metric!r}; it logs {sorted(rows[0])}")
    seeds = sorted({r["seed"] for r in rows})
    last = max((r["epoch"] for r in rows), default=0)
    n = last if epochs is None else min(epochs, last)
    out = np.full((len(seeds), n), np.nan)
    col = {s: i for i, s in enumerate(seeds)}
    for r in rows:
        if r["epoch"] <= n and r.get(metric) is not None:
            out[col[r["seed"]], r["epoch"] - 1] = r[metric]
    return out


def column_metric(spec: RunSpec, column: Column) -> str:
    """The logged metric holding `column`'s test MSE in a run of `spec`."""
    if spec.train_experiment == "composite-ambiguous" and column.experiment == "composite-confusion":
        return f"confusion_{column.split}_mse"
    return f"{column.split}_mse"


def read_epoch(spec: RunSpec, experiment: str) -> int | None:
    """Epoch at which `spec`'s run is read for `experiment` (None: it does not serve it)."""
    for point in spec.serves:
        if point.experiment == experiment:
            return point.epoch
    return None


@dataclass
class OfflineResults:
    """The numbers of Table 8.1 and Figures 7–12, read from the run folders."""

    curves: dict[str, dict[str, np.ndarray]]
    """Column label → algo → (seeds, epochs) test MSE, up to the column's read epoch."""
    finals: dict[str, dict[str, np.ndarray]]
    """Column label → algo → (seeds,) test MSE at the read epoch (Table 8.1's numbers; the
    learners beyond the thesis too, `thesis_finals` without them)."""
    bleu: dict[str, dict[str, np.ndarray]]
    """L-CIL / L-CIL f of composite-ambiguous → sentence set → (seeds, epochs) BLEU."""

    @property
    def thesis_finals(self) -> dict[str, dict[str, np.ndarray]]:
        """`finals` of the thesis's learners only (what chapter 8's findings are about)."""
        return {c: {a: v for a, v in by.items() if ALGORITHMS[a].thesis} for c, by in self.finals.items()}


BLEU_SETS: Mapping[str, str] = {
    "train": "composite train sentences",
    "confusion_test": "composite test sentences",
    "test": "ambiguous",
}
"""Logged BLEU prefix → legend of Fig. 12 (the ambiguous set keyed "ambiguous")."""


def read_offline(records: Sequence[RunRecord]) -> OfflineResults:
    """Curves, final values and BLEU of every column from finished runs."""
    curves: dict[str, dict[str, np.ndarray]] = {}
    finals: dict[str, dict[str, np.ndarray]] = {}
    for column in COLUMNS:
        for rec in records:
            epoch = read_epoch(rec.spec, column.experiment)
            if epoch is None:
                continue
            c = metric_curves(rec.dir, column_metric(rec.spec, column), epoch)
            curves.setdefault(column.label, {})[rec.spec.algo] = c
            if column.fills(rec.spec.algo):
                finals.setdefault(column.label, {})[rec.spec.algo] = c[:, -1]
    bleu: dict[str, dict[str, np.ndarray]] = {}
    for rec in records:
        if get_algorithm(rec.spec.algo).decodes and rec.spec.train_experiment == "composite-ambiguous":
            sets = {}
            for prefix, label in BLEU_SETS.items():
                with contextlib.suppress(KeyError):
                    sets["ambiguous" if prefix == "test" else label] = metric_curves(rec.dir, f"{prefix}_bleu")
            bleu[rec.spec.algo] = sets
    return OfflineResults(curves, finals, bleu)


# --- sentence embeddings (Figs. 13–14) ---------------------------------------------


@dataclass
class EmbeddingResults:
    """Test-sentence embeddings of the composite-ambiguous runs."""

    points: dict[str, np.ndarray]
    """algo → (N, 2) t-SNE of seed 0's embeddings."""
    labels: dict[str, list[str]]
    """algo → behaviour id of each sentence."""
    distances: dict[str, dict[str, np.ndarray]]
    """algo → training behaviour id → (seeds,) mean distance of the ambiguous sentences to
    that behaviour's centroid (32-d embedding space)."""


def _test_sentences(dataset: Dataset, seed: int) -> tuple[list[str], list[str]]:
    """Every test sentence (the grammar's 20 per behaviour, however few trajectories the
    preset pairs them with) of the dataset's behaviours, and the behaviour of each."""
    sents, labels = [], []
    for b in dataset.behaviors:
        for sentence in sentences(b, "test", seed=seed):
            sents.append(sentence)
            labels.append(b)
    return sents, labels


BAG_OF_WORDS = "w2v mean"
"""Reference 'encoder' of the embedding finding: a sentence as the mean of its word vectors."""


@dataclass
class RunEmbedding:
    """One run's part of `EmbeddingResults` (`embed_run`: one job of a worker pool)."""

    algo: str
    points: np.ndarray
    """(N, 2) t-SNE of seed 0's embeddings"""
    labels: list[str]
    distances: dict[str, np.ndarray]
    """training behaviour id → (seeds,) mean distance of the ambiguous sentences to its centroid"""
    bag_of_words: dict[str, float] | None
    """the same distances for the mean of the sentences' word vectors (None: no vocabulary)"""


def embedding_runs(records: Sequence[RunRecord]) -> list[RunRecord]:
    """The runs whose embeddings are read: the language-conditioned composite-ambiguous ones."""
    out = []
    for rec in records:
        algo = ALGORITHMS.get(rec.spec.algo)
        if algo is not None and algo.uses_language and rec.spec.train_experiment == "composite-ambiguous":
            out.append(rec)
    return out


def embed_run(rec: RunRecord, ambiguous: str = "ambiguous/second_left") -> RunEmbedding:
    """Embed the composite and the ambiguous test sentences with every seed of one run; t-SNE seed 0's."""
    dataset = RunDir(rec.dir).load_dataset()  # verified against the run's manifest
    policy = Policy.load_all(rec.dir)
    # each seed its own test sentences (independent seeds); as many per behaviour, in one order
    pools = [_test_sentences(dataset, d) for d in policy.data_seeds]
    sents, labels = pools[0]
    # one list for all seeds, or each seed its own (`Policy.load_all` embeds per seed)
    told: Any = sents if len(set(policy.data_seeds)) == 1 else [s for s, _ in pools]
    emb = np.asarray(policy.embed(told))  # (S, N, 32)
    per_seed = [centroid_distances(e, labels, ambiguous) for e in emb]
    bow = _mean_word_vectors(sents, rec.dir)
    return RunEmbedding(
        rec.spec.algo,
        tsne_2d(emb[0], seed=0),
        labels,
        {b: np.array([d[b] for d in per_seed]) for b in per_seed[0]},
        None if bow is None else centroid_distances(bow, labels, ambiguous),
    )


def gather_embeddings(parts: Sequence[RunEmbedding]) -> EmbeddingResults:
    """`EmbeddingResults` of runs' parts (in the records' order); the bag-of-words reference,
    the first run's that has a vocabulary, goes last."""
    res = EmbeddingResults({}, {}, {})
    for part in parts:
        res.points[part.algo] = part.points
        res.labels[part.algo] = part.labels
        res.distances[part.algo] = part.distances
    bow = next((p.bag_of_words for p in parts if p.bag_of_words is not None), None)
    if bow is not None:
        res.distances[BAG_OF_WORDS] = {b: np.array([v]) for b, v in bow.items()}
    return res


def read_embeddings(records: Sequence[RunRecord], ambiguous: str = "ambiguous/second_left") -> EmbeddingResults:
    """Embed the composite test sentences and the ambiguous test sentences with every seed of
    each language-conditioned composite-ambiguous run; t-SNE seed 0's (here, one run after
    another; `lcil reproduce` runs `embed_run` in its worker pool)."""
    return gather_embeddings([embed_run(rec, ambiguous) for rec in embedding_runs(records)])


def _mean_word_vectors(sentences: Sequence[str], run_dir: Path) -> np.ndarray | None:
    vocab = RunDir(run_dir).load_vocab()  # verified against the run's manifest
    if vocab is None:
        return None
    index = {w: i for i, w in enumerate(vocab[0])}
    vectors = vocab[1]
    rows = []
    for s in sentences:
        ids = [index[w] for w in tokenize(s) if w in index]
        rows.append(vectors[ids].mean(axis=0) if ids else np.zeros(vectors.shape[1]))
    return np.asarray(rows)
