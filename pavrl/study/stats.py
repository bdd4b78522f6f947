"""Statistics of a study: confidence intervals over seeds and comparisons of conditions.

Learning curves of different seeds are not independent samples per episode, so conditions
are compared on one number per run: episodes to a competent policy. A run that never gets
competent is right-censored; it is ranked behind every run that did (it counts as
``budget + 1`` episodes), which rank statistics handle without inventing a value. Per pair
of conditions: the two-sided Mann-Whitney U test (exact for small samples), the rank-biserial
correlation as the effect size (+1: every run of the first condition is faster), and a
bootstrap 95% interval of the difference of the medians.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def mean_confidence_interval(
    values: np.ndarray, level: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 and the Student-t interval of the mean (NaN width for one sample)."""
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    mean = values.mean(axis=0)
    if n < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan
    half = stats.t.ppf(0.5 + level / 2, n - 1) * values.std(axis=0, ddof=1) / math.sqrt(n)
    return mean, mean - half, mean + half


def bootstrap_mean_interval(values, resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap 95% interval of the mean (stays inside the data's range, unlike
    the t interval of a few skewed values)."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = rng.choice(values, (resamples, len(values))).mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def censored(episodes_to_competence: list[int | None], budget: int) -> np.ndarray:
    """Episodes to competence with never-competent runs at ``budget + 1``."""
    return np.array([budget + 1 if e is None else e for e in episodes_to_competence], dtype=float)


def compare(
    first: list[int | None],
    second: list[int | None],
    budget: int,
    resamples: int = 2000,
    seed: int = 0,
) -> dict:
    """Compare episodes to competence of two conditions (runs may be censored, see module doc).

    Returns the U statistic, its two-sided p-value, the rank-biserial effect size (positive:
    ``first`` needs fewer episodes) and the bootstrap 95% interval of median(first) - median(second).
    """
    a, b = censored(first, budget), censored(second, budget)
    test = stats.mannwhitneyu(a, b, alternative="two-sided")
    # U counts pairs where a > b (ties half); a faster first condition has small U.
    effect = 1.0 - 2.0 * float(test.statistic) / (len(a) * len(b))
    rng = np.random.default_rng(seed)
    diffs = np.array(
        [np.median(rng.choice(a, len(a))) - np.median(rng.choice(b, len(b))) for _ in range(resamples)]
    )
    low, high = np.percentile(diffs, [2.5, 97.5])
    return {
        "u": float(test.statistic),
        "p_value": float(test.pvalue),
        "rank_biserial": effect,
        "median_difference": float(np.median(a) - np.median(b)),
        "median_difference_ci95": [float(low), float(high)],
    }
