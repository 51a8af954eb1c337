"""Examples after the fact (``--examples FILE.yaml``), skipped examples, non-finite example values,
frame-rate plausibility, and the loop record -> replay -> correct -> retrain on recorded data alone.

Sessions are built here with the project's human-arm model and written with ``logs/writer.py`` (or
the mcap library for what the writer cannot express); expected values are literals or computed
here from the constructed arrays.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from retarget_cli import cli
from retarget_cli.cli import app
from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs.examples_file import merge_examples, read_examples_file
from retarget_cli.logs.reader import read_session
from retarget_cli.logs.writer import write_session
from retarget_cli.model_io import load_model
from retarget_cli.robot import joint_limits
from retarget_cli.session import SKELETON_JOINTS, Examples, Session, rate_warnings
from retarget_cli.skeleton import arm_angles, operator_skeleton

ARM = tuple(f"/j{i}" for i in range(1, 8))
T0 = 2_000_000_000
FPS = 30
PERIOD = 1e9 / FPS


def _angles(frames: int) -> np.ndarray:
    """A smooth exploration of HERB's workspace in operator angles (rad)."""
    t = np.arange(frames) / FPS
    return np.stack([np.pi + 0.35 * np.sin(0.37 * t), 0.7 + 0.35 * np.sin(0.29 * t + 1.0),
                     0.15 * np.sin(0.21 * t), 1.0 + 0.35 * np.sin(0.41 * t + 0.5)], axis=1)


def _session(frames: int = 450, example_frames=(60, 150, 240), dropout: slice | None = None,
             period_ns: float = PERIOD) -> Session:
    herb = load_robot_config("herb")
    X = _angles(frames)
    positions = operator_skeleton(X, herb.operator_arm, herb.base_rotation)
    times = T0 + np.round(np.arange(frames) * period_ns).astype(np.int64)
    at = np.asarray(example_frames, dtype=np.int64)
    targets = np.tile(np.array([3.1, 0.5, 0.0, 1.2, 0.0, 0.0, 0.0]), (at.size, 1)) + 0.01 * np.arange(at.size)[:, None]
    ex_times = times[at]
    if dropout is not None:  # the tracker lost the operator: those frames are absent from the log
        keep = np.ones(frames, dtype=bool)
        keep[dropout] = False
        times, positions = times[keep], positions[keep]
    return Session(source="constructed", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
                   examples=Examples(ex_times, np.searchsorted(times, ex_times), ARM, targets), robot="herb")


def _yaml(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _run_cli(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["retarget", *map(str, args)])
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    captured = capsys.readouterr()
    return exit_info.value.code, captured.out, captured.err


def _invoke(args, folder: Path, monkeypatch):
    monkeypatch.chdir(folder)
    return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=False)


# ----------------------------------------------------------------------------- the file format


def test_examples_file_is_parsed_into_times_and_partial_targets(tmp_path):
    path = _yaml(tmp_path / "c.yaml", "examples:\n  - t: 1.5\n    joints: {j2: 0.25, /j4: 1.0}\n"
                                     "  - t: 3\n    joints: {/j1: '-1e-3'}\n")
    parsed = read_examples_file(path, ARM)
    assert parsed.t_s.tolist() == [1.5, 3.0]
    assert parsed.joint_names == ("/j2", "/j4", "/j1")  # spelled as the robot spells them
    np.testing.assert_array_equal(parsed.targets, [[0.25, 1.0, np.nan], [np.nan, np.nan, -0.001]])


BAD_FILES = {
    "yaml": ("examples: [\n", r"not a YAML examples file .* at line 2"),
    "list": ("- t: 1\n", r"expected a mapping with key 'examples'"),
    "top_key": ("examples: []\nsession: x\n", r"unknown key 'session'; valid: examples"),
    "missing": ("{}\n", r"missing key 'examples'"),
    "empty": ("examples: []\n", r"holds no example"),
    "entry": ("examples: [3]\n", r"example 0: expected a mapping with keys t, joints"),
    "entry_key": ("examples: [{t: 1, joints: {/j1: 0}, time: 2}]\n", r"example 0: unknown key 'time'; valid: t, joints"),
    "no_t": ("examples: [{t: 1, joints: {/j1: 0}}, {joints: {/j1: 0}}]\n", r"example 1: missing key 't'"),
    "t_text": ("examples: [{t: soon, joints: {/j1: 0}}]\n", r"example 0, key t: expected a number .*'soon'"),
    "t_negative": ("examples: [{t: -1.0, joints: {/j1: 0}}]\n", r"example 0, key t: -1 is before the first frame"),
    "t_nan": ("examples: [{t: .nan, joints: {/j1: 0}}]\n", r"example 0, key t: nan is not a finite number"),
    "joints_empty": ("examples: [{t: 1, joints: {}}]\n", r"example 0, key joints: .* an empty mapping"),
    "joint_unknown": ("examples: [{t: 1, joints: {/j9: 0}}]\n",
                      r"example 0: unknown joint '/j9'; valid: /j1, /j2, /j3, /j4, /j5, /j6, /j7"),
    "joint_nan": ("examples: [{t: 1, joints: {/j1: 0}}, {t: 2, joints: {/j3: .nan}}]\n",
                  r"example 1, joint /j3: nan is not a finite number \(radians\); NaN and inf are refused"),
    "joint_inf": ("examples: [{t: 2, joints: {/j3: -.inf}}]\n",
                  r"example 0, joint /j3: -inf is not a finite number \(radians\); NaN and inf are refused"),
    "joint_bool": ("examples: [{t: 2, joints: {/j3: yes}}]\n", r"example 0, joint /j3: expected a number"),
    "joint_twice": ("examples: [{t: 2, joints: {j3: 1, /j3: 2}}]\n", r"example 0: joint '/j3' given twice"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_examples_file_is_one_error_naming_file_example_and_key(tmp_path, case):
    text, pattern = BAD_FILES[case]
    path = _yaml(tmp_path / f"{case}.yaml", text)
    with pytest.raises(RetargetError) as info:
        read_examples_file(path, ARM)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message
    assert __import__("re").search(pattern, message), message


def test_bad_examples_file_on_the_command_line_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    write_session(tmp_path / "s.mcap", _session())
    bad = _yaml(tmp_path / "c.yaml", "examples: [{t: 1, joints: {/j2: .inf}}]\n")
    for command in (["train", tmp_path / "s.mcap", "--out", tmp_path / "m.yaml"], ["audit", tmp_path / "s.mcap"],
                    ["replay", tmp_path / "s.mcap", "--out", tmp_path / "r.rrd"]):
        code, out, err = _run_cli(monkeypatch, capsys, *command, "--examples", bad)
        assert code == 2 and out == "", (command, err)
        assert err.count("\n") == 1 and f"{bad}: example 0, joint /j2: inf is not a finite number" in err
    assert not (tmp_path / "m.yaml").exists() and not (tmp_path / "r.rrd").exists()
    code, _, err = _run_cli(monkeypatch, capsys, "train", tmp_path / "s.mcap", "--examples", tmp_path / "none.yaml")
    assert code == 2 and "--examples" in err and "no such examples file" in err


# ----------------------------------------------------------------------------- merging


def test_file_examples_follow_the_logs_and_label_the_nearest_frame(tmp_path):
    session = _session(frames=300)
    path = _yaml(tmp_path / "c.yaml", "examples:\n"
                 "  - t: 4.01\n    joints: {/j2: 0.7}\n"          # frame 120 is at 4.000 s, 121 at 4.033 s
                 "  - t: 50\n    joints: {/j4: 1.0}\n"            # after the session's end (300 frames = 9.97 s)
                 "  - t: 1.0\n    joints: {j1: 3.0, /j7: 0.1}\n")  # frame 30
    merged = merge_examples(session, read_examples_file(path, ARM), tolerance_ms=20.0)
    ex = merged.examples
    assert ex.numbering().tolist() == [0, 1, 2, 3, 5]  # log's 0..2, the file's 0 -> 3, its 2 -> 5 (its 1 skipped)
    assert ex.frame_index.tolist() == [60, 150, 240, 120, 30]
    assert ex.times_ns[3:].tolist() == [session.times_ns[120], session.times_ns[30]]  # the labelled frame's time
    assert ex.joint_names == ARM
    assert ex.targets[3, 1] == 0.7 and np.isnan(np.delete(ex.targets[3], 1)).all()
    assert ex.targets[4, 0] == 3.0 and ex.targets[4, 6] == 0.1
    assert len(ex.skipped) == 1 and "c.yaml example 1 (number 4) at t=50.000 s skipped" in ex.skipped[0]
    assert "session ends at 9.967 s" in ex.skipped[0] and ex.skipped[0] in merged.warnings
    # Every example of the file skipped: nothing of it would be used, so that is an error.
    gone = _yaml(tmp_path / "gone.yaml", "examples: [{t: 99, joints: {/j1: 0}}]\n")
    with pytest.raises(RetargetError, match=r"gone.yaml: none of its 1 examples has a skeleton frame near it"):
        merge_examples(session, read_examples_file(gone, ARM), tolerance_ms=20.0)


def test_train_with_examples_file_trains_the_merged_set_and_records_the_file(tmp_path, monkeypatch):
    write_session(tmp_path / "s.mcap", _session())
    _yaml(tmp_path / "c.yaml", "examples: [{t: 12.0, joints: {/j2: 0.9}}]\n")
    result = _invoke(["train", "s.mcap", "--examples", "c.yaml", "--json"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert [row["number"] for row in payload["examples"]] == [0, 1, 2, 3]
    assert payload["examples"][3]["t_s"] == pytest.approx(12.0, abs=1e-6)
    model = load_model(tmp_path / "model.yaml")
    assert model.provenance["options"]["examples"]["path"] == "c.yaml"
    assert len(model.provenance["options"]["examples"]["sha256"]) == 64
    # --drop takes the file example's number like any other.
    result = _invoke(["train", "s.mcap", "--examples", "c.yaml", "--drop", "3", "--json"], tmp_path, monkeypatch)
    assert json.loads(result.stdout)["summary"]["dropped"] == [3]


def test_an_examples_file_for_a_log_without_examples_is_its_only_examples(tmp_path, monkeypatch):
    """The case the file is for (a log recorded without an example topic): merged, not a traceback
    (a (0, 0) target array could not be reshaped); train uses exactly the file's entries."""
    session = _session()
    write_session(tmp_path / "s.mcap", Session(source="constructed", times_ns=session.times_ns,
                                               joint_names=SKELETON_JOINTS, positions=session.positions,
                                               examples=Examples.empty(), robot="herb"))
    _yaml(tmp_path / "c.yaml", "examples: [{t: 2.0, joints: {/j2: 0.9}}, {t: 9.0, joints: {j4: 1.4}}]\n")
    merged = merge_examples(read_session(tmp_path / "s.mcap"), read_examples_file(tmp_path / "c.yaml", ARM), 20.0)
    assert merged.examples.frame_index.tolist() == [60, 270] and merged.examples.joint_names == ("/j2", "/j4")
    np.testing.assert_array_equal(merged.examples.targets, [[0.9, np.nan], [np.nan, 1.4]])
    result = _invoke(["train", "s.mcap", "--examples", "c.yaml", "--json"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    assert [row["number"] for row in json.loads(result.stdout)["examples"]] == [0, 1]


def test_inspect_lists_the_files_examples_after_the_logs_saying_where_each_came_from(tmp_path, monkeypatch):
    """inspect --examples: the log's examples (counted here with the mcap reader), then every entry of
    the file (counted from the YAML written here), numbered after them, with the file's own values."""
    import hashlib

    import yaml
    from mcap.reader import make_reader

    write_session(tmp_path / "s.mcap", _session())
    text = ("examples:\n  - t: 1.0\n    joints: {/j2: 0.7}\n  - t: 12.5\n    joints: {j1: 3.0, /j4: 1.1}\n"
            "  - t: 4.0\n    joints: {/j7: -0.2}\n")
    _yaml(tmp_path / "c.yaml", text)
    entries = yaml.safe_load(text)["examples"]
    with open(tmp_path / "s.mcap", "rb") as handle:
        logged = sum(1 for _ in make_reader(handle).iter_messages(topics=["/retarget/examples"]))
    result = _invoke(["inspect", "s.mcap", "--examples", "c.yaml", "--json"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    rows = report["examples"]
    assert len(rows) == logged + len(entries) and logged == 3
    assert [r["source"] for r in rows] == ["log"] * logged + ["c.yaml"] * len(entries)
    assert [r["index"] for r in rows] == list(range(logged + len(entries)))
    for row, entry in zip(rows[logged:], entries):  # each labels the frame nearest its t (frames 1/30 s apart)
        assert row["time_s"] == pytest.approx(entry["t"], abs=0.5 / FPS)
        assert row["targets"] == {"/" + name.lstrip("/"): value for name, value in entry["joints"].items()}
    assert report["examples_file"] == {"path": "c.yaml", "sha256": hashlib.sha256(text.encode()).hexdigest()}
    monkeypatch.setenv("COLUMNS", "200")
    table = _invoke(["inspect", "s.mcap", "--examples", "c.yaml"], tmp_path, monkeypatch).stdout
    assert f"{logged + len(entries)} ({logged} from the log, {len(entries)} from c.yaml)" in table


# ----------------------------------------------------------------------------- the log's own examples


def test_an_example_in_a_tracker_dropout_is_skipped_by_name_and_the_rest_keep_their_numbers(tmp_path, monkeypatch):
    # Example 0 at frame 60 falls in a dropout (frames 50..79 missing): the nearest frame, 49, is 11/30 s away.
    write_session(tmp_path / "s.mcap", _session(dropout=slice(50, 80)))
    session = read_session(tmp_path / "s.mcap")
    assert session.examples.numbering().tolist() == [1, 2]
    warning = [w for w in session.warnings if "skipped" in w]
    assert len(warning) == 1 and "/retarget/examples example 0 at 2.000 s skipped: no skeleton frame within 20 ms" in warning[0]
    assert "nearest 366.7 ms away" in warning[0]
    for command in (["inspect", "s.mcap"], ["replay", "s.mcap", "--out", "run.rrd"], ["train", "s.mcap", "--json"]):
        result = _invoke(command, tmp_path, monkeypatch)  # each of them exited 2 on such a log
        assert result.exit_code == 0, (command, result.output)
    assert [row["number"] for row in json.loads(result.stdout)["examples"]] == [1, 2]


def test_every_example_in_a_dropout_is_fatal_for_train_naming_them(tmp_path, monkeypatch, capsys):
    write_session(tmp_path / "s.mcap", _session(example_frames=(60, 70), dropout=slice(50, 80)))
    code, _, err = _run_cli(monkeypatch, capsys, "train", tmp_path / "s.mcap", "--out", tmp_path / "m.yaml")
    assert code == 2 and err.count("\n") == 1
    assert "no examples to train on (all 2 were skipped: /retarget/examples example 0 at 2.000 s skipped" in err
    assert "example 1 at 2.333 s skipped" in err
    assert _invoke(["inspect", "s.mcap"], tmp_path, monkeypatch).exit_code == 0  # inspect reports, does not fail


def test_an_example_whose_frame_lacks_arm_angles_is_skipped_by_train_not_fatal(tmp_path, monkeypatch, capsys):
    session = _session()
    hand = SKELETON_JOINTS.index("right_hand")
    session.positions[148:153, hand] = np.nan  # the hand is lost around example 1 (frame 150)
    write_session(tmp_path / "s.mcap", session)
    result = _invoke(["train", "s.mcap", "--json"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert [(row["number"], row["dropped"]) for row in payload["examples"]] == [(0, False), (1, True), (2, False)]
    assert any("example(s) 1 skipped: the operator's arm angles are undefined at their frames (150;" in n
               for n in payload["summary"]["notes"])
    session.positions[:, hand] = np.nan  # no frame has arm angles: nothing to train on
    write_session(tmp_path / "none.mcap", session)
    code, _, err = _run_cli(monkeypatch, capsys, "train", tmp_path / "none.mcap", "--out", tmp_path / "m.yaml")
    assert code == 2 and "arm angles are undefined at the frames of every example (0,1,2; frames 60, 150, 240)" in err


def _log_with_examples(path: Path, example_payloads: list[bytes]) -> Path:
    """A constructed session (no examples) plus raw JSON example messages at frames 30, 60, ..."""
    from mcap.writer import Writer

    from retarget_cli.logs import schemas

    session = _session(frames=200, example_frames=())
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        skeleton = writer.register_channel("/skeleton", "json", writer.register_schema(
            schemas.FRAME_TRANSFORMS, "jsonschema", b"{}"))
        examples = writer.register_channel("/retarget/examples", "json", writer.register_schema(
            schemas.JOINT_STATES, "jsonschema", b"{}"))
        pending = {30 * (k + 1): data for k, data in enumerate(example_payloads)}
        for f, t in enumerate(session.times_ns.tolist()):
            transforms = [{"parent_frame_id": "openni_depth_frame", "child_frame_id": name,
                           "translation": dict(zip("xyz", map(float, session.positions[f, j])))}
                          for j, name in enumerate(SKELETON_JOINTS)]
            writer.add_message(skeleton, log_time=t, publish_time=t, data=json.dumps({"transforms": transforms}).encode())
            if f in pending:
                writer.add_message(examples, log_time=t, publish_time=t, data=pending[f])
        writer.finish()
    return path


def test_nan_and_inf_in_a_log_example_are_handled_alike_left_out_with_a_warning(tmp_path):
    payloads = [b'{"joints": [{"name": "/j1", "position": 3.0}, {"name": "/j2", "position": NaN}]}',
                b'{"joints": [{"name": "/j1", "position": 3.1}, {"name": "/j2", "position": -Infinity}]}',
                b'{"joints": [{"name": "/j1", "position": 3.2}, {"name": "/j2", "position": 0.4}]}']
    session = read_session(_log_with_examples(tmp_path / "s.mcap", payloads))
    ex = session.examples
    np.testing.assert_array_equal(ex.targets, [[3.0, np.nan], [3.1, np.nan], [3.2, 0.4]])
    notes = [w for w in session.warnings if "non-finite" in w]
    assert notes == ["/retarget/examples example 0: joint /j2 has a non-finite position (nan); left out "
                     "(the example does not constrain it)",
                     "/retarget/examples example 1: joint /j2 has a non-finite position (-inf); left out "
                     "(the example does not constrain it)"]


# ----------------------------------------------------------------------------- frame rate


def test_frame_rates_outside_1hz_to_1khz_warn_naming_the_likely_unit(tmp_path):
    # The same 30 Hz tracker with log times written in microseconds: 33,333 units per frame.
    write_session(tmp_path / "us.mcap", _session(frames=90, example_frames=(), period_ns=PERIOD / 1000))
    warnings = [w for w in read_session(tmp_path / "us.mcap").warnings if "frame rate" in w]
    assert len(warnings) == 1
    assert "frame rate 30,000 Hz is implausible" in warnings[0] and "look like microseconds" in warnings[0]
    assert "(30 Hz if they are microseconds)" in warnings[0]
    write_session(tmp_path / "ok.mcap", _session(frames=90, example_frames=()))
    assert not [w for w in read_session(tmp_path / "ok.mcap").warnings if "frame rate" in w]
    # Derived by hand: milliseconds make 30 Hz read as 30 MHz; one frame every 4 s is 0.25 Hz.
    assert "look like milliseconds" in rate_warnings(np.arange(10) * 33, "x")[0]
    assert "0.25 Hz is below 1 Hz" in rate_warnings(np.arange(10) * 4_000_000_000, "x")[0]
    assert rate_warnings(np.arange(10) * 1_000_000, "x") == []  # 1 kHz: the edge is plausible


# ----------------------------------------------------------------------------- the loop


def test_record_replay_correct_retrain_makes_the_function_at_t_the_target(tmp_path, monkeypatch):
    """replay --suggest-example T prints the function's value at T and the train command; the edited
    entry, trained with that command, makes the function at T equal the corrected target (the newest
    example with eta = 1, lambda = 0 is reproduced exactly)."""
    write_session(tmp_path / "s.mcap", _session())
    assert _invoke(["train", "s.mcap"], tmp_path, monkeypatch).exit_code == 0
    t_asked = 13.31  # after every log example; frame 399 is at 13.300 s, 400 at 13.333 s
    result = _invoke(["replay", "--out", "run.rrd", "--suggest-example", t_asked, "--json"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    suggested = json.loads(result.stdout)["suggested_examples"]
    entry = suggested["examples"][0]
    assert entry["frame"] == 399 and entry["t"] == pytest.approx(399 / FPS, abs=1e-6)
    # The suggestion is the trained function at that frame's arm angles (computed here from the model).
    model = load_model(tmp_path / "model.yaml")
    herb = load_robot_config("herb")
    X = arm_angles(read_session(tmp_path / "s.mcap"), herb, joint_limits(herb)).values
    np.testing.assert_allclose(list(entry["joints"].values()), model.function.predict(X[399:400])[0], atol=1e-12)
    assert "--suggest-example" not in result.stderr and "examples:" in result.stderr  # the YAML, on stderr with --json

    # The operator corrects two joints and keeps the rest of the suggestion.
    target = dict(entry["joints"], **{"/j2": entry["joints"]["/j2"] + 0.3, "/j4": entry["joints"]["/j4"] - 0.2})
    lines = ["examples:", f"  - t: {entry['t']}", "    joints: {" + ", ".join(f"{k}: {v!r}" for k, v in target.items()) + "}"]
    _yaml(tmp_path / "corrections.yaml", "\n".join(lines) + "\n")
    command = shlex.split(suggested["command"])
    assert command[:2] == ["retarget", "train"] and "--examples" in command
    assert _invoke(command[1:], tmp_path, monkeypatch).exit_code == 0
    retrained = load_model(tmp_path / "model.yaml")
    np.testing.assert_allclose(retrained.function.predict(X[399:400])[0], list(target.values()), atol=1e-9)
    # And the replay of the retrained model shows the target there.
    again = _invoke(["replay", "--out", "run.rrd", "--suggest-example", t_asked, "--json"], tmp_path, monkeypatch)
    shown = json.loads(again.stdout)["suggested_examples"]["examples"][0]["joints"]
    np.testing.assert_allclose(list(shown.values()), list(target.values()), atol=1e-9)


def test_compare_kernels_takes_the_models_examples_file(tmp_path, monkeypatch):
    write_session(tmp_path / "s.mcap", _session())
    _yaml(tmp_path / "c.yaml", "examples: [{t: 12.0, joints: {/j2: 0.9}}, {t: 13.0, joints: {/j2: 0.8}}]\n")
    assert _invoke(["train", "s.mcap", "--examples", "c.yaml"], tmp_path, monkeypatch).exit_code == 0
    result = _invoke(["compare-kernels", "--out", "c.rrd", "--json"], tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    assert "examples of c.yaml as the model was trained with them" in result.stderr
    metrics = json.loads(result.stdout)
    assert metrics["examples_file"]["path"] == "c.yaml"
    assert len(metrics["audit"]["examples"]) == 5  # the log's 3 and the file's 2


def test_replay_with_examples_file_retrains_the_model_with_them(tmp_path, monkeypatch):
    write_session(tmp_path / "s.mcap", _session())
    assert _invoke(["train", "s.mcap"], tmp_path, monkeypatch).exit_code == 0
    _yaml(tmp_path / "c.yaml", "examples: [{t: 13.3, joints: {/j2: 1.1}}]\n")
    result = _invoke(["replay", "--out", "run.rrd", "--examples", "c.yaml", "--suggest-example", "13.3", "--json"],
                     tmp_path, monkeypatch)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert payload["suggested_examples"]["examples"][0]["joints"]["/j2"] == pytest.approx(1.1, abs=1e-9)
    assert [e["number"] for e in payload["examples"]] == [0, 1, 2, 3]
    assert payload["provenance"]["examples_file"]["path"] == "c.yaml"
