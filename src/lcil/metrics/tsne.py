"""# Sentence-embedding analysis (thesis §8.1.5, Figures 13–14)

The thesis projects the encoder's sentence embeddings r (GRU hidden 32) of the test
sentences to 2-D with t-SNE and looks at where the ambiguous behaviour's sentences land.
A picture is not a measurement, so next to the projection we measure, in the original
embedding space, how far the ambiguous sentences lie from each training behaviour's
centroid.

## API

- `tsne_2d(embeddings, seed=0)` → (N, 2): scikit-learn's exact t-SNE with PCA
  initialisation and a fixed `random_state`, so the same input gives the same picture.
- `centroid_distances(embeddings, labels, query)` → `{label: mean distance}` of the
  `query` points to every other label's centroid (Euclidean, embedding units).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

DEFAULT_PERPLEXITY = 30.0
"""scikit-learn's default; lowered automatically for small sets (it must be < N)."""


class EmbeddingShapeError(ValueError):
    """Embeddings that are not an (N, D) finite array matching their labels."""


def _as_points(embeddings: ArrayLike) -> np.ndarray:
    x = np.asarray(embeddings, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise EmbeddingShapeError(f"embeddings must be a non-empty (N, D) array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise EmbeddingShapeError("embeddings contain NaN or inf")
    return x


def tsne_2d(embeddings: ArrayLike, seed: int = 0, perplexity: float = DEFAULT_PERPLEXITY) -> np.ndarray:
    """2-D t-SNE of (N, D) embeddings; deterministic for a given `seed`.

    The exact method (not Barnes–Hut) is used: test sets have at most a few hundred
    sentences, where it is fast enough and has no approximation to vary.
    """
    from sklearn.manifold import TSNE  # lazily: scikit-learn is slow to import, needed for figures only

    x = _as_points(embeddings)
    n = x.shape[0]
    if n < 3:
        # t-SNE needs perplexity < N; with 1–2 points any layout is the layout.
        out = np.zeros((n, 2))
        if n == 2:
            out[1, 0] = 1.0
        return out
    perp = float(min(perplexity, max(1.0, (n - 1) / 3.0)))
    tsne = TSNE(
        n_components=2,
        perplexity=perp,
        init="pca",
        method="exact",
        random_state=seed,
        learning_rate="auto",
    )
    layout: np.ndarray = tsne.fit_transform(x)  # scikit-learn ships no type information
    return layout


def centroid_distances(embeddings: ArrayLike, labels: Sequence[str], query: str) -> dict[str, float]:
    """Mean Euclidean distance of the points labelled `query` to each other label's centroid."""
    x = _as_points(embeddings)
    lab = np.asarray(list(labels))
    if lab.shape[0] != x.shape[0]:
        raise EmbeddingShapeError(f"{x.shape[0]} embeddings but {lab.shape[0]} labels")
    q = lab == query
    if not q.any():
        raise KeyError(f"no embedding labelled {query!r}; labels present: {sorted(set(lab.tolist()))}")
    out: dict[str, float] = {}
    for name in dict.fromkeys(lab.tolist()):
        if name == query:
            continue
        centroid = x[lab == name].mean(axis=0)
        out[name] = float(np.linalg.norm(x[q] - centroid, axis=1).mean())
    return out
