"""The model file: deterministic bytes, exact reload, compact snapshots, and clear refusals."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.model_io import check_robot, dump_model, load_model, make_provenance, save_model
from retarget_cli.priors import LinearPrior
from retarget_cli.retargeter import TrainingSettings, examples_from_arrays, train

CONFIG = load_robot_config("herb")
UP = LinearPrior.from_config(CONFIG, "unnatural")
RNG = np.random.default_rng(21)
X = np.column_stack([np.pi + RNG.uniform(-1, 1, 9), RNG.uniform(-1, 1, 9), RNG.uniform(-1, 1, 9),
                     RNG.uniform(0.2, 2, 9)])
TARGETS = LinearPrior.from_config(CONFIG, "natural").predict(X) + RNG.normal(0, 0.05, (9, 7))
TARGETS[4, 5:] = np.nan  # one example leaves the last two joints unconstrained
EXAMPLES = examples_from_arrays(X, TARGETS, CONFIG.arm_joints).with_dropped([6])
PROBE = np.pi * np.array([1, 0, 0, 0]) + RNG.normal(0, 0.8, (300, 4))
PROBE_TIMES = np.sort(RNG.integers(0, 11_000_000_000, 300)).astype(np.int64)

CASES = {
    "online": dict(),
    "online-decay-budget-per-joint": dict(regularization=0.07, learning_rate=0.9, budget=4, per_joint=True),
    "online-fixed-width": dict(policy="fixed-width", width=5.0, regularization=0.02),
    "batch": dict(mode="batch"),
    "batch-fixed-width": dict(mode="batch", policy="fixed-width", regularization=0.1),
}


def trained(case: str):
    # the curvature search is not what this file tests: the quick measurement keeps it fast
    return train(EXAMPLES, UP, TrainingSettings.from_kernel_defaults(CONFIG.kernel, **CASES[case]),
                 curvature_search=False)


def provenance(tmp_path: Path):
    log = tmp_path / "session.mcap"
    log.write_bytes(b"not really a log, but hashed all the same")
    return make_provenance(CONFIG, log, {"prior": "unnatural"})


@pytest.mark.parametrize("case", list(CASES))
def test_save_load_resave_is_byte_identical_and_predicts_identically(case: str, tmp_path: Path) -> None:
    result = trained(case)
    prov = provenance(tmp_path)
    save_model(tmp_path / "m.yaml", result, CONFIG, prov)
    model = load_model(tmp_path / "m.yaml")
    save_model(tmp_path / "again.yaml", model.as_training_result(), CONFIG, prov)
    assert (tmp_path / "m.yaml").read_bytes() == (tmp_path / "again.yaml").read_bytes()
    np.testing.assert_array_equal(model.predict(PROBE), result.function.predict(PROBE))  # bit for bit
    if result.snapshots is not None:
        assert len(model.snapshots) == len(result.snapshots)
        for mine, theirs in zip(result.snapshots.learners, model.snapshots.learners):
            np.testing.assert_array_equal(theirs.predict(PROBE), mine.predict(PROBE))
        np.testing.assert_array_equal(model.stepwise_predict(PROBE, PROBE_TIMES),
                                      result.stepwise_predict(PROBE, PROBE_TIMES))
    np.testing.assert_array_equal(model.examples.dropped, EXAMPLES.dropped)
    np.testing.assert_array_equal(model.examples.targets, EXAMPLES.targets)  # NaN where not named
    assert model.settings == result.settings
    assert [repr(r) for r in model.rows] == [repr(r) for r in result.rows]  # repr: NaN == NaN here


def test_snapshots_are_stored_compactly_and_match_the_online_learners() -> None:
    result = trained("online-decay-budget-per-joint")
    text = dump_model(result, CONFIG, make_provenance(CONFIG, None))
    steps = yaml.safe_load(text)["snapshots"]["steps"]
    assert len(steps) == int(EXAMPLES.used.sum()) + 1
    assert all("terms" not in step for step in steps)  # every one is a run of the history times a scale
    assert [s["stop"] - s["first"] for s in steps] == [0, 1, 2, 3, 4, 4, 4, 4, 4]  # the budget keeps 4
    # Replaying the online updates by hand gives the stored snapshots to float rounding.
    learner = result.settings.new_learner(7)
    used = np.flatnonzero(EXAMPLES.used)
    for k, i in enumerate(used, start=1):
        y = EXAMPLES.targets[i] - UP.predict(EXAMPLES.x[i])
        y = np.where(np.isfinite(y), y, learner.predict(EXAMPLES.x[i][None])[0])
        learner.update(EXAMPLES.x[i], y)
        np.testing.assert_allclose(result.snapshots.learners[k].coefficients, learner.coefficients,
                                   rtol=1e-14, atol=1e-16)


def test_same_inputs_give_the_same_bytes_and_time_only_when_asked(tmp_path: Path) -> None:
    prov = provenance(tmp_path)
    assert dump_model(trained("online"), CONFIG, prov) == dump_model(trained("online"), CONFIG, prov)
    stamped = make_provenance(CONFIG, tmp_path / "session.mcap", timestamp=True)
    assert stamped.created and "created: null" in dump_model(trained("online"), CONFIG, prov)
    doc = yaml.safe_load(dump_model(trained("online"), CONFIG, prov))
    assert doc["provenance"]["source_log"]["sha256"] == prov.source_sha256
    assert doc["provenance"]["config"]["sha256"] == CONFIG.sha256


def test_floats_are_written_repr_exact() -> None:
    values = np.concatenate([RNG.normal(0, 1, 200), RNG.normal(0, 1, 50) * 1e-300, [1e16, 2.0**-1074, 0.1 + 0.2]])
    text = yaml.safe_dump(values.tolist(), default_flow_style=None, width=1 << 30)
    assert np.array_equal(np.array(yaml.safe_load(text)), values)  # the library premise the writer relies on
    # ...and the model writer keeps it: every stored number of a model with awkward floats reads back
    # bit for bit (fields compared with the in-memory learner and the inputs, not with load_model).
    x = np.pi + np.array([[0.1 + 0.2, 1e-300, 2.0**-1074, 1 / 3], [-0.7, 0.3, 1e-17, 2 / 3]])
    targets = LinearPrior.from_config(CONFIG, "natural").predict(x) + np.array([[1e-300, 0.1 + 0.2, 0, 0, 1e-16, 0, 0],
                                                                                 [0, 0, 1 / 3, 0, 0, 2.0**-1074, 0]])
    examples = examples_from_arrays(x, targets, CONFIG.arm_joints)
    result = train(examples, UP, TrainingSettings.from_kernel_defaults(CONFIG.kernel), curvature_search=False)
    doc = yaml.safe_load(dump_model(result, CONFIG, make_provenance(CONFIG, None)))
    learner = result.function.learner
    for key, stored in (("centres", learner.centres), ("coefficients", learner.coefficients), ("widths", learner.widths)):
        assert np.array_equal(np.array(doc["offset"][key]), np.asarray(stored)), key
    assert np.array_equal(np.array([e["x"] for e in doc["examples"]]), x)
    written = np.array([[e["targets"][j] for j in CONFIG.arm_joints] for e in doc["examples"]])
    assert np.array_equal(written, targets)


def test_non_models_are_refused(tmp_path: Path) -> None:
    """The whole one-line message of each file that is not a model at all."""
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    (tmp_path / "number.yaml").write_text("7\n")
    (tmp_path / "binary.yaml").write_bytes(b"\x89PNG\x00\xff")  # 0x89 cannot start a UTF-8 character
    for name, problem in (("list.yaml", "not a retarget model (expected a mapping with 'schema: retarget.model')"),
                          ("number.yaml", "not a retarget model (expected a mapping with 'schema: retarget.model')"),
                          ("binary.yaml", "not a YAML model file (not UTF-8 text: byte 0, line 1)"),
                          ("missing.yaml", "cannot read model (No such file or directory)")):
        with pytest.raises(RetargetError) as err:
            load_model(tmp_path / name)
        assert str(err.value) == f"{tmp_path / name}: {problem}"


def test_a_model_for_another_robot_is_refused(tmp_path: Path) -> None:
    save_model(tmp_path / "m.yaml", trained("online"), CONFIG, make_provenance(CONFIG, None))
    model = load_model(tmp_path / "m.yaml")
    check_robot(model, CONFIG)
    check_robot(model, load_robot_config("herb_unnatural"))  # the same robot with another default prior


# (the config replay is given, the whole one-line message): another robot names the model's robot
# and the flag to pass; a config of the model's name whose arm joints changed lists both joint lists
# in order, comma-separated (the model's as written by save_model: CONFIG.arm_joints).
OTHER_ROBOT = [
    (lambda: load_robot_config("iiwa14"),
     "model made for robot 'herb', not 'iiwa14'; pass --config herb or train a model for iiwa14"),
    (lambda: dataclasses.replace(CONFIG, arm_joints=("/j1", "/j2", "/j3", "/j4", "/j5", "/j6", "/wrist")),
     "'robot.joint_names' /j1, /j2, /j3, /j4, /j5, /j6, /j7 differ from config 'herb' "
     "(/j1, /j2, /j3, /j4, /j5, /j6, /wrist)"),
    (lambda: dataclasses.replace(CONFIG, arm_joints=("/j2", "/j1", "/j3", "/j4", "/j5", "/j6", "/j7")),
     "'robot.joint_names' /j1, /j2, /j3, /j4, /j5, /j6, /j7 differ from config 'herb' "
     "(/j2, /j1, /j3, /j4, /j5, /j6, /j7)"),  # the same joints in another order map columns wrongly
]


@pytest.mark.parametrize("index", range(len(OTHER_ROBOT)))
def test_a_model_for_another_robot_or_other_joints_is_refused_with_the_whole_message(tmp_path: Path,
                                                                                    index: int) -> None:
    save_model(tmp_path / "m.yaml", trained("online"), CONFIG, make_provenance(CONFIG, None))
    model = load_model(tmp_path / "m.yaml")
    config, problem = OTHER_ROBOT[index]
    with pytest.raises(RetargetError) as err:
        check_robot(model, config())
    assert str(err.value) == f"{tmp_path / 'm.yaml'}: {problem}"


def test_stepwise_replay_of_a_batch_model_is_refused_with_the_whole_message(tmp_path: Path) -> None:
    save_model(tmp_path / "m.yaml", trained("batch"), CONFIG, make_provenance(CONFIG, None))
    model = load_model(tmp_path / "m.yaml")
    assert model.snapshots is None  # batch training keeps no function per example
    with pytest.raises(RetargetError) as err:
        model.stepwise_predict(PROBE, PROBE_TIMES)
    assert str(err.value) == f"{tmp_path / 'm.yaml'}: trained in batch mode, it has no snapshots for --stepwise"


def test_short_lists_and_mappings_are_written_on_one_line_in_flow_style() -> None:
    """The documented look of the file (module docstring): a list or mapping of plain values is one
    line in YAML flow style, however long; nesting is block style. Expected lines are spelled here from
    the inputs (floats as repr, which YAML writes unchanged for these values)."""
    result = train(SMALL, UP, TrainingSettings.from_kernel_defaults(CONFIG.kernel), curvature_search=False)
    lines = dump_model(result, CONFIG, make_provenance(CONFIG, None)).splitlines()

    def flow(values) -> str:
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    joints = "[" + ", ".join(CONFIG.arm_joints) + "]"
    assert f"  joint_names: {joints}" in lines  # robot.joint_names, and prior.joint_names alike
    assert "  inputs: [shoulder_yaw, shoulder_pitch, upper_arm_twist, elbow]" in lines
    assert f"  bias: {flow(UP.bias)}" in lines
    assert all(f"  - {flow(row)}" in lines for row in UP.matrix)  # a matrix: one row a line
    for x in SMALL.x:
        assert f"  x: {flow(x)}" in lines
    first_targets = "{" + ", ".join(f"{j}: {float(t)!r}" for j, t in zip(CONFIG.arm_joints, SMALL.targets[0])) + "}"
    assert f"  targets: {first_targets}" in lines
    assert "  - {examples: 0, number: null, time_ns: null, first: 0, stop: 0, scale: 1.0}" in lines
    assert "  options: {}" in lines and "  notes: []" in lines
    block = lines.index("  centres:")  # (m, 4) centres: block list, one flow row per term
    assert all(line.startswith("  - [") and line.count(",") == 3 for line in lines[block + 1:block + 5])


def test_a_model_as_prior_round_trips_with_its_own_terms(tmp_path: Path) -> None:
    save_model(tmp_path / "first.yaml", trained("batch"), CONFIG, make_provenance(CONFIG, None))
    first = load_model(tmp_path / "first.yaml")
    prior = first.as_prior()
    second = train(EXAMPLES, prior, TrainingSettings.from_kernel_defaults(CONFIG.kernel), curvature_search=False)
    save_model(tmp_path / "second.yaml", second, CONFIG, make_provenance(CONFIG, None))
    loaded = load_model(tmp_path / "second.yaml")
    assert loaded.prior.describe()["source_sha256"] == first.sha256
    np.testing.assert_array_equal(loaded.predict(PROBE), second.function.predict(PROBE))
    np.testing.assert_array_equal(loaded.prior.predict(PROBE), first.predict(PROBE))


def test_an_unwritable_output_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(RetargetError, match="does not exist"):
        save_model(tmp_path / "no" / "such" / "m.yaml", trained("online"), CONFIG, make_provenance(CONFIG, None))
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- every key of the layout

DELETE = object()  # table value: remove the key instead of setting it

# (file variant, key path, wording of the type the loader expects): each key is both deleted and
# given a value of the wrong type; the one-line message must be "<file>: '<full key path>' is missing"
# or "... must be <wording>, got <type> <value>". Variants: "curvature" (the config's default,
# online fixed curvature), "width" (online fixed width), "budget" (a budget dropped old terms: the
# snapshot history is written in full), "full-step" (snapshot 2 written in full, as the writer does
# when a snapshot is not a run of the history) and "model-prior" (a trained model as the prior).
TYPED_KEYS = [
    ("curvature", "robot", "a mapping"),
    ("curvature", "robot.name", "a string"),
    ("curvature", "robot.config", "a string"),
    ("curvature", "robot.config_sha256", "a string"),
    ("curvature", "robot.joint_names", "a list"),
    ("curvature", "robot.inputs", "a list"),
    ("curvature", "training", "a mapping"),
    ("curvature", "prior", "a mapping"),
    ("curvature", "prior.kind", "a string"),
    ("curvature", "prior.name", "a string"),
    ("curvature", "prior.joint_names", "a list"),
    ("curvature", "prior.inputs", "a list"),
    ("curvature", "prior.matrix", "a list"),
    ("curvature", "prior.bias", "a list"),
    ("curvature", "offset", "a mapping"),
    ("curvature", "offset.policy", "a string"),
    ("curvature", "offset.curvature", "a number"),
    ("curvature", "offset.max_width", "a number"),
    ("curvature", "offset.per_joint", "true or false"),
    ("curvature", "offset.n_terms", "a number"),
    ("curvature", "offset.centres", "a list"),
    ("curvature", "offset.coefficients", "a list"),
    ("curvature", "offset.widths", "a list"),
    ("curvature", "offset.learning_rate", "a number"),
    ("curvature", "offset.regularization", "a number"),
    ("width", "offset.width", "a number"),
    ("curvature", "examples", "a list"),
    ("curvature", "examples[1].number", "a number"),
    ("curvature", "examples[1].time_ns", "a number"),
    ("curvature", "examples[1].t_s", "a number"),
    ("curvature", "examples[1].frame", "a number"),
    ("curvature", "examples[1].dropped", "true or false"),
    ("curvature", "examples[1].x", "a list"),
    ("curvature", "examples[1].targets", "a mapping"),
    ("curvature", "snapshots.steps", "a list"),
    ("curvature", "snapshots.steps[2].number", "a number"),
    ("curvature", "snapshots.steps[2].time_ns", "a number"),
    ("curvature", "snapshots.steps[2].first", "a number"),
    ("curvature", "snapshots.steps[2].stop", "a number"),
    ("curvature", "snapshots.steps[2].scale", "a number"),
    ("budget", "snapshots.history.n_terms", "a number"),
    ("budget", "snapshots.history.centres", "a list"),
    ("budget", "snapshots.history.coefficients", "a list"),
    ("budget", "snapshots.history.widths", "a list"),
    ("full-step", "snapshots.steps[2].terms.n_terms", "a number"),
    ("full-step", "snapshots.steps[2].terms.centres", "a list"),
    ("full-step", "snapshots.steps[2].terms.coefficients", "a list"),
    ("full-step", "snapshots.steps[2].terms.widths", "a list"),
    ("model-prior", "prior.prior", "a mapping"),
    ("model-prior", "prior.prior.kind", "a string"),
    ("model-prior", "prior.prior.inputs", "a list"),
    ("model-prior", "prior.prior.matrix", "a list"),
    ("model-prior", "prior.offset", "a mapping"),
    ("model-prior", "prior.offset.policy", "a string"),
    ("model-prior", "prior.offset.n_terms", "a number"),
    ("model-prior", "prior.offset.widths", "a list"),
    ("model-prior", "prior.offset.learning_rate", "a number"),
]
_WRONG = {"a string": (7, "int 7")}  # any other wording: the text "seven"

# (variant, key path, value or DELETE, the exact problem after "'<key path>' "; a report row is named
# as a whole: "'report[0]' ...")
SPECIAL_KEYS = [
    ("curvature", "schema", DELETE, "is None, expected 'retarget.model' (is this a retarget model file?)"),
    ("curvature", "schema", 7, "is 7, expected 'retarget.model' (is this a retarget model file?)"),
    ("curvature", "version", DELETE, "is None; this tool reads version 1"),
    ("curvature", "version", "1", "is '1'; this tool reads version 1"),
    ("curvature", "version", 2, "is 2; this tool reads version 1"),
    ("curvature", "schema", "something.else", "is 'something.else', expected 'retarget.model' (is this a retarget model file?)"),
    ("curvature", "robot.joint_names[2]", 5, "must be a joint name (text), got int 5"),
    ("curvature", "robot.inputs", ["elbow"],
     "is ['elbow']; this tool's inputs are ['shoulder_yaw', 'shoulder_pitch', 'upper_arm_twist', 'elbow']"),
    ("curvature", "prior.inputs", ["shoulder_pitch", "shoulder_yaw", "upper_arm_twist", "elbow"],
     "is ['shoulder_pitch', 'shoulder_yaw', 'upper_arm_twist', 'elbow']; this tool's inputs are "
     "['shoulder_yaw', 'shoulder_pitch', 'upper_arm_twist', 'elbow']"),  # the matrix's columns swapped
    ("curvature", "prior.kind", "spline", "is 'spline'; valid: linear, model"),
    ("model-prior", "prior.prior.kind", "spline", "is 'spline'; valid: linear, model"),
    ("curvature", "prior.joint_names[0]", 5, "must be a joint name (text), got int 5"),
    ("curvature", "offset.policy", "splines", "is 'splines'; valid: fixed-width, fixed-curvature"),
    ("curvature", "offset.n_terms", -1, "must be a whole number >= 0, got -1"),
    ("curvature", "offset.n_terms", True, "must be a whole number >= 0, got True"),
    ("curvature", "offset.learning_rate", float("inf"), "must be a finite number, got inf"),
    ("curvature", "offset.coefficients", [[0.0] * 7], "has shape 1x7, expected 4x7"),
    ("curvature", "prior.bias", [0.0, float("nan"), 0.0, 0.0, 0.0, 0.0, 0.0], "must hold finite numbers"),
    ("curvature", "offset.min_width", "seven", "must be a number, got str 'seven'"),  # optional, but typed
    ("curvature", "offset.budget", "seven", "must be a number, got str 'seven'"),
    ("curvature", "examples[1]", 3, "must be a mapping"),
    ("curvature", "examples[1].targets./j2", "up", "must be a number, got str 'up'"),
    ("curvature", "examples[0].targets./j9", 1.0, "is not a robot joint; valid: /j1, /j2, /j3, /j4, /j5, /j6, /j7"),
    ("curvature", "examples[1].x", [1.0, 2.0], "has shape 2, expected 4"),
    ("curvature", "snapshots.history", DELETE, "is missing"),
    ("curvature", "snapshots.history", 7, "must be a mapping"),
    ("curvature", "snapshots.steps", [], "is empty (the untrained snapshot 0 is always written)"),
    ("curvature", "snapshots.steps[2]", "seven", "must be a mapping"),
    ("curvature", "snapshots.steps[3].stop", 99, "range 0..99 is outside the 4 history terms"),
    ("curvature", "training.speed", 1.0, "is not a training setting; valid: budget, curvature, learning_rate, "
     "max_width, min_width, mode, per_joint, policy, regularization, width"),
    *[("curvature", f"training.{key}", "fast", "must be a number, got 'fast'")
      for key in ("width", "curvature", "max_width", "min_width", "learning_rate", "regularization", "budget")],
    # every setting is written (None where unset), so a missing one is refused, not defaulted
    *[("width", f"training.{key}", DELETE, "is missing")
      for key in ("mode", "policy", "width", "curvature", "max_width", "min_width", "per_joint", "learning_rate",
                  "regularization", "budget")],
    ("curvature", "summary.max_curvature", "low", "must be a number, got str 'low'"),
    ("curvature", "provenance.source_log", "run.mcap", "must be a mapping, got str 'run.mcap'"),
    ("curvature", "report[0]", 3, "must be a mapping"),
    ("curvature", "report[0].residual_before", DELETE, "is incomplete or not numeric ('residual_before')"),
]


def _layout_cases() -> list:
    cases = []
    for variant, key, wording in TYPED_KEYS:
        value, shown = _WRONG.get(wording, ("seven", "str 'seven'"))
        cases.append(pytest.param(variant, key, DELETE, f"'{key}' is missing", id=f"{variant}:{key}:missing"))
        cases.append(pytest.param(variant, key, value, f"'{key}' must be {wording}, got {shown}",
                                  id=f"{variant}:{key}:type"))
    for variant, key, value, problem in SPECIAL_KEYS:
        named = "report[0]" if key.startswith("report[0]") else key
        cases.append(pytest.param(variant, key, value, f"'{named}' {problem}", id=f"{variant}:{key}:{problem[:24]}"))
    return cases


def _key_parts(key: str) -> list:
    """'examples[1].targets./j2' -> ['examples', 1, 'targets', '/j2'] (joint names hold no dots)."""
    parts: list = []
    for piece in key.split("."):
        name, *indices = piece.replace("]", "").split("[")
        parts += ([name] if name else []) + [int(i) for i in indices]
    return parts


SMALL = examples_from_arrays(X[:4], TARGETS[:4], CONFIG.arm_joints)  # a small file: the table loads it 150 times


def _written(tmp: Path, name: str, examples, prior, **settings) -> dict:
    """A model file as ``save_model`` writes it, parsed."""
    result = train(examples, prior, TrainingSettings.from_kernel_defaults(CONFIG.kernel, **settings),
                   curvature_search=False)
    save_model(tmp / f"{name}.yaml", result, CONFIG, make_provenance(CONFIG, None))
    return yaml.safe_load((tmp / f"{name}.yaml").read_text())


@pytest.fixture(scope="module")
def layout_docs(tmp_path_factory) -> dict:
    """The parsed model files of each variant, trained and written once for the whole table."""
    tmp = tmp_path_factory.mktemp("layout")
    docs = {"curvature": _written(tmp, "curvature", SMALL, UP),
            "width": _written(tmp, "width", SMALL, UP, policy="fixed-width", width=5.0),
            "budget": _written(tmp, "budget", SMALL, UP, budget=2, regularization=0.05)}
    assert isinstance(docs["budget"]["snapshots"]["history"], dict)  # the premise of its rows
    full = copy.deepcopy(docs["curvature"])
    offset, step = full["offset"], full["snapshots"]["steps"][2]
    assert (step["first"], step["stop"], step["scale"]) == (0, 2, 1.0)  # lambda = 0: offset[0:2] as it is
    del step["first"], step["stop"], step["scale"]
    step["terms"] = {"n_terms": 2, **{k: copy.deepcopy(offset[k][:2]) for k in ("centres", "coefficients", "widths")}}
    docs["full-step"] = full
    save_model(tmp / "first.yaml", train(SMALL, UP, TrainingSettings.from_kernel_defaults(CONFIG.kernel, mode="batch"),
                                         curvature_search=False), CONFIG, make_provenance(CONFIG, None))
    docs["model-prior"] = _written(tmp, "model-prior", SMALL, load_model(tmp / "first.yaml").as_prior())
    return docs


def _write_doc(path: Path, doc: dict) -> None:
    """JSON is YAML and much faster to write than PyYAML's dumper (the table writes 150 files);
    YAML for the values JSON cannot spell (inf, nan)."""
    try:
        text = json.dumps(doc, allow_nan=False)
    except ValueError:
        text = yaml.safe_dump(doc, sort_keys=False)
    path.write_text(text)


def _edited(doc: dict, key: str, value, must_exist: bool = False) -> dict:
    """A deep copy of ``doc`` with the key at dotted path ``key`` set to ``value`` (deleted for DELETE);
    ``must_exist`` asserts the edit changes a key the writer writes rather than adding one."""
    doc = copy.deepcopy(doc)
    *parents, last = _key_parts(key)
    container = doc
    for part in parents:
        container = container[part]
    if must_exist:
        assert last in container
    if value is DELETE:
        del container[last]
    else:
        container[last] = value
    return doc


@pytest.mark.parametrize("variant, key, value, message", _layout_cases())
def test_every_key_of_the_layout_is_refused_by_its_full_path(layout_docs, tmp_path: Path, variant: str,
                                                              key: str, value, message: str) -> None:
    doc = _edited(layout_docs[variant], key, value)
    path = tmp_path / "broken.yaml"
    _write_doc(path, doc)
    with pytest.raises(RetargetError) as err:
        load_model(path)
    assert str(err.value) == f"{path}: {message}"


def test_the_layout_variants_load_unedited(layout_docs, tmp_path: Path) -> None:
    """The table's premise: every variant is a readable model before its key is broken."""
    for name, doc in layout_docs.items():
        path = tmp_path / f"{name}.yaml"
        _write_doc(path, doc)
        load_model(path)


def test_a_model_used_as_prior_keeps_its_name_and_the_summary_is_optional(layout_docs, tmp_path: Path) -> None:
    """A model trained on a model prior reads that prior back under the name the file gives it
    ("model:<file>", what inspect and replay show); summary.max_curvature is informational (the
    layout's summary is what train measured) and a file without it loads, its curvature unknown."""
    doc = layout_docs["model-prior"]
    assert doc["prior"]["kind"] == "model" and doc["prior"]["name"] == "model:first.yaml"
    path = tmp_path / "model-prior.yaml"
    _write_doc(path, doc)
    assert load_model(path).prior.name == "model:first.yaml"
    _write_doc(path, _edited(doc, "summary.max_curvature", DELETE, must_exist=True))
    assert math.isnan(load_model(path).as_training_result().max_curvature)


# (variant, key path, value, the whole message after "<file>: "): values of the right type that the
# training settings or the learner refuse; the file's block is named, then the reason in brackets.
REFUSED_BLOCKS = [
    ("curvature", "training.mode", "sideways", "'training' is invalid (--mode is 'sideways'; valid: online, batch)"),
    ("curvature", "training.policy", "splines",
     "'training' is invalid (--kernel is 'splines'; valid: fixed-width, fixed-curvature)"),
    ("curvature", "training.learning_rate", 0,
     "'training' is invalid (--learning-rate must be a finite number > 0, got 0)"),
    ("curvature", "training.learning_rate", 1.5, "'training' is invalid (--learning-rate must be in (0, 1], got 1.5)"),
    ("curvature", "training.budget", 0, "'training' is invalid (--budget must be a whole number >= 1, got 0)"),
    ("curvature", "offset.widths", [-1.0, 1.0, 1.0, 1.0], "'offset' cannot be rebuilt (widths must be > 0)"),
    ("model-prior", "prior.offset.widths", [1.0, 1.0, 1.0, -1.0],
     "'prior.offset' cannot be rebuilt (widths must be > 0)"),
]


@pytest.mark.parametrize("variant, key, value, message", REFUSED_BLOCKS)
def test_settings_and_terms_that_cannot_be_used_name_their_block(layout_docs, tmp_path: Path, variant: str,
                                                                 key: str, value, message: str) -> None:
    doc = _edited(layout_docs[variant], key, value, must_exist=True)
    path = tmp_path / "broken.yaml"
    _write_doc(path, doc)
    with pytest.raises(RetargetError) as err:
        load_model(path)
    assert str(err.value) == f"{path}: {message}"
