"""The simulated study: determinism, the operator model's mechanisms, the reach task, the command."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from retarget_cli import study as sim
from retarget_cli.config import load_robot_config
from retarget_cli.learner import FixedCurvature, OffsetLearner
from retarget_cli.robot import load_robot

FAST = sim.StudyParameters(time_limit_s=15.0, patience_s=(20.0, 30.0))


@pytest.fixture(scope="module")
def config():
    return load_robot_config("herb")


@pytest.fixture(scope="module")
def kin(config):
    return sim.Kinematics.of_robot(load_robot(config), FAST)


@pytest.fixture(scope="module")
def natural(config):
    return sim.Mapping.of_prior(config.prior("natural"))


@pytest.fixture(scope="module")
def small_study(config, kin):
    return sim.run_study(config, kin, users=3, attempts=2, seed=7, kernels=("fixed-curvature",))


def _careful(op: sim.Operator, **traits) -> sim.Operator:
    """An operator with perfect proprioception and no motor noise, other traits as given."""
    base = dict(bias=np.zeros(4), unfocus_sd=0.0, motor_sd=0.0)
    return dataclasses.replace(op, **{**base, **traits})


# ----------------------------------------------------------------------------- determinism


def test_same_seed_gives_the_same_study(config, kin, small_study) -> None:
    again = sim.run_study(config, kin, users=3, attempts=2, seed=7, kernels=("fixed-curvature",))
    assert np.array_equal(small_study.success, again.success)
    assert np.array_equal(small_study.time_s, again.time_s, equal_nan=True)
    for key, runs in small_study.training.items():
        for a, b in zip(runs, again.training[key]):
            assert np.array_equal(a.example_inputs, b.example_inputs)
            assert np.array_equal(a.learner.coefficients, b.learner.coefficients)
    dump = lambda d: json.dumps(sim.to_json(d, sim.analyse(d)), default=lambda v: np.asarray(v).tolist())  # noqa: E731
    assert dump(small_study) == dump(again)
    other = sim.run_study(config, kin, users=3, attempts=2, seed=8, kernels=("fixed-curvature",))
    assert not np.array_equal(small_study.targets, other.targets)


def test_a_users_study_does_not_depend_on_the_others(config, kin, small_study) -> None:
    # Fewer users and both kernels: user 0 and 1 still get the same traits, training and reaches.
    both = sim.run_study(config, kin, users=2, attempts=2, seed=7, kernels=("fixed-width", "fixed-curvature"))
    k = both.kernels.index("fixed-curvature")
    assert np.array_equal(both.success[k], small_study.success[0, :2])
    assert np.array_equal(both.time_s[k], small_study.time_s[0, :2], equal_nan=True)
    for u in range(2):
        assert np.array_equal(both.operators[u].bias, small_study.operators[u].bias)
        assert (both.training[("fixed-curvature", "unnatural")][u].n_examples
                == small_study.training[("fixed-curvature", "unnatural")][u].n_examples)
    # The untrained conditions are the same trials for both kernels.
    assert np.array_equal(both.success[0][:, [0, 2]], both.success[1][:, [0, 2]])


def test_kernel_free_conditions_are_identical_under_every_kernel_and_parameter(config) -> None:
    # Common random numbers: NP and UP (no kernel) are the same trials, bit for bit, whichever
    # policy or width/curvature trains the other conditions, and simulated alone or side by side.
    runs = []
    robot = load_robot(config)
    for kernels, width, curvature in ((("fixed-width",), 1.0, None), (("fixed-width",), 8.0, None),
                                      (("fixed-curvature", "fixed-width"), None, 0.5)):
        params = dataclasses.replace(FAST, width=width, curvature=curvature, time_limit_s=8.0)
        kin = sim.Kinematics.of_robot(robot, params)
        runs.append(sim.run_study(config, kin, users=2, attempts=2, seed=11, kernels=kernels, record_paths=False))
    for d in runs[1:]:
        for k in range(len(d.kernels)):
            for c in (0, 2):  # NP, UP
                assert d.success[k, :, c].tobytes() == runs[0].success[0, :, c].tobytes()
                assert d.time_s[k, :, c].tobytes() == runs[0].time_s[0, :, c].tobytes()
                assert d.outcome[k, :, c].tobytes() == runs[0].outcome[0, :, c].tobytes()
    # The widths really differed (so the trained conditions could differ).
    assert {d.width for d in runs[:2]} == {1.0, 8.0}


def test_policies_share_operators_and_examples_until_their_functions_diverge(config, kin) -> None:
    d = sim.run_study(config, kin, users=3, attempts=1, seed=5, record_paths=False)
    for prior in sim.PRIORS:
        for fw, fc in zip(d.training[("fixed-width", prior)], d.training[("fixed-curvature", prior)]):
            assert np.array_equal(fw.believed[: min(len(fw.believed), len(fc.believed))],
                                  fc.believed[: min(len(fw.believed), len(fc.believed))])
            if fw.n_examples and fc.n_examples:
                # Before the first example the two functions are the same prior: the first complaint
                # is at the same frame, with the same pose, target and noise.
                assert fw.example_frames[0] == fc.example_frames[0]
                assert np.array_equal(fw.example_inputs[0], fc.example_inputs[0])
                assert np.array_equal(fw.example_targets[0], fc.example_targets[0])


def test_matched_width_is_the_first_up_corrections_curvature_width(config) -> None:
    width, curvature, rule = sim.kernel_parameters(config, sim.StudyParameters())
    offset = np.asarray(config.prior("unnatural").bias) - np.asarray(config.prior("natural").bias)
    assert curvature == config.kernel.curvature
    assert width == pytest.approx(curvature / np.abs(offset).sum())  # HERB's UP: one joint, so |.|_1 = |.|_2
    assert "matched" in rule
    # A fixed-curvature learner given that correction gets exactly that width.
    learner = OffsetLearner(FixedCurvature(curvature))
    learner.update(np.zeros(4), -offset)
    assert learner.widths[0] == pytest.approx(width)
    assert sim.kernel_parameters(config, sim.StudyParameters(width=2.5, curvature=1.0))[:2] == (2.5, 1.0)


def test_seeds_batched_together_equal_each_seed_alone(config, kin) -> None:
    kin = sim.Kinematics.of_robot(load_robot(config), dataclasses.replace(FAST, time_limit_s=6.0))
    both = sim.run_studies(config, kin, users=2, attempts=1, seeds=(3, 4), kernels=("fixed-width",), record_paths=False)
    for d in both:
        alone = sim.run_study(config, kin, users=2, attempts=1, seed=d.seed, kernels=("fixed-width",), record_paths=False)
        assert np.array_equal(alone.success, d.success) and np.array_equal(alone.time_s, d.time_s, equal_nan=True)


# ----------------------------------------------------------------------------- mappings


def test_stacked_mappings_equal_each_mapping(config) -> None:
    rng = np.random.default_rng(0)
    up = config.prior("unnatural")
    mappings = [sim.Mapping.of_prior(up)]  # no offset
    for per_joint, m in ((False, 3), (True, 5)):
        learner = OffsetLearner(FixedCurvature(2.0, per_joint=per_joint))
        for _ in range(m):
            learner.update(rng.normal(size=4), rng.normal(0, 0.3, size=7))
        mappings.append(sim.Mapping.of_prior(up, learner))
    stacked = sim.StackedMappings.of(mappings)
    X = rng.normal(size=(3, 4))
    got = stacked(X, np.arange(3))
    for t, mapping in enumerate(mappings):
        assert np.allclose(got[t], mapping(X[t : t + 1])[0], atol=1e-12)


# ----------------------------------------------------------------------------- training


def test_careful_operator_gives_no_examples_on_np_and_repairs_up(config, kin, natural) -> None:
    op = _careful(sim.draw_operators(1, 0, FAST)[0], leniency=0.15, patience_s=30.0)
    centre = sim.exploration_centre(kin, natural)
    up = sim.Mapping.of_prior(config.prior("unnatural"))
    on_np = sim.train_operator(op, natural, natural, config.kernel, "fixed-curvature", centre, kin,
                               np.random.default_rng(1))
    on_up = sim.train_operator(op, up, natural, config.kernel, "fixed-curvature", centre, kin,
                               np.random.default_rng(1))
    # With the tracker drift (0.02 rad) below its leniency, NP looks right: nothing to teach.
    assert on_np.n_examples == 0 and on_np.stop_reason == "satisfied"
    assert on_up.n_examples >= 1
    # The first example corrects shoulder pitch (J2) by about -0.6 rad, the UP offset, and the operator
    # focused on the angle that drives J2.
    first = on_up.learner.coefficients[0]
    assert first[1] == pytest.approx(-0.6, abs=0.1)
    assert on_up.focus[0] == 1
    # After training the function is close to the intention along the path it explored.
    trained = sim.Mapping.of_prior(config.prior("unnatural"), on_up.learner)
    error = np.abs(kin.clamp(trained(on_up.held)) - kin.clamp(natural(on_up.believed))).max(axis=1)
    assert np.median(error) < 0.15 < 0.6


def test_poor_proprioception_adds_offsets_to_unfocused_joints(config, kin, natural) -> None:
    # The focus side-effect: the same operator with more wander in its unfocused angles leaves larger
    # corrections in joints other than the one it meant to fix.
    base = sim.draw_operators(1, 0, FAST)[0]
    centre = sim.exploration_centre(kin, natural)
    up = sim.Mapping.of_prior(config.prior("unnatural"))
    side = {}
    for sd in (0.0, 0.3):
        op = _careful(base, unfocus_sd=sd, leniency=0.2)
        run = sim.train_operator(op, up, natural, config.kernel, "fixed-width", centre, kin, np.random.default_rng(3))
        a = run.learner.coefficients[0]
        assert run.focus[0] == 1 and abs(a[1]) > 0.4
        side[sd] = np.abs(np.delete(a[:4], 1)).max()
    assert side[0.0] < 0.06 < 0.15 < side[0.3]


def test_the_number_of_examples_comes_from_the_stopping_rule(config, kin, natural) -> None:
    # A hopeless operator (wander far above its leniency) keeps complaining right after each example:
    # it gives up after give_up_after + 1 rapid complaints, the last not taken as an example.
    op = _careful(sim.draw_operators(1, 0, FAST)[0], unfocus_sd=0.4, leniency=0.05, patience_s=30.0)
    up = sim.Mapping.of_prior(config.prior("unnatural"))
    centre = sim.exploration_centre(kin, natural)
    run = sim.train_operator(op, up, natural, config.kernel, "fixed-curvature", centre, kin, np.random.default_rng(0))
    assert run.stop_reason == "frustrated" and run.n_examples == FAST.give_up_after
    assert (np.diff(run.example_frames) <= FAST.frustration_s * FAST.rate_hz).all()
    # The same operator with endless tolerance for frustration trains until its time is up.
    patient = sim.Kinematics.of_robot(load_robot(config), dataclasses.replace(FAST, give_up_after=10**6))
    run = sim.train_operator(op, up, natural, config.kernel, "fixed-curvature", centre, patient, np.random.default_rng(0))
    assert run.stop_reason == "out of time" and run.n_examples > FAST.give_up_after
    assert run.end_frame == int(round(op.patience_s * FAST.rate_hz))


# ----------------------------------------------------------------------------- the task


def test_table_contact(kin, natural) -> None:
    start = sim.start_pose(kin, natural)[None]
    assert not kin.touches_table(kin.links(kin.clamp(natural(start))))[0]
    # A hand below the table top, over the table: contact.
    low = sim.model_ik(kin, natural, np.array([[0.5, -0.1, FAST.table_height - 0.05]]), start)
    assert kin.touches_table(kin.links(kin.clamp(natural(low))))[0]


def test_reach_outcomes(config, kin, natural) -> None:
    op = _careful(sim.draw_operators(1, 0, FAST)[0])
    targets = sim.draw_targets(4, 3, 0, FAST).reshape(-1, 3)
    frozen = sim.Mapping("frozen", np.zeros((7, 4)), natural(sim.start_pose(kin, natural)[None])[0])  # ignores the operator
    cases = [natural] * len(targets) + [frozen]
    res = sim.run_reaches(kin, sim.StackedMappings.of(cases), natural, [op] * len(cases),
                          np.concatenate([targets, targets[:1]]), [np.random.default_rng(i) for i in range(len(cases))])
    ok = res.success[:-1]
    # NP with a careful operator: most grasps succeed, within a few seconds, end effector within tolerance.
    assert ok.mean() >= 0.75
    assert (res.time_s[:-1][ok] < 12).all() and (res.final_distance[:-1][ok] <= FAST.tolerance).all()
    # The others knocked the bottle (the gripper arrived a little high or low): not a table touch.
    assert set(res.outcome[:-1][~ok].tolist()) <= {sim.OUTCOMES.index("knocked over")}
    # A robot that does not follow: timeout at the limit, no time recorded.
    assert not res.success[-1] and res.timed_out[-1] and np.isnan(res.time_s[-1])
    assert sim.OUTCOMES[res.outcome[-1]] == "timeout"
    assert len(res.hand_paths[-1]) == pytest.approx(FAST.max_steps / 3, abs=1)


def test_a_grasp_needs_the_gripper_turned_and_slow(config, kin, natural) -> None:
    op = _careful(sim.draw_operators(1, 0, FAST)[0])
    targets = sim.draw_targets(2, 3, 0, FAST).reshape(-1, 3)
    rngs = lambda: [np.random.default_rng(i) for i in range(len(targets))]  # noqa: E731 - the same noise each run
    stacked = sim.StackedMappings.of([natural] * len(targets))
    base = sim.run_reaches(kin, stacked, natural, [op] * len(targets), targets, rngs(), record_paths=False)
    assert base.success.any()
    # Demand an impossible approach angle: nothing is a grasp any more (the same trials time out).
    strict = sim.Kinematics.of_robot(load_robot(config), dataclasses.replace(FAST, grasp_angle_tolerance_deg=0.0,
                                                                             time_limit_s=6.0))
    res = sim.run_reaches(strict, stacked, natural, [op] * len(targets), targets, rngs(), record_paths=False)
    assert not res.success.any()
    # A bottle that falls at any speed: every would-be grasp knocks it over instead.
    fragile = sim.Kinematics.of_robot(load_robot(config), dataclasses.replace(FAST, max_grasp_speed=1e-9))
    res = sim.run_reaches(fragile, stacked, natural, [op] * len(targets), targets, rngs(), record_paths=False)
    assert not res.success.any() and res.knocked_over[base.success].all()


def test_reaching_under_up_is_slower_than_under_np(config, kin, natural) -> None:
    op = _careful(sim.draw_operators(1, 0, FAST)[0])
    up = sim.Mapping.of_prior(config.prior("unnatural"))
    targets = sim.draw_targets(1, 4, 0, FAST)[0]
    res = sim.run_reaches(kin, sim.StackedMappings.of([natural] * 4 + [up] * 4), natural, [op] * 8,
                          np.concatenate([targets, targets]), [np.random.default_rng(i) for i in range(8)])
    assert res.success[:4].all()
    t_np = res.time_s[:4]
    t_up = np.where(res.success[4:], res.time_s[4:], FAST.time_limit_s)
    assert (t_up > t_np).all()


# ----------------------------------------------------------------------------- analysis and command


def test_analysis_is_consistent_with_the_trials(small_study) -> None:
    (a,) = sim.analyse(small_study)
    rates = small_study.success[0].mean(axis=2)
    assert a.success["UP trained"].mean == pytest.approx(rates[:, 3].mean())
    assert a.training_effect == pytest.approx((rates[:, [1, 3]].mean() - rates[:, [0, 2]].mean()))
    assert a.prior_effect == pytest.approx((rates[:, [0, 1]].mean() - rates[:, [2, 3]].mean()))
    assert a.non_inferiority[0].mean_difference == pytest.approx((rates[:, 3] - rates[:, 0]).mean())
    ups = [r.n_examples for r in small_study.training[("fixed-curvature", "unnatural")]]
    assert list(a.examples["UP trained"]) == ups


def _retarget(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    # the module, not the console script: the script exists only where the package is installed
    # (mutmut runs the suite on a copy with no install; tests/test_install.py checks the script)
    return subprocess.run([sys.executable, "-m", "retarget_cli.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def _cli(monkeypatch, capsys, tmp_path: Path, *args: str) -> tuple[int, str, str]:
    """The CLI in-process, in ``tmp_path`` (a subprocess costs seconds of imports): code, stdout, stderr."""
    from cli_run import run_cli

    monkeypatch.chdir(tmp_path)
    return run_cli(monkeypatch, capsys, *args)


def test_command_writes_tables_and_recording_and_json_is_one_document_on_stdout(tmp_path: Path, monkeypatch, capsys) -> None:
    fast = tmp_path / "fast.yaml"
    fast.write_text("time: {time_limit_s: 10.0}\ntraining: {patience_s: [15.0, 20.0]}\n")
    common = ("study", "--users", "2", "--attempts", "1", "--kernel", "fixed-curvature", "--params", str(fast))
    code, out, err = _cli(monkeypatch, capsys, tmp_path, *common, "--out", "t.rrd")
    assert code == 0, err
    assert "Repeated-measures ANOVA" in out and "Non-inferiority" in out
    assert "[Wilson 95%]" in out  # titles are not eaten as rich markup
    code, out, err = _cli(monkeypatch, capsys, tmp_path, *common, "--out", "s.rrd", "--json")
    assert code == 0, err
    payload = json.loads(out)  # the whole of stdout is one JSON document: no tables
    result = payload["kernels"]["fixed-curvature"]
    assert set(result["conditions"]) == set(sim.CONDITIONS)
    for condition in result["conditions"].values():
        low, high = condition["success"]["ci95"]
        assert 0.0 <= low <= condition["success"]["mean"] <= high <= 1.0
    assert [e["effect"] for e in result["anova"]["effects"]] == ["prior quality", "training", "prior quality x training"]
    assert len(result["non_inferiority"][0]["p_values"]) == 11
    assert min(result["non_inferiority_exact"][0]["p_values"]) >= 0.25  # 2 users: p >= 2^-2
    assert payload["provenance"]["config_sha256"] and payload["provenance"]["options"]["seed"] == 0
    assert payload["parameters"]["time_limit_s"] == 10.0 and payload["provenance"]["params_file"] == str(fast)
    assert "Repeated-measures" not in out and "study: config herb" in err

    from rerun.chunk import RrdReader

    entities = {chunk.entity_path for chunk in RrdReader(str(tmp_path / "s.rrd")).stream()}
    assert any(e.startswith("/world/training/fixed-curvature/unnatural/op") for e in entities)
    assert any(e.startswith("/results/success/") for e in entities)
    # operators are numbered as the printed tables number users (1..N), not from 0; every user has bottles
    users = {e.split("/")[5] for e in entities if e.startswith("/world/training/") and len(e.split("/")) > 5}
    assert users == {"op1", "op2"}
    assert {"/world/bottles/op1", "/world/bottles/op2"} <= entities
    assert "/summary" in entities


def test_command_runs_many_seeds_and_reports_distributions(tmp_path: Path, monkeypatch, capsys) -> None:
    fast = tmp_path / "fast.yaml"
    fast.write_text("time: {time_limit_s: 8.0}\ntraining: {patience_s: [10.0, 12.0]}\n")
    code, out, err = _cli(monkeypatch, capsys, tmp_path, "study", "--users", "2", "--attempts", "1", "--seeds", "0-2",
                          "--params", fast, "--width", "2.0", "--out", "m.rrd", "--json")
    assert code == 0, err
    payload = json.loads(out)
    seeds = payload["seeds"]
    assert seeds["seeds"] == [0, 1, 2]
    for kernel in sim.KERNELS:
        success = seeds["kernels"][kernel]["success"]["UP trained"]
        assert len(success["per_seed"]) == 3 and success["min"] <= success["median"] <= success["max"]
    assert payload["first_seed"]["kernel_parameters"]["width"] == 2.0
    difference = seeds["kernel_difference_up_trained"]
    assert difference["fixed_curvature_better"] + difference["fixed_width_better"] + difference["ties"] == 3
    assert payload["provenance"]["options"]["seeds"] == "0-2"


@pytest.mark.parametrize("args, message", [
    (["--seeds", "3-1"], "--seeds '3-1'"),
    (["--seeds", "a,b"], "is not a seed"),
    (["--width", "-1"], "--width must be a number > 0"),
    (["--params", "missing.yaml"], "--params missing.yaml: no such study parameter file"),
])
def test_command_option_errors_are_one_line(tmp_path: Path, monkeypatch, capsys, args, message) -> None:
    code, out, err = _cli(monkeypatch, capsys, tmp_path, "study", *args, "--out", "s.rrd")
    assert code == 2 and err.strip().count("\n") == 0 and message in err and out == ""
    assert not (tmp_path / "s.rrd").exists()


def test_command_rejects_bad_options_in_one_line(tmp_path: Path) -> None:
    done = _retarget("study", "--kernel", "gaussian", "--out", "s.rrd", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "fixed-width, fixed-curvature, both" in done.stderr
    assert not (tmp_path / "s.rrd").exists()


def test_unfocused_correction_reports_the_side_effect(config, kin, natural) -> None:
    base = sim.draw_operators(1, 0, FAST)[0]
    centre = sim.exploration_centre(kin, natural)
    up = sim.Mapping.of_prior(config.prior("unnatural"))
    sizes = {}
    for sd in (0.0, 0.3):
        op = _careful(base, unfocus_sd=sd, leniency=0.2)
        run = sim.train_operator(op, up, natural, config.kernel, "fixed-width", centre, kin, np.random.default_rng(3))
        sizes[sd] = sim.unfocused_corrections(run)
        assert sizes[sd].shape == (run.n_examples,)
    assert sizes[0.0].mean() < sizes[0.3].mean()
