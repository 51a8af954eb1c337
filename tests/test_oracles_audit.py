"""The audit's flags and the numbers they report, on cases worked out by hand (issue 14).

Zero prior, so targets are offsets; each expected number follows from the audit's definitions
(module docstring of ``retarget_cli.audit``) and a one-term kernel computed here.
"""

from __future__ import annotations

import numpy as np
import pytest

from retarget_cli.audit import AuditInput, AuditThresholds, audit_examples
from retarget_cli.learner import FixedCurvature, FixedWidth

N = 4
JOINTS = ("/a", "/b", "/c", "/d")
LIMITS = np.tile([-3.0, 3.0], (N, 1))


def _audit(x, targets, policy=None, workspace=None, intended_x=None, workspace_intended=None, **kw):
    x = np.asarray(x, dtype=float)
    targets = np.asarray(targets, dtype=float)
    audit = AuditInput(
        joint_names=JOINTS, numbers=np.arange(10, 10 + len(x)), x=x, targets=targets,
        prior_x=np.zeros_like(targets), limits=kw.pop("limits", LIMITS),
        policy=policy or FixedWidth(width=16.0), workspace_x=workspace,
        workspace_prior=None if workspace is None else np.zeros((len(workspace), N)),
        workspace_intended=workspace_intended, intended_x=intended_x, **kw,
    )
    return audit_examples(audit, AuditThresholds())


def _only(flags, kind):
    found = [f for f in flags if f.kind == kind]
    assert len(found) == 1, [f.kind for f in flags]
    return found[0]


FAR = np.array([[0.0, 0, 0, 0], [3.0, 0, 0, 0]])  # 3 rad apart: no kernel of width 16 reaches


def test_conflict_reports_distance_delta_and_implied_curvature_at_its_thresholds() -> None:
    # d = 0.25 (the threshold, inclusive) and delta = 0.2 exactly (inclusive): 2 * 0.2 / 0.0625 = 6.4
    x = [[0.0, 0, 0, 0], [0.25, 0, 0, 0]]
    targets = [[0.0, 0.5, 0, 0], [0.0, 0.3, 0, 0]]
    assert 0.5 - 0.3 == 0.2
    flag = _only(_audit(x, targets, policy=FixedCurvature(curvature=2.0, max_width=1e4)), "conflict")
    assert flag.example == 11 and flag.numbers["other"] == 10
    assert flag.numbers["distance"] == 0.25 and flag.numbers["joint"] == "/b"
    assert flag.numbers["delta"] == pytest.approx(0.2, abs=1e-15)
    assert flag.numbers["implied_curvature"] == pytest.approx(6.4, rel=1e-12)
    assert flag.numbers["bound"] == 2.0
    assert flag.reason == ("example 11: 0.250 rad from example 10 but asks /b to differ by 0.20 rad: implied "
                           "curvature 6.4 rad/rad^2, 3.2x the bound c=2")  # 6.4 / 2
    # fixed width has no bound to compare with: the sentence ends at the implied curvature
    assert _only(_audit(x, targets), "conflict").reason == (
        "example 11: 0.250 rad from example 10 but asks /b to differ by 0.20 rad: implied curvature 6.4 rad/rad^2")
    # just beyond either threshold: no conflict
    assert not [f for f in _audit([[0, 0, 0, 0], [0.2501, 0, 0, 0]], targets) if f.kind == "conflict"]
    assert not [f for f in _audit(x, [[0, 0.5, 0, 0], [0, 0.3001, 0, 0]]) if f.kind == "conflict"]


def test_limits_flags_named_targets_outside_and_not_at_the_limit() -> None:
    limits = np.array([[-1.0, 1.0], [-0.5, 0.5], [-3, 3], [-3, 3]])
    targets = [[1.0, -0.6, np.nan, 0.0], [1.2, 0.5, 0.0, 0.0]]  # 1.0 and 0.5 sit on their limits
    flags = [f for f in _audit(FAR, targets, limits=limits) if f.kind == "limits"]
    assert [(f.example, f.numbers["joint"], f.numbers["target"]) for f in flags] == [(10, "/b", -0.6), (11, "/a", 1.2)]
    assert (flags[0].numbers["lower"], flags[0].numbers["upper"]) == (-0.5, 0.5)
    assert [f.reason for f in flags] == ["example 10: target /b = -0.600 rad is outside its limits [-0.500, 0.500]",
                                         "example 11: target /a = 1.200 rad is outside its limits [-1.000, 1.000]"]


def test_unreachable_reports_the_miss_left_by_a_learning_rate_below_one() -> None:
    # From an empty learner the update stores a = eta * y: the function reaches eta * y, missing (1 - eta) |y|.
    y = np.array([0.0, 0.3, 0.0, -0.4])  # |y| = 0.5
    flags = _audit(FAR[:1], [y], learning_rate=0.5)
    flag = _only(flags, "unreachable")
    assert flag.numbers["miss"] == pytest.approx(0.25, rel=1e-12)
    assert flag.reason == "example 10: after the update f still misses the target by 0.250 rad (> 0.02)"
    # eta = 0.97: the miss is 0.015 <= 0.02, no flag
    assert not [f for f in _audit(FAR[:1], [y], learning_rate=0.97) if f.kind == "unreachable"]


def test_focus_side_effect_numbers_without_an_intended_mapping() -> None:
    # residual (empty learner) = target: |/b| = 0.5 carries 0.25/0.30 = 83% of |r|^2 (>= 75%): the focus;
    # /d moves by 0.2 > 0.15: the side-effect. /a by 0.1 stays below the threshold.
    flag = _only(_audit(FAR[:1], [[0.1, 0.5, 0.0, 0.2]]), "side-effect")
    assert flag.numbers["focus"] == {"/b": 0.5}
    assert flag.numbers["side"] == {"/d": 0.2}
    assert flag.numbers["focus_share"] == pytest.approx(0.25 / 0.30, rel=1e-12)
    assert flag.reason == "example 10: corrects /b by +0.50 rad but also moves /d by +0.20 rad (> 0.15): is that intended?"
    # a broad correction (three joints needed to carry 75%) is not a focused one
    assert not [f for f in _audit(FAR[:1], [[0.3, 0.3, 0.3, 0.3]]) if f.kind == "side-effect"]


def test_worse_at_the_example_against_the_intended_pose() -> None:
    # Intended offset at the example (0, 0.1, 0, 0); the example asks (0, 0.4, 0, 0): error 0.1 -> 0.3.
    flags = _audit(FAR[:1], [[0.0, 0.4, 0.0, 0.0]], intended_x=np.array([[0.0, 0.1, 0.0, 0.0]]))
    flag = _only(flags, "worse")
    assert flag.numbers["error_before"] == pytest.approx(0.1, rel=1e-12)
    assert flag.numbers["error_after"] == pytest.approx(0.3, rel=1e-12)
    assert flag.numbers["where"] == "example"
    assert flag.reason == "example 10: at its own pose it moves f away from the intended pose, error 0.100 -> 0.300 rad"


def test_wide_reports_the_fraction_of_workspace_a_wide_kernel_moves() -> None:
    # Fixed width w = 0.5 (sigma 1.41 rad); one example of 0.4 rad on /c at the origin. Workspace: 40
    # poses along the first angle, 0..3 rad. Change at distance s: 0.4 exp(-0.25 s^2), compared with
    # level = max(0.05, 0.5 * 0.4) = 0.2, i.e. s < sqrt(4 ln 2) = 1.665 rad.
    workspace = np.column_stack([np.linspace(0.0, 3.0, 40), np.zeros((40, 3))])
    change = 0.4 * np.exp(-0.25 * workspace[:, 0] ** 2)
    fraction = float(np.mean(change > 0.2))
    flags = _audit([[0.0, 0, 0, 0]], [[0.0, 0.0, 0.4, 0.0]], policy=FixedWidth(width=0.5), workspace=workspace)
    assert fraction <= 0.75 and not [f for f in flags if f.kind == "wide"]
    # The same kernel over a workspace within 1.5 rad of it: every pose moves by more than 0.2 rad.
    near = workspace[workspace[:, 0] < 1.5]
    flag = _only(_audit([[0.0, 0, 0, 0]], [[0.0, 0.0, 0.4, 0.0]], policy=FixedWidth(width=0.5), workspace=near), "wide")
    assert flag.numbers["fraction"] == 1.0
    assert flag.numbers["change_threshold"] == pytest.approx(0.2, rel=1e-12)
    assert flag.numbers["correction"] == pytest.approx(0.4, rel=1e-12)
    assert flag.reason == ("example 10: it changes f by more than 0.200 rad (50% of its correction) at 100% of the "
                           "visited frames (> 75%)")


def test_bound_fires_when_three_terms_stack_at_one_pose() -> None:
    # Targets y, 2y, 3y at one pose: each residual is y, each term's curvature at the centre is c,
    # and they add: 2c after the second example (<= 2.5c, quiet), 3c after the third.
    y = np.array([0.0, 0.2, 0.0, 0.0])
    x = np.zeros((3, 4))
    flags = _audit(x, [y, 2 * y, 3 * y], policy=FixedCurvature(curvature=2.0, max_width=1e4))
    bound = [f for f in flags if f.kind == "bound"]
    assert [f.example for f in bound] == [12]
    assert bound[0].numbers["achieved_curvature"] == pytest.approx(6.0, rel=1e-6)
    assert bound[0].numbers["ratio"] == pytest.approx(3.0, rel=1e-6)
    assert bound[0].reason == ("example 12: reaching its target needs curvature 6 rad/rad^2 near it, 3.00x the bound "
                               "c=2 (> 2.5x)")


def test_audit_training_passes_the_workspace_and_the_regularization() -> None:
    """Through the entry point train and audit use: the workspace checks run on the session's frames,
    and lambda decays the first term before the second example is judged (miss = eta*lambda |o_1(x_2)|)."""
    from retarget_cli.audit import audit_training
    from retarget_cli.config import load_robot_config
    from retarget_cli.priors import LinearPrior
    from retarget_cli.retargeter import TrainingSettings, examples_from_arrays
    from retarget_cli.robot import joint_limits

    config = load_robot_config("herb")
    prior = LinearPrior.from_config(config, "natural")
    x = np.array([[np.pi, 0.5, 0.0, 1.0], [np.pi + 0.3, 0.5, 0.0, 1.0]])
    shift = np.zeros((2, 7))
    shift[:, 1] = 0.3  # both ask J2 0.3 rad above the prior
    examples = examples_from_arrays(x, prior.predict(x) + shift, config.arm_joints)
    frames = np.column_stack([np.pi + np.linspace(-0.5, 0.5, 50), np.full(50, 0.5), np.zeros(50), np.ones(50)])
    settings = TrainingSettings.from_kernel_defaults(config.kernel, policy="fixed-width", width=0.05,
                                                     regularization=0.5)
    report = audit_training(examples, prior, settings, joint_limits(config), frames_x=frames)
    kinds = {(f.example, f.kind): f for f in report.flags}
    assert (0, "wide") in kinds and kinds[(0, "wide")].numbers["fraction"] == 1.0  # w = 0.05 reaches every frame
    o1 = 0.3 * np.exp(-0.5 * 0.05 * 0.3 ** 2)  # the first term at the second example, J2
    assert kinds[(1, "unreachable")].numbers["miss"] == pytest.approx(0.5 * o1, rel=1e-9)


def test_side_effect_against_the_intended_pose_names_what_it_fixes_and_what_it_moves() -> None:
    # Empty learner: f = 0 before and f = the target (0.3, 0.4, 0, 0) after (one term at its own centre).
    # Intended offset (0.3, 0, 0, 0): /a's error 0.3 -> 0 (fixed, > 0.15/3), /b's 0 -> 0.4 (moved, > 0.15).
    flags = _audit(FAR[:1], [[0.3, 0.4, 0.0, 0.0]], intended_x=np.array([[0.3, 0.0, 0.0, 0.0]]))
    flag = _only(flags, "side-effect")
    assert flag.numbers["side"] == {"/b": pytest.approx(0.4, rel=1e-12)}
    assert flag.numbers["focus"] == {"/a": pytest.approx(0.3, rel=1e-12)}
    assert flag.numbers["basis"] == "intended"
    assert flag.reason == ("example 10: against the intended pose it fixes /a (0.30 -> 0.00) rad but moves "
                           "/b (0.00 -> 0.40) rad away")


def test_worse_in_the_region_it_changes_reports_its_frames_and_errors() -> None:
    # One term of 0.4 rad on /b at the origin, w = 16: it changes f by 0.4 exp(-8 s^2) at distance s.
    # Workspace: s = 0, 0.1, ..., 1.0 along the first angle, intended offset 0 there. The region is
    # where the change exceeds wide_change = 0.05: s < sqrt(ln 8 / 8) = 0.51, the first 6 frames; the
    # error there grows from 0 to the mean change. (Wide needs > 0.2 rad at 75%: only 3 of 11 frames.)
    s = np.linspace(0.0, 1.0, 11)
    workspace = np.column_stack([s, np.zeros((11, 3))])
    change = 0.4 * np.exp(-8.0 * s ** 2)
    assert (change[:6] > 0.05).all() and (change[6:] < 0.05).all()
    after = float(change[:6].mean())
    assert f"{after:.3f}" == "0.237"
    flags = _audit([[0.0, 0, 0, 0]], [[0.0, 0.4, 0.0, 0.0]], workspace=workspace,
                   workspace_intended=np.zeros((11, N)))
    flag = _only(flags, "worse")
    assert flag.numbers == {"error_before": 0.0, "error_after": pytest.approx(after, rel=1e-12), "frames": 6,
                            "where": "region"}
    assert flag.reason == ("example 10: where it changes f (6 visited frames), the error against the intended "
                           "mapping grows from 0.000 to 0.237 rad")


def test_a_workspace_of_one_frame_still_gets_the_workspace_checks() -> None:
    # The one visited frame is the example's pose: the term (0, 0, 0.4, 0) changes f there by 0.4 rad,
    # more than half its correction, at 1 of 1 frames (wide), and the error against an intended
    # offset of 0 there grows from 0 to 0.4 rad (worse, region of 1 frame).
    flags = _audit([[0.0, 0, 0, 0]], [[0.0, 0.0, 0.4, 0.0]], policy=FixedWidth(width=0.5),
                   workspace=np.zeros((1, 4)), workspace_intended=np.zeros((1, N)))
    assert _only(flags, "wide").numbers["fraction"] == 1.0
    worse = _only(flags, "worse")
    assert (worse.numbers["frames"], worse.numbers["where"]) == (1, "region")
    assert worse.numbers["error_after"] == pytest.approx(0.4, rel=1e-12)


def test_conflict_compares_only_the_joints_both_examples_name() -> None:
    # 0.25 rad apart. Example 10 does not name /c; example 11 asks /c = 0.9: that is no conflict with
    # example 10 (which asks nothing of /c), but /b's 0.5 against 0.2 is (0.3 >= 0.2), implied 2*0.3/0.0625.
    x = [[0.0, 0, 0, 0], [0.25, 0, 0, 0]]
    flag = _only(_audit(x, [[0.0, 0.5, np.nan, 0.0], [0.0, 0.2, 0.9, 0.0]]), "conflict")
    assert (flag.numbers["joint"], flag.numbers["other"]) == ("/b", 10)
    assert flag.numbers["delta"] == pytest.approx(0.3, rel=1e-12)
    assert flag.numbers["implied_curvature"] == pytest.approx(9.6, rel=1e-12)
    # examples naming disjoint joints never conflict, however different their values
    disjoint = _audit(x, [[0.5, np.nan, np.nan, np.nan], [np.nan, np.nan, 0.9, np.nan]])
    assert not [f for f in disjoint if f.kind == "conflict"]


def test_audit_training_leaves_out_dropped_examples_and_undefined_poses() -> None:
    """A dropped example (its arm angles defined) is not audited and does not shape the function the
    others are judged against; neither is an example without arm angles."""
    from retarget_cli.audit import audit_training
    from retarget_cli.config import load_robot_config
    from retarget_cli.priors import LinearPrior
    from retarget_cli.retargeter import TrainingSettings, examples_from_arrays
    from retarget_cli.robot import joint_limits

    config = load_robot_config("herb")
    prior = LinearPrior.from_config(config, "natural")
    x = np.array([[np.pi, 0.5, 0.0, 1.0], [np.pi + 0.1, 0.5, 0.0, 1.0], [np.pi - 1.5, 0.5, 0.0, 1.0],
                  [np.nan] * 4])
    shift = np.zeros((4, 7))
    shift[1, 1] = 3.0  # example 1, 0.1 rad from example 0, asks J2 3 rad higher: conflict, and J2 > 2.0 (limits)
    targets = prior.predict(np.nan_to_num(x)) + shift
    examples = examples_from_arrays(x, targets, config.arm_joints)
    settings = TrainingSettings.from_kernel_defaults(config.kernel, policy="fixed-width", width=4.0)
    limits = joint_limits(config)
    everything = audit_training(examples.with_dropped([3]), prior, settings, limits)
    assert everything.numbers == (0, 1, 2)
    assert {f.kind for f in everything.flags if f.example == 1} >= {"conflict", "limits"}  # the premise
    report = audit_training(examples.with_dropped([1]), prior, settings, limits)
    assert report.numbers == (0, 2)  # 1 dropped, 3 without arm angles
    assert report.flags == ()  # nothing left to flag: 0 and 2 are 1.5 rad apart and ask nothing


@pytest.mark.parametrize("t, flagged", [(0.2, False), (0.24, False), (0.26, True), (0.3, True)])
def test_worse_in_the_region_needs_the_error_to_grow_by_more_than_the_margin(t: float, flagged: bool) -> None:
    # One visited frame, at the example's pose, where the intended offset is (0, -1, 0, 0): before the
    # example f = 0 there (error 1), after it f = its target (0, t, 0, 0) (error 1 + t). The error grows
    # by t > worse_region_min = 0.05 every time, but 'worse' needs more than worse_margin = 25% too:
    # 1 + t <= 1.25 is quiet, 1 + t > 1.25 is flagged.
    flags = _audit([[0.0, 0, 0, 0]], [[0.0, t, 0.0, 0.0]], workspace=np.zeros((1, 4)),
                   workspace_intended=np.array([[0.0, -1.0, 0.0, 0.0]]))
    worse = [f for f in flags if f.kind == "worse"]
    if not flagged:
        assert worse == []
        return
    assert len(worse) == 1 and worse[0].numbers == {
        "error_before": 1.0, "error_after": pytest.approx(1.0 + t, rel=1e-12), "frames": 1, "where": "region"}


def _herb_one_example(shift: dict[int, float]):
    """HERB's natural prior and one example at (pi, 0.5, 0, 1) asking the prior plus ``shift`` (joint: rad)."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.priors import LinearPrior
    from retarget_cli.retargeter import examples_from_arrays
    from retarget_cli.robot import joint_limits

    config = load_robot_config("herb")
    prior = LinearPrior.from_config(config, "natural")
    x = np.array([[np.pi, 0.5, 0.0, 1.0]])
    offset = np.zeros((1, 7))
    for joint, value in shift.items():
        offset[0, joint] = value
    examples = examples_from_arrays(x, prior.predict(x) + offset, config.arm_joints)
    return config, prior, x, examples, joint_limits(config)


def test_audit_training_checks_the_region_against_the_sessions_intended_poses() -> None:
    """Through audit_training, the frames' intended poses reach the region check: the session's
    intended mapping is the prior itself, and one example lifts J2 0.4 rad above it. As in
    test_worse_in_the_region_it_changes_reports_its_frames_and_errors (w = 16, frames s = 0..1 rad
    from the example along the first angle): the region is the first 6 frames, error 0 -> mean change."""
    from retarget_cli.audit import audit_training
    from retarget_cli.retargeter import TrainingSettings

    config, prior, x, examples, limits = _herb_one_example({1: 0.4})
    s = np.linspace(0.0, 1.0, 11)
    frames = x + np.column_stack([s, np.zeros((11, 3))])
    after = float((0.4 * np.exp(-8.0 * s[:6] ** 2)).mean())
    settings = TrainingSettings.from_kernel_defaults(config.kernel, policy="fixed-width", width=16.0)
    report = audit_training(examples, prior, settings, limits, frames_x=frames, intended=prior.predict(frames))
    assert [(f.example, f.kind) for f in report.flags] == [(0, "worse")]
    assert report.flags[0].numbers == {"error_before": pytest.approx(0.0, abs=1e-12),
                                       "error_after": pytest.approx(after, rel=1e-9), "frames": 6, "where": "region"}
    # without the intended poses there is nothing to be worse against (and 3 of 11 frames is not wide)
    assert audit_training(examples, prior, settings, limits, frames_x=frames).flags == ()


def test_a_session_of_one_example_gets_the_checks_against_its_intended_pose() -> None:
    """One example, labelled on frame 3 of a session with an intended stream. Intended there: the prior
    plus 0.3 rad on J2. The example asks J2 +0.3 (right) and J4 +0.4 (wrong). From the empty learner f
    goes from 0 to the example's offset at its pose: J2's error 0.3 -> 0 (fixed), J4's 0 -> 0.4 (moved
    away, > 0.15): a side-effect against the intended pose; the error norm 0.3 -> 0.4 (+0.1 > 0.05):
    worse at the example. (Without the intended pose the residual check sees a two-joint correction
    with no third joint moved: no flag.)"""
    import dataclasses

    from retarget_cli.audit import audit_training
    from retarget_cli.retargeter import TrainingSettings

    config, prior, x, examples, limits = _herb_one_example({1: 0.3, 3: 0.4})
    examples = dataclasses.replace(examples, frame_index=np.array([3]))
    intended = np.tile(prior.predict(x)[0] + 5.0, (5, 1))  # the other frames are far off: only frame 3 counts
    intended[3] = prior.predict(x)[0] + np.array([0.0, 0.3, 0, 0, 0, 0, 0])
    settings = TrainingSettings.from_kernel_defaults(config.kernel)
    report = audit_training(examples, prior, settings, limits, intended=intended)
    flags = {f.kind: f for f in report.flags}
    assert [(f.example, f.kind) for f in report.flags] == [(0, "side-effect"), (0, "worse")]
    assert flags["side-effect"].numbers == {"side": {"/j4": pytest.approx(0.4, rel=1e-9)},
                                            "focus": {"/j2": pytest.approx(0.3, rel=1e-9)}, "basis": "intended"}
    assert flags["worse"].numbers == {"error_before": pytest.approx(0.3, rel=1e-9),
                                      "error_after": pytest.approx(0.4, rel=1e-9), "where": "example"}
    assert audit_training(examples, prior, settings, limits).flags == ()  # no intended stream
