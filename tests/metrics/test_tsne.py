"""t-SNE of sentence embeddings and the centroid-distance measurement."""

import numpy as np
import pytest

from lcil.metrics.tsne import EmbeddingShapeError, centroid_distances, tsne_2d


def _clusters(seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(0, 0.1, (20, 32))
    b = rng.normal(0, 0.1, (20, 32)) + 3.0
    return np.concatenate([a, b]), ["a"] * 20 + ["b"] * 20


def test_tsne_deterministic_and_separates_clusters():
    x, labels = _clusters()
    y1, y2 = tsne_2d(x, seed=0), tsne_2d(x, seed=0)
    assert y1.shape == (40, 2)
    np.testing.assert_array_equal(y1, y2)
    # two well-separated clusters stay separated: every within-cluster distance is below
    # every between-cluster distance.
    d = np.linalg.norm(y1[:, None] - y1[None], axis=-1)
    lab = np.array(labels)
    same = lab[:, None] == lab[None]
    assert d[same].max() < d[~same].min()


def test_tsne_small_sets():
    assert tsne_2d(np.ones((1, 4))).shape == (1, 2)
    assert tsne_2d(np.eye(5)).shape == (5, 2)  # perplexity clamped below N


def test_tsne_bad_input():
    with pytest.raises(EmbeddingShapeError):
        tsne_2d(np.ones(4))
    with pytest.raises(EmbeddingShapeError, match="NaN"):
        tsne_2d(np.array([[0.0, np.nan], [1.0, 1.0], [2.0, 2.0]]))


def test_centroid_distances():
    x = np.array([[0.0, 0], [2, 0], [10, 0], [12, 0], [1, 1], [1, -1]])
    labels = ["u", "u", "r", "r", "amb", "amb"]
    d = centroid_distances(x, labels, "amb")
    # u centroid (1, 0): both amb points at distance 1; r centroid (11, 0): sqrt(101).
    assert d == pytest.approx({"u": 1.0, "r": np.sqrt(101.0)})
    with pytest.raises(KeyError, match="second_left"):
        centroid_distances(x, labels, "second_left")
    with pytest.raises(EmbeddingShapeError):
        centroid_distances(x, labels[:3], "amb")
