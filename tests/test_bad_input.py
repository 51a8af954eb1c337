"""Bad session logs: each gives one RetargetError line naming the problem, and exit code 2 from the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

from retarget_cli import cli
from retarget_cli.errors import RetargetError
from retarget_cli.logs import schemas
from retarget_cli.logs.reader import read_session
from retarget_cli.logs.writer import write_session
from retarget_cli.session import SKELETON_JOINTS, Examples, Session

from mcap_files import one_message_mcap

T0 = 2_000_000_000
PERIOD = 33_333_333


def _torso(k: int, x: float = 0.0) -> bytes:
    return json.dumps({"transforms": [{"child_frame_id": "torso", "translation": {"x": x, "y": 0.0, "z": 1.0}}]}).encode()


def _json_log(path, messages, topic="/skeleton", schema="foxglove.FrameTransforms", extra=()):
    with open(path, "wb") as handle:
        writer = Writer(handle, compression=CompressionType.NONE)
        writer.start()
        channel = writer.register_channel(topic, "json", writer.register_schema(schema, "jsonschema", b"{}"))
        for t, data in messages:
            writer.add_message(channel, log_time=t, publish_time=t, data=data)
        for topic_name, schema_name in extra:
            other = writer.register_channel(topic_name, "json", writer.register_schema(schema_name, "jsonschema", b"{}"))
            writer.add_message(other, log_time=T0, publish_time=T0, data=b"{}")
        writer.finish()
    return path


def _good(k: int) -> tuple[int, bytes]:
    return T0 + k * PERIOD, _torso(k)


def empty(tmp_path):
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    return path


def not_mcap(tmp_path):
    path = tmp_path / "notes.mcap"
    path.write_text("timestamp,x,y,z\n0,1,2,3\n")
    return path


def no_skeleton(tmp_path):
    return _json_log(tmp_path / "noskel.mcap", [(T0, b'{"joints": []}')], topic="/joint_states",
                     schema="foxglove.JointStates", extra=[("/camera/image", "foxglove.CompressedImage")])


def bad_json(tmp_path):
    return _json_log(tmp_path / "badjson.mcap", [_good(0), _good(1), (T0 + 2 * PERIOD, b'{"transforms": [{"child_')])


def wrong_shape(tmp_path):
    return _json_log(tmp_path / "shape.mcap", [_good(0), (T0 + PERIOD, b'{"transforms": "torso"}')])


def string_coordinate(tmp_path):
    # in a middle message's y: the error names its message, not the one its value's index would be
    data = b'{"transforms": [{"child_frame_id": "torso", "translation": {"x": 0, "y": "1.0", "z": 0}}]}'
    return _json_log(tmp_path / "strings.mcap", [_good(0), (T0 + PERIOD, data), _good(2), _good(3)])


def nan_position(tmp_path):
    data = b'{"transforms": [{"child_frame_id": "torso", "translation": {"x": NaN, "y": 0, "z": 0}}]}'
    return _json_log(tmp_path / "nan.mcap", [_good(0), (T0 + PERIOD, data)])


def backwards(tmp_path):
    return _json_log(tmp_path / "back.mcap", [_good(0), _good(1), _good(2), (T0 + PERIOD, _torso(3))])


def bad_cdr(tmp_path):
    path = tmp_path / "badcdr.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start(profile="ros2")
        schema = writer.register_schema(schemas.TF_MESSAGE, "ros2msg", schemas.TF_MESSAGE_MSGDEF.encode())
        channel = writer.register_channel("/tf", "cdr", schema)
        writer.add_message(channel, log_time=T0, publish_time=T0, data=b"\x00\x01\x00\x00\x05\x00\x00\x00\x01")
        writer.finish()
    return path


def infinite_cdr(tmp_path):
    path = tmp_path / "inf.mcap"
    with open(path, "wb") as handle:
        writer = Ros2Writer(handle)
        schema = writer.register_msgdef(schemas.TF_MESSAGE, schemas.TF_MESSAGE_MSGDEF)
        for k, x in enumerate([0.0, 0.0, math.inf]):
            transform = {"child_frame_id": "right_elbow_1", "transform": {"translation": {"x": x}, "rotation": {"w": 1.0}}}
            writer.write_message("/tf", schema, {"transforms": [transform]}, log_time=T0 + k * PERIOD)
        writer.finish()
    return path


def corrupt_chunk(tmp_path):
    rng = np.random.default_rng(3)
    frames = 600
    session = Session(source="x", times_ns=T0 + np.arange(frames, dtype=np.int64) * PERIOD, joint_names=SKELETON_JOINTS,
                      positions=rng.normal(size=(frames, len(SKELETON_JOINTS), 3)), examples=Examples.empty())
    path = tmp_path / "corrupt.mcap"
    write_session(path, session)
    data = bytearray(path.read_bytes())
    middle = len(data) // 3
    data[middle : middle + 64] = bytes(64)  # zero a stretch inside a compressed chunk
    path.write_bytes(bytes(data))
    return path


def huge_coordinate(tmp_path):
    # JSON integers are exact in Python: one beyond float range made numpy raise OverflowError.
    data = b'{"transforms": [{"child_frame_id": "torso", "translation": {"x": 1' + b"0" * 400 + b', "y": 0, "z": 0}}]}'
    return _json_log(tmp_path / "huge.mcap", [_good(0), (T0 + PERIOD, data)])


def _example_log(path, example_messages):
    """Three torso frames and one example message at each of the first frames' log times."""
    with open(path, "wb") as handle:
        writer = Writer(handle, compression=CompressionType.NONE)
        writer.start()
        skeleton = writer.register_channel("/skeleton", "json", writer.register_schema(schemas.FRAME_TRANSFORMS, "jsonschema", b"{}"))
        examples = writer.register_channel("/retarget/examples", "json", writer.register_schema(schemas.JOINT_STATES, "jsonschema", b"{}"))
        for k in range(3):
            writer.add_message(skeleton, log_time=T0 + k * PERIOD, publish_time=T0 + k * PERIOD, data=_torso(k))
        for k, data in enumerate(example_messages):
            writer.add_message(examples, log_time=T0 + k * PERIOD, publish_time=T0 + k * PERIOD, data=data)
        writer.finish()
    return path


def huge_example_position(tmp_path):
    data = b'{"joints": [{"name": "/j1", "position": 1' + b"0" * 400 + b"}]}"
    return _example_log(tmp_path / "huge_example.mcap", [data])


def robot_links_only(tmp_path):
    data = b'{"transforms": [{"parent_frame_id": "world", "child_frame_id": "base_link", "translation": {"x": 0, "y": 0, "z": 0}}]}'
    return _json_log(tmp_path / "links.mcap", [(T0 + k * PERIOD, data) for k in range(3)])


CASES = {
    "huge_coordinate": (huge_coordinate, r"topic /skeleton message 1 does not match schema .*translation value 1000\d*\.\.\. is not a number"),
    "huge_example_position": (huge_example_position, r"topic /retarget/examples message 0 does not match schema .*a position is not a number"),
    "ros_style_name_not_array": (lambda tmp_path: _example_log(tmp_path / "rosname.mcap", [b'{"name": "/j1", "position": [0.5]}']),
                                 r"topic /retarget/examples message 0 does not match schema .*'name' and 'position' must be arrays"),
    "robot_links_only": (robot_links_only, r"no skeleton stream found.*; /skeleton holds no skeleton joint \(frame names: base_link;"),
    "empty": (empty, r"empty\.mcap: empty file"),
    "not_mcap": (not_mcap, r"notes\.mcap: not an MCAP file"),
    "no_skeleton": (no_skeleton, r"no skeleton stream found.*topics present: /joint_states \(foxglove\.JointStates, 1 message\), /camera/image"),
    "bad_json": (bad_json, r"topic /skeleton message 2 does not match schema foxglove\.FrameTransforms \(invalid JSON"),
    "wrong_shape": (wrong_shape, r"topic /skeleton message 1 does not match schema .*'transforms' is not an array"),
    "string_coordinate": (string_coordinate, r"topic /skeleton message 1 does not match schema .*translation value '1\.0' is not a number"),
    "nan_position": (nan_position, r"topic /skeleton message 1: joint torso has a non-finite position \[nan, 0\.0, 0\.0\]"),
    "backwards": (backwards, r"topic /skeleton message 3: log time \d+ ns goes backwards"),
    "bad_cdr": (bad_cdr, r"topic /tf message 0 does not match schema tf2_msgs/msg/TFMessage"),
    "infinite_cdr": (infinite_cdr, r"topic /tf message 2: joint right_elbow has a non-finite position \[inf"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_log_gives_one_line_error_naming_the_problem(tmp_path, case):
    build, pattern = CASES[case]
    path = build(tmp_path)
    with pytest.raises(RetargetError) as error:
        read_session(path)
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert __import__("re").search(pattern, message), message


def _run_cli(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["retarget", *map(str, args)])
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    captured = capsys.readouterr()
    return exit_info.value.code, captured.out, captured.err


@pytest.mark.parametrize("case", ["empty", "not_mcap", "no_skeleton", "backwards"])
def test_inspect_exits_2_with_one_error_line(tmp_path, monkeypatch, capsys, case):
    path = CASES[case][0](tmp_path)
    code, out, err = _run_cli(monkeypatch, capsys, "inspect", path)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err


def test_corrupt_chunk_is_read_past_counted_and_refused_by_strict(tmp_path, monkeypatch, capsys):
    # Damage is not an error (the rest of the log is good) but is never silent (issue 11).
    path = corrupt_chunk(tmp_path)
    session = read_session(path)
    assert session.damage is not None and session.damage.chunks == 1 and 0 < session.frame_count < 600
    code, out, err = _run_cli(monkeypatch, capsys, "inspect", path, "--strict")
    assert code == 2 and out == "" and err.count("\n") == 1 and "damaged: 1 chunks" in err


def test_inspect_on_truncated_log_reports_recovery_and_exits_0(tmp_path, monkeypatch, capsys):
    rng = np.random.default_rng(4)
    frames = 2000
    session = Session(source="x", times_ns=T0 + np.arange(frames, dtype=np.int64) * PERIOD, joint_names=SKELETON_JOINTS,
                      positions=rng.normal(size=(frames, len(SKELETON_JOINTS), 3)), examples=Examples.empty())
    full = tmp_path / "full.mcap"
    write_session(full, session)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    monkeypatch.setattr(sys, "argv", ["retarget", "inspect", str(cut), "--json"])
    cli.main()  # returns normally: exit code 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert report["truncated"] is True and 0 < report["frames"] < frames
    assert "truncated" in captured.err


def test_cli_subprocess_prints_one_line_and_no_traceback(tmp_path):
    path = not_mcap(tmp_path)
    result = subprocess.run([sys.executable, "-m", "retarget_cli.cli", "inspect", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"error: {path}: not an MCAP file (no MCAP magic at the start)"]


def test_skeleton_in_an_unread_encoding_is_named_in_the_error(tmp_path):
    path = one_message_mcap(tmp_path / "flat.mcap", schema_encoding="flatbuffer", message_encoding="flatbuffer",
                            schema_data=b"\x00")
    with pytest.raises(RetargetError, match=r"/skeleton: foxglove\.FrameTransforms in 'flatbuffer' encoding is not read \(json or protobuf only\)"):
        read_session(path)


def test_a_damaged_protobuf_schema_is_one_line_naming_the_topic(tmp_path):
    path = one_message_mcap(tmp_path / "proto.mcap", schema_encoding="protobuf", message_encoding="protobuf",
                            schema_data=b"\x00")
    with pytest.raises(RetargetError, match=r"topic /skeleton: cannot build protobuf schema 'foxglove\.FrameTransforms'"):
        read_session(path)


def test_nested_joint_frames_are_composed_not_misread(tmp_path):
    """A joint under a joint holds a relative translation: it is composed to the root (the elbow is
    shoulder + offset, by hand), not read as a position in the sensor frame."""
    transforms = [{"parent_frame_id": "camera", "child_frame_id": "right_shoulder", "translation": {"x": 0.2}},
                  {"parent_frame_id": "right_shoulder", "child_frame_id": "right_elbow", "translation": {"z": -0.3}}]
    path = _json_log(tmp_path / "nested.mcap", [(T0, json.dumps({"transforms": transforms}).encode())])
    session = read_session(path)
    np.testing.assert_allclose(session.joint("right_elbow")[0], [0.2, 0.0, -0.3])
    assert any("transform tree" in w and "'camera'" in w for w in session.warnings)
