"""compare-kernels metrics against an independent computation on a small constructed case (issue 14).

Every expected value here is worked out in the test: a 10-line NORMA loop and a kernel solve
written from CONVENTIONS section 1, numpy clipping and second differences, and the metric
definitions of the README read literally. Nothing is taken from ``retarget_cli.learner``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from retarget_cli.compare import (
    MATCH_TOLERANCE,
    ComparisonInput,
    LearnerSettings,
    MethodSpec,
    clamped_frames,
    compare_methods,
    compare_session,
    far_grid,
    fixed_width_metric,
    leave_one_out_errors,
    match_width,
    offset_targets,
    peak_acceleration,
)

N = 3  # robot joints
JOINTS = ("/a", "/b", "/c")
W = 4.0  # fixed width, 1/rad^2 (sigma = 0.5 rad)
C = 2.0  # fixed curvature bound
DT_NS = 10_000_000  # 100 Hz
G = np.array([[0.5, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.2, 0.0, 0.3]])  # (4, 3)
B = np.array([0.1, -0.1, 0.0])


class LinearPrior:
    """f_prior(x) = x G + b: NaN rows stay NaN (gaps)."""

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.atleast_2d(X) @ G + B


def kernel(X: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """(F, m): exp(-0.5 w_i |x - x_i|^2)."""
    d2 = ((X[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    return np.exp(-0.5 * widths[None, :] * d2)


def norma(x: np.ndarray, y: np.ndarray, policy: str, width: float = W) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Terms (centres, coefficients, widths) after each example, eta = 1, lambda = 0 (fixed width ``width``).

    Unnamed joints (NaN) take the current offset as target (residual 0).
    """
    centres, coefs, widths = np.zeros((0, 4)), np.zeros((0, N)), np.zeros(0)
    out = [(centres, coefs, widths)]
    for xi, yi in zip(x, y):
        current = kernel(xi[None], centres, widths) @ coefs if len(widths) else np.zeros((1, N))
        r = np.where(np.isfinite(yi), yi - current[0], 0.0)
        w = width if policy == "width" else min(C / np.linalg.norm(r), 1e4)
        centres, coefs, widths = np.vstack([centres, xi]), np.vstack([coefs, r]), np.append(widths, w)
        out.append((centres, coefs, widths))
    return out


def offset(terms, X: np.ndarray) -> np.ndarray:
    centres, coefs, widths = terms
    if len(widths) == 0:
        return np.zeros((X.shape[0], N))
    return kernel(X, centres, widths) @ coefs


def ridge_terms(x: np.ndarray, y: np.ndarray):
    """lambda = 0 batch solution: the interpolant K a = y (unnamed joints: target 0)."""
    filled = np.where(np.isfinite(y), y, 0.0)
    widths = np.full(len(x), W)
    a = np.linalg.solve(kernel(x, x, widths), filled)
    return x, a, widths


def error_norms(Q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-row |q - ref| over the joints ref defines; NaN where a row is undefined."""
    diff = np.where(np.isfinite(ref), Q - ref, 0.0)
    norms = np.linalg.norm(diff, axis=1)
    return np.where(np.isfinite(Q).all(axis=1) & np.isfinite(ref).any(axis=1), norms, np.nan)


def second_difference_peak(Q: np.ndarray) -> float:
    """Uniform 100 Hz grid: max |q[k+1] - 2 q[k] + q[k-1]| / dt^2 over frames whose neighbours are defined."""
    dt = DT_NS * 1e-9
    acc = (Q[2:] - 2 * Q[1:-1] + Q[:-2]) / dt ** 2
    ok = np.isfinite(acc).all(axis=1)
    return float(np.abs(acc[ok]).max())


@pytest.fixture(scope="module")
def case():
    # Three examples 1 rad apart (2 sigma): each one's kernel reaches the others (exp(-2) = 0.135),
    # so leaving one out changes the prediction at it. Example 2 does not name joint /c.
    x = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    q = np.array([[0.5, -0.35, 0.0], [0.55, 0.05, 0.3], [0.2, 0.7, np.nan]])
    y = q - LinearPrior().predict(x)
    # Frames: a loop through the workspace passing over every example, plus a far excursion, and a gap.
    s = np.linspace(0.0, 1.0, 301)
    frames = np.column_stack([
        1.6 * np.sin(2 * np.pi * s) ** 2 - 0.3,
        1.4 * np.sin(np.pi * s) * np.cos(3 * np.pi * s) ** 2,
        0.6 * np.sin(4 * np.pi * s),
        0.4 * np.cos(2 * np.pi * s),
    ])
    frames[140:144] = np.nan  # a tracking gap
    intended = frames @ G + B + np.column_stack([0.3 + 0.1 * frames[:, 0], 0.2 * np.ones(301), 0.1 * frames[:, 1]])
    limits = np.array([[-0.6, 0.5], [-0.25, 0.8], [-1.0, 1.0]])
    problem = ComparisonInput(
        joint_names=JOINTS, prior=LinearPrior(), example_x=x, example_targets=q,
        example_indices=np.array([10, 60, 200]), frames_x=frames,
        times_ns=np.arange(301, dtype=np.int64) * DT_NS, limits=limits, intended=intended,
        settings=LearnerSettings(learning_rate=1.0, regularization=0.0, max_width=1e4),
    )
    specs = [MethodSpec("prior"), MethodSpec("fixed-width", width=W), MethodSpec("fixed-curvature", curvature=C),
             MethodSpec("global-offset"), MethodSpec("batch-ridge", width=W)]
    result = compare_methods(problem, specs)
    return problem, x, q, y, frames, intended, limits, result


def _by_kind(result):
    return {m.kind: m for m in result.metrics}


def _final_terms(kind, x, y):
    if kind == "fixed-width":
        return norma(x, y, "width")
    if kind == "fixed-curvature":
        return norma(x, y, "curvature")
    raise AssertionError(kind)


def _oracle_offset(kind: str, x: np.ndarray, y: np.ndarray, X: np.ndarray) -> np.ndarray:
    """o(X) of each method trained on (x, y), written from the method definitions."""
    if kind == "prior":
        return np.zeros((X.shape[0], N))
    if kind == "global-offset":
        named = np.isfinite(y)
        mean = np.array([y[named[:, d], d].mean() if named[:, d].any() else 0.0 for d in range(N)])
        return np.tile(mean, (X.shape[0], 1))
    if kind == "batch-ridge":
        return offset(ridge_terms(x, y), X)
    return offset(_final_terms(kind, x, y)[-1], X)


KINDS = ("prior", "fixed-width", "fixed-curvature", "global-offset", "batch-ridge")


@pytest.mark.parametrize("kind", KINDS)
def test_loo_error_really_leaves_each_example_out(case, kind) -> None:
    problem, x, q, y, *_ , result = case
    errors = []
    for i in range(len(x)):
        keep = np.arange(len(x)) != i
        predicted = _oracle_offset(kind, x[keep], y[keep], x[i][None])[0]
        residual = np.where(np.isfinite(y[i]), y[i] - predicted, 0.0)
        errors.append(np.linalg.norm(residual))
    expected = float(np.mean(errors))
    assert _by_kind(result)[kind].loo_error == pytest.approx(expected, rel=1e-9, abs=1e-12)
    if kind != "prior":  # the case is built so that training on the example itself would be visible
        in_sample = np.mean([np.linalg.norm(np.where(np.isfinite(y[i]), y[i] - _oracle_offset(kind, x, y, x[i][None])[0], 0))
                             for i in range(len(x))])
        assert abs(expected - in_sample) > 0.01
    direct = leave_one_out_errors(MethodSpec(kind, width=W if "width" in kind or "ridge" in kind else None,
                                             curvature=C if kind == "fixed-curvature" else None),
                                  x, y, problem.settings)
    np.testing.assert_allclose(direct, errors, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_visited_error_and_trajectory_are_the_clamped_function_on_the_visited_frames(case, kind) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    f = LinearPrior().predict(frames) + _oracle_offset(kind, x, y, frames)
    expected = float(np.nanmean(error_norms(f, intended)))
    assert _by_kind(result)[kind].visited_error == pytest.approx(expected, rel=1e-9)
    label = next(m.label for m in result.metrics if m.kind == kind)
    np.testing.assert_allclose(result.trajectories[label], np.clip(f, limits[:, 0], limits[:, 1]), rtol=0, atol=1e-12)


def test_far_distance_is_the_75th_percentile_of_nearest_example_distances(case) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    ok = np.isfinite(frames).all(axis=1)
    nearest = np.array([min(np.linalg.norm(f - e) for e in x) for f in frames[ok]])
    assert result.far_distance == pytest.approx(np.quantile(nearest, 0.75), rel=1e-12)
    far = result.far_frames
    assert far.size >= 3 and far.size < ok.sum() // 4  # a few grid points, far fewer than the frames
    distance = np.array([min(np.linalg.norm(frames[k] - e) for e in x) for k in far])
    assert (distance > result.far_distance).all()
    np.testing.assert_array_equal(far, far_grid(frames, x, problem.grid_steps, result.far_distance))


@pytest.mark.parametrize("kind", KINDS)
def test_far_error_and_far_change_are_means_over_the_far_grid_only(case, kind) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    far = result.far_frames
    o = _oracle_offset(kind, x, y, frames)
    f = LinearPrior().predict(frames) + o
    m = _by_kind(result)[kind]
    assert m.far_error == pytest.approx(float(np.mean(error_norms(f[far], intended[far]))), rel=1e-9)
    assert m.far_change == pytest.approx(float(np.mean(np.linalg.norm(o[far], axis=1))), rel=1e-9, abs=1e-15)
    # the case tells the far grid from all frames: the means over all visited frames differ
    assert abs(float(np.nanmean(error_norms(f, intended))) - m.far_error) > 1e-3
    if kind in ("fixed-width", "fixed-curvature", "batch-ridge"):
        assert abs(float(np.nanmean(np.linalg.norm(o, axis=1))) - m.far_change) > 1e-3


@pytest.mark.parametrize("kind", KINDS)
def test_clamped_frames_counts_frames_not_frame_joint_pairs(case, kind) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    f = LinearPrior().predict(frames) + _oracle_offset(kind, x, y, frames)
    outside = (f < limits[:, 0]) | (f > limits[:, 1])  # NaN rows compare False
    expected = int(outside.any(axis=1).sum())
    assert _by_kind(result)[kind].clamped_frames == expected
    if kind == "fixed-width":  # several joints leave their limits in the same frames here
        assert outside.sum() > expected > 0
        assert clamped_frames(f, limits) == expected


@pytest.mark.parametrize("kind", KINDS)
def test_peak_acceleration_is_of_the_clamped_trajectory_and_offset_part_of_o_alone(case, kind) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    o = _oracle_offset(kind, x, y, frames)
    f = LinearPrior().predict(frames) + o
    clamped = np.clip(f, limits[:, 0], limits[:, 1])
    m = _by_kind(result)[kind]
    assert m.peak_acceleration == pytest.approx(second_difference_peak(clamped), rel=1e-6)
    if kind == "prior":
        assert m.peak_offset_acceleration == 0.0
    else:
        assert m.peak_offset_acceleration == pytest.approx(second_difference_peak(o), rel=1e-6)
    if kind == "fixed-width":  # clamping changes the peak here, so the two readings are told apart
        assert abs(second_difference_peak(clamped) - second_difference_peak(f)) > 0.05 * second_difference_peak(f)


def test_peak_acceleration_skips_frames_next_to_a_gap() -> None:
    t = np.arange(7, dtype=np.int64) * DT_NS
    Q = np.array([[0.0], [0.0], [0.0], [np.nan], [5.0], [5.0], [5.0]])
    assert peak_acceleration(Q, t) == 0.0  # the step across the gap is not a motion
    Q[5, 0] = 5.01  # a real bump between defined frames: 0.01 rad / (0.01 s)^2 = 100 rad/s^2 at frames 5 and 6
    assert peak_acceleration(Q, t) == pytest.approx(200.0, rel=1e-9)  # 5.00, 5.01, 5.00: 2 * 0.01 / 1e-4


def test_max_curvature_reach_and_examples_needed(case) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    m = _by_kind(result)
    # Fixed curvature: each term's curvature at its centre is |a_i| w_i = C; the sum of overlapping
    # terms reaches at least C (and is reported rather than assumed), fixed width's at least max |a_d| w.
    curv_terms = norma(x, y, "curvature")[-1]
    np.testing.assert_allclose(np.linalg.norm(curv_terms[1], axis=1) * curv_terms[2], C, rtol=1e-9)
    assert m["fixed-curvature"].max_curvature >= C * (1 - 1e-6)
    width_terms = norma(x, y, "width")[-1]
    assert m["fixed-width"].max_curvature >= np.abs(width_terms[1]).max() * W * (1 - 1e-6)
    assert m["prior"].max_curvature == 0.0 and m["global-offset"].max_curvature == 0.0
    factor = math.sqrt(2 * math.log(10))
    np.testing.assert_allclose(m["fixed-width"].reach, [factor / math.sqrt(W)] * 3, rtol=1e-12)
    np.testing.assert_allclose(m["fixed-curvature"].reach, factor / np.sqrt(curv_terms[2]), rtol=1e-9)
    assert all(r == math.inf for r in m["global-offset"].reach)
    # examples_needed: first k whose snapshot's visited error is at most half the prior's
    prior_error = np.nanmean(error_norms(LinearPrior().predict(frames), intended))
    for kind, policy in (("fixed-width", "width"), ("fixed-curvature", "curvature")):
        errs = [np.nanmean(error_norms(LinearPrior().predict(frames) + offset(t, frames), intended))
                for t in norma(x, y, policy)]
        expected = next((k for k, e in enumerate(errs) if e <= 0.5 * prior_error), None)
        assert m[kind].examples_needed == expected
    assert m["prior"].examples_needed is None


def test_log_grid_by_hand() -> None:
    from retarget_cli.compare import log_grid

    # [2^-3.5, 2^2.5] around 1 with ratio 2: 2^-4 .. 2^3, exactly the minimum of 8 points
    assert log_grid(1.0, 2 ** -3.5, 2 ** 2.5) == tuple(2.0 ** k for k in range(-4, 4))
    # [2^-3.2, 2^1.7] with ratio 2 is 2^-4 .. 2^2, 7 points, too few: ratio sqrt 2, 2^-3.5 .. 2^2 (12 points)
    assert log_grid(1.0, 2 ** -3.2, 2 ** 1.7) == pytest.approx(tuple(2.0 ** (k / 2) for k in range(-7, 5)), rel=1e-12)


def test_metrics_json_carries_the_far_grid_and_each_method_by_name(case) -> None:
    from retarget_cli.compare import metrics_json

    problem, x, q, y, frames, intended, limits, result = case
    doc = metrics_json(result)
    assert doc["far_grid"] == {"frames": int(result.far_frames.size), "far_distance": result.far_distance,
                               "steps": problem.grid_steps}
    assert doc["has_intended"] is True  # the case has an intended mapping
    by_kind = {m["kind"]: m for m in doc["methods"]}
    for m in result.metrics:
        assert by_kind[m.kind]["loo_error"] == m.loo_error and by_kind[m.kind]["far_change"] == m.far_change
        assert by_kind[m.kind]["clamped_frames"] == m.clamped_frames


# ----------------------------------------------------------------------------- sweeps, rivals, summary


@pytest.fixture(scope="module")
def session(case):
    """compare_session with given sweeps (out of order, one repeated), rivals, fronts and summary."""
    return compare_session(case[0], W, C, widths=[16.0, 1.0, 4.0, 16.0], curvatures=[8.0, 0.5, 2.0])


def test_compare_session_sweeps_exactly_the_widths_and_curvatures_it_is_given(session) -> None:
    """--widths / --curvature lists: those values, sorted, once each; not the default log grids."""
    assert session.grid.widths == (1.0, 4.0, 16.0) and session.grid.curvatures == (0.5, 2.0, 8.0)
    swept = [m.spec for m in session.methods if not m.spec.role]
    assert sorted(m.width for m in swept if m.kind == "fixed-width") == [1.0, 4.0, 16.0]
    assert sorted(m.curvature for m in swept if m.kind == "fixed-curvature") == [0.5, 2.0, 8.0]


def test_match_width_finds_the_same_width_searching_up_or_down(case) -> None:
    """The bracket is found by doubling from below or halving from above; either way the bisection
    ends within the tolerance of the target, at the same width (the metric grows with w here)."""
    problem = case[0]
    target = fixed_width_metric(problem, 3.0, "max_curvature", offset_targets(problem))
    up = match_width(problem, "max_curvature", target, start=0.4)
    down = match_width(problem, "max_curvature", target, start=40.0)
    for found in (up, down):
        assert found.width is not None
        assert abs(found.achieved - target) <= MATCH_TOLERANCE * target
    assert up.width == pytest.approx(3.0, rel=0.02) and down.width == pytest.approx(3.0, rel=0.02)


def test_peak_acceleration_of_a_trajectory_with_no_defined_neighbourhood_is_zero() -> None:
    """Every frame is a gap or next to one: no second difference is defined, so no acceleration."""
    t = np.arange(5, dtype=np.int64) * DT_NS
    Q = np.array([[0.0], [np.nan], [1.0], [np.nan], [0.0]])
    assert peak_acceleration(Q, t) == 0.0


def test_summary_states_each_band_of_the_matched_curve_as_the_curve_computed_it(session) -> None:
    """Every band's verdict and curvature span is in the summary, and only the curve's bands say
    "lower" (a family is lower only where its interval excludes zero)."""
    from retarget_cli.compare import CURVE_ROLES, _band_words

    curve = session.curve
    for role in CURVE_ROLES:
        for band in curve.bands(role):
            assert _band_words(band) in session.summary
            inside = [p for p in curve.of(role) if band.low <= p.curvature <= band.high]
            for p in inside:
                expected = ("fixed curvature lower" if p.high < 0 else "fixed width lower" if p.low > 0
                            else "no difference shown")
                assert p.verdict == band.verdict == expected

def test_far_threshold_of_a_single_example_is_the_75th_percentile_of_its_distances(case) -> None:
    problem, x, q, y, frames, intended, limits, result = case
    ok = np.isfinite(frames).all(axis=1)
    distances = np.linalg.norm(frames[ok] - x[0], axis=1)  # one example: its distance is the nearest
    expected = float(np.quantile(distances, 0.75))
    assert expected > 0.5
    from retarget_cli.compare import far_threshold

    assert far_threshold(frames, x[:1]) == pytest.approx(expected, rel=1e-12)
    one = dataclasses.replace(problem, example_x=x[:1], example_targets=q[:1], example_indices=np.array([10]))
    single = compare_methods(one, [MethodSpec("prior")])
    assert single.far_distance == pytest.approx(expected, rel=1e-12)
    assert (np.linalg.norm(frames[single.far_frames] - x[0], axis=1) > expected).all()


def test_an_explicit_far_distance_is_the_far_grid_s_distance(case) -> None:
    """--far-distance given: the far grid keeps the grid frames farther than it from every example,
    whatever the default percentile would be."""
    problem, x, q, y, frames, intended, limits, result = case
    ok = np.isfinite(frames).all(axis=1)
    nearest = np.array([min(np.linalg.norm(f - e) for e in x) for f in frames[ok]])
    beyond = float(nearest.max()) + 0.1  # farther than any visited frame is from its nearest example
    far = compare_methods(dataclasses.replace(problem, far_distance=beyond), [MethodSpec("fixed-width", width=W)])
    assert far.far_distance == beyond and far.far_frames.size == 0
    assert far.metrics[0].far_change is None and far.metrics[0].far_error is None
    # Half the default distance: the grid frames between it and the default are kept too.
    half = 0.5 * result.far_distance
    near = compare_methods(dataclasses.replace(problem, far_distance=half), [MethodSpec("prior")])
    distance = np.array([min(np.linalg.norm(frames[k] - e) for e in x) for k in near.far_frames])
    assert near.far_distance == half and (distance > half).all()
    assert ((distance > half) & (distance <= result.far_distance)).any()
    assert set(result.far_frames) < set(near.far_frames)


def _metrics(label: str, kind: str, visited: float, curvature: float, acceleration: float, role: str = "",
             width: float | None = None, c: float | None = None):
    from retarget_cli.compare import MethodMetrics

    return MethodMetrics(label=label, kind=kind, width=width, curvature=c, loo_error=None, visited_error=visited,
                         far_error=None, far_change=None, max_curvature=curvature, peak_acceleration=0.0,
                         peak_offset_acceleration=acceleration, reach=(), clamped_frames=0, examples_needed=None,
                         role=role)


def _point(role: str, c: float, diff: float, low: float, high: float, verdict: str):
    from retarget_cli.compare import CurvePoint

    return CurvePoint(role, c, 2.0 * c, 10.0 * c, 3.0 * c, 2.0 * c, 0.3, 0.3 - diff, diff, low, high, verdict)


def test_the_summary_says_when_fixed_width_is_lower_and_where_no_difference_is_shown(case) -> None:
    """Either family may win (summary_text's contract), per band of curvatures: a hand-made curve
    where fixed curvature is lower at c = 1-2, no difference is shown at 4 and fixed width is lower at
    8-16 (by 0.02-0.05 rad), against the matched-curvature rival only."""
    from retarget_cli.compare import ComparisonResult, MatchedCurve, summary_text

    problem = case[0]
    points = (_point("matched-curvature", 1.0, -0.03, -0.05, -0.01, "fixed curvature lower"),
              _point("matched-curvature", 2.0, -0.01, -0.02, -0.001, "fixed curvature lower"),
              _point("matched-curvature", 4.0, 0.01, -0.01, 0.03, "no difference shown"),
              _point("matched-curvature", 8.0, 0.02, 0.01, 0.04, "fixed width lower"),
              _point("matched-curvature", 16.0, 0.05, 0.02, 0.08, "fixed width lower"))
    curve = MatchedCurve("visited_error", 100, 0, 0.95, 1.0, 0.0, points)
    result = ComparisonResult(problem, [], [], np.zeros((0, N)), np.zeros(0, int), 0.0, {}, curve=curve)
    E = problem.example_x.shape[0]
    assert summary_text(result) == (
        f"Against the fixed width matched on achieved curvature (visited-error difference, 95% bootstrap interval "
        f"over the {E} examples, 100 resamples): fixed curvature lower for c = 1-2 (by 0.01-0.03 rad; intervals "
        "within [-0.05, -0.001]), no difference shown for c = 4, fixed width lower for c = 8-16 (by 0.02-0.05 rad; "
        "intervals within [0.01, 0.08]).")
    # the same curve at a second setting where c = 4 turns: the flip is named with both verdicts
    other = MatchedCurve("visited_error", 100, 0, 0.95, 0.5, 0.2,
                         points[:2] + (_point("matched-curvature", 4.0, 0.03, 0.01, 0.05, "fixed width lower"),)
                         + points[3:])
    result.sensitivity = (other,)
    assert summary_text(result).endswith(
        "; at matched achieved curvature the verdict changes with the settings for c = 4 (eta=1 lambda=0: no "
        "difference shown, eta=0.5 lambda=0.2: fixed width lower).")
    result.sensitivity = (dataclasses.replace(other, points=points),)
    assert summary_text(result).endswith("; at matched achieved curvature the verdicts hold at every setting tried "
                                         "(eta=1 lambda=0, eta=0.5 lambda=0.2).")


def test_no_match_is_sought_for_a_target_that_is_zero_or_undefined(case) -> None:
    """match_width returns at once (no training) when the target is not a finite number > 0 or the
    start width is not > 0: a session without examples has no matched rivals."""
    from retarget_cli.compare import Match, matched_rivals

    problem = case[0]
    assert match_width(problem, "max_curvature", 0.0, 4.0) == Match("max_curvature", 0.0, None, None, 0)
    assert match_width(problem, "peak_offset_acceleration", -1.0, 4.0) == Match("peak_offset_acceleration", -1.0,
                                                                                 None, None, 0)
    assert match_width(problem, "max_curvature", 2.0, 0.0) == Match("max_curvature", 2.0, None, None, 0)
    undefined = match_width(problem, "max_curvature", math.inf, 4.0)
    assert (undefined.target, undefined.width, undefined.achieved, undefined.evaluations) == (math.inf, None, None, 0)
    assert undefined.relative_error is None
    empty = dataclasses.replace(problem, example_x=np.zeros((0, 4)), example_targets=np.zeros((0, N)),
                                example_indices=np.zeros(0, int))
    rivals = matched_rivals(empty, C)
    assert rivals.matched_curvature == Match("max_curvature", 0.0, None, None, 0)
    assert rivals.matched_acceleration == Match("peak_offset_acceleration", 0.0, None, None, 0)
    assert rivals.first_kernel is None and rivals.specs() == []


def test_the_matched_rivals_json_block_by_hand(case) -> None:
    """Rivals.as_dict (compare-kernels --json 'rivals'): each key holds the documented quantity,
    recomputed here with the test's own NORMA loop and second differences."""
    from retarget_cli.compare import matched_rivals

    problem, x, q, y, frames, intended, limits, result = case
    d = matched_rivals(problem, C).as_dict()
    assert set(d) == {"curvature", "reference_max_curvature", "reference_peak_offset_acceleration",
                      "matched_curvature", "matched_acceleration", "first_kernel_width"}
    assert d["curvature"] == C
    assert d["first_kernel_width"] == float(f"{C / np.linalg.norm(y[0]):.4g}")  # c / |a_1|, 4 digits
    reference = second_difference_peak(offset(norma(x, y, "curvature")[-1], frames))
    assert d["reference_peak_offset_acceleration"] == pytest.approx(reference, rel=1e-6)
    keys = {"metric", "target", "width", "achieved", "relative_error", "evaluations"}
    acc, curv = d["matched_acceleration"], d["matched_curvature"]
    assert set(acc) == keys and set(curv) == keys
    assert acc["metric"] == "peak_offset_acceleration" and acc["target"] == d["reference_peak_offset_acceleration"]
    assert acc["achieved"] == pytest.approx(second_difference_peak(offset(norma(x, y, "width", acc["width"])[-1], frames)),
                                            rel=1e-6)
    assert curv["metric"] == "max_curvature" and curv["target"] == d["reference_max_curvature"]
    a = norma(x, y, "width", curv["width"])[-1][1]
    assert curv["achieved"] >= np.abs(a).max() * curv["width"] * (1 - 1e-6)  # at least one term's own peak
    for m in (acc, curv):
        assert m["width"] == float(f"{m['width']:.4g}") and m["evaluations"] > 1
        assert m["relative_error"] == pytest.approx(abs(m["achieved"] - m["target"]) / m["target"], rel=1e-12)
        assert m["relative_error"] <= 0.02  # the contract


def test_fixed_width_metric_names_the_valid_metrics(case) -> None:
    with pytest.raises(ValueError) as err:
        fixed_width_metric(case[0], W, "loo_error")
    assert str(err.value) == "metric 'loo_error'; valid: max_curvature, peak_offset_acceleration"


# ----------------------------------------------------------------------------- the matched curve


def _visited_by_hand(problem, terms) -> float:
    """Mean over defined frames of |prior + o - intended| (unclamped, as visited_error reads)."""
    q = problem.prior.predict(problem.frames_x) + offset(terms, problem.frames_x)
    return float(np.nanmean(error_norms(q, problem.intended)))


def test_matched_curve_interval_is_scipys_bca_of_the_error_difference_by_an_independent_norma(case) -> None:
    """At c = C: the point estimate and the BCa interval of (visited error of fixed curvature c) - (of the
    matched width), with the statistic rebuilt from the 10-line NORMA over the same seeded resamples."""
    from scipy.stats import bootstrap

    from retarget_cli.compare import matched_curve

    problem, x, q, y = case[:4]
    curve = matched_curve(problem, [C], resamples=60, seed=3)
    for point in curve.points:
        assert point.width is not None

        @np.errstate(divide="ignore")  # a repeated example leaves residual 0: width capped at 1e4
        def statistic(rows):
            rows = np.sort(rows)
            fc = _visited_by_hand(problem, norma(x[rows], y[rows], "curvature")[-1])
            return fc - _visited_by_hand(problem, norma(x[rows], y[rows], "width", width=point.width)[-1])

        everything = np.arange(len(x))
        assert point.difference == pytest.approx(statistic(everything), abs=1e-9)
        assert point.error_curvature == pytest.approx(_visited_by_hand(problem, norma(x, y, "curvature")[-1]), abs=1e-9)
        expected = bootstrap((everything,), statistic, n_resamples=60, vectorized=False, method="BCa",
                             confidence_level=0.95, random_state=np.random.default_rng(3)).confidence_interval
        assert (point.low, point.high) == pytest.approx((expected.low, expected.high), abs=1e-9)
        verdict = ("fixed curvature lower" if point.high < 0 else "fixed width lower" if point.low > 0
                   else "no difference shown")
        assert point.verdict == verdict


def test_curve_bands_are_the_runs_of_equal_verdicts() -> None:
    from retarget_cli.compare import curve_bands

    verdicts = ["no difference shown", "fixed curvature lower", "fixed curvature lower", "fixed width lower",
                "no difference shown", "no difference shown"]
    points = [_point("matched-curvature", 2.0 ** k, 0.01 * k, 0.01 * k - 0.005, 0.01 * k + 0.005, v)
              for k, v in enumerate(verdicts)]
    bands = curve_bands(points[::-1])  # any order in, ascending c out
    assert [(b.low, b.high, b.verdict, b.points) for b in bands] == [
        (1.0, 1.0, verdicts[0], 1), (2.0, 4.0, verdicts[1], 2), (8.0, 8.0, verdicts[3], 1), (16.0, 32.0, verdicts[4], 2)]
    assert bands[1].difference == pytest.approx((0.01, 0.02)) and bands[1].interval == pytest.approx((0.005, 0.025))


def test_plateau_grids_extend_each_end_until_one_more_step_is_flat(case) -> None:
    """Each extended end: the last step changes that family's visited error by at most the tolerance
    (recomputed by the independent NORMA), the points added continue the grid's own ratio, and an end
    that stops short says why (the next point would pass max_width)."""
    from retarget_cli.compare import PLATEAU_TOLERANCE, SweepGrid, plateau_grids

    problem, x, q, y = case[:4]
    start = SweepGrid((2.0, 4.0, 8.0), (1.0, 2.0, 4.0), (), W, C)
    grid, ends = plateau_grids(problem, start)

    def error(family, value):
        if family == "fixed-width":
            return _visited_by_hand(problem, norma(x, y, "width", width=value)[-1])
        global C
        saved, C = C, value  # the oracle's curvature bound
        try:
            return _visited_by_hand(problem, norma(x, y, "curvature")[-1])
        finally:
            C = saved

    for family, values, first in (("fixed-width", grid.widths, start.widths), ("fixed-curvature", grid.curvatures,
                                                                              start.curvatures)):
        steps = np.diff(np.log2(values))
        inside = (np.asarray(values[:-1]) >= first[0]) & (np.asarray(values[1:]) <= first[-1])
        np.testing.assert_allclose(steps[inside], 1.0)  # the start grid's ratio 2 ...
        np.testing.assert_allclose(steps[~inside], 2.0)  # ... extended by its square at both ends
        assert set(first) <= set(values)
        for end in (e for e in ends if e.family == family):
            a, b = (values[0], values[1]) if end.end == "low" else (values[-1], values[-2])
            change = abs(error(family, a) - error(family, b))
            assert end.change == pytest.approx(change, abs=1e-9)
            if end.plateau:
                assert change <= PLATEAU_TOLERANCE and end.stopped == "plateau"
            else:
                assert end.stopped in ("limit", "steps")
                if end.stopped == "limit":
                    nxt = a * 4.0 if end.end == "high" else a / 4.0
                    assert nxt > problem.settings.max_width or nxt < 1e-4


def test_verdicts_per_band_do_not_change_when_the_grids_are_extended() -> None:
    """The bundled UP sample: the matched curve over c = 2, 4 and over that grid extended two steps
    at each end; every shared curvature keeps its interval and verdict (each c sees the same seeded
    resamples), so the bands of the narrow grid are the wide grid's bands cut to its range."""
    from pathlib import Path

    from retarget_cli.commands.common import load_inputs
    from retarget_cli.commands.compare import build_problem
    from retarget_cli.compare import CURVE_ROLES, matched_curve
    from retarget_cli.retargeter import TrainingSettings

    sample = Path(__file__).resolve().parents[1] / "sample_logs" / "herb_unnatural.mcap"
    if not sample.is_file():
        pytest.skip("bundled sample missing")
    inputs = load_inputs(sample, None, None)
    problem, _ = build_problem(inputs, TrainingSettings.from_kernel_defaults(inputs.config.kernel))
    narrow = matched_curve(problem, [2.0, 4.0], resamples=20, seed=0)
    wide = matched_curve(problem, [0.5, 1.0, 2.0, 4.0, 8.0], resamples=20, seed=0)
    for role in CURVE_ROLES:
        shared = {p.curvature: p for p in wide.of(role) if 2.0 <= p.curvature <= 4.0}
        assert [dataclasses.astuple(p) for p in narrow.of(role)] == [dataclasses.astuple(shared[c]) for c in (2.0, 4.0)]
        cut = [(max(b.low, 2.0), min(b.high, 4.0), b.verdict) for b in wide.bands(role) if b.high >= 2.0 and b.low <= 4.0]
        assert [(b.low, b.high, b.verdict) for b in narrow.bands(role)] == cut
