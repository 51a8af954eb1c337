"""The retargeter on constructed arrays: online and batch training, drop, unnamed joints,
stepwise prediction from snapshots, and the errors a user can cause with a session."""

from __future__ import annotations

import numpy as np
import pytest

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.learner import FixedWidth, OffsetLearner
from retarget_cli.priors import LinearPrior
from retarget_cli.retargeter import (
    TrainingSettings,
    examples_from_arrays,
    intended_targets,
    pose_error,
    session_examples,
    stepwise_predict,
    train,
)
from retarget_cli.session import SKELETON_JOINTS, Examples, Session

CONFIG = load_robot_config("herb")
UP = LinearPrior.from_config(CONFIG, "unnatural")
NP = LinearPrior.from_config(CONFIG, "natural")


def constructed(count: int = 8, seed: int = 3):
    """Examples well apart in operator space asking for NP (targets = NP(x) + noise)."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([np.pi + rng.uniform(-1, 1, count), rng.uniform(-1, 1, count),
                         rng.uniform(-1, 1, count), rng.uniform(0.2, 2.0, count)])
    targets = NP.predict(x) + rng.normal(0, 0.02, size=(count, 7))
    return examples_from_arrays(x, targets, CONFIG.arm_joints)


def settings(**overrides) -> TrainingSettings:
    return TrainingSettings.from_kernel_defaults(CONFIG.kernel, **overrides)


def quick_train(examples, prior, training: TrainingSettings):
    """``train`` with the quick curvature measurement (the search is not what these tests check)."""
    return train(examples, prior, training, curvature_search=False)


def test_online_training_is_norma_on_offset_targets_with_the_prior_in_the_residual() -> None:
    examples = constructed()
    result = quick_train(examples, UP, settings(policy="fixed-width", width=3.0, regularization=0.1,
                                          learning_rate=0.8))
    reference = OffsetLearner(FixedWidth(3.0), learning_rate=0.8, regularization=0.1)
    for x, q in zip(examples.x, examples.targets):
        reference.update(x, q - UP.predict(x))
    np.testing.assert_array_equal(result.function.learner.coefficients, reference.coefficients)
    np.testing.assert_array_equal(result.function.learner.centres, examples.x)
    probe = examples.x + 0.1
    np.testing.assert_allclose(result.function.predict(probe), UP.predict(probe) + reference.predict(probe),
                               atol=1e-15)


def test_eta_one_lambda_zero_reproduces_each_newest_example_and_rows_report_it() -> None:
    examples = constructed()
    result = train(examples, UP, settings())
    snaps = result.snapshots
    assert len(snaps) == len(examples) + 1 and snaps.learners[0].n_terms == 0
    for k in range(1, len(snaps)):
        f_k = snaps.function(k, UP).predict(examples.x[k - 1][None])[0]
        np.testing.assert_allclose(f_k, examples.targets[k - 1], atol=1e-12)
    rows = result.rows
    assert [r.number for r in rows] == list(range(len(examples)))
    assert rows[0].residual_before == pytest.approx(np.linalg.norm(examples.targets[0] - UP.predict(examples.x[0])))
    assert max(r.residual_after for r in rows) < 1e-12
    # fixed curvature, vector mode: a lone first term has ||a|| w = c, so sigma = sqrt(||a||/c), and
    # its largest joint curvature is c * max|a_d| / ||a|| (c exactly for a one-joint correction)
    a = examples.targets[0] - UP.predict(examples.x[0])
    assert rows[0].sigma == pytest.approx(np.sqrt(np.linalg.norm(a) / 2.0))
    assert rows[0].max_curvature == pytest.approx(2.0 * np.abs(a).max() / np.linalg.norm(a), rel=1e-6)
    assert result.max_curvature >= max(r.max_curvature for r in rows) - 1e-9


def test_batch_fixed_width_is_the_kernel_ridge_solution_on_offset_targets() -> None:
    examples = constructed()
    lam, w = 0.05, 2.0
    result = quick_train(examples, UP, settings(mode="batch", policy="fixed-width", width=w, regularization=lam))
    assert result.snapshots is None
    d = examples.x[:, None, :] - examples.x[None, :, :]
    K = np.exp(-0.5 * w * np.einsum("ijk,ijk->ij", d, d))
    A = np.linalg.solve(K + lam * np.eye(len(K)), examples.targets - UP.predict(examples.x))
    np.testing.assert_allclose(result.function.learner.coefficients, A, atol=1e-10)
    with pytest.raises(RetargetError, match="batch mode"):
        result.stepwise_predict(examples.x, examples.times_ns)


def test_drop_leaves_examples_out_and_keeps_the_others_numbers() -> None:
    examples = constructed()
    dropped = quick_train(examples.with_dropped([2, 5]), UP, settings())
    keep = [0, 1, 3, 4, 6, 7]
    alone = quick_train(examples_from_arrays(examples.x[keep], examples.targets[keep], CONFIG.arm_joints), UP, settings())
    np.testing.assert_array_equal(dropped.function.learner.coefficients, alone.function.learner.coefficients)
    assert [r.number for r in dropped.rows] == list(range(8))
    assert [r.dropped for r in dropped.rows] == [n in (2, 5) for n in range(8)]
    assert dropped.snapshots.numbers.tolist() == keep
    with pytest.raises(RetargetError, match="no example 9; valid example numbers: 0..7"):
        examples.with_dropped([9])


def test_a_joint_the_example_does_not_name_is_left_where_it_was() -> None:
    examples = constructed(count=3)
    targets = examples.targets.copy()
    targets[2, 4:] = np.nan  # the third example names J1..J4 only
    partial = examples_from_arrays(examples.x, targets, CONFIG.arm_joints)
    result = quick_train(partial, UP, settings())
    before = result.snapshots.function(2, UP).predict(partial.x[2][None])[0]
    after = result.function.predict(partial.x[2][None])[0]
    np.testing.assert_allclose(after[4:], before[4:], atol=1e-15)  # residual 0 on the unnamed joints
    np.testing.assert_allclose(after[:4], targets[2, :4], atol=1e-12)
    assert result.rows[2].residual_before == pytest.approx(np.linalg.norm(targets[2, :4] - before[:4]))


def test_stepwise_predict_uses_the_snapshot_of_the_examples_before_each_frame() -> None:
    examples = constructed()
    result = quick_train(examples, UP, settings(regularization=0.05))
    rng = np.random.default_rng(5)
    frames = 400
    X = np.pi * np.array([1, 0, 0, 0]) + rng.normal(0, 0.6, size=(frames, 4))
    X[17] = np.nan
    times = np.sort(rng.integers(0, 10_000_000_000, frames)).astype(np.int64)
    times[100] = examples.times_ns[3]  # a frame exactly at an example: the function before it
    got = result.stepwise_predict(X, times)
    for f in range(frames):  # the reference: a loop over frames, one snapshot each
        k = int(np.sum(examples.times_ns < times[f]))
        ref = result.snapshots.function(k, UP).predict(X[f][None])[0]
        np.testing.assert_allclose(got[f], ref, atol=1e-12, equal_nan=True)
    assert np.isnan(got[17]).all()
    early = times < examples.times_ns[0]
    np.testing.assert_array_equal(got[early], UP.predict(X[early]))
    late = times > examples.times_ns[-1]
    np.testing.assert_allclose(got[late], result.function.predict(X[late]), atol=1e-12)
    assert stepwise_predict(UP, result.snapshots, X[:0], times[:0]).shape == (0, 7)


def _session(example_joints: tuple[str, ...], example_frames: list[int], gap: slice | None = None) -> Session:
    from retarget_cli.skeleton import operator_skeleton

    frames = 90
    t = np.arange(frames) / 30.0
    X = np.column_stack([np.pi + 0.3 * np.sin(t), 0.5 + 0.2 * np.cos(t), 0.1 * t, 1.0 + 0.2 * np.sin(2 * t)])
    positions = operator_skeleton(X, "right", CONFIG.base_rotation)
    if gap is not None:
        positions[gap, SKELETON_JOINTS.index("right_elbow")] = np.nan
    times = 10_000_000_000 + np.round(t * 1e9).astype(np.int64)
    at = np.array(example_frames)
    targets = np.full((len(at), len(example_joints)), 0.3)
    return Session("constructed.mcap", times, SKELETON_JOINTS, positions,
                   Examples(times[at], at, example_joints, targets),
                   intended=NP.predict(X)[:, :4], intended_joint_names=("/j1", "/j2", "j3", "/j4"))


def _angles(session: Session) -> np.ndarray:
    from retarget_cli.robot import joint_limits
    from retarget_cli.skeleton import arm_angles

    return arm_angles(session, CONFIG, joint_limits(CONFIG)).values


def test_an_example_naming_an_unknown_joint_is_refused_with_the_valid_names() -> None:
    session = _session(("/j2", "/elbow_flex"), [10, 40, 70])
    with pytest.raises(RetargetError) as err:
        session_examples(session, CONFIG, _angles(session))
    assert str(err.value) == ("constructed.mcap: example 0 (t=0.33 s) names joint '/elbow_flex'; "
                              "valid: /j1, /j2, /j3, /j4, /j5, /j6, /j7")
    # leading slashes are optional, as in the config
    ok = session_examples(_session(("j2",), [10]), CONFIG, _angles(_session(("j2",), [10])))
    assert ok.named[0].tolist() == [False, True, False, False, False, False, False]


def test_an_example_where_the_arm_angles_are_undefined_names_the_example() -> None:
    session = _session(CONFIG.arm_joints, [10, 40, 70], gap=slice(38, 42))
    examples = session_examples(session, CONFIG, _angles(session))
    with pytest.raises(RetargetError, match=r"example 1 \(t=1.33 s\): the operator's arm angles are undefined "
                                            r"at frame 40 .*--drop 1"):
        quick_train(examples, UP, settings())
    result = quick_train(examples.with_dropped([1]), UP, settings())
    assert result.function.learner.n_terms == 2


def test_intended_targets_map_names_and_pose_error_skips_undefined_frames() -> None:
    session = _session(CONFIG.arm_joints, [10])
    intended = intended_targets(session, CONFIG)
    assert intended.shape == (90, 7) and np.isnan(intended[:, 4:]).all()
    np.testing.assert_array_equal(intended[:, 2], session.intended[:, 2])  # 'j3' found as /j3
    Q = NP.predict(_angles(session))
    assert pose_error(Q, intended) < 1e-6
    shifted = Q + np.array([0, 0.3, 0, 0.4, 9, 9, 9])  # wrist errors do not count: not intended
    shifted[5] = np.nan
    assert pose_error(shifted, intended) == pytest.approx(0.5)
    # An intended stream none of whose names the robot has measures nothing: NaN, never a 0 error.
    assert np.isnan(pose_error(Q, np.full_like(Q, np.nan)))


# ------------------------------------------------------------------------ costs that scale (issue 20)


def _replayed_learners(examples, prior, training: TrainingSettings) -> list[OffsetLearner]:
    """The online learner after each example, replayed here by hand with ``OffsetLearner.update``."""
    learner = training.new_learner(7)
    out = [learner.copy()]
    for x, q in zip(examples.x, examples.targets):
        wanted = q - prior.predict(x)
        learner.update(x, np.where(np.isfinite(wanted), wanted, learner.predict_one(x)))
        out.append(learner.copy())
    return out


@pytest.mark.parametrize("overrides", [{}, {"regularization": 0.2, "learning_rate": 0.7, "budget": 3},
                                       {"per_joint": True, "regularization": 0.05, "budget": 5}])
def test_snapshots_built_from_the_updates_are_the_learner_after_each_example(overrides) -> None:
    """Training keeps one table of terms (O(n) memory) instead of a learner per example (O(n^2)):
    each snapshot built from it must be the learner replayed by hand, bit for bit without decay."""
    examples = constructed(count=9)
    result = quick_train(examples, UP, settings(**overrides))
    by_hand = _replayed_learners(examples, UP, settings(**overrides))
    assert len(result.snapshots) == len(by_hand) == 10
    for k, learner in enumerate(by_hand):
        snap = result.snapshots.learners[k]
        np.testing.assert_array_equal(snap.centres, learner.centres)
        np.testing.assert_array_equal(snap.widths, learner.widths)
        if not overrides:
            np.testing.assert_array_equal(snap.coefficients, learner.coefficients)
        else:
            np.testing.assert_allclose(snap.coefficients, learner.coefficients, rtol=1e-12, atol=1e-300)
    assert all(step.terms is None for step in result.snapshots.history.steps)  # every one a run of the table


def test_training_holds_memory_linear_in_the_examples() -> None:
    """A learner per example held sum_k k terms: 200 examples kept 20,100 terms (2.4 MB); the table
    holds 200 (tens of kB) however many snapshots are asked for."""
    import gc
    import tracemalloc

    rng = np.random.default_rng(8)
    x = np.column_stack([np.pi + rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200),
                         rng.uniform(0.2, 2.0, 200)])
    examples = examples_from_arrays(x, NP.predict(x) + rng.normal(0, 0.05, (200, 7)), CONFIG.arm_joints)
    quick_train(constructed(), NP, settings())  # warm up: first calls import and cache, which is not the data held
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        result = quick_train(examples, NP, settings())
        gc.collect()
        held = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert len(result.snapshots) == 201
    assert held < 0.8e6


def test_a_session_with_more_examples_than_the_cap_is_refused_in_one_line() -> None:
    from retarget_cli.retargeter import MAX_EXAMPLES

    frames = 40
    X = np.tile([np.pi, 0.5, 0.1, 1.0], (frames, 1))
    positions = __import__("retarget_cli.skeleton", fromlist=["operator_skeleton"]).operator_skeleton(
        X, CONFIG.operator_arm, CONFIG.base_rotation)
    times = np.arange(frames, dtype=np.int64) * 33_000_000
    count = MAX_EXAMPLES + 1
    examples = Examples(np.full(count, times[5]), np.full(count, 5), ("/j2",), np.full((count, 1), 0.4))
    session = Session(source="big.mcap", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
                      examples=examples, robot="herb")
    with pytest.raises(RetargetError, match=r"^big\.mcap: 10,001 examples; at most 10,000 per session are trained"):
        session_examples(session, CONFIG, X)
