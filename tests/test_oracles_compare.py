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


def test_summary_states_each_fronts_advantage_as_the_front_computed_it(session) -> None:
    won = [d for d in session.fronts if d.winner is not None and d.y == "visited_error"]
    assert won, "the case must have a front with a winner"
    for d in won:
        assert f"best visited error is {d.advantage:.3g} rad ({d.relative * 100:.0f} %)" in session.summary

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


def test_the_summary_says_when_fixed_width_is_lower(case) -> None:
    """Either family may win (summary_text's contract): here the matched-curvature rival has the lower
    visited error (0.2 against 0.3: by 0.1 rad, 0.1/0.3 = 33 %), fixed curvature wins at matched
    acceleration (0.3 against 0.4: 25 %), and fixed width dominates the front."""
    from retarget_cli.compare import ComparisonResult, Dominance, summary_text

    problem = case[0]
    metrics = [
        _metrics("fixed-curvature c=2", "fixed-curvature", 0.3, 2.5, 40.0, c=2.0),
        _metrics("fixed-width w=3 (matched curvature)", "fixed-width", 0.2, 2.5, 55.0, "matched-curvature", 3.0),
        _metrics("fixed-width w=5 (matched acceleration)", "fixed-width", 0.4, 3.5, 40.0, "matched-acceleration", 5.0),
    ]
    front = Dominance("visited_error", "max_curvature", {}, {"fixed-width": 3, "fixed-curvature": 1}, (1.0, 4.0),
                      "fixed-width", 0.05, 0.2, 1.0, 0.0)
    result = ComparisonResult(problem, [], metrics, np.zeros((0, N)), np.zeros(0, int), 0.0, {},
                              headline={"fixed-curvature": metrics[0].label, "matched-curvature": metrics[1].label,
                                        "matched-acceleration": metrics[2].label},
                              fronts=[front])
    assert summary_text(result) == (
        "At matched achieved curvature (2.5 vs 2.5 rad/rad^2) fixed-curvature c=2 has visited error 0.3 rad "
        "against 0.2 for fixed-width w=3: fixed width is lower by 0.1 rad (33 %); "
        "at matched peak offset acceleration (40 vs 40 rad/s^2) fixed-curvature c=2 has visited error 0.3 rad "
        "against 0.4 for fixed-width w=5: fixed curvature is lower by 0.1 rad (25 %); "
        "on the front of visited error against achieved curvature fixed width dominates: within the same "
        "achieved curvature (1-4 rad/rad^2) its best visited error is 0.05 rad (20 %) lower on average, lower at "
        "100 % of budgets and never higher, and it holds 3 of the 4 points on the joint front.")
    tie = dataclasses.replace(metrics[1], visited_error=0.3)
    result.metrics, result.fronts = [metrics[0], tie], []
    assert summary_text(result).startswith(
        "At matched achieved curvature (2.5 vs 2.5 rad/rad^2) fixed-curvature c=2 has visited error 0.3 rad "
        "against 0.3 for fixed-width w=3: neither is lower; no fixed width matches")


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
