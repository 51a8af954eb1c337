"""The example audit ("mirror"): each flag fires on a case built for it and stays quiet otherwise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget_cli.audit import (
    FLAG_KINDS,
    AuditInput,
    AuditThresholds,
    audit_examples,
    flagged_example_indices,
)
from retarget_cli.learner import FixedCurvature, FixedWidth

N = 7
JOINTS = tuple(f"/j{i}" for i in range(1, 8))
# CONVENTIONS section 2, with HERB's J1 offset.
LIMITS = np.array([[0.5416, 5.7416], [-2.0, 2.0], [-2.8, 2.8], [-0.9, 3.1], [-4.76, 1.24], [-1.6, 1.6], [-3.0, 3.0]])
HOME = np.array([np.pi, 0, 0, 0, 0, 0, 0])  # arm forward: every joint well inside its limits
REPO = Path(__file__).resolve().parents[1]


def _audit(x, offsets, policy=None, workspace=None, intended=None, prior_value=None, **kw):
    """Audit with a constant prior (J1 at pi so targets stay inside the limits); ``offsets`` (E, n)."""
    x = np.asarray(x, dtype=float)
    prior = HOME if prior_value is None else prior_value
    prior_x = np.tile(prior, (x.shape[0], 1))
    audit = AuditInput(
        joint_names=JOINTS, numbers=np.arange(x.shape[0]), x=x, targets=prior_x + offsets, prior_x=prior_x,
        limits=LIMITS, policy=policy or FixedCurvature(curvature=2.0), workspace_x=workspace,
        workspace_prior=None if workspace is None else np.tile(prior, (workspace.shape[0], 1)),
        workspace_intended=intended, **kw,
    )
    return audit_examples(audit, AuditThresholds())


def _kinds(flags, example=None):
    return {f.kind for f in flags if example is None or f.example == example}


def _offsets(*rows):
    out = np.zeros((len(rows), N))
    for i, row in enumerate(rows):
        for joint, value in row.items():
            out[i, joint] = value
    return out


SPREAD = np.array([[0.0, 0, 0, 0], [1.5, 0, 0, 0], [0, 1.5, 0, 0], [0, 0, 1.5, 0]])


def test_clean_examples_raise_no_flag() -> None:
    # four consistent corrections of J2 far apart, with small human errors on other joints
    offsets = _offsets({1: -0.3, 0: 0.02}, {1: -0.3, 3: -0.03}, {1: -0.25}, {1: -0.3, 2: 0.04})
    assert _audit(SPREAD, offsets) == []


def test_focus_side_effect_fires_on_a_fix_that_also_moves_another_joint() -> None:
    # the study's case: the operator fixes J2 and adds a large unintended offset to J4
    flags = _audit(SPREAD[:2], _offsets({1: -0.3}, {1: -0.6, 3: 0.3}))
    assert _kinds(flags) == {"side-effect"}
    flag = flags[0]
    assert flag.example == 1 and set(flag.numbers["focus"]) == {"/j2"} and set(flag.numbers["side"]) == {"/j4"}
    assert "/j4" in flag.reason and "0.30" in flag.reason
    # a two-joint correction with comparable parts is a deliberate fix, not a side-effect
    assert _audit(SPREAD[:1], _offsets({1: -0.4, 3: 0.35})) == []
    # nor is a broad correction of every joint: it is not focused on a few
    assert "side-effect" not in _kinds(_audit(SPREAD[:1], _offsets({j: 0.2 for j in range(N)})))


def test_side_effect_against_the_intended_pose_catches_a_fix_that_disturbs_another_joint() -> None:
    # intended: J2 down 0.3 (repairing UP); the example does that AND bends J4 by 0.3
    x = SPREAD[:2]
    offsets = _offsets({1: -0.3}, {1: -0.3, 3: 0.3})
    intended = np.tile(HOME + _offsets({1: -0.3})[0], (2, 1))
    flags = _audit(x, offsets, intended_x=intended)
    assert [(f.example, f.kind) for f in flags] == [(1, "side-effect")]
    assert flags[0].numbers["side"]["/j4"] == pytest.approx(0.3) and "/j2" in flags[0].numbers["focus"]
    # the same correction when it IS intended is quiet
    assert _audit(x, offsets, intended_x=HOME + offsets) == []


def test_conflict_fires_on_close_examples_asking_for_different_poses_with_implied_curvature() -> None:
    x = [[0.0, 0, 0, 0], [0.1, 0, 0, 0]]
    flags = _audit(x, _offsets({0: 0.3}, {0: -0.3}))
    conflict = [f for f in flags if f.kind == "conflict"]
    assert len(conflict) == 1 and conflict[0].example == 1 and conflict[0].numbers["other"] == 0
    assert conflict[0].numbers["implied_curvature"] == pytest.approx(2 * 0.6 / 0.1 ** 2)
    assert "x the bound c=2" in conflict[0].reason
    # the same two requests far apart are no conflict
    assert "conflict" not in _kinds(_audit([[0.0, 0, 0, 0], [1.0, 0, 0, 0]], _offsets({0: 0.3}, {0: -0.3})))


def test_limits_fires_on_a_target_outside_the_joint_limits() -> None:
    flags = _audit(SPREAD[:2], _offsets({3: 0.2}, {3: 3.3}))
    limits = [f for f in flags if f.kind == "limits"]
    assert [f.example for f in limits] == [1] and limits[0].numbers["joint"] == "/j4"
    assert limits[0].numbers["upper"] == pytest.approx(3.1)


def test_bound_fires_when_the_function_cannot_reach_within_the_curvature_bound() -> None:
    # three agreeing examples 0.1 rad apart: each new small residual stacks a narrow term (curvature c)
    # on the others; two terms reach 2c, the third pushes past 2.5c
    x = [[0.0, 0, 0, 0], [0.1, 0, 0, 0], [0.2, 0, 0, 0]]
    offsets = _offsets({0: 0.5}, {0: 0.55}, {0: 0.6})
    flags = _audit(x, offsets)
    bound = [f for f in flags if f.kind == "bound"]
    assert [f.example for f in bound] == [2] and bound[0].numbers["ratio"] > 2.5
    assert "conflict" not in _kinds(flags)  # the targets agree: only the bound is at stake
    # fixed width has no curvature bound to break
    assert "bound" not in _kinds(_audit(x, offsets, policy=FixedWidth(width=4.0)))


def test_unreachable_fires_when_the_update_misses_its_target() -> None:
    flags = _audit(SPREAD[:1], _offsets({1: -0.4}), learning_rate=0.5)
    miss = [f for f in flags if f.kind == "unreachable"]
    assert len(miss) == 1 and miss[0].numbers["miss"] == pytest.approx(0.2)


def test_wide_fires_on_a_kernel_that_changes_most_of_the_workspace() -> None:
    rng = np.random.default_rng(0)
    workspace = rng.uniform(-1, 1, (1500, 4))
    offsets = _offsets({1: -0.3})
    assert _kinds(_audit(SPREAD[:1], offsets, policy=FixedWidth(width=0.1), workspace=workspace)) == {"wide"}
    assert _audit(SPREAD[:1], offsets, policy=FixedWidth(width=16.0), workspace=workspace) == []


def test_worse_fires_when_an_example_moves_the_function_away_from_the_intended_mapping() -> None:
    rng = np.random.default_rng(1)
    workspace = rng.uniform(-1, 1, (1000, 4))
    prior = np.array([np.pi, 0.3, 0, 0, 0, 0, 0])
    intended = np.tile(prior - np.array([0, 0.3, 0, 0, 0, 0, 0]), (1000, 1))  # UP -> NP: J2 down 0.3
    good = _offsets({1: -0.3})
    bad = _offsets({1: -0.3}, {1: +0.3})  # the second example undoes the correction nearby
    x = [[0.0, 0, 0, 0], [0.8, 0, 0, 0]]
    assert "worse" not in _kinds(_audit(x[:1], good, workspace=workspace, intended=intended, prior_value=prior))
    flags = _audit(x, bad, workspace=workspace, intended=intended, prior_value=prior)
    worse = [f for f in flags if f.kind == "worse"]
    assert [(f.example, f.numbers["where"]) for f in worse] == [(1, "region")]
    assert worse[0].numbers["error_after"] > worse[0].numbers["error_before"] + 0.05
    # with the intended pose at the examples, the wrong example is caught at its own pose too,
    # and it is not called a side-effect (it fixes nothing)
    flags = _audit(x, bad, workspace=workspace, intended=intended, prior_value=prior, intended_x=intended[:2])
    found = {(f.example, f.kind, f.numbers.get("where")) for f in flags}
    assert found == {(1, "worse", "example"), (1, "worse", "region")}
    at_example = next(f for f in flags if f.numbers["where"] == "example")
    first_term_there = 0.3 * np.exp(-0.5 * (2.0 / 0.3) * 0.8 ** 2)  # w = c/|a| = 2/0.3, 0.8 rad away
    assert at_example.numbers["error_before"] == pytest.approx(0.3 - first_term_there)
    assert at_example.numbers["error_after"] == pytest.approx(0.6)  # eta = 1 reproduces the wrong target


def test_flagged_example_indices_are_sorted_unique_and_filterable() -> None:
    flags = _audit([[0.0, 0, 0, 0], [0.1, 0, 0, 0], [3.0, 0, 0, 0]], _offsets({0: 0.3}, {0: -0.3}, {3: 3.3}))
    assert flagged_example_indices(flags) == (1, 2)
    assert flagged_example_indices(flags, kinds=("limits",)) == (2,)
    assert all(f.kind in FLAG_KINDS for f in flags)


# ----------------------------------------------------------------------------- on sessions, end to end


def _run_audit(*args: str) -> dict:
    import json

    from typer.testing import CliRunner

    from retarget_cli.cli import app

    result = CliRunner().invoke(app, ["audit", *args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_audit_is_quiet_on_a_clean_session_and_catches_a_built_in_side_effect(tmp_path: Path) -> None:
    from test_compare import write_up_session

    clean, bad = tmp_path / "clean.mcap", tmp_path / "bad.mcap"
    write_up_session(clean)
    write_up_session(bad, example_errors={3: {3: 0.35}})  # example 3 also bends the elbow by 0.35 rad
    report = _run_audit(str(clean))
    assert report["flags"] == [] and len(report["examples"]) == 8
    report = _run_audit(str(bad))
    kinds = {(f["example"], f["kind"]) for f in report["flags"]}
    assert kinds == {(3, "side-effect")} and report["flagged"] == [3]
    side = report["flags"][0]["numbers"]
    assert set(side["side"]) == {"/j4"} and side["side"]["/j4"] == pytest.approx(0.35, abs=0.05)
    assert "/j2" in side["focus"]  # it did fix the unnatural prior's J2


@pytest.mark.parametrize("name", ["herb_unnatural.mcap", "herb_natural.mcap"])
def test_audit_is_quiet_on_the_bundled_samples(name: str) -> None:
    sample = REPO / "sample_logs" / name
    if not sample.is_file():
        pytest.skip(f"sample_logs/{name} not generated yet")
    assert _run_audit(str(sample))["flags"] == []


def test_train_prints_the_audit_and_puts_it_in_its_json(tmp_path: Path) -> None:
    import json

    from typer.testing import CliRunner

    from retarget_cli.cli import app
    from test_compare import write_up_session

    bad = tmp_path / "bad.mcap"
    write_up_session(bad, example_errors={3: {3: 0.35}})
    result = CliRunner().invoke(app, ["train", str(bad), "--out", str(tmp_path / "model.yaml"), "--json"])
    assert result.exit_code == 0, result.output
    # the suggested command names the session and the model, so it runs as printed
    assert f"retarget replay {bad} --model {tmp_path / 'model.yaml'} --drop 3 --out run.rrd" in result.stderr
    assert json.loads(result.stdout)["audit"]["flagged"] == [3]
    assert "side-effect" in json.dumps(json.loads(result.stdout)["audit"]["flags"])


# ----------------------------------------------------------------------------- issue 19/21: named joints, ties


def test_a_joint_the_example_names_is_never_its_side_effect() -> None:
    """Issue 19: an examples file naming /j2 and /j4 asked to move both; the old audit said
    'corrects /j2 by +2.62 rad but also moves /j4 by -0.52 rad ... is that intended?'. Residual by
    hand: the example's offsets minus the untrained function's (zero) at its pose."""
    from retarget_cli.audit import check_side_effect

    residual = np.array([0.0, 2.62, 0.0, -0.52, 0.0, 0.0, 0.0])
    named = np.isfinite(np.array([np.nan, 2.62, np.nan, -0.52, np.nan, np.nan, np.nan]))
    assert check_side_effect(0, residual, JOINTS, AuditThresholds(), named) == []
    # The same correction as a whole recorded pose (every joint named): /j4 is the paper's side effect,
    # 2.62^2 / (2.62^2 + 0.52^2) = 0.962 of |r|^2 is in /j2 (> focus_share 0.75) and 0.52 > 0.15.
    whole = check_side_effect(0, residual, JOINTS, AuditThresholds(), np.ones(N, dtype=bool))
    assert [f.reason for f in whole] == [
        "example 0: corrects /j2 by +2.62 rad but also moves /j4 by -0.52 rad (> 0.15): is that intended?"]
    # End to end: the audit of a partial example (NaN = not named) flags no side effect.
    offsets = np.full((1, N), np.nan)
    offsets[0, [1, 3]] = [2.62 - 2.0, -0.52]  # J2's target stays inside its limits [-2, 2]
    flags = _audit(SPREAD[:1], offsets)
    assert "side-effect" not in _kinds(flags)


def test_tied_side_effects_are_named_in_joint_order() -> None:
    """Issue 21: numpy's default argsort is not stable for small arrays on AVX-512, so tied residuals
    could list the side-effect joints in another order. |r| = (0, 0, 0, 2, 0.3, 0.3, 0.3): /j4 carries
    4 / 4.27 = 0.94 of |r|^2, and the three tied 0.3 rad joints follow in joint order."""
    from retarget_cli.audit import check_side_effect

    residual = np.array([0.0, 0.0, 0.0, 2.0, 0.3, 0.3, 0.3])
    flags = check_side_effect(3, residual, JOINTS, AuditThresholds(), np.ones(N, dtype=bool))
    assert [f.reason for f in flags] == [
        "example 3: corrects /j4 by +2.00 rad but also moves /j5 by +0.30, /j6 by +0.30, /j7 by +0.30 rad "
        "(> 0.15): is that intended?"]
    assert list(flags[0].numbers["side"]) == ["/j5", "/j6", "/j7"]


def test_the_workspace_offset_kept_incrementally_equals_a_full_prediction() -> None:
    """The audit keeps the offset over the workspace from update to update in O(W) (decay, evict,
    append) instead of predicting every term at every step; after each update it must equal the
    learner's own prediction (with decay and a budget, both of which the increment models)."""
    from retarget_cli.audit import _evicted_terms, _updated_workspace
    from retarget_cli.learner import OffsetLearner

    rng = np.random.default_rng(3)
    workspace = rng.uniform(-1, 1, (50, 4))
    audit = AuditInput(JOINTS, np.arange(1), np.zeros((1, 4)), np.zeros((1, N)), np.zeros((1, N)), LIMITS,
                       FixedCurvature(2.0), workspace_x=workspace)
    for per_joint in (False, True):
        learner = OffsetLearner(FixedCurvature(2.0, per_joint=per_joint), learning_rate=0.8, regularization=0.1,
                                budget=3, n_inputs=4, n_outputs=N)
        kept = np.zeros((50, N))
        for _ in range(6):
            evicting = _evicted_terms(learner)
            report = learner.update(rng.uniform(-1, 1, 4), rng.normal(0, 0.5, N))
            kept = _updated_workspace(audit, kept, learner, report.width, evicting)
            np.testing.assert_allclose(kept, learner.predict(workspace), rtol=1e-12, atol=1e-14)


def test_training_rows_give_the_audit_the_same_curvature_it_would_measure() -> None:
    """`train` hands its rows' curvature to the audit (the same learner replayed): the flags must be
    those the audit finds measuring by itself."""
    from retarget_cli.audit import audit_training
    from retarget_cli.retargeter import TrainingSettings, examples_from_arrays, train
    from retarget_cli.priors import LinearPrior

    herb = __import__("retarget_cli.config", fromlist=["load_robot_config"]).load_robot_config("herb")
    prior = LinearPrior.from_config(herb, "natural")
    # three corrections of J2 at one pose, each 0.5 rad beyond the last: their terms stack to 3c there
    x = np.tile([[np.pi, 0.2, 0.1, 1.0]], (4, 1)) + np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0.7, 0, 0, 0]])
    targets = prior.predict(x) + np.array([[0, 0.5, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0, 0],
                                           [0, 1.5, 0, 0, 0, 0, 0], [0, 0.3, 0, 0, 0, 0, 0]])
    examples = examples_from_arrays(x, targets, herb.arm_joints)
    settings = TrainingSettings()
    result = train(examples, prior, settings)
    alone = audit_training(examples, prior, settings, LIMITS)
    shared = audit_training(examples, prior, settings, LIMITS, trained=result)
    assert [f.example for f in alone.flags if f.kind == "bound"] == [2]
    assert [f.as_dict() for f in shared.flags] == [f.as_dict() for f in alone.flags]
