"""compare-kernels metrics against an independent computation on a small constructed case (issue 14).

Every expected value here is worked out in the test: a 10-line NORMA loop and a kernel solve
written from CONVENTIONS section 1, numpy clipping and second differences, and the metric
definitions of the README read literally. Nothing is taken from ``retarget_cli.learner``.
"""

from __future__ import annotations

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


def norma(x: np.ndarray, y: np.ndarray, policy: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Terms (centres, coefficients, widths) after each example, eta = 1, lambda = 0.

    Unnamed joints (NaN) take the current offset as target (residual 0).
    """
    centres, coefs, widths = np.zeros((0, 4)), np.zeros((0, N)), np.zeros(0)
    out = [(centres, coefs, widths)]
    for xi, yi in zip(x, y):
        current = kernel(xi[None], centres, widths) @ coefs if len(widths) else np.zeros((1, N))
        r = np.where(np.isfinite(yi), yi - current[0], 0.0)
        w = W if policy == "width" else min(C / np.linalg.norm(r), 1e4)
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
        assert f"its best visited error is {d.advantage:.3g} rad ({d.relative * 100:.0f} %)" in session.summary
