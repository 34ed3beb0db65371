"""# Statistics across seeds

The thesis reports every curve and every number of chapter 8 as a mean over independent
runs (seeds) with a 95% confidence interval (§8.1):

    b_i = mean(X_i) ± t_{.975, n-1} · sqrt(Var(X_i) / n)

with `Var` the sample variance (ddof = 1) and `n` the number of seeds (the thesis wrote
10 and 9 degrees of freedom because it had 10 runs). `t_interval` is
`scipy.stats.t.interval(0.95, n - 1, loc=mean, scale=scipy.stats.sem(x))`.

Table 8.1 marks the lowest mean of each column in bold and puts an asterisk on every
method whose mean differs significantly from it; we decide "significantly" with Welch's
two-sided t-test (unequal variances, since BC has 5 seeds and the others 10) at p < 0.05.

## API

- `t_interval(samples, axis=0)` → `MeanInterval(mean, low, high, n)` (a named tuple), vectorised (e.g. over
  epochs: samples of shape (seeds, epochs)).
- `welch_pvalue(a, b)` → two-sided p-value.
- `mark_column({algo: samples})` → `{algo: Cell}` with `best` and `significant` flags.
- `mark_beside(column, others)` → cells of methods shown beside a column without joining its
  marking (each tested against the column's best; never bold).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as _st

ALPHA = 0.05
"""Significance level of Table 8.1's asterisks."""

CONFIDENCE = 0.95
"""Coverage of every interval (§8.1)."""


class NotEnoughSamplesError(ValueError):
    """A statistic was asked of an empty sample."""


class MeanInterval(NamedTuple):
    """A mean with its two-sided t-interval across seeds; unpacks as (mean, low, high, n)."""

    mean: np.ndarray
    """Sample mean (the input's shape without the seed axis)."""
    low: np.ndarray
    """Lower bound; NaN when there is a single seed (no variance to estimate)."""
    high: np.ndarray
    """Upper bound; NaN when there is a single seed."""
    n: int
    """Number of seeds the interval is computed from."""

    @property
    def half_width(self) -> np.ndarray:
        """t_{.975, n-1} · sqrt(Var / n)."""
        half: np.ndarray = (self.high - self.low) / 2.0
        return half


def t_interval(samples: ArrayLike, axis: int = 0, confidence: float = CONFIDENCE) -> MeanInterval:
    """Mean and t-interval of `samples` along `axis` (the seed axis), §8.1's formula."""
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 0:
        x = x[None]
    n = x.shape[axis]
    if n == 0:
        raise NotEnoughSamplesError("t_interval: no samples along the seed axis")
    mean = x.mean(axis=axis)
    if n == 1:
        nan = np.full_like(mean, np.nan)
        return MeanInterval(mean, nan, nan.copy(), 1)
    sem = np.asarray(_st.sem(x, axis=axis, ddof=1))
    # scipy's interval is NaN at scale 0; seeds that agree exactly have an interval of width 0
    spread = sem > 0
    low, high = _st.t.interval(confidence, n - 1, loc=mean, scale=np.where(spread, sem, 1.0))
    low, high = np.where(spread, low, mean), np.where(spread, high, mean)
    return MeanInterval(mean, low, high, n)


def welch_pvalue(a: ArrayLike, b: ArrayLike) -> float:
    """Two-sided p-value of Welch's t-test for equal means of `a` and `b`.

    Degenerate samples get the answer the data imply rather than scipy's NaN: two
    constant samples are significantly different exactly when their values differ; a
    sample of one value cannot be tested (NaN).
    """
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    if a.size < 2 or b.size < 2:
        return float("nan")
    va, vb = a.var(ddof=1), b.var(ddof=1)
    if va == 0.0 and vb == 0.0:
        return 1.0 if a.mean() == b.mean() else 0.0
    return float(_st.ttest_ind(a, b, equal_var=False).pvalue)


@dataclass(frozen=True)
class Cell:
    """One method's entry in one column of Table 8.1."""

    mean: float
    """Mean across seeds of the final-epoch test MSE."""
    half_width: float
    """Half-width of the 95% t-interval (NaN with a single seed)."""
    n: int
    """Number of seeds."""
    best: bool
    """Lowest mean of the column (shown in bold)."""
    p_vs_best: float
    """Welch p-value against the best method (NaN for the best itself)."""
    significant: bool
    """p_vs_best < ALPHA (shown with an asterisk)."""


def mark_column(samples: Mapping[str, ArrayLike], alpha: float = ALPHA) -> dict[str, Cell]:
    """Table 8.1's marking of one column: bold for the lowest mean, asterisk where a
    method differs from it with Welch's p < `alpha`."""
    if not samples:
        raise NotEnoughSamplesError("mark_column: no methods in the column")
    arrays = {k: np.asarray(v, dtype=np.float64).ravel() for k, v in samples.items()}
    for k, v in arrays.items():
        if v.size == 0:
            raise NotEnoughSamplesError(f"mark_column: method {k!r} has no samples")
    means = {k: float(v.mean()) for k, v in arrays.items()}
    best = min(means, key=means.__getitem__)
    out: dict[str, Cell] = {}
    for k, v in arrays.items():
        iv = t_interval(v)
        p = float("nan") if k == best else welch_pvalue(v, arrays[best])
        out[k] = Cell(
            mean=means[k],
            half_width=float(iv.half_width),
            n=v.size,
            best=k == best,
            p_vs_best=p,
            significant=bool(p < alpha),
        )
    return out


def mark_beside(
    samples: Mapping[str, ArrayLike], others: Mapping[str, ArrayLike], alpha: float = ALPHA
) -> dict[str, Cell]:
    """Cells of methods shown beside a column (Table 8.1's learners beyond the thesis): each
    tested against the lowest mean of `samples` (asterisk where Welch's p < `alpha`), never
    bold, so the column's own marking (`mark_column(samples)`) is unchanged by them."""
    if not samples:
        raise NotEnoughSamplesError("mark_beside: no methods in the column")
    arrays = {k: np.asarray(v, dtype=np.float64).ravel() for k, v in samples.items()}
    best = arrays[min(arrays, key=lambda k: float(arrays[k].mean()))]
    out: dict[str, Cell] = {}
    for k, v in others.items():
        v = np.asarray(v, dtype=np.float64).ravel()
        if v.size == 0:
            raise NotEnoughSamplesError(f"mark_beside: method {k!r} has no samples")
        p = welch_pvalue(v, best)
        out[k] = Cell(
            mean=float(v.mean()),
            half_width=float(t_interval(v).half_width),
            n=v.size,
            best=False,
            p_vs_best=p,
            significant=bool(p < alpha),
        )
    return out


def mark_with_beside(
    samples: Mapping[str, ArrayLike], beside: Mapping[str, ArrayLike], alpha: float = ALPHA
) -> dict[str, Cell]:
    """One column of a table with rows beside it: `mark_column(samples)`, then `beside`'s
    cells by `mark_beside` (tested against the column's best, never bold). With no
    `samples` the rows beside are the column (`mark_column(beside)`)."""
    if not samples:
        return mark_column(beside, alpha)
    return {**mark_column(samples, alpha), **(mark_beside(samples, beside, alpha) if beside else {})}
