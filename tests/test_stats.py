"""The report's statistics against scipy.stats and textbook values on known data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from torch_homing.trainers import stats
from torch_homing.trainers.report.figures import fit_trend

A = [12.1, 14.3, 13.8, 15.2, 12.9, 14.7, 13.3, 16.0]
B = [10.2, 11.9, 10.8, 12.5, 11.1, 9.7]


def test_mean_ci_is_scipy_t_interval():
    ci = stats.mean_ci(A)
    low, high = sps.t.interval(0.95, len(A) - 1, loc=np.mean(A), scale=sps.sem(A))
    assert ci.mean == pytest.approx(np.mean(A))
    assert (ci.low, ci.high) == pytest.approx((low, high), rel=1e-12)
    assert ci.n == len(A)
    # textbook: 1..5 has s = 1.5811, t_{0.975,4} = 2.7764, half-width 1.9632
    assert stats.mean_ci([1, 2, 3, 4, 5]).half_width == pytest.approx(1.9632, abs=1e-4)
    ci90 = stats.mean_ci(A, 0.90)
    assert ci90.half_width == pytest.approx(sps.t.ppf(0.95, len(A) - 1) * sps.sem(A), rel=1e-12)


def test_mean_ci_edge_cases():
    assert stats.mean_ci([3.0, math.nan, 5.0]).mean == 4.0  # NaN dropped
    one = stats.mean_ci([2.0])
    assert one.mean == 2.0 and math.isinf(one.half_width) and one.format() == "2 (n=1)"
    assert math.isnan(stats.mean_ci([]).mean) and stats.mean_ci([]).format() == "–"
    assert stats.mean_ci([7.0, 7.0, 7.0]).half_width == 0.0


def test_proportion_ci_is_wilson():
    ci = stats.proportion_ci([1] * 7 + [0] * 13)
    res = sps.binomtest(7, 20).proportion_ci(0.95, method="wilson")
    assert ci.mean == pytest.approx(0.35)
    assert (ci.low, ci.high) == pytest.approx((res.low, res.high), rel=1e-9)
    zero = stats.proportion_ci([0] * 10)
    assert zero.low == 0.0 and zero.high == pytest.approx(
        sps.binomtest(0, 10).proportion_ci(method="wilson").high
    )
    assert zero.format() == "0 [0, 0.278]"  # asymmetric: shown as an interval, not ±


def test_welch_matches_scipy():
    ours = stats.welch_t_test(A, B)
    ref = sps.ttest_ind(A, B, equal_var=False)
    assert ours.statistic == pytest.approx(ref.statistic, rel=1e-12)
    assert ours.p_value == pytest.approx(ref.pvalue, rel=1e-9)
    assert (ours.n_a, ours.n_b) == (8, 6)
    assert math.isnan(stats.welch_t_test([1.0], B).p_value)  # too few values
    assert math.isnan(stats.welch_t_test([2, 2, 2], [3, 3, 3]).p_value)  # no variance


def test_mann_whitney_matches_scipy_and_the_exact_small_sample_value():
    ours = stats.mann_whitney_u(A, B)
    ref = sps.mannwhitneyu(A, B, alternative="two-sided")
    assert (ours.statistic, ours.p_value) == pytest.approx((ref.statistic, ref.pvalue))
    # 4 against 4, completely separated: U = 16, exact two-sided p = 2 / C(8, 4) = 2/70
    sep = stats.mann_whitney_u([5, 6, 7, 8], [1, 2, 3, 4])
    assert sep.statistic == 16 and sep.p_value == pytest.approx(2 / 70)
    assert math.isnan(stats.mann_whitney_u([1, 1], [1, 1]).p_value)  # all tied


def test_fit_trend_recovers_an_exponential_and_falls_back_on_flat_data():
    x = np.arange(2, 202, dtype=float)
    rng = np.random.default_rng(0)
    y = -200 + 800 * np.exp(-(x - 2) / 40) + rng.normal(0, 5, len(x))
    curve, label = fit_trend(x, y)
    assert label.startswith("fit a + b·exp(−x/c), c = ")
    assert float(label.rsplit("= ", 1)[1]) == pytest.approx(40, rel=0.1)
    assert np.abs(curve - (-200 + 800 * np.exp(-(x - 2) / 40))).max() < 10
    flat, how = fit_trend(x, np.full(len(x), -500.0))
    assert how.startswith("running mean") and np.allclose(flat, -500.0)
    with_gaps = y.copy()
    with_gaps[::7] = np.nan
    curve, _ = fit_trend(x, with_gaps)
    assert np.isnan(curve[::7]).all() and np.isfinite(np.delete(curve, np.s_[::7])).all()


@pytest.mark.parametrize(
    ("k", "n", "confidence"),
    [(7, 20, 0.95), (0, 10, 0.95), (10, 10, 0.95), (1, 100, 0.9), (28, 50, 0.99)],
)
def test_wilson_is_scipys_wilson_interval(k, n, confidence):
    ci = stats.wilson(k, n, confidence)
    ref = sps.binomtest(k, n).proportion_ci(confidence, method="wilson")
    assert ci.mean == k / n and ci.n == n
    assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), rel=1e-9, abs=1e-15)
    assert 0.0 <= ci.low <= ci.mean <= ci.high <= 1.0


def test_wilson_edge_cases_and_shares_stay_inside_zero_one():
    assert math.isnan(stats.wilson(0, 0).mean)
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        stats.wilson(3, 2)
    # one share per run set (eval.theta=per_run): the t interval of these goes below 0
    shares = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0]
    assert stats.mean_ci(shares).low < 0
    ci = stats.proportion_ci(shares)
    assert 0.0 <= ci.low < ci.mean < ci.high < 1 and ci.mean == pytest.approx(0.03) and ci.n == 10
    assert ci.high == pytest.approx(stats.wilson(0.3, 10).high)
    with pytest.raises(ValueError, match="shares in"):
        stats.proportion_ci([0.5, 1.5])


def test_verdict_holds_only_where_both_tests_are_below_005():
    assert stats.verdict(0.049, 0.03, better=True) == "holds"
    assert stats.verdict(0.049, 0.03, better=False) == "reversed"
    assert stats.verdict(0.039, 0.065, better=True) == "Welch only"
    assert stats.verdict(0.2, 0.03, better=True) == "Mann–Whitney only"
    assert stats.verdict(0.05, 0.05, better=True) == "not significant"
    assert stats.verdict(0.34, 0.5, better=True) == "not significant"
    assert stats.verdict(math.nan, math.nan, better=True) == "not significant"
    assert stats.verdict(0.01, math.nan, better=True) == "Welch only"


def test_holm_steps_down_and_keeps_the_order():
    # sorted 0.01, 0.02, 0.04 (m = 3): 0.03, max(0.03, 0.04), max(0.04, 0.04)
    assert stats.holm([0.04, 0.01, 0.02]) == pytest.approx([0.04, 0.03, 0.04])
    assert stats.holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    adjusted = stats.holm([0.01, math.nan])
    assert adjusted[0] == pytest.approx(0.01) and math.isnan(adjusted[1])
