"""The study's statistics on cases with known answers (published tables, identities, hand sums)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from retarget_cli.study_stats import (
    exact_non_inferiority, mean_interval, non_inferiority, paired_comparison, paper_checks, rm_anova_two_way,
    wilson_interval,
)

# Doncaster & Davey (2007), "Analysis of Variance and Covariance", dataset of model 7.2 (three factors
# cross-factored, unreplicated), published at https://www.southampton.ac.uk/~cpd/anovas/datasets/
# ("Model 7_2 Three-factor cross factored unreplicated"). Columns A B C Y. With C read as the subject
# (4 levels, random) and A (3 levels), B (2 levels) fixed, it is a two-way within-subjects design.
_DD72 = """
1 1 1 4.5924  1 1 2 -0.5488 1 1 3 6.1605  1 1 4 2.3374
1 2 1 5.1873  1 2 2 3.3579  1 2 3 6.3092  1 2 4 3.2831
2 1 1 7.3809  2 1 2 9.2085  2 1 3 13.1147 2 1 4 15.2654
2 2 1 12.4188 2 2 2 14.3951 2 2 3 8.5986  2 2 4 3.4945
3 1 1 21.3220 3 1 2 25.0426 3 1 3 22.6600 3 1 4 24.1283
3 2 1 16.5927 3 2 2 10.2129 3 2 3 9.8934  3 2 4 10.0203
"""


def _dd72() -> np.ndarray:
    rows = np.array(_DD72.split(), dtype=float).reshape(-1, 4)
    Y = np.zeros((4, 3, 2))
    for a, b, c, y in rows:
        Y[int(c) - 1, int(a) - 1, int(b) - 1] = y
    return Y


def test_anova_matches_published_table() -> None:
    # The published table (model 7.2): SS A 745.36, B 91.65, B*A 186.37, C 9.07, C*A 33.09,
    # C*B 66.51, C*B*A 71.51; with B and C random it tests B against C*B (F 4.13, p 0.135) and B*A
    # against C*B*A (F 7.82, p 0.021), which are the within-subjects F ratios for B and A x B.
    table = rm_anova_two_way(_dd72(), "A", "B")
    a, b, ab = table.effects
    assert a.ss == pytest.approx(745.36, abs=0.01)
    assert b.ss == pytest.approx(91.65, abs=0.01)
    assert ab.ss == pytest.approx(186.37, abs=0.01)
    assert table.ss_subjects == pytest.approx(9.07, abs=0.01)
    assert a.ss_error == pytest.approx(33.09, abs=0.01)
    assert b.ss_error == pytest.approx(66.51, abs=0.01)
    assert ab.ss_error == pytest.approx(71.51, abs=0.01)
    assert (a.df, a.df_error, b.df, b.df_error, ab.df, ab.df_error) == (2, 6, 1, 3, 2, 6)
    assert b.f == pytest.approx(4.13, abs=0.01) and b.p == pytest.approx(0.135, abs=0.001)
    assert ab.f == pytest.approx(7.82, abs=0.01) and ab.p == pytest.approx(0.021, abs=0.001)
    # A against C*A from the table's mean squares: 372.68 / (33.09 / 6).
    assert a.f == pytest.approx(372.68 / (33.09 / 6), rel=1e-3)


def _hand_sums(Y: np.ndarray) -> dict[str, float]:
    """The definitional sums of squares with explicit loops (an implementation independent of the module)."""
    n, a, b = Y.shape
    G = Y.mean()
    out = dict(A=0.0, B=0.0, AB=0.0, AS=0.0, BS=0.0, ABS=0.0)
    for s in range(n):
        for i in range(a):
            for j in range(b):
                ms, mi, mj = Y[s].mean(), Y[:, i, :].mean(), Y[:, :, j].mean()
                mij, msi, msj = Y[:, i, j].mean(), Y[s, i, :].mean(), Y[s, :, j].mean()
                out["A"] += (mi - G) ** 2
                out["B"] += (mj - G) ** 2
                out["AB"] += (mij - mi - mj + G) ** 2
                out["AS"] += (msi - mi - ms + G) ** 2
                out["BS"] += (msj - mj - ms + G) ** 2
                out["ABS"] += (Y[s, i, j] - mij - msi - msj + mi + mj + ms - G) ** 2
    return out


def test_anova_sums_of_squares_equal_hand_computation() -> None:
    rng = np.random.default_rng(3)
    Y = rng.normal(size=(7, 3, 4)) + np.arange(3)[None, :, None] * 0.5
    hand = _hand_sums(Y)
    a, b, ab = rm_anova_two_way(Y).effects
    assert a.ss == pytest.approx(hand["A"], rel=1e-12)
    assert b.ss == pytest.approx(hand["B"], rel=1e-12)
    assert ab.ss == pytest.approx(hand["AB"], rel=1e-12)
    assert a.ss_error == pytest.approx(hand["AS"], rel=1e-12)
    assert b.ss_error == pytest.approx(hand["BS"], rel=1e-12)
    assert ab.ss_error == pytest.approx(hand["ABS"], rel=1e-10)
    assert a.f == pytest.approx((hand["A"] / 2) / (hand["AS"] / 12), rel=1e-10)


def test_two_by_two_f_equals_squared_paired_t_of_each_contrast() -> None:
    # With two levels per factor, each effect's F is the square of a one-sample t of the subject's
    # contrast, and the p-values agree (a classical identity; scipy computes the t-tests).
    rng = np.random.default_rng(11)
    Y = rng.uniform(0, 1, size=(12, 2, 2)) + np.array([[0.0, 0.3], [0.1, 0.6]])
    table = rm_anova_two_way(Y, "prior", "training")
    contrasts = {
        "prior": Y[:, 0, :].sum(1) - Y[:, 1, :].sum(1),
        "training": Y[:, :, 0].sum(1) - Y[:, :, 1].sum(1),
        "prior x training": Y[:, 0, 0] - Y[:, 0, 1] - Y[:, 1, 0] + Y[:, 1, 1],
    }
    for name, contrast in contrasts.items():
        t = stats.ttest_1samp(contrast, 0.0)
        effect = table.effect(name)
        assert effect.f == pytest.approx(t.statistic**2, rel=1e-10)
        assert effect.p == pytest.approx(t.pvalue, rel=1e-8)


def test_anova_without_error_variance_reports_undefined_f() -> None:
    # Every subject succeeds exactly 40 points more when trained: the effect is certain, F is inf/0.
    base = np.array([[0.2, 0.6], [0.5, 0.9]])
    Y = np.repeat(base[None], 6, axis=0) + np.linspace(0, 0.05, 6)[:, None, None]
    table = rm_anova_two_way(Y)
    for effect in table.effects:
        assert np.isnan(effect.f) and np.isnan(effect.p) and effect.note


def test_non_inferiority_p_values_follow_margin_and_bound() -> None:
    rng = np.random.default_rng(5)
    reference = rng.uniform(0.5, 1.0, size=10)
    treatment = reference - 0.03 + rng.normal(0, 0.05, size=10)
    result = non_inferiority(treatment, reference)
    d = treatment - reference
    # The p-value at each margin is the one-tailed one-sample t-test of the shifted differences.
    for margin, p in zip(result.margins, result.p_values):
        assert p == pytest.approx(stats.ttest_1samp(d + margin, 0.0, alternative="greater").pvalue, rel=1e-10)
    # Larger margins make non-inferiority easier to show.
    assert all(p1 >= p2 for p1, p2 in zip(result.p_values, result.p_values[1:]))
    # Significant at 0.05 exactly when the one-sided 95% lower bound is above -margin.
    for margin, p in zip(result.margins, result.p_values):
        assert (p < 0.05) == (result.lower_bound_95 > -margin)
        assert result.non_inferior(margin) == (p < 0.05)
    low, high = result.ci95
    assert low < result.lower_bound_95 < result.mean_difference < high


def test_non_inferiority_t_with_identical_scores_is_undefined_not_zero() -> None:
    scores = np.array([1.0, 1.0, 2 / 3, 1.0])
    result = non_inferiority(scores, scores, margins=(0.0, 0.05))
    assert all(np.isnan(p) for p in result.p_values)  # zero spread: no t statistic, and never p = 0
    assert not result.non_inferior(0.05)


def test_exact_non_inferiority_equals_scipys_sign_flip_permutation_test() -> None:
    rng = np.random.default_rng(9)
    reference = rng.integers(0, 4, size=8) / 3  # success rates of 3 attempts
    treatment = np.clip(reference + rng.integers(-1, 2, size=8) / 3, 0, 1)
    result = exact_non_inferiority(treatment, reference, margins=(0.0, 0.05, 0.1, 0.2))
    assert result.exact and result.arrangements == 2**8
    for margin, p in zip(result.margins, result.p_values):
        shifted = treatment - reference + margin
        oracle = stats.permutation_test((shifted,), np.mean, permutation_type="samples", alternative="greater",
                                        n_resamples=np.inf)
        assert p == pytest.approx(oracle.pvalue, abs=1e-12)


def test_exact_non_inferiority_never_reports_p_zero_from_zero_variance() -> None:
    # Every user succeeds in both conditions (NP at the ceiling): all differences are zero.
    ones = np.ones(6)
    result = exact_non_inferiority(ones, ones)
    p10 = result.p_value(0.10)
    # Only the observed arrangement (all shifted differences +m) reaches the observed mean: p = 2^-6.
    assert p10 == pytest.approx(1 / 64) and p10 == result.smallest_p > 0
    assert result.non_inferior(0.10)  # 1/64 < 0.05: six users can show it, but no more strongly than that
    assert result.p_value(0.0) == 1.0  # margin 0: every arrangement ties with the observed zero mean
    assert not exact_non_inferiority(ones[:4], ones[:4]).non_inferior(0.10)  # 4 users: p >= 1/16 > 0.05


def test_exact_non_inferiority_beyond_enumeration_is_monte_carlo_and_never_zero() -> None:
    d = np.full(30, 0.5)
    result = exact_non_inferiority(d, np.zeros(30), margins=(0.1,), draws=999)
    assert not result.exact and result.p_values[0] == pytest.approx(1 / 1000)


@pytest.mark.parametrize("k, n", [(0, 18), (1, 18), (9, 18), (17, 18), (18, 18), (0, 1), (1, 1), (3, 6)])
def test_wilson_interval_matches_scipy_and_stays_in_range(k, n) -> None:
    w = wilson_interval(k, n)
    oracle = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert w.low == pytest.approx(oracle.low, abs=1e-12) and w.high == pytest.approx(oracle.high, abs=1e-12)
    assert 0.0 <= w.low <= w.rate <= w.high <= 1.0
    # The t-interval of the same 0/1 outcomes runs past 100% near the ceiling; Wilson does not.
    if 0 < k < n and k >= n - 1 and n > 2:
        outcomes = np.r_[np.ones(k), np.zeros(n - k)]
        assert mean_interval(outcomes).high > 1.0 >= w.high


def test_wilson_interval_by_hand() -> None:
    # 17 of 18 with z = 1.959964: centre (p + z^2/2n)/(1 + z^2/n), half z sqrt(p q/n + z^2/4n^2)/(1 + z^2/n).
    z, n, p = 1.959963984540054, 18, 17 / 18
    centre = (p + z * z / 36) / (1 + z * z / 18)
    half = z * np.sqrt(p * (1 - p) / 18 + z * z / (4 * 18 * 18)) / (1 + z * z / 18)
    w = wilson_interval(17, 18)
    assert (w.low, w.high) == (pytest.approx(centre - half, abs=1e-12), pytest.approx(centre + half, abs=1e-12))
    assert w.high == pytest.approx(0.99012, abs=1e-5)


def test_paired_comparison_sign_test_interval_and_wilcoxon() -> None:
    a = np.array([0.10, 0.32, 0.25, 0.40, 0.18, 0.22, 0.31, 0.27, 0.15, 0.35])
    b = np.array([0.12, 0.30, 0.30, 0.45, 0.25, 0.22, 0.36, 0.33, 0.16, 0.41])
    pc = paired_comparison(a, b, "new", "old")  # lower is better
    d = a - b
    assert pc.median_difference == pytest.approx(np.median(d))
    # Sign test by hand: 8 of the 9 nonzero pairs favour "new" (lower); two-sided binomial p.
    assert (pc.a_better, pc.b_better, pc.n_nonzero) == (8, 1, 9)
    tail = sum(math.comb(9, k) for k in range(0, 2)) / 2**9
    assert pc.sign_test_p == pytest.approx(2 * tail)
    # Interval: order statistics d_(k), d_(n+1-k) with coverage 1 - 2 P(Binom(10, .5) <= k-1) >= 95%: k = 2.
    coverage = 1 - 2 * sum(math.comb(10, j) for j in range(2)) / 2**10
    assert pc.ci == (pytest.approx(np.sort(d)[1]), pytest.approx(np.sort(d)[8]))
    assert pc.ci_level == pytest.approx(coverage) and coverage >= 0.95
    # Wilcoxon signed-rank, exact, by enumerating the 2^9 sign patterns of the nonzero ranks.
    nz = d[d != 0]
    ranks = stats.rankdata(np.abs(nz))
    w_plus = ranks[nz > 0].sum()
    signs = (np.arange(2**9)[:, None] >> np.arange(9)) & 1
    sums = signs @ ranks
    tail = min((sums <= w_plus).mean(), (sums >= w_plus).mean())
    assert pc.wilcoxon_p == pytest.approx(min(1.0, 2 * tail), rel=1e-9)


def test_paired_comparison_of_identical_methods() -> None:
    x = np.array([0.2, 0.4, 0.1])
    pc = paired_comparison(x, x)
    assert pc.median_difference == 0.0 and pc.sign_test_p == 1.0 and np.isnan(pc.wilcoxon_p)
    assert pc.ci == (0.0, 0.0) and pc.n_nonzero == 0


def test_paper_checks_recompute_the_papers_statistics() -> None:
    rows = {c.quantity.split(" (")[0]: c for c in paper_checks()}
    # With d = +9.5 and -8.31 as the two-sided 95% limit: SE = 17.81 / t(.975, df); one-tailed p at
    # margin 10 = P(T > 19.5 / SE). df 5 gives 0.0187 (the reported 0.019); df 6 gives 0.0183.
    for df, expected in ((5, 0.0187), (6, 0.0183)):
        se = 17.81 / stats.t.ppf(0.975, df)
        assert stats.t.sf(19.5 / se, df) == pytest.approx(expected, abs=5e-5)
    assert "0.0187 with df 5" in rows["non-inferiority p"].recomputed
    assert rows["non-inferiority p"].verdict == "reproduces with df 5"
    assert "two-sided" in rows["lower bound of the difference"].verdict
    assert "F(1, 5)" in rows["ANOVA degrees of freedom"].recomputed and "between-subjects" in rows["ANOVA degrees of freedom"].verdict


def test_mean_interval_is_the_t_interval() -> None:
    values = np.array([0.0, 1 / 3, 1.0, 2 / 3, 1.0])
    interval = mean_interval(values)
    lo, hi = stats.t.interval(0.95, 4, loc=values.mean(), scale=stats.sem(values))
    assert (interval.mean, interval.n) == (pytest.approx(values.mean()), 5)
    assert interval.low == pytest.approx(lo) and interval.high == pytest.approx(hi)
    assert np.isnan(mean_interval(np.array([np.nan])).mean)


_NAN_CELL = np.ones((3, 2, 2))
_NAN_CELL[1, 0, 1] = np.nan  # one subject's missing cell

# (call, the whole ValueError message): the study reports these to the user as they are, so the
# shape or the input that is wrong must be named exactly (the shapes are numpy's tuples, by hand).
BAD_STATS_INPUT = [
    (lambda: rm_anova_two_way(np.ones((2, 2))), "need scores of shape (n >= 2, a >= 2, b >= 2), got (2, 2)"),
    (lambda: rm_anova_two_way(np.ones((1, 2, 2))), "need scores of shape (n >= 2, a >= 2, b >= 2), got (1, 2, 2)"),
    (lambda: rm_anova_two_way(np.ones((3, 1, 2))), "need scores of shape (n >= 2, a >= 2, b >= 2), got (3, 1, 2)"),
    (lambda: rm_anova_two_way(_NAN_CELL), "scores must be finite (no missing cells)"),
    (lambda: rm_anova_two_way(np.where(_NAN_CELL == 1, 1.0, np.inf)), "scores must be finite (no missing cells)"),
    (lambda: non_inferiority([1.0], [1.0]), "need two paired 1-D samples of equal length >= 2, got (1,) and (1,)"),
    (lambda: non_inferiority([1.0, 2.0, 3.0], [1.0, 2.0]),
     "need two paired 1-D samples of equal length >= 2, got (3,) and (2,)"),
    (lambda: exact_non_inferiority([], []), "need two paired 1-D samples of equal length >= 1, got (0,) and (0,)"),
    (lambda: exact_non_inferiority([1.0, np.nan], [1.0, 2.0]), "scores must be finite"),
    (lambda: wilson_interval(4, 3), "need 0 <= successes <= trials, got 4 of 3"),
    (lambda: wilson_interval(-1, 3), "need 0 <= successes <= trials, got -1 of 3"),
    (lambda: paired_comparison([[1.0]], [[1.0]]), "need two paired 1-D samples of equal length >= 1, got (1, 1) and (1, 1)"),
    (lambda: paired_comparison([1.0, 2.0], [np.inf, 2.0]), "metrics must be finite"),
]


@pytest.mark.parametrize("index", range(len(BAD_STATS_INPUT)))
def test_unusable_input_is_refused_with_the_whole_message(index: int) -> None:
    call, message = BAD_STATS_INPUT[index]
    with pytest.raises(ValueError) as caught:
        call()
    assert str(caught.value) == message


def test_cluster_bootstrap_resamples_users_not_attempts():
    """The mean of per-user values and the percentile interval of the means of users drawn with
    replacement (the same seeded draws recomputed here); it stays within the users' range, so a time
    interval stays above zero, and it is wider than a Wilson interval that pools clustered attempts
    would be when users differ (here 3 users always succeed and 3 never do)."""
    from retarget_cli.study_stats import CLUSTER_RESAMPLES, CLUSTER_SEED, cluster_bootstrap_mean, wilson_interval

    times = np.array([0.8, 1.2, np.nan, 3.5, 2.0])
    found = cluster_bootstrap_mean(times)
    kept = times[np.isfinite(times)]
    draws = np.random.default_rng(CLUSTER_SEED).integers(0, 4, (CLUSTER_RESAMPLES, 4))
    low, high = np.percentile(kept[draws].mean(axis=1), [2.5, 97.5])
    assert (found.mean, found.low, found.high, found.n) == pytest.approx((kept.mean(), low, high, 4))
    assert 0.8 <= found.low <= found.high <= 3.5
    rates = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])  # 3 attempts each: 9 of 18 pooled
    clustered, pooled = cluster_bootstrap_mean(rates), wilson_interval(9, 18)
    assert clustered.high - clustered.low > pooled.high - pooled.low
    one = cluster_bootstrap_mean(np.array([0.5]))
    assert one.mean == 0.5 and np.isnan(one.low) and np.isnan(one.high)
