"""Bounded YAML: every crash class issue 11 found in model files and configs is a one-line error.

Each case below crashed before ``safe_yaml`` (RecursionError, OverflowError, MemoryError,
UnicodeDecodeError, TypeError, OSError); now it is a ``RetargetError`` naming the file (and the
line or key), and the CLI prints one line and exits 2.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from retarget_cli import cli
from retarget_cli.config import bundled_config_dir, load_robot_config
from retarget_cli.errors import RetargetError, short_repr
from retarget_cli.logs import decoders
from retarget_cli.model_io import load_model, make_provenance, save_model
from retarget_cli.priors import LinearPrior
from retarget_cli.retargeter import TrainingSettings, examples_from_arrays, train
from retarget_cli.safe_yaml import CONFIG_LIMITS, MODEL_LIMITS, load_yaml

CONFIG = load_robot_config("herb")


@pytest.fixture(scope="module")
def model_text(tmp_path_factory) -> str:
    rng = np.random.default_rng(11)
    x = np.column_stack([np.pi + rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5), rng.uniform(-1, 1, 5),
                         rng.uniform(0.2, 2, 5)])
    targets = LinearPrior.from_config(CONFIG, "natural").predict(x) + rng.normal(0, 0.05, (5, 7))
    prior = LinearPrior.from_config(CONFIG, "unnatural")
    result = train(examples_from_arrays(x, targets, CONFIG.arm_joints), prior,
                   TrainingSettings.from_kernel_defaults(CONFIG.kernel), curvature_search=False)
    folder = tmp_path_factory.mktemp("model")
    log = folder / "log.mcap"
    log.write_bytes(b"hashed")
    save_model(folder / "model.yaml", result, CONFIG, make_provenance(CONFIG, log))
    return (folder / "model.yaml").read_text()


def _one_line_error(call) -> str:
    with pytest.raises(RetargetError) as error:
        call()
    message = str(error.value)
    assert "\n" not in message and len(message) < 400, message
    return message


def _write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


# ----------------------------------------------------------------------------- the loader itself


def test_values_equal_yaml_safe_load_on_the_bundled_configs_and_a_model(model_text, tmp_path):
    # yaml.safe_load is the independent reference: within the bounds the values must be the same.
    paths = sorted(bundled_config_dir().glob("*.yaml")) + [_write(tmp_path, "m.yaml", model_text)]
    odd = _write(tmp_path, "odd.yaml", "a: [0x1f, 0o17, 1_000, .inf, -.nan, 1:30, 2001-12-14, yes, ~, '3']\n"
                                       "b: {c: [1.5e+3, -0.0, !!str 5]}\n")
    for path in paths + [odd]:
        mine = load_yaml(path, "file", MODEL_LIMITS)
        theirs = yaml.safe_load(path.read_text())
        assert repr(mine) == repr(theirs), path  # repr: NaN == NaN, and int/float/bool types kept


def test_aliases_are_refused_naming_the_line(tmp_path):
    path = _write(tmp_path, "alias.yaml", "a: &x [1, 2]\nb: *x\n")
    message = _one_line_error(lambda: load_yaml(path))
    assert str(path) in message and "alias" in message and "the anchor is at line 1" in message


def test_billion_laughs_is_refused_fast(tmp_path):
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 10)]
    path = _write(tmp_path, "bomb.yaml", "\n".join(lines) + "\nname: *a9\n")
    start = time.perf_counter()
    assert "alias" in _one_line_error(lambda: load_yaml(path, "model", MODEL_LIMITS))
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("depth", [40, 990, 5000])
def test_nesting_deeper_than_the_limit_is_refused(tmp_path, depth):
    path = _write(tmp_path, "deep.yaml", "a: " + "[" * depth + "]" * depth + "\n")
    message = _one_line_error(lambda: load_yaml(path, "model", MODEL_LIMITS))
    assert str(path) in message and ("nests deeper" in message or "nesting depth" in message)
    block = _write(tmp_path, "deep_block.yaml", "".join(" " * i + "k:\n" for i in range(depth)) + " " * depth + "v\n")
    assert "nest" in _one_line_error(lambda: load_yaml(block, "config", CONFIG_LIMITS))


def test_sizes_are_bounded(tmp_path):
    long_string = _write(tmp_path, "s.yaml", "name: " + "x" * (CONFIG_LIMITS.max_string + 1) + "\n")
    assert "characters" in _one_line_error(lambda: load_yaml(long_string))
    long_list = _write(tmp_path, "l.yaml", "a: [" + ", ".join(["1"] * (CONFIG_LIMITS.max_items + 1)) + "]\n")
    assert "entries" in _one_line_error(lambda: load_yaml(long_list))
    big = _write(tmp_path, "big.yaml", b"a: 1\n" + b"#" * CONFIG_LIMITS.max_bytes)
    assert "larger than" in _one_line_error(lambda: load_yaml(big))


def test_integers_beyond_64_bits_are_refused_at_their_line(tmp_path):
    path = _write(tmp_path, "int.yaml", "a: 1\nb: 1" + "0" * 400 + "\n")
    message = _one_line_error(lambda: load_yaml(path))
    assert "line 2" in message and "64-bit" in message
    ok = _write(tmp_path, "ok.yaml", f"a: {(1 << 63) - 1}\nb: {-(1 << 63)}\n")
    assert load_yaml(ok) == {"a": (1 << 63) - 1, "b": -(1 << 63)}


def test_unreadable_files_are_one_line_errors(tmp_path):
    for path in (tmp_path / "missing.yaml", tmp_path, tmp_path / ("x" * 300 + ".yaml")):
        assert "cannot read" in _one_line_error(lambda: load_yaml(path))
    bad = _write(tmp_path, "bad.yaml", b"a: 1\nb: \xff\xfe\n")
    message = _one_line_error(lambda: load_yaml(bad))
    assert "UTF-8" in message and "line 2" in message


def test_short_repr_is_bounded_and_states_the_size():
    shared = [0] * 10
    for _ in range(9):
        shared = [shared] * 10  # 10^10 leaves by sharing, like an expanded YAML bomb
    start = time.perf_counter()
    text = short_repr(shared)
    assert time.perf_counter() - start < 0.1 and len(text) < 120 and "(10 items)" in text
    assert short_repr("a" * 10**6).endswith("(1000000 characters)")
    assert short_repr(2.5) == "2.5" and short_repr("herb") == "'herb'"


# ----------------------------------------------------------------------------- model files


def _model_with(tmp_path: Path, text: str, old: str, new: str) -> Path:
    assert old in text
    return _write(tmp_path, "model.yaml", text.replace(old, new, 1))


def test_reference_model_loads(model_text, tmp_path):
    assert load_model(_write(tmp_path, "model.yaml", model_text)).robot.name == "herb"


def test_model_deep_yaml_is_refused(model_text, tmp_path):  # was RecursionError (pure-Python composer)
    path = _model_with(tmp_path, model_text, "summary:", "deep: " + "[" * 3000 + "]" * 3000 + "\nsummary:")
    assert str(path) in _one_line_error(lambda: load_model(path))


def test_model_huge_time_ns_is_refused(model_text, tmp_path):  # was OverflowError in _read_examples
    start = model_text.index("time_ns: ", model_text.index("examples:"))
    stop = model_text.index("\n", start)
    path = _write(tmp_path, "model.yaml", model_text[:start] + "time_ns: 1" + "0" * 30 + model_text[stop:])
    message = _one_line_error(lambda: load_model(path))
    assert str(path) in message and "64-bit" in message


def test_model_400_digit_curvature_is_refused(model_text, tmp_path):  # was OverflowError in _read_policy
    path = _model_with(tmp_path, model_text, "  curvature: 2.0\n  max_width", "  curvature: 1" + "0" * 399 + "\n  max_width")
    assert "64-bit" in _one_line_error(lambda: load_model(path))
    path = _model_with(tmp_path, model_text, "  curvature: 2.0\n  max_width", "  curvature: 1.0e+400\n  max_width")
    message = _one_line_error(lambda: load_model(path))
    assert "'offset.curvature' must be a finite number" in message


def test_model_bomb_in_a_name_is_refused(model_text, tmp_path):  # was a hang, then SIGABRT at 3.1 GB
    bomb = "".join(f"b{k}: &b{k} [{', '.join([f'*b{k - 1}'] * 9)}]\n" for k in range(1, 9))
    path = _model_with(tmp_path, model_text, "robot:\n  name: herb", "b0: &b0 [lol, lol]\n" + bomb + "robot:\n  name: *b8")
    start = time.perf_counter()
    assert "alias" in _one_line_error(lambda: load_model(path))
    assert time.perf_counter() - start < 1.0


def test_model_name_that_is_a_list_is_refused_naming_the_key(model_text, tmp_path):
    path = _model_with(tmp_path, model_text, "robot:\n  name: herb", "robot:\n  name: [" + ", ".join(["x"] * 5000) + "]")
    message = _one_line_error(lambda: load_model(path))
    assert "'robot.name' must be a string" in message and "(5000 items)" in message
    joint = _model_with(tmp_path, model_text, "  joint_names: [/j1,", "  joint_names: [[/j1],")
    assert "'robot.joint_names[0]' must be a joint name" in _one_line_error(lambda: load_model(joint))


def test_model_cli_error_is_one_line_exit_2(model_text, tmp_path, monkeypatch, capsys):
    path = _model_with(tmp_path, model_text, "  curvature: 2.0\n  max_width", "  curvature: 1" + "0" * 399 + "\n  max_width")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["replay", "--model", str(path), "--out", str(tmp_path / "run.rrd")])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and err.startswith("error: ") and str(path) in err
    assert list(tmp_path.glob("*.rrd*")) == []


# ----------------------------------------------------------------------------- robot configs


def _config(tmp_path: Path, body: str | bytes, name: str = "robot.yaml") -> Path:
    return _write(tmp_path, name, body)


def test_config_bad_utf8_is_refused(tmp_path):  # was UnicodeDecodeError
    path = _config(tmp_path, b"extends: herb\ndescription: caf\xe9\n")
    message = _one_line_error(lambda: load_robot_config(path))
    assert str(path) in message and "UTF-8" in message and "line 2" in message


def test_config_deep_yaml_is_refused(tmp_path):  # was RecursionError
    path = _config(tmp_path, "extends: herb\ndescription: " + "[" * 3000 + "]" * 3000 + "\n")
    assert str(path) in _one_line_error(lambda: load_robot_config(path))


@pytest.mark.parametrize("value", ["5", "[herb, iiwa14]", "{a: 1}", "''"])
def test_config_extends_that_is_not_a_name_is_refused(tmp_path, value):  # was TypeError
    path = _config(tmp_path, f"extends: {value}\n")
    message = _one_line_error(lambda: load_robot_config(path))
    assert str(path) in message and "'extends' must name one config" in message


def test_config_names_too_long_for_the_file_system_are_refused(tmp_path, monkeypatch, capsys):  # was OSError
    path = _config(tmp_path, "extends: " + "h" * 250 + "\n")
    assert "'extends'" in _one_line_error(lambda: load_robot_config(path))
    too_long = _config(tmp_path, "extends: " + "h" * 300 + "\n")
    assert "at most 255 characters" in _one_line_error(lambda: load_robot_config(too_long))
    urdf = _config(tmp_path, "extends: herb\nurdf: " + "u" * 5000 + ".urdf\n")
    assert "'urdf'" in _one_line_error(lambda: load_robot_config(urdf))
    assert "cannot be looked up" in _one_line_error(lambda: load_robot_config("c" * 5000))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["inspect", "missing.mcap", "--config", "c" * 5000])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and len(err) < 400


def test_config_base_axes_list_is_refused_naming_the_key(tmp_path):  # was TypeError: unhashable type: 'list'
    path = _config(tmp_path, "extends: herb\noperator:\n  base_axes: {x: [up], y: right, z: forward}\n")
    message = _one_line_error(lambda: load_robot_config(path))
    assert "'operator.base_axes.x'" in message and "valid: forward" in message


def test_config_numeric_keys_are_named_not_crashed_on(tmp_path):
    path = _config(tmp_path, "extends: herb\n1: a\nzz: b\n")
    assert "unknown key" in _one_line_error(lambda: load_robot_config(path))
    priors = _config(tmp_path, "extends: herb\npriors: {1: {extends: natural}}\n", "p.yaml")
    assert "not text" in _one_line_error(lambda: load_robot_config(priors))


# ----------------------------------------------------------------------------- JSON in MCAP messages


def test_deeply_nested_json_message_is_a_decode_error():  # was RecursionError in decoders._loads
    """The same reason whichever parser stops: orjson at its depth limit, or the stdlib (which reads the
    NaN orjson refuses) at Python's recursion limit."""
    for payload in (b"[" * 100_000 + b"]" * 100_000, b'{"a": NaN, "b": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"):
        with pytest.raises(decoders.DecodeError) as info:
            decoders.json_skeleton(payload)
        assert str(info.value) == "invalid JSON (nested deeper than 1024 levels)"


# ----------------------------------------------------------------------------- strictness (issue 20)


def _duplicate_files(tmp_path: Path, model_text: str) -> dict[str, tuple[Path, object, str, int, int]]:
    """One file of each kind with one key given twice: kind -> (path, loader, key, first line, second line)."""
    from retarget_cli.logs.examples_file import read_examples_file
    from retarget_cli.study_config import load_study_parameters
    from retarget_cli.sweep import load_grid

    model_lines = model_text.splitlines(keepends=True)
    at = next(i for i, line in enumerate(model_lines) if line.startswith("  curvature:"))
    model = model_lines[:at + 1] + ["  curvature: 99.0\n"] + model_lines[at + 1:]  # training.curvature twice
    files = {
        "examples": ("examples:\n  - t: 1.0\n    joints:\n      /j1: 0.1\n      /j2: 0.2\n      /j1: 0.3\n",
                     lambda p: read_examples_file(p, CONFIG.arm_joints), "/j1", 4, 6),
        "model": ("".join(model), load_model, "curvature", at + 1, at + 2),
        "config": ("extends: herb\nname: twice\nname: again\n", load_robot_config, "name", 2, 3),
        "grid": ("methods:\n  fixed-width: {widths: [1, 4]}\n  fixed-width: {widths: [16]}\n", load_grid,
                 "fixed-width", 2, 3),
        "params": ("time:\n  rate_hz: 30.0\n  rate_hz: 15.0\n", load_study_parameters, "rate_hz", 2, 3),
    }
    return {kind: (_write(tmp_path, f"{kind}.yaml", text), load, key, a, b)
            for kind, (text, load, key, a, b) in files.items()}


@pytest.mark.parametrize("kind", ["examples", "model", "config", "grid", "params"])
def test_a_key_given_twice_is_refused_in_every_file_kind(model_text, tmp_path, kind):
    # PyYAML keeps the last value in silence (yaml.safe_load is the reference for that).
    path, load, key, first, second = _duplicate_files(tmp_path, model_text)[kind]
    assert yaml.safe_load(path.read_text()) is not None
    message = _one_line_error(lambda: load(path))
    assert f"has the key '{key}' twice, at lines {first} and {second}" in message and str(path) in message


def test_keys_that_compare_equal_are_the_same_key(tmp_path):
    path = _write(tmp_path, "a.yaml", "1: a\n1.0: b\n")  # a Python dict would keep one of them
    assert "twice, at lines 1 and 2" in _one_line_error(lambda: load_yaml(path))


def test_the_same_key_in_two_mappings_is_fine(tmp_path):
    path = _write(tmp_path, "a.yaml", "a: {x: 1}\nb: {x: 2}\n")
    assert load_yaml(path) == {"a": {"x": 1}, "b": {"x": 2}}


def test_an_unknown_top_level_key_of_a_model_is_refused_listing_the_valid_ones(model_text, tmp_path):
    from retarget_cli.model_io import TOP_LEVEL_KEYS

    path = _write(tmp_path, "m.yaml", model_text + "sumary: {max_curvature: 1.0}\n")
    message = _one_line_error(lambda: load_model(path))
    assert "'sumary' is not a key of a model file; valid: schema, version, robot," in message
    written = yaml.safe_load(model_text)
    assert tuple(written) == TOP_LEVEL_KEYS  # what save_model writes is exactly what load_model accepts


@pytest.mark.parametrize("args", [["inspect", "SAMPLE"], ["make-sample", "OUT"], ["make-sample", "OUT", "--operators", "1"],
                                  ["train", "SAMPLE", "--out", "m.yaml"]])
def test_an_empty_config_option_is_an_error_not_the_default(tmp_path, monkeypatch, capsys, args):
    sample = Path(__file__).resolve().parents[1] / "sample_logs" / "herb_unnatural.mcap"
    args = [str(sample) if a == "SAMPLE" else str(tmp_path / "out") if a == "OUT" else a for a in args]
    monkeypatch.chdir(tmp_path)
    from cli_run import run_cli

    code, _out, err = run_cli(monkeypatch, capsys, *args, "--config", "")
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: config '' not found; available: herb"), err
    assert list(tmp_path.iterdir()) == []
