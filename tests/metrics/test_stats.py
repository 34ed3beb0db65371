"""Statistics of chapter 8: §8.1's t-interval, Welch's test, Table 8.1's marking."""

import numpy as np
import pytest
from scipy import stats as st

from lcil.metrics.stats import NotEnoughSamplesError, mark_beside, mark_column, t_interval, welch_pvalue


@pytest.mark.parametrize("n", [2, 5, 10])
def test_t_interval_matches_scipy(n):
    rng = np.random.default_rng(n)
    x = rng.normal(0.05, 0.01, size=(n, 7))  # seeds × epochs
    iv = t_interval(x, axis=0)
    for j in range(x.shape[1]):
        lo, hi = st.t.interval(0.95, n - 1, loc=x[:, j].mean(), scale=st.sem(x[:, j]))
        assert iv.low[j] == pytest.approx(lo, rel=1e-12)
        assert iv.high[j] == pytest.approx(hi, rel=1e-12)
    assert iv.n == n
    np.testing.assert_allclose(iv.mean, x.mean(axis=0))


def test_t_interval_is_the_thesis_formula():
    # §8.1: mean ± t_{.975, n-1} sqrt(Var/n), sample variance, here n = 10 -> t ≈ 2.262.
    x = np.arange(10.0)
    iv = t_interval(x)
    expected = 2.2621571627 * np.sqrt(x.var(ddof=1) / 10)
    assert float(iv.half_width) == pytest.approx(expected, rel=1e-9)


def test_t_interval_axis_and_single_seed():
    x = np.ones((3, 4))
    assert t_interval(x, axis=1).mean.shape == (3,)
    one = t_interval(np.array([[0.1, 0.2]]), axis=0)
    assert one.n == 1 and np.all(np.isnan(one.low)) and np.allclose(one.mean, [0.1, 0.2])
    with pytest.raises(NotEnoughSamplesError):
        t_interval(np.zeros((0, 3)))


def test_welch_matches_scipy_and_handles_constants():
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, 5), rng.normal(0.5, 2, 10)
    assert welch_pvalue(a, b) == pytest.approx(st.ttest_ind(a, b, equal_var=False).pvalue)
    assert welch_pvalue([1, 1, 1], [1, 1]) == 1.0
    assert welch_pvalue([1, 1, 1], [2, 2]) == 0.0
    assert np.isnan(welch_pvalue([1.0], [1.0, 2.0]))


def test_marking_on_a_constructed_column():
    z = np.random.default_rng(1).normal(0, 1, 10)
    z = (z - z.mean()) / z.std(ddof=1)  # exactly mean 0, sd 1
    best = 0.020 + 0.001 * z
    same = 0.0202 + 0.001 * z[::-1]  # 0.2 sd above the best: indistinguishable
    worse = 0.060 + 0.002 * z[:5]  # clearly worse, fewer seeds (BC)
    col = mark_column({"elcil": best, "cil": same, "bc": worse})
    assert col["elcil"].best and not col["elcil"].significant and np.isnan(col["elcil"].p_vs_best)
    assert not col["cil"].best and not col["cil"].significant and col["cil"].p_vs_best > 0.05
    assert not col["bc"].best and col["bc"].significant and col["bc"].p_vs_best < 1e-4
    assert col["bc"].n == 5 and col["bc"].mean == pytest.approx(worse.mean())
    assert col["bc"].half_width == pytest.approx(float(t_interval(worse).half_width))


def test_marking_rejects_empty():
    with pytest.raises(NotEnoughSamplesError, match="bc"):
        mark_column({"bc": []})
    with pytest.raises(NotEnoughSamplesError):
        mark_column({})


def test_mark_beside_tests_against_the_columns_best_and_never_takes_the_bold():
    column = {"a": [1.0, 1.1, 0.9, 1.05], "b": [2.0, 2.1, 1.9, 2.05]}
    beside = mark_beside(column, {"x": [0.5, 0.55, 0.45, 0.52], "y": [1.0, 1.12, 0.92, 1.01]})
    assert not beside["x"].best and not beside["y"].best  # even below the column's lowest mean
    assert beside["x"].significant and not beside["y"].significant
    assert beside["x"].p_vs_best == welch_pvalue([0.5, 0.55, 0.45, 0.52], column["a"])
    assert beside["x"].mean == pytest.approx(0.505) and beside["x"].n == 4
    assert mark_column(column)["a"].best  # the column's own marking is not touched
    with pytest.raises(NotEnoughSamplesError):
        mark_beside(column, {"z": []})
