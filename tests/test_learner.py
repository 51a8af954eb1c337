"""Properties of the offset learner (issue 3, CONVENTIONS section 1) that users rely on."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from retarget_cli.errors import RetargetError
from retarget_cli.learner import (
    FixedCurvature,
    FixedWidth,
    LearnerParameterError,
    OffsetLearner,
    curvature_report,
    hessians,
    make_policy,
    max_curvature,
    second_derivatives,
)

C = 2.0  # curvature bound used throughout


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _pair(distance: float, sign: float, d_in: int = 1, direction: np.ndarray | None = None) -> OffsetLearner:
    """Two terms of coefficient +-1 and width c (so |a| w = c, sigma = 1/sqrt(c)) at `distance` sigma."""
    sigma = 1.0 / math.sqrt(C)
    u = np.eye(d_in)[0] if direction is None else direction / np.linalg.norm(direction)
    centres = np.stack([np.zeros(d_in), distance * sigma * u]) + 0.3
    return OffsetLearner.from_terms(centres, np.array([[1.0], [sign]]), np.array([C, C]), FixedCurvature(C))


# ------------------------------------------------------------------------------- one update, NORMA


@pytest.mark.parametrize("eta", [1.0, 0.4])
def test_one_update_from_zero_places_eta_residual_with_curvature_c(eta: float) -> None:
    x0, y = np.array([0.2, -0.4, 1.1, 0.5]), np.array([-0.3])
    learner = OffsetLearner(FixedCurvature(C), learning_rate=eta)
    report = learner.update(x0, y)
    np.testing.assert_allclose(report.coefficient, eta * y)
    np.testing.assert_allclose(learner.predict(x0[None]), [eta * y], rtol=1e-14)
    H = hessians(learner, x0)[0, 0]
    # Hessian at the centre is -a*w*I: magnitude c in every direction, sign opposite to a (a < 0: +c)
    np.testing.assert_allclose(H, C * np.eye(4), rtol=1e-12)
    assert report.curvature == pytest.approx(C)
    assert report.width == pytest.approx(C / (eta * 0.3))


def test_vector_mode_one_width_from_the_coefficient_norm() -> None:
    y = np.array([0.3, -0.4, 0.0, 1.2])
    learner = OffsetLearner(FixedCurvature(C))
    learner.update(np.zeros(2), y)
    w = learner.widths
    assert w.shape == (1,)
    assert w[0] == pytest.approx(C / np.linalg.norm(y))
    per_joint = -np.array([hessians(learner, np.zeros(2))[0, j, 0, 0] for j in range(4)])
    np.testing.assert_allclose(per_joint, y * w[0])  # joint j: a_j * w, all |.| <= c
    assert np.abs(per_joint).max() <= C and np.linalg.norm(per_joint) == pytest.approx(C)


@pytest.mark.parametrize("policy", [FixedWidth(4.0), FixedCurvature(C), FixedCurvature(C, per_joint=True)])
def test_eta_one_lambda_zero_reproduces_each_newest_example(policy) -> None:
    rng = _rng(1)
    learner = OffsetLearner(policy, learning_rate=1.0, regularization=0.0)
    for _ in range(25):
        x, y = rng.uniform(-1, 1, 4), rng.normal(size=7)
        learner.update(x, y)
        np.testing.assert_allclose(learner.predict(x[None])[0], y, atol=1e-12)
        np.testing.assert_allclose(learner.predict_one(x), y, atol=1e-12)


def test_fixed_width_equals_plain_norma_reference() -> None:
    rng = _rng(2)
    eta, lam, w = 0.6, 0.3, 3.0
    X, Y = rng.uniform(-1, 1, (30, 3)), rng.normal(size=(30, 2))
    learner = OffsetLearner(FixedWidth(w), learning_rate=eta, regularization=lam)
    centres, coefs = [], []  # independent reference: the textbook loop
    for x, y in zip(X, Y):
        o = sum((a * math.exp(-0.5 * w * float(np.sum((x - c) ** 2))) for c, a in zip(centres, coefs)), np.zeros(2))
        coefs = [(1 - eta * lam) * a for a in coefs]
        centres.append(x)
        coefs.append(eta * (y - o))
        learner.update(x, y)
    np.testing.assert_allclose(learner.coefficients, np.array(coefs), atol=1e-13)
    Q = rng.uniform(-1.5, 1.5, (200, 3))
    ref = np.array([sum(a * math.exp(-0.5 * w * float(np.sum((q - c) ** 2))) for c, a in zip(centres, coefs)) for q in Q])
    np.testing.assert_allclose(learner.predict(Q), ref, atol=1e-12)


def test_per_joint_mode_equals_independent_scalar_learners() -> None:
    rng = _rng(3)
    X, Y = rng.uniform(-1, 1, (20, 4)), rng.normal(size=(20, 3)) * [0.1, 1.0, 3.0]
    joint = OffsetLearner(FixedCurvature(C, per_joint=True), learning_rate=0.8, regularization=0.1)
    scalars = [OffsetLearner(FixedCurvature(C), learning_rate=0.8, regularization=0.1) for _ in range(3)]
    for x, y in zip(X, Y):
        joint.update(x, y)
        for j, s in enumerate(scalars):
            s.update(x, y[j : j + 1])
    assert joint.widths.shape == (20, 3)
    Q = rng.uniform(-1.5, 1.5, (300, 4))
    expected = np.column_stack([s.predict(Q)[:, 0] for s in scalars])
    np.testing.assert_allclose(joint.predict(Q), expected, atol=1e-12)
    np.testing.assert_allclose(joint.widths, np.column_stack([s.widths for s in scalars]))


def test_decay_scales_an_old_centres_curvature() -> None:
    eta, lam, m = 0.5, 0.2, 7
    learner = OffsetLearner(FixedCurvature(C), learning_rate=eta, regularization=lam)
    x0 = np.zeros(2)
    learner.update(x0, [0.8])
    for i in range(m):  # far away: no influence on the old centre, nor it on them
        learner.update(np.array([50.0 * (i + 1), 0.0]), [0.5])
    curv = -hessians(learner, x0)[0, 0, 0, 0]
    assert curv == pytest.approx(C * (1 - eta * lam) ** m, rel=1e-12)


# ----------------------------------------------------------------------------------- curvature


def test_separated_examples_keep_the_bound() -> None:
    rng = _rng(4)
    targets = rng.normal(size=(12, 7)) * 0.5
    sigma_max = math.sqrt(np.linalg.norm(targets, axis=1).max() / C)
    grid = np.array([[i, j, k % 2, k // 2] for i in range(3) for j in range(2) for k in range(2)], float)
    X = grid * 6.05 * sigma_max + rng.uniform(-1, 1, 4)
    learner = OffsetLearner(FixedCurvature(C))
    for x, y in zip(X, targets):
        learner.update(x, y)
    d = np.linalg.norm(X[:, None] - X[None], axis=2) + np.eye(12) * 1e9
    assert d.min() >= 6 * learner.sigmas.max()  # the premise holds
    report = curvature_report(learner)
    assert report.value <= C * (1 + 1e-6)
    # what is found is the largest lone term's own curvature |a_j| w (< c per joint in vector mode)
    own = (np.abs(learner.coefficients) * learner.widths[:, None]).max()
    assert report.value == pytest.approx(own, rel=1e-6)
    assert not report.exceeds
    assert max_curvature(learner) == report.value


@pytest.mark.parametrize(
    "distance, sign, expected",
    [(0.0, 1.0, 2.0), (1.0, 1.0, 1.3237), (math.sqrt(3.0), -1.0, 1.4463)],
)
def test_close_examples_exceed_the_bound_as_tabulated(distance: float, sign: float, expected: float) -> None:
    report = curvature_report(_pair(distance, sign))
    assert report.ratio == pytest.approx(expected, abs=2e-4)
    assert report.exceeds


def test_close_pair_in_four_dimensions_peaks_across_the_line_joining_them() -> None:
    u = np.array([1.0, -2.0, 0.5, 1.0]) / math.sqrt(6.25)
    learner = _pair(1.0, 1.0, d_in=4, direction=u)
    # along the line joining the centres: the 1-D table's 1.32c
    assert curvature_report(learner, directions=u).ratio == pytest.approx(1.3237, abs=2e-4)
    # across it, at the midpoint, both bumps add their -a*w*k: 2 exp(-1/8) c = 1.765c (not in the
    # CONVENTIONS table, which is 1-D); the default (all directions) must find it
    report = curvature_report(learner)
    assert report.ratio == pytest.approx(2 * math.exp(-1 / 8), rel=1e-6)
    assert abs(report.direction @ u) < 1e-3
    # the midpoints of close centres are start points: found even without the climb
    assert curvature_report(learner, search=False).ratio == pytest.approx(2 * math.exp(-1 / 8), rel=1e-9)
    np.testing.assert_allclose(report.point, learner.centres.mean(axis=0), atol=1e-4)


def test_online_close_examples_are_reported_above_the_bound() -> None:
    learner = OffsetLearner(FixedCurvature(C))
    learner.update(np.zeros(4), [0.0, 0.6, 0, 0, 0, 0, 0])
    learner.update(np.full(4, 0.05), [0.0, 1.4, 0, 0, 0, 0, 0])  # same direction, near: adds a bump
    report = curvature_report(learner)
    assert report.exceeds and report.joint == 1 and report.value > 1.2 * C


def test_larger_residuals_give_wider_kernels() -> None:
    widths = []
    for r in (0.01, 0.1, 0.5, 1.0, 3.0):
        learner = OffsetLearner(FixedCurvature(C))
        report = learner.update(np.zeros(4), [r, 0.0])
        widths.append(report.width)
        assert report.sigma == pytest.approx(math.sqrt(r / C))
    assert all(a > b for a, b in zip(widths, widths[1:]))


def test_scaling_inputs_and_curvature_leaves_the_offset_unchanged() -> None:
    rng = _rng(5)
    X, Y, s = rng.uniform(-1, 1, (15, 4)), rng.normal(size=(15, 7)) * 0.4, 3.7
    a = OffsetLearner(FixedCurvature(C, max_width=1e4), learning_rate=0.9, regularization=0.05)
    b = OffsetLearner(FixedCurvature(C / s**2, max_width=1e4 / s**2), learning_rate=0.9, regularization=0.05)
    for x, y in zip(X, Y):
        a.update(x, y)
        b.update(s * x, y)
    Q = rng.uniform(-1.5, 1.5, (500, 4))
    np.testing.assert_allclose(b.predict(s * Q), a.predict(Q), atol=1e-12)


@pytest.mark.parametrize("per_joint", [False, True])
def test_zero_tiny_and_huge_residuals_never_give_nan_or_inf(per_joint: bool) -> None:
    learner = OffsetLearner(FixedCurvature(C, max_width=1e4, per_joint=per_joint))
    reports = []
    for i, r in enumerate([0.0, 1e-300, 5e-324, 1e-8, 1e100, 1e200, 0.0]):
        reports.append(learner.update(np.array([3.0 * i, 0.0]), [r, -r]))
    zero = reports[0]
    assert zero.capped and np.all(zero.coefficient == 0) and np.all(np.asarray(zero.width) == 1e4)
    assert learner.n_terms == 7  # a zero correction still appends its (inert) term
    for tiny in reports[1:4]:  # c/|a| above max_width: capped there, curvature below the bound
        assert tiny.capped and np.all(np.asarray(tiny.width) == 1e4) and tiny.curvature < C
    for arr in (learner.widths, learner.sigmas, learner.coefficients):
        assert np.isfinite(arr).all() and (learner.widths > 0).all()
    Q = np.random.default_rng(6).uniform(-5, 25, (200, 2))
    assert np.isfinite(learner.predict(Q)).all()
    assert all(np.isfinite(r.sigma).all() and math.isfinite(r.curvature) for r in reports)
    assert math.isfinite(curvature_report(learner).value)


def test_a_correction_exactly_at_the_cap_gets_max_width_and_is_reported_capped() -> None:
    # |a| * max_width == c exactly (binary-exact numbers): the bound rule's width c/|a| equals the cap.
    # The cap applies when |a| <= c / max_width (its definition; batch and per-joint modes use the same
    # inclusive test), so the width is max_width, the term's curvature is c, and the report says capped.
    # Vector mode, one output: |a| = 0.5, max_width = 4, c = 2.
    report = OffsetLearner(FixedCurvature(2.0, max_width=4.0)).update(np.zeros(2), [0.5])
    assert (report.width, report.capped, report.floored, report.curvature) == (4.0, True, False, 2.0)
    # two outputs: ||(0.375, -0.5)|| = 0.625 exactly (a 3-4-5 triangle), max_width = 2, c = 1.25
    assert 0.375**2 + 0.5**2 == 0.625**2 and 0.625 * 2.0 == 1.25
    report = OffsetLearner(FixedCurvature(1.25, max_width=2.0)).update(np.zeros(2), [0.375, -0.5])
    assert (report.width, report.capped, report.floored) == (2.0, True, False)
    # the same example in per-joint mode (each joint its own scalar rule) and in a batch fit say the same
    per_joint = OffsetLearner(FixedCurvature(2.0, max_width=4.0, per_joint=True)).update(np.zeros(2), [0.5])
    assert per_joint.capped and np.asarray(per_joint.width).tolist() == [4.0]
    batch = OffsetLearner.fit_batch(np.zeros((1, 2)), np.array([[0.5]]), FixedCurvature(2.0, max_width=4.0))
    assert batch.fit_info.n_capped == 1 and batch.widths.tolist() == [4.0]


@pytest.mark.parametrize("per_joint", [False, True])
def test_curvature_of_extremely_narrow_terms_is_measured_not_nan(per_joint: bool) -> None:
    # Widths beyond 1e154 (a user's --width, or max_width in a config) square to inf: the measured
    # curvature must still be |a| w at the centre, with no NaN in the Hessians (eigh raised on them).
    policy = FixedCurvature(C, max_width=1e300, per_joint=per_joint) if per_joint else FixedWidth(1e300)
    learner = OffsetLearner(policy)
    learner.update(np.zeros(2), [0.5, 0.0])
    learner.update(np.array([100.0, 0.0]), [0.0, -0.25])  # isolated: each term peaks alone
    expected = 0.5 * 1e300 if not per_joint else C
    assert curvature_report(learner).value == pytest.approx(expected, rel=1e-12)
    assert curvature_report(learner, directions=np.eye(2)).value == pytest.approx(expected, rel=1e-12)
    assert np.isfinite(hessians(learner, learner.centres)).all()
    assert np.isfinite(second_derivatives(learner, learner.centres, np.eye(2))).all()


def test_min_width_floor_reports_that_it_breaks_the_bound() -> None:
    learner = OffsetLearner(FixedCurvature(C, min_width=1.0))
    report = learner.update(np.zeros(4), [5.0])  # c/|a| = 0.4 < floor
    assert report.floored and report.width == 1.0 and report.curvature == pytest.approx(5.0)
    assert not learner.update(np.ones(4) * 9, [0.5]).floored


@pytest.mark.parametrize("given", [10000, np.int64(10000), "1e4"])
def test_max_width_is_kept_as_the_float_it_was_validated_as(given) -> None:
    """A max_width given as an int (YAML's `10000`), a numpy integer or a numeric string (YAML 1.1 reads
    `1e4` as a string) is the float 1e4 afterwards: read back, in to_dict (what JSON and YAML print)
    and where it caps the width of a zero correction."""
    policy = FixedCurvature(2.0, max_width=given)
    assert type(policy.max_width) is float and policy.max_width == 1e4
    assert json.dumps(policy.to_dict()) == (
        '{"policy": "fixed-curvature", "curvature": 2.0, "max_width": 10000.0, "min_width": null, "per_joint": false}'
    )
    report = OffsetLearner(policy).update(np.zeros(2), [0.0])
    assert (report.width, report.capped) == (1e4, True)


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: FixedWidth(0.0), "width"),
        (lambda: FixedWidth(float("nan")), "width"),
        (lambda: FixedCurvature(-2.0), "curvature"),
        (lambda: FixedCurvature(2.0, max_width=0.0), "max_width"),
        (lambda: FixedCurvature(2.0, min_width=-1.0), "min_width"),
        (lambda: FixedCurvature(2.0, max_width=10.0, min_width=20.0), "min_width"),
        (lambda: OffsetLearner(FixedWidth(1.0), learning_rate=0.0), "learning_rate"),
        (lambda: OffsetLearner(FixedWidth(1.0), learning_rate=1.5), "learning_rate"),
        (lambda: OffsetLearner(FixedWidth(1.0), regularization=-0.1), "regularization"),
        (lambda: OffsetLearner(FixedWidth(1.0), budget=0), "budget"),
        (lambda: OffsetLearner(FixedWidth(1.0), budget=2.5), "budget"),
        (lambda: OffsetLearner("fixed-width"), "policy"),
        (lambda: make_policy("wide"), "kernel.policy"),
        (lambda: OffsetLearner(FixedWidth(1.0)).update([np.nan, 0.0], [1.0]), "x"),
        (lambda: OffsetLearner(FixedWidth(1.0)).update([0.0], [np.inf]), "y"),
    ],
)
def test_invalid_parameters_are_refused_by_name(make, name: str) -> None:
    with pytest.raises(RetargetError, match=name) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)


def test_dimension_mismatch_is_refused() -> None:
    learner = OffsetLearner(FixedWidth(1.0))
    learner.update(np.zeros(4), np.zeros(7))
    with pytest.raises(RetargetError, match="x must have 4"):
        learner.update(np.zeros(3), np.zeros(7))
    with pytest.raises(RetargetError, match=r"X must have shape \(n, 4\)"):
        learner.predict(np.zeros((5, 3)))


@pytest.mark.parametrize("width", [1, 3, 5])
def test_curvature_points_of_the_wrong_width_are_refused_by_their_shape(width: int) -> None:
    """2-D points whose rows are not n_inputs long (a width-1 column would broadcast silently against
    4-D centres) are refused with the documented one-line error, by every function that takes points."""
    learner = OffsetLearner(FixedCurvature(C))
    learner.update(np.zeros(4), [0.3, -0.2])
    points = np.zeros((2, width))
    message = f"points must have shape (p, 4) (got (2, {width}))"
    for call in (lambda: hessians(learner, points), lambda: second_derivatives(learner, points, np.eye(4)),
                 lambda: curvature_report(learner, points)):
        with pytest.raises(LearnerParameterError) as info:
            call()
        assert str(info.value) == message


@pytest.mark.parametrize("rows", [1, 2, 4])
def test_from_terms_refuses_coefficients_with_the_wrong_number_of_rows(rows: int) -> None:
    """One coefficient row per centre: 1 row would broadcast silently over 3 centres, 2 or 4 would not fit."""
    centres, widths = np.zeros((3, 4)), np.ones(3)
    with pytest.raises(LearnerParameterError) as info:
        OffsetLearner.from_terms(centres, np.ones((rows, 2)), widths, FixedWidth(1.0))
    assert str(info.value) == f"coefficients must have shape (3, d_out) (got ({rows}, 2))"


def test_budget_keeps_the_newest_terms() -> None:
    rng = _rng(7)
    X, Y = rng.uniform(-1, 1, (6, 2)), rng.normal(size=(6, 3))
    learner = OffsetLearner(FixedCurvature(C), budget=3)
    reports = [learner.update(x, y) for x, y in zip(X, Y)]
    assert learner.n_terms == 3 and learner.n_updates == 6
    np.testing.assert_array_equal(learner.centres, X[3:])
    np.testing.assert_array_equal(learner.coefficients, np.array([r.coefficient for r in reports[3:]]))
    assert [r.evicted for r in reports] == [0, 0, 0, 1, 1, 1]
    rebuilt = OffsetLearner.from_terms(learner.centres, learner.coefficients, learner.widths, learner.policy)
    Q = rng.uniform(-1, 1, (100, 2))
    np.testing.assert_allclose(learner.predict(Q), rebuilt.predict(Q), atol=1e-15)


def test_copy_is_an_independent_snapshot() -> None:
    rng = _rng(8)
    learner = OffsetLearner(FixedCurvature(C), regularization=0.5)
    for _ in range(5):
        learner.update(rng.uniform(-1, 1, 4), rng.normal(size=7))
    snapshot = learner.copy()
    Q = rng.uniform(-1, 1, (50, 4))
    before = snapshot.predict(Q)
    for _ in range(40):  # decay + growth past capacity must not touch the snapshot
        learner.update(rng.uniform(-1, 1, 4), rng.normal(size=7))
    np.testing.assert_array_equal(snapshot.predict(Q), before)
    snapshot.update(np.zeros(4), np.ones(7))
    assert snapshot.n_terms == 6 and learner.n_terms == 45


def test_large_batches_equal_exact_evaluation_and_keep_nan_rows() -> None:
    rng = _rng(9)
    for policy in (FixedCurvature(C), FixedCurvature(C, per_joint=True)):
        learner = OffsetLearner(policy)
        for _ in range(40):
            learner.update(rng.uniform(2, 6, 4), rng.normal(size=7) * 0.3)  # offset from 0 like HERB J1
        Q = rng.uniform(1.5, 6.5, (3000, 4))
        Q[17] = np.nan
        fast = learner.predict(Q)
        exact = np.array([learner.predict_one(q) for q in Q[:200]])
        np.testing.assert_allclose(fast[:17], exact[:17], atol=1e-12)
        np.testing.assert_allclose(fast[18:200], exact[18:], atol=1e-12)
        assert np.isnan(fast[17]).all() and np.isfinite(np.delete(fast, 17, axis=0)).all()


def test_large_batches_far_from_the_origin_in_one_coordinate_keep_the_promised_accuracy() -> None:
    """predict's docstring: the GEMM path's error is ~ eps * w * spread^2, spread measured about the
    centres' mean, so it does not grow with the distance from the origin. Centres and frames around
    (1000, 0, 0, 0) (one angle far from the others, as HERB's J1 sits near pi, here exaggerated),
    against a direct float64 sum of the Gaussian terms."""
    rng = _rng(10)
    w, shift = 4.0, np.array([1000.0, 0.0, 0.0, 0.0])
    centres = rng.uniform(-1, 1, (30, 4)) + shift
    coefficients = rng.normal(size=(30, 7)) * 0.3
    X = rng.uniform(-1.2, 1.2, (200, 4)) + shift  # > 64 rows: the GEMM path
    learner = OffsetLearner.from_terms(centres, coefficients, np.full(30, w), FixedWidth(w))
    diff = X[:, None, :] - centres[None, :, :]  # exact differences of nearby numbers
    direct = np.exp(-0.5 * w * (diff**2).sum(axis=2)) @ coefficients
    spread2 = np.max(((np.vstack([X, centres]) - centres.mean(axis=0)) ** 2).sum(axis=1))  # <= 4 * 1.2^2
    tolerance = np.finfo(float).eps * w * spread2 * np.abs(coefficients).sum(axis=0)  # per joint
    assert (tolerance < 2e-13).all()
    assert (np.abs(learner.predict(X) - direct) <= tolerance).all()


# ------------------------------------------------------------------------------------------ batch


@pytest.mark.parametrize("lam", [0.1, 1.0])
def test_batch_fixed_width_equals_sklearn_kernel_ridge(lam: float) -> None:
    from sklearn.kernel_ridge import KernelRidge

    rng = _rng(10)
    X, Y, w = rng.uniform(-1, 1, (25, 4)), rng.normal(size=(25, 7)), 4.0
    learner = OffsetLearner.fit_batch(X, Y, FixedWidth(width=w), regularization=lam)
    ref = KernelRidge(kernel="rbf", gamma=w / 2, alpha=lam).fit(X, Y)
    np.testing.assert_allclose(learner.coefficients, ref.dual_coef_, atol=1e-9)
    Q = rng.uniform(-1.5, 1.5, (400, 4))
    np.testing.assert_allclose(learner.predict(Q), ref.predict(Q), atol=1e-9)
    assert learner.fit_info is not None and learner.fit_info.loss == "summed"


def test_batch_without_regularization_interpolates() -> None:
    rng = _rng(11)
    X, Y = rng.uniform(-2, 2, (10, 4)), rng.normal(size=(10, 7))
    learner = OffsetLearner.fit_batch(X, Y, FixedWidth(4.0), regularization=0.0)
    np.testing.assert_allclose(learner.predict(X), Y, atol=1e-9)
    assert learner.fit_info.solver == "lstsq"


@pytest.mark.parametrize("per_joint", [False, True])
def test_batch_varying_widths_reaches_the_fixed_point_and_reports_it(per_joint: bool) -> None:
    rng = _rng(12)
    X = rng.uniform(-1.5, 1.5, (12, 4))
    Y = np.array([0.0, -0.6, 0, 0, 0, 0, 0]) + rng.normal(size=(12, 7)) * 0.05
    policy = FixedCurvature(C, per_joint=per_joint)
    learner = OffsetLearner.fit_batch(X, Y, policy, regularization=0.0)
    info = learner.fit_info
    assert info.converged and info.bound_error < 1e-8 and info.rounds < 100
    np.testing.assert_allclose(learner.predict(X), Y, atol=1e-9)
    a, w = learner.coefficients, learner.widths
    rule = np.abs(a) * w if per_joint else np.linalg.norm(a, axis=1) * w
    free = (np.abs(a) if per_joint else np.linalg.norm(a, axis=1)) * policy.max_width > C
    np.testing.assert_allclose(rule[free], C, rtol=1e-7)
    stopped = OffsetLearner.fit_batch(X, Y, policy, max_rounds=1).fit_info
    assert stopped.rounds == 1 and not stopped.converged and stopped.width_change > 1e-6


# -------------------------------------------------------------------------- analytic curvature


@pytest.mark.parametrize("policy", [FixedCurvature(C), FixedCurvature(C, per_joint=True), FixedWidth(3.0)])
def test_analytic_curvature_equals_finite_differences(policy) -> None:
    rng = _rng(13)
    learner = OffsetLearner(policy, learning_rate=0.7, regularization=0.1)
    for _ in range(8):
        learner.update(rng.uniform(-0.7, 0.7, 3), rng.normal(size=2) * 0.5)
    P, U = rng.uniform(-0.8, 0.8, (6, 3)), rng.normal(size=(4, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    h = 1e-4
    f = learner.predict
    fd = np.stack([(f(P + h * u) - 2 * f(P) + f(P - h * u)) / h**2 for u in U], axis=1)  # (p, k, d_out)
    np.testing.assert_allclose(second_derivatives(learner, P, U), fd, atol=2e-5 * np.abs(fd).max())
    H = hessians(learner, P)
    np.testing.assert_allclose(np.einsum("pjab,ka,kb->pkj", H, U, U), fd, atol=2e-5 * np.abs(fd).max())
    report = curvature_report(learner)
    # the reported maximum is attained where it says: check it with finite differences too
    p, u = report.point, report.direction
    fd_peak = (f((p + h * u)[None]) - 2 * f(p[None]) + f((p - h * u)[None]))[0, report.joint] / h**2
    assert abs(fd_peak) == pytest.approx(report.value, rel=1e-5)


@pytest.mark.parametrize("d_in", [1, 2])
def test_curvature_search_finds_the_peak_of_a_dense_grid(d_in: int) -> None:
    rng = _rng(14)
    learner = OffsetLearner(FixedCurvature(C))
    for _ in range(6):  # close, unequal corrections: peaks sit between and beside the centres
        learner.update(rng.uniform(-0.4, 0.4, d_in), rng.normal(size=1) * 0.5)
    axis = np.linspace(-2.0, 2.0, 200_001 if d_in == 1 else 601)
    grid = np.stack(np.meshgrid(*[axis] * d_in, indexing="ij"), axis=-1).reshape(-1, d_in)
    brute = np.abs(np.linalg.eigvalsh(hessians(learner, grid)[:, 0])).max()
    report = curvature_report(learner)
    assert report.value >= brute * (1 - 1e-6)  # the grid is no better than the search
    assert report.value <= brute * (1 + (1e-6 if d_in == 1 else 1e-3))  # and the grid confirms it
    assert curvature_report(learner, search=False).value < report.value  # the climb mattered


# ----------------------------------------------- curvature search: same result as the plain version


def _reference_curvature(learner: OffsetLearner, search: bool = True) -> tuple[float, np.ndarray, int, np.ndarray]:
    """The curvature search as it was before batching (one eigh, with eigenvectors, per candidate
    stack; the direction tracked at every step): value, per-joint values, joint and point."""
    C, A, W = learner.centres, learner.coefficients, learner.widths
    if W.ndim == 1:
        W = np.broadcast_to(W[:, None], A.shape)

    def objective(P: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, w = A[:, joints].T, W[:, joints].T
        delta = P[:, None, :] - C[None, :, :]
        akw = a * w * np.exp(-0.5 * w * np.einsum("smd,smd->sm", delta, delta))
        delta = delta * np.sqrt(w)[:, :, None]
        outer = (delta[:, :, :, None] * delta[:, :, None, :]).reshape(delta.shape[0], delta.shape[1], -1)
        H = np.matmul(akw[:, None, :], outer)[:, 0, :].reshape(-1, C.shape[1], C.shape[1])
        H -= akw.sum(axis=1)[:, None, None] * np.eye(C.shape[1])
        ev, vec = np.linalg.eigh(H)
        best = np.argmax(np.abs(ev), axis=1)
        idx = np.arange(len(best))
        return np.abs(ev[idx, best]), vec[idx, :, best]

    sig, h = 1.0 / np.sqrt(W.min(axis=1)), 1.0 / np.sqrt(W.max(axis=1))
    P = C
    if C.shape[0] >= 2:  # centres plus midpoints of each centre's 6 nearest within 4 sigma
        d = np.sqrt(((C[:, None] - C[None]) ** 2).sum(-1))
        np.fill_diagonal(d, np.inf)
        k = min(6, C.shape[0] - 1)
        i, j = np.repeat(np.arange(C.shape[0]), k), np.argsort(d, axis=1)[:, :k].ravel()
        pairs = np.unique(np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1), axis=0)
        i, j = pairs[:, 0], pairs[:, 1]
        keep = d[i, j] < 4.0 * np.maximum(sig[i], sig[j])
        i, j = i[keep], j[keep]
        P, h = np.concatenate([C, 0.5 * (C[i] + C[j])]), np.concatenate([h, np.minimum(h[i], h[j])])
    joints = np.flatnonzero(np.any(A != 0.0, axis=0))
    pts, jj, step = np.repeat(P, joints.size, axis=0), np.tile(joints, P.shape[0]), np.repeat(h, joints.size)
    val, vec = objective(pts, jj)
    if search:
        top = np.argsort(-val, kind="stable")[:12]
        order = np.lexsort((-val, jj))
        first = order[np.r_[True, jj[order][1:] != jj[order][:-1]]]
        chosen = np.unique(np.concatenate([top, first]))
        pts, jj, step, val, vec = pts[chosen], jj[chosen], 0.25 * step[chosen], val[chosen], vec[chosen]
        moves = np.concatenate([np.eye(C.shape[1]), -np.eye(C.shape[1])])
        q, h_min = moves.shape[0], 4e-4 * step
        for _ in range(200):
            active = np.flatnonzero(step > h_min)
            if active.size == 0:
                break
            cand = pts[active, None, :] + step[active, None, None] * moves[None]
            cv, cvec = objective(cand.reshape(-1, C.shape[1]), np.repeat(jj[active], q))
            cv, cvec = cv.reshape(-1, q), cvec.reshape(-1, q, C.shape[1])
            best = np.argmax(cv, axis=1)
            bv = cv[np.arange(active.size), best]
            better = bv > val[active]
            mv, st = active[better], active[~better]
            pts[mv], val[mv], vec[mv] = cand[better, best[better]], bv[better], cvec[better, best[better]]
            step[mv] *= 1.5
            step[st] *= 0.5
    per_joint = np.zeros(A.shape[1])
    np.maximum.at(per_joint, jj, val)
    t = int(np.argmax(val))
    return float(val[t]), per_joint, int(jj[t]), pts[t]


def _random_learner(seed: int) -> OffsetLearner:
    """4-D learner with 5-50 terms over HERB-like arm angles, some clustered (sums peak off-centre)."""
    rng = _rng(seed)
    m = int(rng.integers(5, 51))
    policy = [FixedWidth(4.0), FixedCurvature(C), FixedCurvature(C, per_joint=True)][seed % 3]
    X = rng.uniform([2.0, -1.5, -1.5, 0.0], [4.5, 1.5, 1.5, 2.5], (m, 4))
    if seed % 2:
        X[1::2] = X[0::2][: m // 2] + 0.05 * rng.normal(size=(m // 2, 4))
    learner = OffsetLearner(policy)
    for x, y in zip(X, rng.normal(size=(m, 7)) * 0.3):
        learner.update(x, y)
    return learner


def _assert_same_curvature(learner: OffsetLearner) -> None:
    for search in (True, False):
        value, per_joint, joint, point = _reference_curvature(learner, search)
        report = curvature_report(learner, search=search)
        assert report.value == pytest.approx(value, rel=1e-9, abs=0)
        np.testing.assert_allclose(report.per_joint, per_joint, rtol=1e-9, atol=0)
        assert report.joint == joint
        np.testing.assert_allclose(report.point, point, rtol=0, atol=1e-9)
        # the direction is a unit eigenvector of the reported joint's Hessian for the reported value
        H = hessians(learner, report.point)[0, joint]
        assert np.linalg.norm(report.direction) == pytest.approx(1.0, abs=1e-12)
        assert abs(report.direction @ H @ report.direction) == pytest.approx(report.value, rel=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_batched_curvature_search_finds_what_the_plain_search_found(seed: int) -> None:
    _assert_same_curvature(_random_learner(seed))


@pytest.fixture(scope="module")
def sample_models(tmp_path_factory: pytest.TempPathFactory) -> list[OffsetLearner]:
    from pathlib import Path

    from typer.testing import CliRunner

    from retarget_cli.cli import app
    from retarget_cli.model_io import load_model

    samples = sorted((Path(__file__).resolve().parents[1] / "sample_logs").glob("herb_*.mcap"))
    if not samples:
        pytest.skip("sample_logs not generated yet")
    out, learners = tmp_path_factory.mktemp("models"), []
    for sample in samples:
        result = CliRunner().invoke(app, ["train", str(sample), "--out", str(out / f"{sample.stem}.yaml")])
        assert result.exit_code == 0, result.output
        learners.append(load_model(out / f"{sample.stem}.yaml").function.learner)
    return learners


def test_curvature_of_the_sample_models_is_what_the_plain_search_found(sample_models) -> None:
    assert len(sample_models) == 3
    for learner in sample_models:
        _assert_same_curvature(learner)


@pytest.mark.parametrize("spelling, expected", [("per-joint", True), ("vector", False), (True, True), (False, False)])
def test_make_policy_reads_the_config_spellings_of_per_joint(spelling, expected) -> None:
    """configs write kernel.per_joint as ``vector`` or ``per-joint`` (CONVENTIONS: per-joint widths)."""
    policy = make_policy("fixed-curvature", curvature=2.0, per_joint=spelling)
    assert isinstance(policy, FixedCurvature) and policy.per_joint is expected


@pytest.mark.parametrize("kwargs, message", [
    ({"learning_rate": 0.0}, "OffsetLearner: learning_rate must be a finite number > 0 (got 0.0)"),
    ({"learning_rate": "fast"}, "OffsetLearner: learning_rate must be a number > 0 (got 'fast')"),
    ({"n_inputs": 0}, "OffsetLearner: n_inputs must be an integer >= 1 (got 0)"),
    ({"n_outputs": 0}, "OffsetLearner: n_outputs must be an integer >= 1 (got 0)"),
])
def test_offset_learner_parameter_errors_name_the_class_and_the_parameter(kwargs, message) -> None:
    with pytest.raises(LearnerParameterError) as info:
        OffsetLearner(FixedWidth(4.0), **kwargs)
    assert message in str(info.value)


# ------------------------------------------------------------------------ costs that scale (issue 20)


def _spectral_by_hand(learner: OffsetLearner, points: np.ndarray) -> np.ndarray:
    """``(p, d_out)`` largest |eigenvalue| of each output's Hessian, from ``hessians`` (einsum)."""
    return np.abs(np.linalg.eigvalsh(hessians(learner, points))).max(axis=-1)


@pytest.mark.parametrize("per_joint", [False, True])
def test_local_curvature_is_the_hessian_at_the_newest_centre_and_its_nearest_midpoint(per_joint: bool) -> None:
    from retarget_cli.learner import local_curvature

    rng = _rng(4)
    learner = OffsetLearner(FixedCurvature(C, per_joint=per_joint), n_inputs=4, n_outputs=3)
    for _ in range(12):
        learner.update(rng.uniform(-0.6, 0.6, 4), rng.normal(0, 0.4, 3))
    centres, widths = learner.centres, learner.widths
    sigma = 1.0 / np.sqrt(widths if widths.ndim == 1 else widths.min(axis=1))
    d = np.linalg.norm(centres - centres[-1], axis=1)
    d[-1] = np.inf
    j = int(np.argmin(d))  # the nearest earlier centre (within 4 sigma here: the points are close)
    assert d[j] < 4 * max(sigma[-1], sigma[j])
    points = np.stack([centres[-1], 0.5 * (centres[-1] + centres[j])])
    assert local_curvature(learner) == pytest.approx(float(_spectral_by_hand(learner, points).max()), rel=1e-12)


@pytest.mark.parametrize("per_joint", [False, True])
def test_blocked_curvature_report_equals_hessians_at_every_start(per_joint: bool) -> None:
    """The report evaluates its starts in blocks over the terms within reach (shared-width GEMMs in
    vector mode); the value without the search must be the largest spectral norm, over the same
    starts, of the Hessians ``hessians`` computes term by term."""
    from retarget_cli.learner import _start_points, _terms

    rng = _rng(5)
    learner = OffsetLearner.from_terms(rng.uniform(-1, 1, (40, 4)), rng.normal(0, 0.5, (40, 7)),
                                       rng.uniform(1.0, 8.0, (40, 7) if per_joint else 40),
                                       FixedCurvature(C, per_joint=per_joint))
    starts, _ = _start_points(*_terms(learner)[::2])
    report = curvature_report(learner, search=False)
    by_hand = _spectral_by_hand(learner, starts)
    assert report.value == pytest.approx(float(by_hand.max()), rel=1e-12)
    np.testing.assert_allclose(report.per_joint, by_hand.max(axis=0), rtol=1e-12)


def test_nearest_pairs_match_a_brute_force_search_and_break_ties_by_index() -> None:
    from retarget_cli.learner import _nearest_pairs

    rng = _rng(6)
    C4 = rng.uniform(-1, 1, (300, 4))
    sig = rng.uniform(0.1, 0.4, 300)
    found = set(zip(*map(list, _nearest_pairs(C4, sig, 6))))
    expected = set()
    for i in range(300):  # by hand: every centre's 6 nearest, kept within 4 sigma of the wider term
        d = [(float(np.linalg.norm(C4[i] - C4[j])), j) for j in range(300) if j != i]
        for dist, j in sorted(d)[:6]:
            if dist < 4.0 * max(sig[i], sig[j]):
                expected.add((min(i, j), max(i, j)))
    assert found == expected
    # Ties at the k-th distance go to the lower index, whatever the sort: numpy's default argsort is
    # not stable on this machine's AVX-512 path (its first 5 of seven equal distances are 1, 2, 3, 4, 6).
    from retarget_cli.learner import _k_smallest

    row = np.array([[np.inf, 1, 1, 1, 1, 1, 1, 1], [0.5, 2, 1, 1, 3, 1, 1, 1]])
    assert np.flatnonzero(_k_smallest(row, 5)[0]).tolist() == [1, 2, 3, 4, 5]
    assert np.flatnonzero(_k_smallest(row, 3)[1]).tolist() == [0, 2, 3]


def test_the_curvature_report_stays_within_a_memory_budget() -> None:
    """Issue 20: compare-kernels' matched-rival search on 10,000 examples exhausted 23.5 GB: the
    report held every (start, joint, term) difference at once. Blocked, 2,500 terms stay below 100 MB
    (the unblocked pairwise distances alone were 200 MB)."""
    import tracemalloc

    rng = _rng(7)
    m = 2500
    learner = OffsetLearner.from_terms(rng.uniform(-20, 20, (m, 4)), rng.normal(0, 0.5, (m, 7)),
                                       np.full(m, 4.0), FixedCurvature(C))
    tracemalloc.start()
    try:
        report = curvature_report(learner, search=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100e6
    assert report.value >= float(np.abs(learner.coefficients).max()) * 4.0 * (1 - 1e-9)  # a lone term's own a*w
