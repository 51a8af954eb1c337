"""The study's statistics against scipy, intermediate by intermediate (issue 14).

Means, standard errors (ddof = 1), two-sided 95% t-intervals, one-sided 95% lower bounds and the
non-inferiority p-values are recomputed with ``scipy.stats`` (``sem``, ``t.interval``,
``ttest_1samp``); the 2x2 repeated-measures ANOVA is checked through an identity that needs no
ANOVA code: with two levels per factor, each F equals the square of a paired t statistic on the
subjects' contrasts (main effect: the difference of the level means; interaction: the difference
of differences), and its p is that t-test's two-sided p.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from retarget_cli.study_stats import DEFAULT_MARGINS, mean_interval, non_inferiority, rm_anova_two_way


def _paired(seed: int, n: int = 9):
    rng = np.random.default_rng(seed)
    reference = rng.uniform(0.4, 1.0, n).round(3)
    treatment = np.clip(reference - 0.03 + rng.normal(0, 0.08, n), 0, 1).round(3)
    return treatment, reference


@pytest.mark.parametrize("seed", range(4))
def test_non_inferiority_intermediates_match_scipy(seed: int) -> None:
    t, r = _paired(seed)
    d = t - r
    result = non_inferiority(t, r)
    assert result.n == d.size
    assert result.mean_difference == pytest.approx(d.mean(), rel=1e-12)
    assert result.standard_error == pytest.approx(stats.sem(d, ddof=1), rel=1e-12)
    low, high = stats.t.interval(0.95, d.size - 1, loc=d.mean(), scale=stats.sem(d))
    assert result.ci95 == pytest.approx((low, high), rel=1e-12)
    # one-sided 95% lower bound = the lower end of the two-sided 90% interval
    assert result.lower_bound_95 == pytest.approx(stats.t.interval(0.90, d.size - 1, loc=d.mean(), scale=stats.sem(d))[0], rel=1e-12)
    assert result.margins == DEFAULT_MARGINS
    for margin, p in zip(result.margins, result.p_values):
        # H0: mean difference <= -margin, one-tailed
        expected = stats.ttest_1samp(d, -margin, alternative="greater").pvalue
        assert p == pytest.approx(expected, rel=1e-9)
        # non-inferior at 5% exactly when the lower bound clears -margin
        assert result.non_inferior(margin) == (expected < 0.05)
        assert result.non_inferior(margin) == (result.lower_bound_95 > -margin)


def test_non_inferiority_with_no_spread_is_undefined_never_p_zero() -> None:
    # Issue 9: zero variance is no evidence; the t statistic is undefined there (the limit p = 0 of
    # the old code overstated it). The exact sign-flip test (study_stats.exact_non_inferiority) is
    # the one that answers such data.
    r = np.array([0.5, 0.6, 0.7, 0.8])
    result = non_inferiority(r - 0.05, r, margins=(0.0, 0.05, 0.1))
    assert result.standard_error == pytest.approx(0.0, abs=1e-15)
    assert all(np.isnan(p) for p in result.p_values)
    assert not any(result.non_inferior(m) for m in result.margins)


@pytest.mark.parametrize("values", [[0.2, 0.5, 0.9, 1.0, 0.4], [1.0, 1.0, 0.0], list(np.linspace(0, 1, 12) ** 2)])
def test_mean_interval_matches_scipy_t_interval(values) -> None:
    v = np.array(values)
    mi = mean_interval(v)
    assert mi.n == v.size and mi.mean == pytest.approx(v.mean(), rel=1e-12)
    low, high = stats.t.interval(0.95, v.size - 1, loc=v.mean(), scale=stats.sem(v, ddof=1))
    assert (mi.low, mi.high) == pytest.approx((low, high), rel=1e-12)
    with_gap = mean_interval(np.append(v, np.nan))  # NaN (no score) is left out, not counted
    assert (with_gap.mean, with_gap.low, with_gap.high, with_gap.n) == pytest.approx((mi.mean, mi.low, mi.high, mi.n))


def test_mean_interval_of_one_value_has_no_interval() -> None:
    mi = mean_interval(np.array([0.7]))
    assert mi.mean == 0.7 and mi.n == 1 and np.isnan(mi.low) and np.isnan(mi.high)


@pytest.mark.parametrize("seed", range(3))
def test_two_by_two_anova_equals_squared_paired_t_tests(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 8
    subject = rng.normal(0.6, 0.1, n)[:, None, None]
    Y = subject + np.array([[0.0, 0.1], [-0.3, 0.15]])[None] + rng.normal(0, 0.08, (n, 2, 2))
    table = rm_anova_two_way(Y, "prior", "training")
    contrasts = {
        "prior": Y[:, 0, :].mean(axis=1) - Y[:, 1, :].mean(axis=1),
        "training": Y[:, :, 0].mean(axis=1) - Y[:, :, 1].mean(axis=1),
        "prior x training": (Y[:, 0, 0] - Y[:, 0, 1]) - (Y[:, 1, 0] - Y[:, 1, 1]),
    }
    for name, contrast in contrasts.items():
        effect = table.effect(name)
        t = stats.ttest_1samp(contrast, 0.0)
        assert effect.df == 1 and effect.df_error == n - 1
        assert effect.f == pytest.approx(t.statistic ** 2, rel=1e-9)
        assert effect.p == pytest.approx(t.pvalue, rel=1e-9)
        # partial eta^2 = F / (F + df_error) for a 1-df effect
        assert effect.partial_eta_sq == pytest.approx(effect.f / (effect.f + n - 1), rel=1e-9)
    # by hand for the main effect: SS_A = n * b * sum_i (m_i - G)^2 with b = 2
    G = Y.mean()
    m_a = Y.mean(axis=(0, 2))
    assert table.effect("prior").ss == pytest.approx(n * 2 * ((m_a - G) ** 2).sum(), rel=1e-12)


# ----------------------------------------------------------------------------- exact tests and intervals


@pytest.mark.parametrize("k,n", [(0, 12), (3, 12), (11, 36), (36, 36), (1, 1)])
def test_wilson_interval_matches_scipy(k: int, n: int) -> None:
    from retarget_cli.study_stats import wilson_interval

    got = wilson_interval(k, n)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert got.rate == pytest.approx(k / n, rel=1e-15)
    assert (got.low, got.high) == pytest.approx((ci.low, ci.high), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_sign_flip_non_inferiority_by_enumerating_every_arrangement(seed: int) -> None:
    import itertools

    from retarget_cli.study_stats import exact_non_inferiority

    rng = np.random.default_rng(seed)
    reference = rng.integers(0, 4, 7) / 3.0  # success rates of 3 attempts: many ties
    treatment = np.clip(reference + rng.integers(-1, 2, 7) / 3.0, 0, 1)
    d = treatment - reference
    result = exact_non_inferiority(treatment, reference, margins=(0.0, 0.05, 0.1))
    assert result.exact and result.arrangements == 2 ** 7 and result.smallest_p == 2.0 ** -7
    for margin, p in zip(result.margins, result.p_values):
        s = d + margin
        means = [np.mean(np.array(signs) * s) for signs in itertools.product((1.0, -1.0), repeat=7)]
        expected = sum(m >= s.mean() - 1e-12 for m in means) / len(means)
        assert p == pytest.approx(expected, abs=1e-15), margin


def test_paired_comparison_against_binomial_order_statistics() -> None:
    from math import comb

    from retarget_cli.study_stats import paired_comparison

    rng = np.random.default_rng(5)
    a, b = rng.normal(0.2, 0.05, 15), rng.normal(0.25, 0.05, 15)
    a[3] = b[3]  # one tie: left out of the sign test
    result = paired_comparison(a, b)
    d = np.sort(a - b)
    assert result.median_difference == pytest.approx(np.median(d), rel=1e-15)
    nonzero = d[d != 0]
    assert result.n_nonzero == 14 and result.a_better == int((nonzero < 0).sum())
    assert result.sign_test_p == pytest.approx(stats.binomtest(result.a_better, 14, 0.5).pvalue, rel=1e-12)
    assert result.wilcoxon_p == pytest.approx(stats.wilcoxon(nonzero).pvalue, rel=1e-12)
    # distribution-free interval [d_(k), d_(n+1-k)]: the largest k with coverage >= 95% (by hand: binomial sums)
    n = 15
    def coverage(k: int) -> float:
        return 1 - 2 * sum(comb(n, i) for i in range(k)) / 2 ** n
    k = max(k for k in range(1, n // 2 + 1) if coverage(k) >= 0.95)
    assert k == 4  # coverage(4) = 0.965, coverage(5) = 0.882
    assert result.ci == (d[k - 1], d[n - k])
    assert result.ci_level == pytest.approx(coverage(k), rel=1e-12)


# ----------------------------------------------------------------------------- edges (mutation survivors)


def test_paired_samples_of_different_lengths_are_refused() -> None:
    with pytest.raises(ValueError):
        non_inferiority(np.ones(3), np.ones(4))
    with pytest.raises(ValueError):  # would broadcast silently into 4 "pairs"
        non_inferiority(np.array([0.1, 0.5, 0.9, 0.3]), np.array([0.5]))
    with pytest.raises(ValueError):
        non_inferiority(np.ones(1), np.ones(1))  # one pair has no spread to test


def test_paired_comparison_counts_wins_when_higher_is_better() -> None:
    from retarget_cli.study_stats import paired_comparison

    a = np.array([0.9, 0.8, 0.5, 0.7, 0.6])
    b = np.array([0.5, 0.85, 0.4, 0.7, 0.2])  # a - b: +0.4, -0.05, +0.1, 0, +0.4
    result = paired_comparison(a, b, lower_is_better=False)
    assert (result.a_better, result.b_better, result.n_nonzero) == (3, 1, 4)
    assert result.sign_test_p == pytest.approx(stats.binomtest(3, 4, 0.5).pvalue, rel=1e-12)


def test_no_trials_give_an_undefined_rate_and_interval() -> None:
    from retarget_cli.study_stats import wilson_interval

    got = wilson_interval(0, 0)
    assert got.trials == 0 and np.isnan(got.rate) and np.isnan(got.low) and np.isnan(got.high)


def test_paper_anova_df_verdicts() -> None:
    """2x2 within-subjects ANOVA of n users: F(1, n-1); F(1, 4n-4) is a between-subjects df."""
    from retarget_cli.study_stats import paper_checks

    def verdict(df):
        return paper_checks(users=6, anova_df=df)[-1].verdict

    assert verdict((1, 20)).startswith("not a repeated-measures df")
    assert verdict((1, 5)) == "consistent"
    assert verdict((1, 12)) == "unexplained"


@pytest.mark.parametrize("where", ["a", "b"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_paired_comparison_refuses_a_non_finite_metric_in_either_sample(where: str, bad: float) -> None:
    from retarget_cli.study_stats import paired_comparison

    a, b = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.2, 0.2, 0.1, 0.5])
    (a if where == "a" else b)[2] = bad
    with pytest.raises(ValueError, match="metrics must be finite"):
        paired_comparison(a, b)


def test_paired_comparison_names_the_methods_a_and_b_by_default() -> None:
    from retarget_cli.study_stats import paired_comparison

    result = paired_comparison(np.array([0.1, 0.3]), np.array([0.2, 0.2]))
    assert (result.name_a, result.name_b) == ("a", "b")
    named = paired_comparison(np.array([0.1, 0.3]), np.array([0.2, 0.2]), "new", "old")
    assert (named.name_a, named.name_b) == ("new", "old")


def test_paper_checks_sentences_in_full() -> None:
    """Every row of paper_checks() for the paper's reported values (6 users, p = 0.019 with df 6,
    d = +9.5, L = -8.31, margin 10, F(1,20)), the p-values recomputed here with scipy.

    SE from the bound: (d - L) / t_q(df) with q = .975 for a two-sided 95% limit, .95 for a one-sided
    bound; one-tailed p at the margin = P(T_df > (d + m) / SE).
    """
    from retarget_cli.study_stats import PaperCheck, paper_checks

    def p(df: int, q: float) -> float:
        se = (9.5 - (-8.31)) / stats.t.ppf(q, df)
        return stats.t.sf((9.5 + 10.0) / se, df)

    two_5, two_6, one_5 = p(5, 0.975), p(6, 0.975), p(5, 0.95)
    assert round(two_5, 3) == 0.019 and round(two_6, 3) != 0.019 and round(one_5, 3) != 0.019
    assert paper_checks() == (
        PaperCheck("users", "6", "paired df = n - 1 = 5", "-"),
        PaperCheck("non-inferiority p (margin 10 points)", "0.019 with df 6",
                   f"{two_5:.4f} with df 5, {two_6:.4f} with df 6 (from d = +9.5, L = -8.31 two-sided)",
                   "reproduces with df 5"),
        PaperCheck("lower bound of the difference", "-8.31 points",
                   f"as a one-sided 95% bound it would give p = {one_5:.4f} (df 5)",
                   "it is the two-sided 95% interval's limit"),
        PaperCheck("ANOVA degrees of freedom", "F(1,20)",
                   "2x2 within-subjects with 6 users: F(1, 5); between-subjects with 24 scores: F(1, 20)",
                   "not a repeated-measures df: that of a between-subjects ANOVA"),
    )


def test_sign_flip_p_beyond_exact_enumeration_matches_the_full_enumeration_done_here() -> None:
    """n = 20 pairs: 2^20 arrangements exceed the draws, so the test samples signs ((1 + hits) /
    (1 + draws)); the full enumeration, done here with numpy, gives the exact p it estimates."""
    from retarget_cli.study_stats import exact_non_inferiority

    rng = np.random.default_rng(8)
    d = rng.normal(0.02, 0.1, 20)
    result = exact_non_inferiority(d, np.zeros(20), margins=(0.0, 0.05))
    assert not result.exact
    flips = 1.0 - 2.0 * ((np.arange(2**20)[:, None] >> np.arange(20)) & 1)  # every sign arrangement
    for margin, p in zip((0.0, 0.05), result.p_values):
        s = d + margin
        exact_p = np.count_nonzero(flips @ s / 20 >= s.mean() - 1e-12) / 2**20
        assert 0.05 < exact_p < 0.95 or margin  # the first margin gives a p well inside (0, 1)
        assert abs(p - exact_p) < 0.01  # 65,535 draws: standard error below 0.002
