"""model.yaml read field by field against its documented meaning and units (issue 14).

The file is parsed with PyYAML here and evaluated by hand, ``f(x) = matrix x + bias +
sum_i a_i exp(-0.5 w_i |x - x_i|^2)`` (the file's own header and ``model_io``'s docstring): widths
are ``w = 1/sigma^2`` in 1/rad^2 (not scikit-learn's ``gamma = w/2``), coefficients are NORMA's
``a_i = eta r_i`` (recomputed here with a plain loop), fixed curvature means ``|a_i| w_i = c``, and
the budget is kept both in the file and in the loaded learner.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml

from retarget_cli.config import load_robot_config
from retarget_cli.model_io import load_model, make_provenance, save_model
from retarget_cli.priors import LinearPrior
from retarget_cli.retargeter import TrainingSettings, examples_from_arrays, train

CONFIG = load_robot_config("herb")
PRIOR = LinearPrior.from_config(CONFIG, "unnatural")
X = np.array([[3.0, 0.2, 0.1, 1.0], [3.6, -0.4, 0.3, 1.4], [2.7, 0.6, -0.2, 0.8], [3.3, 0.0, 0.0, 1.2]])
# Targets: the natural mapping plus small per-example changes (the operator undoes UP's J2 offset).
TARGETS = LinearPrior.from_config(CONFIG, "natural").predict(X) + np.array(
    [[0.02, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0], [0.0, 0.03, 0.0, -0.02, 0.0, 0.0, 0.0],
     [0.0, 0.0, 0.05, 0.0, 0.0, 0.02, 0.0], [0.0, -0.01, 0.0, 0.0, 0.0, 0.0, 0.03]])
PROBE = np.array([[3.1, 0.1, 0.0, 1.1], [3.5, -0.3, 0.2, 1.3], [2.5, 0.9, -0.5, 0.5]])


def _saved(tmp_path: Path, **settings) -> tuple[Path, dict]:
    examples = examples_from_arrays(X, TARGETS, CONFIG.arm_joints)
    result = train(examples, PRIOR, TrainingSettings.from_kernel_defaults(CONFIG.kernel, **settings),
                   curvature_search=False)
    path = tmp_path / "model.yaml"
    save_model(path, result, CONFIG, make_provenance(CONFIG, None, {}))
    return path, yaml.safe_load(path.read_text())


def _by_hand(doc: dict, P: np.ndarray) -> np.ndarray:
    prior = np.asarray(doc["prior"]["matrix"]) @ P.T + np.asarray(doc["prior"]["bias"])[:, None]
    c = np.asarray(doc["offset"]["centres"])
    a = np.asarray(doc["offset"]["coefficients"])
    w = np.asarray(doc["offset"]["widths"])
    k = np.exp(-0.5 * w[None, :] * ((P[:, None, :] - c[None]) ** 2).sum(axis=2))
    return prior.T + k @ a


def _norma(policy: str, value: float, eta: float = 1.0, lam: float = 0.0, budget: int | None = None,
           upto: int | None = None):
    """Plain NORMA (residual, decay, append; then the budget drops the oldest) over X, TARGETS
    (the first ``upto`` examples only, if given)."""
    cs, As, ws = [], [], []
    for x, q in zip(X[:upto], TARGETS[:upto]):
        o = sum(a * np.exp(-0.5 * w * np.sum((x - c) ** 2)) for c, a, w in zip(cs, As, ws)) if cs else 0.0
        r = q - PRIOR.predict(x[None])[0] - o
        As = [(1 - eta * lam) * a for a in As]
        a = eta * r
        cs.append(x), As.append(a), ws.append(value if policy == "fixed-width" else value / np.linalg.norm(a))
        if budget is not None and len(cs) > budget:
            cs, As, ws = cs[-budget:], As[-budget:], ws[-budget:]
    return np.array(cs), np.array(As), np.array(ws)


def test_fixed_width_file_holds_w_not_gamma_and_evaluates_by_hand(tmp_path: Path) -> None:
    path, doc = _saved(tmp_path, policy="fixed-width", width=5.0)
    assert doc["offset"]["policy"] == "fixed-width" and doc["offset"]["width"] == 5.0
    assert doc["offset"]["widths"] == [5.0] * 4  # w = 1/sigma^2 as given on the command line
    centres, coefficients, widths = _norma("fixed-width", 5.0)
    np.testing.assert_allclose(doc["offset"]["centres"], centres, rtol=0, atol=0)
    np.testing.assert_allclose(doc["offset"]["coefficients"], coefficients, rtol=1e-12, atol=1e-15)
    model = load_model(path)
    np.testing.assert_allclose(model.predict(PROBE), _by_hand(doc, PROBE), rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(model.function.learner.widths, [5.0] * 4)


def test_fixed_curvature_widths_are_c_over_the_coefficient_norm(tmp_path: Path) -> None:
    path, doc = _saved(tmp_path, policy="fixed-curvature", curvature=2.0)
    a = np.asarray(doc["offset"]["coefficients"])
    w = np.asarray(doc["offset"]["widths"])
    np.testing.assert_allclose(np.linalg.norm(a, axis=1) * w, 2.0, rtol=1e-12)  # |a_i| w_i = c
    centres, coefficients, widths = _norma("fixed-curvature", 2.0)
    np.testing.assert_allclose(a, coefficients, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(w, widths, rtol=1e-12)
    assert doc["offset"]["curvature"] == 2.0
    model = load_model(path)
    np.testing.assert_allclose(model.predict(PROBE), _by_hand(doc, PROBE), rtol=1e-12, atol=1e-14)


def test_budget_is_written_and_kept_by_the_loaded_learner(tmp_path: Path) -> None:
    path, doc = _saved(tmp_path, policy="fixed-width", width=5.0, budget=2, regularization=0.1, learning_rate=0.8)
    assert doc["training"]["budget"] == 2 and doc["offset"]["budget"] == 2
    assert doc["offset"]["n_terms"] == 2
    centres, coefficients, widths = _norma("fixed-width", 5.0, eta=0.8, lam=0.1, budget=2)
    np.testing.assert_array_equal(doc["offset"]["centres"], centres)  # the newest two examples
    np.testing.assert_allclose(doc["offset"]["coefficients"], coefficients, rtol=1e-12, atol=1e-15)
    assert doc["offset"]["learning_rate"] == 0.8 and doc["offset"]["regularization"] == 0.1
    model = load_model(path)
    assert model.settings.budget == 2
    learner = model.function.learner
    assert learner.budget == 2
    # ...and it acts: one more update keeps the newest two terms
    learner = learner.copy()
    learner.update(np.array([3.2, 0.1, 0.1, 1.0]), np.zeros(7))
    assert learner.n_terms == 2
    np.testing.assert_array_equal(learner.centres[0], X[-1])
    np.testing.assert_allclose(model.predict(PROBE), _by_hand(doc, PROBE), rtol=1e-12, atol=1e-14)


def test_prior_block_is_the_configs_unnatural_prior(tmp_path: Path) -> None:
    """UP = NP plus 0.6 rad on J2 (CONVENTIONS section 1 and configs/herb.yaml)."""
    _, doc = _saved(tmp_path, policy="fixed-width", width=5.0)
    prior = doc["prior"]
    assert prior["kind"] == "linear" and prior["name"] == "unnatural"
    natural = LinearPrior.from_config(CONFIG, "natural")
    bias = np.asarray(prior["bias"])
    np.testing.assert_allclose(bias - natural.predict(np.zeros((1, 4)))[0], [0, 0.6, 0, 0, 0, 0, 0], atol=1e-12)
    assert doc["robot"]["joint_names"] == list(CONFIG.arm_joints)
    assert doc["robot"]["inputs"] == ["shoulder_yaw", "shoulder_pitch", "upper_arm_twist", "elbow"]


@pytest.mark.parametrize("field", ["widths", "coefficients", "centres"])
def test_hand_edited_terms_change_the_loaded_function_as_documented(tmp_path: Path, field: str) -> None:
    """The loader reads each term field with the documented meaning (no hidden rescaling)."""
    path, doc = _saved(tmp_path, policy="fixed-width", width=5.0)
    values = np.asarray(doc["offset"][field], dtype=float)
    doc["offset"][field] = (values * 1.5 if field != "centres" else values + 0.1).tolist()
    doc.pop("snapshots", None)  # the snapshots describe the old terms: drop them for this edit
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    np.testing.assert_allclose(load_model(path).predict(PROBE), _by_hand(doc, PROBE), rtol=1e-12, atol=1e-14)


def _kernel_sum(centres, coefficients, widths, P: np.ndarray) -> np.ndarray:
    """sum_i a_i exp(-0.5 w_i |x - x_i|^2) at P, from plain lists (zero without terms)."""
    c, a, w = (np.asarray(v, dtype=float) for v in (centres, coefficients, widths))
    if c.size == 0:
        return np.zeros((P.shape[0], 7))
    return np.exp(-0.5 * w[None, :] * ((P[:, None, :] - c[None]) ** 2).sum(axis=2)) @ a


def test_provenance_records_the_options_the_resolved_log_and_the_hashes(tmp_path: Path, monkeypatch) -> None:
    """provenance: the tool and its version, the config's name, path and SHA-256, the log as given,
    its absolute path with symlinks resolved and its SHA-256, and the options exactly as passed."""
    (tmp_path / "logs").mkdir()
    content = b"a session's bytes, hashed all the same"
    (tmp_path / "logs" / "session.mcap").write_bytes(content)
    (tmp_path / "link.mcap").symlink_to(tmp_path / "logs" / "session.mcap")
    monkeypatch.chdir(tmp_path)
    options = {"prior": "unnatural", "kernel": "fixed-width", "width": 5.0, "drop": [2]}
    result = train(examples_from_arrays(X, TARGETS, CONFIG.arm_joints), PRIOR,
                   TrainingSettings.from_kernel_defaults(CONFIG.kernel), curvature_search=False)
    save_model(tmp_path / "model.yaml", result, CONFIG, make_provenance(CONFIG, "link.mcap", options))
    prov = yaml.safe_load((tmp_path / "model.yaml").read_text())["provenance"]
    # the version as pyproject.toml declares it (read here; an installed copy's metadata may be absent)
    declared = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["version"]
    assert prov["tool"] == f"retarget {declared}"
    assert prov["config"] == {"name": "herb", "path": str(CONFIG.path),
                              "sha256": hashlib.sha256(Path(CONFIG.path).read_bytes()).hexdigest()}
    assert prov["source_log"] == {"path": "link.mcap",
                                  "absolute": os.path.realpath(tmp_path) + "/logs/session.mcap",
                                  "sha256": hashlib.sha256(content).hexdigest()}
    assert prov["options"] == options and prov["created"] is None
    assert load_model(tmp_path / "model.yaml").source_log == "link.mcap"  # where replay looks for the session


def test_snapshot_k_is_a_run_of_the_offset_times_the_decay_of_later_updates(tmp_path: Path) -> None:
    """Compact snapshots (model_io's docstring): without a budget ``history`` is ``offset`` itself and
    snapshot k is ``offset[0:k]`` with the decay of the 4 - k later updates undone: the final offset's
    coefficients carry (1 - eta lambda)^(4 - k) more decay than snapshot k's, so its scale is the inverse."""
    eta, lam = 0.8, 0.1
    path, doc = _saved(tmp_path, policy="fixed-width", width=5.0, learning_rate=eta, regularization=lam)
    snaps = doc["snapshots"]
    assert snaps["history"] == "offset"
    steps = snaps["steps"]
    assert [(s["examples"], s["first"], s["stop"]) for s in steps] == [(k, 0, k) for k in range(5)]
    np.testing.assert_allclose([s["scale"] for s in steps[1:]], [(1 - eta * lam) ** -(4 - k) for k in range(1, 5)],
                               rtol=1e-12)  # snapshot 0 has no terms: its scale multiplies nothing
    assert [s["number"] for s in steps] == [None, 0, 1, 2, 3]
    assert [s["time_ns"] for s in steps] == [None] + [e["time_ns"] for e in doc["examples"]]
    model = load_model(path)
    offset = doc["offset"]
    for k, s in enumerate(steps):
        by_hand = _kernel_sum(offset["centres"][:k], np.asarray(offset["coefficients"][:k]) * s["scale"],
                              offset["widths"][:k], PROBE)
        centres, coefficients, widths = _norma("fixed-width", 5.0, eta=eta, lam=lam, upto=k)
        np.testing.assert_allclose(by_hand, _kernel_sum(centres, coefficients, widths, PROBE), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(model.snapshots.learners[k].predict(PROBE), by_hand, rtol=1e-12, atol=1e-15)


def test_a_budget_writes_the_snapshot_history_in_full(tmp_path: Path) -> None:
    """With a budget of 2 the offset keeps the newest 2 terms but the snapshots need all 4: ``history``
    is then its own table, and snapshot k is ``history[max(0, k - 2):k]`` times its scale."""
    eta, lam = 0.8, 0.1
    path, doc = _saved(tmp_path, policy="fixed-width", width=5.0, learning_rate=eta, regularization=lam, budget=2)
    history = doc["snapshots"]["history"]
    assert isinstance(history, dict) and history["n_terms"] == 4
    np.testing.assert_array_equal(history["centres"], X)  # every example, in time order
    np.testing.assert_array_equal(doc["offset"]["centres"], X[2:])
    steps = doc["snapshots"]["steps"]
    assert [(s["first"], s["stop"]) for s in steps] == [(0, 0), (0, 1), (0, 2), (1, 3), (2, 4)]
    model = load_model(path)
    for k, s in enumerate(steps):
        rows = slice(s["first"], s["stop"])
        by_hand = _kernel_sum(history["centres"][rows], np.asarray(history["coefficients"][rows]) * s["scale"],
                              history["widths"][rows], PROBE)
        centres, coefficients, widths = _norma("fixed-width", 5.0, eta=eta, lam=lam, budget=2, upto=k)
        np.testing.assert_allclose(by_hand, _kernel_sum(centres, coefficients, widths, PROBE), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(model.snapshots.learners[k].predict(PROBE), by_hand, rtol=1e-12, atol=1e-15)


def test_a_snapshot_written_in_full_is_read_from_its_own_terms(tmp_path: Path) -> None:
    """A step may carry explicit ``terms`` instead of ``first/stop/scale`` (the writer's fallback):
    the loader takes that snapshot's centres, coefficients and widths from there, the others unchanged."""
    path, doc = _saved(tmp_path, policy="fixed-width", width=5.0)
    step = doc["snapshots"]["steps"][2]
    terms = {"n_terms": 1, "centres": [[3.2, 0.1, 0.0, 1.1]], "coefficients": [[0.1, -0.2, 0.0, 0.0, 0.0, 0.0, 0.3]],
             "widths": [2.0]}
    doc["snapshots"]["steps"][2] = {"examples": 2, "number": step["number"], "time_ns": step["time_ns"], "terms": terms}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    model = load_model(path)
    np.testing.assert_allclose(model.snapshots.learners[2].predict(PROBE),
                               _kernel_sum(terms["centres"], terms["coefficients"], terms["widths"], PROBE),
                               rtol=1e-12, atol=1e-15)
    offset = doc["offset"]
    np.testing.assert_allclose(model.snapshots.learners[3].predict(PROBE),
                               _kernel_sum(offset["centres"][:3], offset["coefficients"][:3], offset["widths"][:3], PROBE),
                               rtol=1e-12, atol=1e-15)


def test_a_model_prior_without_a_recorded_source_reads_back_with_an_empty_source(tmp_path: Path) -> None:
    """``prior.source``/``source_sha256`` of a model used as prior are optional: absent, they read as ""
    (ModelPrior's documented default) and the prior still predicts as its own prior plus terms."""
    first_path, first_doc = _saved(tmp_path, policy="fixed-width", width=5.0)
    first = load_model(first_path)
    second = train(examples_from_arrays(X, TARGETS, CONFIG.arm_joints), first.as_prior(),
                   TrainingSettings.from_kernel_defaults(CONFIG.kernel), curvature_search=False)
    path = tmp_path / "second.yaml"
    save_model(path, second, CONFIG, make_provenance(CONFIG, None, {}))
    doc = yaml.safe_load(path.read_text())
    assert doc["prior"]["kind"] == "model" and doc["prior"]["source"] == str(first_path)
    del doc["prior"]["source"], doc["prior"]["source_sha256"]
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    prior = load_model(path).prior
    assert (prior.source, prior.source_sha256) == ("", "")
    assert prior.describe()["source"] == "" and prior.describe()["source_sha256"] == ""
    np.testing.assert_allclose(prior.predict(PROBE), _by_hand(first_doc, PROBE), rtol=1e-12, atol=1e-14)


def test_a_width_floor_is_written_in_the_offset_block_and_kept_by_the_loaded_learner(tmp_path: Path) -> None:
    """offset.min_width (README model file: the fixed-curvature width floor, 1/rad^2) is the one the
    loaded learner applies: losing it on the way would let later corrections bend past the floor."""
    path, doc = _saved(tmp_path, policy="fixed-curvature", curvature=2.0, min_width=0.75)
    assert doc["offset"]["min_width"] == 0.75 and doc["training"]["min_width"] == 0.75
    learner = load_model(path).function.learner.copy()
    assert learner.policy.min_width == 0.75
    report = learner.update(np.array([3.2, 0.1, 0.1, 1.0]), np.full(7, 5.0))  # c/|a| far below the floor
    assert report.floored and report.width == 0.75
