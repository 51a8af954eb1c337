"""Statistics of the user study (pure numpy; ``scipy.stats`` imported inside the functions).

Invariants:

- Scores are per subject: a subject's success rate in a condition is the mean over its attempts
  (a fraction in [0, 1]); every function takes arrays with subjects on axis 0 and no NaN.
- ``rm_anova_two_way``: a fully within-subjects a x b design, ``Y`` shape ``(n, a, b)``, one score per
  subject and cell (balanced, no missing cells). scipy 1.17 has no repeated-measures ANOVA, so it is
  written here from its definition: each effect is tested against its own subject-by-effect
  interaction (``F_A = MS_A / MS_AxS``, ``F_B = MS_B / MS_BxS``, ``F_AB = MS_AB / MS_ABxS``), no
  sphericity correction (with two levels per factor sphericity holds trivially).
- ``non_inferiority``: paired, one-tailed, with margin ``m`` (a fraction, 0.1 = 10 points): H0 is
  ``mean(treatment - reference) <= -m``, H1 ``> -m``; scipy's ``ttest_rel(treatment + m, reference,
  alternative="greater")`` gives the p-value. Non-inferior at level 0.05 exactly when the one-sided
  95% lower bound of the mean difference lies above ``-m``.
- Degenerate data never produce a traceback: an F with zero error variance is NaN (``note`` says
  why); a t-test on differences with zero spread is undefined and gives p = NaN (never 0: zero
  variance is no evidence of anything, and with success rates of a few attempts it is common: every
  user succeeding in both conditions).
- ``exact_non_inferiority``: the paired randomisation (sign-flip) test of the same hypothesis, exact
  over all ``2^n`` sign arrangements (Monte Carlo beyond ``EXACT_MAX_N`` users, seeded, with the
  ``(1 + hits) / (1 + draws)`` estimate). It assumes only that the shifted differences are symmetric
  under H0, needs no variance estimate, and its smallest possible p is ``2^-n`` (1/64 for the paper's
  6 users): it cannot report p = 0.
- ``wilson_interval``: the Wilson score interval of a proportion (always inside [0, 1]).
- ``paired_comparison``: two methods' per-session (or per-user) metrics, paired: median difference
  with its distribution-free confidence interval (order statistics of the differences, coverage from
  the binomial), the exact sign test and the Wilcoxon signed-rank test (scipy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Effect:
    """One row of an ANOVA table: sum of squares, degrees of freedom, F, p and partial eta squared."""

    name: str
    ss: float
    df: float
    ss_error: float
    df_error: float
    f: float  # NaN when the error term has no variance
    p: float  # NaN with f
    partial_eta_sq: float  # ss / (ss + ss_error); NaN when both are zero
    note: str = ""


@dataclass(frozen=True)
class AnovaTable:
    """A two-way repeated-measures ANOVA: the two main effects and their interaction."""

    factor_a: str
    factor_b: str
    n_subjects: int
    effects: tuple[Effect, Effect, Effect]  # A, B, A x B
    ss_subjects: float

    def effect(self, name: str) -> Effect:
        for eff in self.effects:
            if eff.name == name:
                return eff
        raise KeyError(name)


def rm_anova_two_way(Y: np.ndarray, factor_a: str = "A", factor_b: str = "B") -> AnovaTable:
    """Two-way within-subjects ANOVA of ``Y`` ``(n_subjects, a_levels, b_levels)``.

    Sums of squares from the cell, marginal and subject means (balanced design):
    ``SS_A = n b sum_i (m_i - G)^2``, ``SS_AxS = b sum_si (m_si - m_i - m_s + G)^2`` and likewise for B;
    ``SS_AB = n sum_ij (m_ij - m_i - m_j + G)^2``; ``SS_ABxS`` is what remains of the total.
    """
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 3 or min(Y.shape) < 2 or Y.shape[0] < 2:
        raise ValueError(f"need scores of shape (n >= 2, a >= 2, b >= 2), got {Y.shape}")
    if not np.isfinite(Y).all():
        raise ValueError("scores must be finite (no missing cells)")
    n, a, b = Y.shape
    grand = Y.mean()
    m_s = Y.mean(axis=(1, 2))  # (n,)
    m_a = Y.mean(axis=(0, 2))  # (a,)
    m_b = Y.mean(axis=(0, 1))  # (b,)
    m_ab = Y.mean(axis=0)  # (a, b)
    m_sa = Y.mean(axis=2)  # (n, a)
    m_sb = Y.mean(axis=1)  # (n, b)

    ss_total = float(((Y - grand) ** 2).sum())
    ss_s = float(a * b * ((m_s - grand) ** 2).sum())
    ss_a = float(n * b * ((m_a - grand) ** 2).sum())
    ss_b = float(n * a * ((m_b - grand) ** 2).sum())
    ss_ab = float(n * ((m_ab - m_a[:, None] - m_b[None, :] + grand) ** 2).sum())
    ss_as = float(b * ((m_sa - m_a[None, :] - m_s[:, None] + grand) ** 2).sum())
    ss_bs = float(a * ((m_sb - m_b[None, :] - m_s[:, None] + grand) ** 2).sum())
    # The remainder; clipped because rounding can leave -1e-16 where it is exactly zero.
    ss_abs = max(ss_total - ss_s - ss_a - ss_b - ss_ab - ss_as - ss_bs, 0.0)

    df_a, df_b = a - 1, b - 1
    effects = (
        _effect(factor_a, ss_a, df_a, ss_as, df_a * (n - 1), ss_total),
        _effect(factor_b, ss_b, df_b, ss_bs, df_b * (n - 1), ss_total),
        _effect(f"{factor_a} x {factor_b}", ss_ab, df_a * df_b, ss_abs, df_a * df_b * (n - 1), ss_total),
    )
    return AnovaTable(factor_a, factor_b, n, effects, ss_s)


def _effect(name: str, ss: float, df: float, ss_err: float, df_err: float, ss_total: float) -> Effect:
    from scipy import stats

    eta = ss / (ss + ss_err) if ss + ss_err > 0 else float("nan")
    # Error sums at rounding level of the total are zero: F would be a ratio of rounding noise.
    if ss_err <= 1e-12 * ss_total or ss_err == 0.0:
        # Every subject shows the same effect: F is infinite (or 0/0); report it as undefined.
        return Effect(name, ss, df, ss_err, df_err, float("nan"), float("nan"), eta,
                      note="no error variance (every subject shows the same effect): F undefined")
    f = (ss / df) / (ss_err / df_err)
    p = float(stats.f.sf(f, df, df_err))
    return Effect(name, ss, df, ss_err, df_err, float(f), p, eta)


@dataclass(frozen=True)
class NonInferiority:
    """Paired non-inferiority of ``treatment`` against ``reference`` (differences ``treatment - reference``)."""

    treatment: str
    reference: str
    n: int
    mean_difference: float
    standard_error: float
    lower_bound_95: float  # one-sided 95% lower confidence bound of the mean difference
    ci95: tuple[float, float]  # two-sided 95% confidence interval of the mean difference
    margins: tuple[float, ...]
    p_values: tuple[float, ...]  # one-tailed p for H0: mean difference <= -margin, per margin

    def non_inferior(self, margin: float, alpha: float = 0.05) -> bool:
        """Whether H0 (worse by at least ``margin``) is rejected at ``alpha`` (False when p is undefined)."""
        return bool(_shifted_t_p(self.mean_difference, self.standard_error, self.n, margin) < alpha)


DEFAULT_MARGINS: tuple[float, ...] = tuple(round(0.01 * k, 2) for k in range(11))


def non_inferiority(
    treatment: np.ndarray,
    reference: np.ndarray,
    margins: tuple[float, ...] = DEFAULT_MARGINS,
    treatment_name: str = "treatment",
    reference_name: str = "reference",
) -> NonInferiority:
    """One-tailed paired t-tests of non-inferiority with each margin (fractions, 0.1 = 10 points)."""
    from scipy import stats

    t = np.asarray(treatment, dtype=float)
    r = np.asarray(reference, dtype=float)
    if t.shape != r.shape or t.ndim != 1 or t.size < 2:
        raise ValueError(f"need two paired 1-D samples of equal length >= 2, got {t.shape} and {r.shape}")
    d = t - r
    n = d.size
    mean = float(d.mean())
    se = float(d.std(ddof=1) / np.sqrt(n))
    t95 = float(stats.t.ppf(0.95, n - 1))
    t975 = float(stats.t.ppf(0.975, n - 1))
    p_values = []
    for m in margins:
        if se > 1e-12 * max(1.0, abs(mean)):
            res = stats.ttest_rel(t + m, r, alternative="greater")
            p_values.append(float(res.pvalue))
        else:
            p_values.append(float("nan"))  # zero spread: undefined, not 0
    return NonInferiority(
        treatment=treatment_name,
        reference=reference_name,
        n=n,
        mean_difference=mean,
        standard_error=se,
        lower_bound_95=mean - t95 * se,
        ci95=(mean - t975 * se, mean + t975 * se),
        margins=tuple(float(m) for m in margins),
        p_values=tuple(p_values),
    )


def _shifted_t_p(mean: float, se: float, n: int, margin: float) -> float:
    """One-tailed p of H0 ``mean <= -margin`` from the mean, its standard error and n."""
    from scipy import stats

    shifted = mean + margin
    if not se > 1e-12 * max(1.0, abs(mean)):
        return float("nan")  # zero spread: the t statistic is undefined (see the module docstring)
    return float(stats.t.sf(shifted / se, n - 1))


@dataclass(frozen=True)
class MeanInterval:
    """A condition's mean over subjects with its two-sided 95% t-interval."""

    mean: float
    low: float
    high: float
    n: int


def mean_interval(values: np.ndarray, level: float = 0.95) -> MeanInterval:
    """Mean of the finite ``values`` and its t-interval; NaN bounds with fewer than two values."""
    from scipy import stats

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return MeanInterval(float("nan"), float("nan"), float("nan"), 0)
    mean = float(v.mean())
    if v.size < 2:
        return MeanInterval(mean, float("nan"), float("nan"), int(v.size))
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))
    return MeanInterval(mean, mean - half, mean + half, int(v.size))


#: Resamples of the users behind ``cluster_bootstrap_mean`` and their seed.
CLUSTER_RESAMPLES = 2000
CLUSTER_SEED = 0


def cluster_bootstrap_mean(per_user: np.ndarray, level: float = 0.95, resamples: int = CLUSTER_RESAMPLES,
                           seed: int = CLUSTER_SEED) -> MeanInterval:
    """Mean over users of one value per user (a success rate over its attempts, a mean time) and its
    percentile interval by bootstrap over users: attempts are clustered by user, so users, not
    attempts, are resampled (``resamples`` draws of the finite users with replacement, generator seeded
    with ``seed``). The interval lies within the users' range (a time interval stays above zero). NaN
    bounds with fewer than two users."""
    v = np.asarray(per_user, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return MeanInterval(float("nan"), float("nan"), float("nan"), 0)
    if v.size < 2:
        return MeanInterval(float(v.mean()), float("nan"), float("nan"), int(v.size))
    means = v[np.random.default_rng(seed).integers(0, v.size, (resamples, v.size))].mean(axis=1)
    low, high = np.percentile(means, [50.0 * (1.0 - level), 50.0 * (1.0 + level)])
    return MeanInterval(float(v.mean()), float(low), float(high), int(v.size))


# ----------------------------------------------------------------------------- exact tests and intervals

EXACT_MAX_N = 16  # up to this many pairs every sign arrangement is enumerated (65,536 rows)


@dataclass(frozen=True)
class ExactNonInferiority:
    """Paired sign-flip (randomisation) test of non-inferiority, per margin (fractions)."""

    treatment: str
    reference: str
    n: int
    mean_difference: float
    margins: tuple[float, ...]
    p_values: tuple[float, ...]  # one-tailed, H0: mean(treatment - reference) <= -margin
    arrangements: int  # sign arrangements the p-values are over (2^n when exact)
    exact: bool  # False: Monte Carlo over ``arrangements`` random sign vectors
    smallest_p: float  # the smallest p-value this n allows (2^-n exact, 1/(1+draws) Monte Carlo)

    def p_value(self, margin: float) -> float:
        for m, p in zip(self.margins, self.p_values):
            if abs(m - margin) < 1e-12:
                return p
        raise KeyError(f"margin {margin} was not tested; tested: {self.margins}")

    def non_inferior(self, margin: float, alpha: float = 0.05) -> bool:
        """Whether H0 (worse by at least ``margin``) is rejected at ``alpha``."""
        return bool(self.p_value(margin) < alpha)


def _sign_matrix(n: int, seed: int, draws: int) -> tuple[np.ndarray, bool]:
    """``(R, n)`` signs: every arrangement for ``n <= EXACT_MAX_N``, else ``draws`` seeded random ones."""
    if n <= EXACT_MAX_N:
        codes = np.arange(2**n, dtype=np.int64)[:, None] >> np.arange(n, dtype=np.int64)[None, :]
        return np.where(codes & 1, -1.0, 1.0), True
    rng = np.random.default_rng(seed)
    return rng.choice(np.array([-1.0, 1.0]), size=(draws, n)), False


def exact_non_inferiority(
    treatment: np.ndarray,
    reference: np.ndarray,
    margins: tuple[float, ...] = DEFAULT_MARGINS,
    treatment_name: str = "treatment",
    reference_name: str = "reference",
    seed: int = 0,
    draws: int = 65_535,
) -> ExactNonInferiority:
    """Sign-flip test of ``mean(treatment - reference) > -margin`` for each margin.

    For margin ``m`` the shifted differences ``s_i = d_i + m`` are, under H0 at its boundary,
    symmetric about 0, so every sign arrangement ``e_i s_i`` is equally likely; p is the share of
    arrangements whose mean is at least the observed mean (the observed arrangement counts, so
    ``p >= 2^-n``). Ties are compared with a tolerance of ``1e-12`` (rates of a few attempts tie).
    """
    t = np.asarray(treatment, dtype=float)
    r = np.asarray(reference, dtype=float)
    if t.shape != r.shape or t.ndim != 1 or t.size < 1:
        raise ValueError(f"need two paired 1-D samples of equal length >= 1, got {t.shape} and {r.shape}")
    if not (np.isfinite(t).all() and np.isfinite(r).all()):
        raise ValueError("scores must be finite")
    d = t - r
    n = d.size
    signs, exact = _sign_matrix(n, seed, draws)
    p_values = []
    for m in margins:
        s = d + m
        observed = s.mean()
        means = signs @ s / n
        hits = int(np.count_nonzero(means >= observed - 1e-12))
        p_values.append(hits / signs.shape[0] if exact else (1 + hits) / (1 + signs.shape[0]))
    rows = signs.shape[0]
    return ExactNonInferiority(
        treatment=treatment_name, reference=reference_name, n=n, mean_difference=float(d.mean()),
        margins=tuple(float(m) for m in margins), p_values=tuple(float(p) for p in p_values),
        arrangements=rows, exact=exact, smallest_p=1.0 / rows if exact else 1.0 / (1 + rows),
    )


@dataclass(frozen=True)
class Proportion:
    """A success proportion with its Wilson score interval (fractions in [0, 1])."""

    successes: int
    trials: int
    rate: float  # NaN with no trials
    low: float
    high: float


def wilson_interval(successes: int, trials: int, level: float = 0.95) -> Proportion:
    """Wilson score interval ``(p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``."""
    from scipy import stats

    k, n = int(successes), int(trials)
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= successes <= trials, got {k} of {n}")
    if n == 0:
        return Proportion(0, 0, float("nan"), float("nan"), float("nan"))
    z = float(stats.norm.ppf(0.5 + level / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # Clipped only against rounding (the interval lies inside [0, 1] by construction).
    return Proportion(k, n, p, float(max(0.0, centre - half)), float(min(1.0, centre + half)))


@dataclass(frozen=True)
class PairedComparison:
    """Two methods' paired per-session metrics: differences ``a - b``."""

    name_a: str
    name_b: str
    n: int  # pairs
    n_nonzero: int  # pairs whose difference is not zero (the sign and signed-rank tests use these)
    median_difference: float
    ci: tuple[float, float]  # distribution-free interval of the median difference
    ci_level: float  # its actual coverage (>= the level asked for; order statistics are discrete)
    a_better: int  # pairs with a < b when lower is better, a > b otherwise
    b_better: int
    sign_test_p: float  # two-sided exact binomial test of P(a better) = 1/2 over the nonzero pairs
    wilcoxon_p: float  # two-sided Wilcoxon signed-rank (scipy; exact for small n); NaN without nonzero pairs
    lower_is_better: bool


def paired_comparison(a: np.ndarray, b: np.ndarray, name_a: str = "a", name_b: str = "b",
                      level: float = 0.95, lower_is_better: bool = True) -> PairedComparison:
    """Paired comparison of two methods measured on the same sessions (``a``, ``b``: ``(n,)``).

    The interval is ``[d_(k), d_(n+1-k)]`` of the sorted differences with the largest ``k`` whose
    coverage ``1 - 2 P(Binom(n, 1/2) < k)`` is at least ``level`` (the whole range, and its coverage,
    when n is too small for the level). Pure apart from ``scipy.stats`` (binomial and Wilcoxon).
    """
    from scipy import stats

    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 1:
        raise ValueError(f"need two paired 1-D samples of equal length >= 1, got {x.shape} and {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("metrics must be finite")
    d = np.sort(x - y)
    n = d.size
    nonzero = d[d != 0.0]
    better_a = int(np.count_nonzero(nonzero < 0)) if lower_is_better else int(np.count_nonzero(nonzero > 0))
    better_b = nonzero.size - better_a
    sign_p = float(stats.binomtest(better_a, nonzero.size, 0.5).pvalue) if nonzero.size else 1.0
    if nonzero.size:
        wilcoxon_p = float(stats.wilcoxon(nonzero).pvalue)
    else:
        wilcoxon_p = float("nan")
    k, coverage = 1, 1.0 - 2.0 * float(stats.binom.cdf(0, n, 0.5))
    for candidate in range(2, n // 2 + 1):
        cov = 1.0 - 2.0 * float(stats.binom.cdf(candidate - 1, n, 0.5))
        if cov < level:
            break
        k, coverage = candidate, cov
    return PairedComparison(
        name_a=name_a, name_b=name_b, n=n, n_nonzero=int(nonzero.size), median_difference=float(np.median(d)),
        ci=(float(d[k - 1]), float(d[n - k])), ci_level=coverage, a_better=better_a, b_better=better_b,
        sign_test_p=sign_p, wilcoxon_p=wilcoxon_p, lower_is_better=lower_is_better,
    )


# ----------------------------------------------------------------------------- the paper's own statistics


@dataclass(frozen=True)
class PaperCheck:
    """One reported statistic of the paper, what it implies when recomputed, and the verdict."""

    quantity: str
    reported: str
    recomputed: str
    verdict: str


def paper_checks(users: int = 6, p_reported: float = 0.019, df_reported: int = 6, bound_points: float = -8.31,
                 difference_points: float = 9.5, margin_points: float = 10.0,
                 anova_df: tuple[int, int] = (1, 20)) -> tuple[PaperCheck, ...]:
    """Recompute the paper's non-inferiority and ANOVA degrees of freedom from its reported values.

    With mean difference ``d`` (UP trained - NP, points) and a reported bound ``L``: if ``L`` is the
    two-sided 95% lower limit, ``SE = (d - L) / t_.975(df)``; the one-tailed p at margin ``m`` is
    ``P(T_df > (d + m) / SE)``. Computed for df = n - 1 (a paired test of n users) and for the
    reported df, and for ``L`` read as a one-sided bound instead. A 2 x 2 within-subjects ANOVA of
    n users tests each effect on (1, n - 1) df; (1, 4n - 4) is the df of a between-subjects ANOVA
    of 4n independent scores.
    """
    from scipy import stats

    def p_at(df: int, two_sided: bool) -> float:
        quantile = stats.t.ppf(0.975 if two_sided else 0.95, df)
        se = (difference_points - bound_points) / quantile
        return float(stats.t.sf((difference_points + margin_points) / se, df))

    paired_df = users - 1
    p_two_paired, p_two_reported = p_at(paired_df, True), p_at(df_reported, True)
    p_one_paired = p_at(paired_df, False)
    within = (1, users - 1)
    between = (1, 4 * users - 4)
    return (
        PaperCheck("users", f"{users}", f"paired df = n - 1 = {paired_df}", "-"),
        PaperCheck(f"non-inferiority p (margin {margin_points:g} points)", f"{p_reported:g} with df {df_reported}",
                   f"{p_two_paired:.4f} with df {paired_df}, {p_two_reported:.4f} with df {df_reported} "
                   f"(from d = {difference_points:+g}, L = {bound_points:g} two-sided)",
                   f"reproduces with df {paired_df}" if round(p_two_paired, 3) == p_reported
                   and round(p_two_reported, 3) != p_reported else "does not reproduce exactly"),
        PaperCheck("lower bound of the difference", f"{bound_points:g} points",
                   f"as a one-sided 95% bound it would give p = {p_one_paired:.4f} (df {paired_df})",
                   "it is the two-sided 95% interval's limit" if round(p_one_paired, 3) != p_reported
                   and round(p_two_paired, 3) == p_reported else "ambiguous"),
        PaperCheck("ANOVA degrees of freedom", f"F({anova_df[0]},{anova_df[1]})",
                   f"2x2 within-subjects with {users} users: F{within}; between-subjects with {4 * users} scores: F{between}",
                   "not a repeated-measures df: that of a between-subjects ANOVA" if tuple(anova_df) == between
                   and tuple(anova_df) != within else "consistent" if tuple(anova_df) == within else "unexplained"),
    )
