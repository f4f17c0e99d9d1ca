"""The drift tests' own statistics, written from the textbook and scipy, not from the project.

``tests/test_results_drift.py`` and ``tests/test_prose_drift.py`` recompute the published
numbers with these functions, so a wrong rule in ``torch_homing.trainers.stats`` or the report
modules cannot pass by agreeing with itself. Each function is the standard definition, a few
lines long; where a test has several standard variants the docstring names the one used (the
one the pages' rule, SPEC §6, and the project's report use, so that a correct page passes).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

ALPHA = 0.05  # SPEC §6: a claim holds only where both tests give p < 0.05


def mean_ci(values, confidence: float = 0.95) -> tuple[float, float]:
    """The mean and the half-width of its Student-t interval, t_{(1+c)/2, n−1} · s / √n with
    s the n − 1 standard deviation (SPEC §6: "mean ± 95 % CI over runs (Student t)")."""
    x = np.asarray(values, dtype=float)
    half = stats.t.ppf((1 + confidence) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean()), float(half)


def t_interval(values, bounds: tuple[float, float] | None = None) -> tuple[float, float, float]:
    """(mean, low, high) of the Student-t interval, clipped to ``bounds`` where given (the grid
    pages clip an interval of a measure to the measure's range, and say so)."""
    mean, half = mean_ci(values)
    low, high = mean - half, mean + half
    if bounds is not None:
        low, high = max(low, bounds[0]), min(high, bounds[1])
    return mean, low, high


def wilson(successes: float, n: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """(share, low, high) of the Wilson score interval for ``successes`` of ``n``:
    (p + z²/2n ± z √(p(1−p)/n + z²/4n²)) / (1 + z²/n), clipped to [0, 1]."""
    p, z = successes / n, stats.norm.ppf((1 + confidence) / 2)
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def median_interval(values, confidence: float = 0.95) -> tuple[float, float, float]:
    """(median, low, high): the distribution-free interval of the median between the order
    statistics x_(l) and x_(n+1−l), l the (1 − c)/2 quantile of Binomial(n, ½) (at least 1)."""
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    lo = max(int(stats.binom.ppf((1 - confidence) / 2, n, 0.5)), 1)
    return float(np.median(x)), float(x[lo - 1]), float(x[n - lo])


def welch_p(a, b) -> float:
    """Welch's two-sided t-test p (unequal variances): scipy's ``ttest_ind(equal_var=False)``.
    Two constant samples have no t statistic: NaN."""
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def mann_whitney_p(a, b) -> float:
    """Mann–Whitney U's two-sided p, with the choice scipy's default ("auto") makes, spelled out:
    the exact null distribution where a sample has ≤ 8 values and no value is tied, else the
    normal approximation with the tie correction and the continuity correction. Where every
    value is tied U carries no information and its tie-corrected variance is 0: NaN (scipy would
    say 1.0; the pages print "nan" there)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    pooled = np.concatenate([a, b])
    if np.all(pooled == pooled[0]):
        return math.nan
    ties = len(np.unique(pooled)) < len(pooled)
    exact = min(len(a), len(b)) <= 8 and not ties
    method = "exact" if exact else "asymptotic"
    return float(stats.mannwhitneyu(a, b, alternative="two-sided", method=method).pvalue)


def holm(p_values) -> list[float]:
    """Holm's step-down adjusted p, in the order given: the i-th smallest of m finite p becomes
    max over j ≤ i of min(1, (m − j + 1) p_(j)). A NaN p is no test: it stays NaN and does not
    count in m."""
    p = [float(v) for v in p_values]
    finite = sorted((v, i) for i, v in enumerate(p) if math.isfinite(v))
    out, running = [math.nan] * len(p), 0.0
    for rank, (v, i) in enumerate(finite):
        running = max(running, min(1.0, (len(finite) - rank) * v))
        out[i] = running
    return out


def verdict(welch: float, mann_whitney: float, a_better: bool) -> str:
    """SPEC §6's word for "A is better than B": "holds" where both p < 0.05 and A is better,
    "reversed" where both p < 0.05 and A is worse, "not significant" where both p ≥ 0.05 (a NaN
    p is no evidence), "Welch only" / "Mann–Whitney only" where just one test is below."""
    w, u = (math.isfinite(p) and p < ALPHA for p in (welch, mann_whitney))
    if w and u:
        return "holds" if a_better else "reversed"
    if w:
        return "Welch only"
    if u:
        return "Mann–Whitney only"
    return "not significant"
