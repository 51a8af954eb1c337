"""Message decoding errors as a user sees them: one line from ``retarget inspect`` naming file, topic,
message index and the reason, for every error class of the ROS 2 CDR readers (the hand-written fast
path in ``logs/cdr.py`` and the generic ``mcap_ros2`` decoder behind ``decoders.guarded``), and the
.msg layout check that chooses between them.

Messages are encoded here by hand from the CDR rules (4-byte encapsulation header, alignment relative
to its end, strings as uint32 length with NUL); expected library messages (``struct.error``) come from
``struct`` itself at the offset the layout puts the field, never from the code under test.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from mcap.writer import Writer
from rosbags.typesys import get_types_from_msg
from test_logs_bags import _ros1_store, _tf_bytes, write_bag

from retarget_cli.logs import cdr, schemas
from retarget_cli.logs.reader import read_session
from retarget_cli.session import SKELETON_JOINTS

from cli_run import run_cli
from mcap_files import one_message_mcap

T0 = 3_000_000_000
PERIOD = 33_333_333
LE = b"\x00\x01\x00\x00"  # plain CDR, little-endian
TF = schemas.TF_MESSAGE
JS = schemas.JOINT_STATE
# A TFMessage with one extra field: not the standard layout, so mcap_ros2's generic decoder reads it.
TF_QUALITY = schemas.TF_MESSAGE_MSGDEF.replace("string child_frame_id\n", "string child_frame_id\nuint8 quality\n")
JS_EXTRA = schemas.JOINT_STATE_MSGDEF.replace("string[] name\n", "string[] name\nuint8 quality\n")


def pad(buffer: bytes, align: int) -> bytes:
    return buffer + bytes(-(len(buffer) - 4) % align)


def string(buffer: bytes, text: str, length: int | None = None) -> bytes:
    raw = text.encode() + b"\x00"
    return pad(buffer, 4) + struct.pack("<I", len(raw) if length is None else length) + raw


def tf_message(children, quality: bool = False) -> bytes:
    """A TFMessage of transforms from 'camera' to each child at (k, 1, 2), identity rotations."""
    data = LE + struct.pack("<I", len(children))
    for k, child in enumerate(children):
        data = string(pad(data, 4) + struct.pack("<iI", 3, 0), "camera")
        data = string(data, child)
        if quality:
            data += b"\x07"
        data = pad(data, 8) + struct.pack("<7d", float(k), 1.0, 2.0, 0.0, 0.0, 0.0, 1.0)
    return data


def joint_state(names, positions, extra: bool = False) -> bytes:
    data = string(LE + struct.pack("<iI", 3, 0), "")
    data = pad(data, 4) + struct.pack("<I", len(names))
    for name in names:
        data = string(data, name)
    if extra:
        data += b"\x07"
    data = pad(data, 4) + struct.pack("<I", len(positions))
    if positions:
        data = pad(data, 8) + struct.pack(f"<{len(positions)}d", *positions)
    return pad(data, 4) + struct.pack("<II", 0, 0)  # velocity[], effort[]


def ros2_log(path, channels) -> None:
    """channels: [(topic, schema name, .msg text, [message bytes])], one message per PERIOD."""
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        for topic, name, text, messages in channels:
            channel = writer.register_channel(topic, "cdr", writer.register_schema(name, "ros2msg", text.encode()))
            for k, data in enumerate(messages):
                writer.add_message(channel, log_time=T0 + k * PERIOD, publish_time=T0 + k * PERIOD, data=data)
        writer.finish()


def struct_error(fmt: str, data: bytes, offset: int) -> str:
    """What ``struct`` says when ``fmt`` at ``offset`` does not fit in ``data``."""
    with pytest.raises(struct.error) as info:
        struct.unpack_from(fmt, data, offset)
    return str(info.value)


GOOD_TF = tf_message(list(SKELETON_JOINTS))
ONE = tf_message(["torso"])
# Layout of ONE: count at 4, stamp at 8..16, frame_id length at 16 ("camera\0": 20..27), child length
# at 28 ("torso\0": 32..38), seven doubles at 44 (8-aligned counting from byte 4), 100 bytes in all.
assert len(ONE) == 100
SHORT_NAMES = pad(string(LE + struct.pack("<iI", 3, 0), ""), 4)  # header then the name count, at 20


def _tf_cases():
    return {
        "not plain CDR": (ONE[:1] + b"\x07" + ONE[2:], "not plain CDR (encapsulation header)"),
        "transform count": (LE + struct.pack("<I", 1000) + ONE[8:], "transform count 1000 larger than the message"),
        "frame_id too long": (ONE[:16] + struct.pack("<I", 200) + ONE[20:], "string runs past the end of the message"),
        "child too long": (ONE[:28] + struct.pack("<I", 69) + ONE[32:], "string runs past the end of the message"),
        "translation cut": (ONE[:60], struct_error("<7d", ONE[:60], 44)),
        "count cut": (LE + b"\x01\x00", struct_error("<I", LE + b"\x01\x00", 4)),
    }


@pytest.mark.parametrize("case", sorted(_tf_cases()))
def test_a_bad_tf_message_is_one_line_naming_file_topic_message_and_reason(tmp_path, monkeypatch, capsys, case):
    data, reason = _tf_cases()[case]
    path = tmp_path / "tf.mcap"
    ros2_log(path, [("/tf", TF, schemas.TF_MESSAGE_MSGDEF, [GOOD_TF, GOOD_TF, data])])
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    assert err == f"error: {path}: topic /tf message 2 does not match schema {TF} ({reason})\n"


def _joint_cases():
    good = joint_state(["/j1", "/j2"], [0.5, -0.25])
    # frame_id "" at 12..17, the name count at 20, the first name's length at 24 ("/j1\0" at 28..32),
    # the second's at 32, the position count at 40, the positions at 44 (8-aligned from byte 4)
    assert good[20:24] == good[40:44] == struct.pack("<I", 2) and good[24:28] == struct.pack("<I", 4)
    return {
        "name count": (SHORT_NAMES + struct.pack("<I", 500) + bytes(8), "name count 500 larger than the message"),
        "name too long": (good[:24] + struct.pack("<I", 99) + good[28:], "string runs past the end of the message"),
        "positions cut": (good[:40] + struct.pack("<I", 9) + good[44:], "float64 array runs past the end of the message"),
        "header cut": (LE + b"\x03\x00", struct_error("<I", LE + b"\x03\x00", 12)),
    }


@pytest.mark.parametrize("case", sorted(_joint_cases()))
def test_a_bad_joint_state_message_is_one_line_naming_file_topic_message_and_reason(tmp_path, monkeypatch, capsys, case):
    data, reason = _joint_cases()[case]
    path = tmp_path / "js.mcap"
    good = joint_state(["/j1", "/j2"], [0.5, -0.25])
    ros2_log(path, [("/tf", TF, schemas.TF_MESSAGE_MSGDEF, [GOOD_TF] * 3),
                    ("/retarget/examples", JS, schemas.JOINT_STATE_MSGDEF, [good, data])])
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    assert err == f"error: {path}: topic /retarget/examples message 1 does not match schema {JS} ({reason})\n"


def _generic_cases():
    tf = tf_message(["torso"], quality=True)
    js = joint_state(["/j1"], [0.5], extra=True)
    # TFMessage: the stamp's int32 sec at 8, the uint8 quality at 38 (after "torso\0" at 32..38);
    # JointState: the stamp's uint32 nanosec at 8 (sec at 4).
    return {
        "tf cut in the stamp": ("/tf", TF, TF_QUALITY, tf[:9], struct_error("<i", tf[:9], 8)),
        "tf cut in the quality": ("/tf", TF, TF_QUALITY, tf[:38], struct_error("<B", tf[:38], 38)),
        "joints cut in the stamp": ("/retarget/examples", JS, JS_EXTRA, js[:10], struct_error("<I", js[:10], 8)),
    }


@pytest.mark.parametrize("case", sorted(_generic_cases()))
def test_a_message_the_generic_ros2_decoder_refuses_is_one_line_with_the_library_error(tmp_path, monkeypatch, capsys, case):
    """Schemas of another layout are read by mcap_ros2: its failure is named by type and message."""
    topic, name, text, data, reason = _generic_cases()[case]
    assert not cdr.standard_layout(name, text)
    path = tmp_path / "generic.mcap"
    if name == TF:
        channels = [(topic, name, text, [tf_message(list(SKELETON_JOINTS), quality=True), data])]
    else:
        channels = [("/tf", TF, schemas.TF_MESSAGE_MSGDEF, [GOOD_TF] * 3),
                    (topic, name, text, [joint_state(["/j1"], [0.5], extra=True), data])]
    ros2_log(path, channels)
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    # struct.error's type name is "error"
    assert err == f"error: {path}: topic {topic} message 1 does not match schema {name} (CDR decoding failed (error: {reason}))\n"


# ----------------------------------------------------------------------------- the layout check


def test_message_layout_drops_constants_defaults_comments_and_stray_words():
    text = """# a robot's joint state, with the extras .msg files allow
int32 MODE_IDLE=0
uint8 MODE_RUN = 1
string NAME="x y"
std_msgs/Header header
string[] name    # the joints
float64[] position [0.0]
float64 scale 1.5
orphan
================================================================================
MSG: std_msgs/msg/Header
int32 VERSION=2
builtin_interfaces/Time stamp
string frame_id
"""
    assert cdr.message_layout("sensor_msgs/msg/JointState", text) == {
        "sensor_msgs/JointState": (("std_msgs/Header", "header"), ("string[]", "name"),
                                   ("float64[]", "position"), ("float64", "scale")),
        "std_msgs/Header": (("builtin_interfaces/Time", "stamp"), ("string", "frame_id")),
    }


def test_constants_in_a_standard_schema_keep_the_fast_path():
    """A TFMessage schema with constants and a stray word has the standard fields: the fast reader applies."""
    text = schemas.TF_MESSAGE_MSGDEF.replace(
        "string child_frame_id\n", "string child_frame_id\nuint8 KIND_BODY=1\nint32 KIND_HAND = 2\nreserved\n")
    assert cdr.standard_layout(TF, text)


def test_a_blank_or_comment_only_section_in_a_schema_hides_no_dependency(tmp_path) -> None:
    """A section between two separator lines with nothing but comments or blanks defines no type: the
    dependencies after it are still read and every message gives its transforms. (mcap_ros2 reads such
    a section as an empty redefinition of the type before it, a TFMessage without transforms.)"""
    sep = "=" * 80
    main, rest = schemas.TF_MESSAGE_MSGDEF.split(f"\n{sep}\n", 1)
    expected = [[[float(k), 1.0, 2.0] for k in range(len(SKELETON_JOINTS))]] * 3  # tf_message puts child k at (k, 1, 2)
    for gap in ("", "# transforms of the tracked users\n", "\n  \n"):
        text = f"{main}\n{sep}\n{gap}{sep}\n{rest}"
        path = tmp_path / "gap.mcap"
        ros2_log(path, [("/tf", TF, text, [GOOD_TF] * 3)])
        session = read_session(path)
        assert session.frame_count == 3
        np.testing.assert_array_equal(session.positions, expected)


# ----------------------------------------------------------------------------- ROS 1 parents


def test_nested_joint_frames_in_a_ros1_bag_are_composed_not_misread(tmp_path):
    """Parent frames and rotations of a ROS 1 TFMessage come from the generic decoder (``decoders.object_poses``):
    the elbow under the shoulder is composed to the sensor frame (by hand: (2, 0.2, 0.5) + (0, 0, -0.3))."""
    path = tmp_path / "nested.bag"
    arm = [("camera", "right_shoulder", (2.0, 0.2, 0.5)), ("right_shoulder", "right_elbow", (0.0, 0.0, -0.3))]
    write_bag(path, [(T0, arm), (T0 + PERIOD, arm)], [], "bag")
    session = read_session(path)
    np.testing.assert_allclose(session.joint("right_elbow"), [[2.0, 0.2, 0.2]] * 2)


# ----------------------------------------------------------------------------- ROS 1 errors


def _ros1_tf_log(path, text: str, data: bytes):
    """An MCAP with one ROS 1 ``/tf`` message (``ros1``/``ros1msg``, schema name as a .bag spells it)."""
    return one_message_mcap(path, schema_encoding="ros1msg", message_encoding="ros1", schema_data=text.encode(),
                            data=data, topic="/tf", schema_name="tf2_msgs/TFMessage")


def test_a_ros1_definition_rosbags_cannot_parse_is_one_line_naming_topic_type_and_library_error(
        tmp_path, monkeypatch, capsys) -> None:
    """The error names the topic, the type and rosbags' exception type; rosbags' parse error quotes the
    whole definition over several lines, and the user gets its first 200 characters on one line and
    how long it was."""
    standard = _ros1_store().generate_msgdef("tf2_msgs/msg/TFMessage", ros_version=1)[0]
    text = standard.replace("geometry_msgs/TransformStamped[] transforms", "geometry_msgs/TransformStamped[ transforms")
    assert text != standard
    with pytest.raises(Exception) as info:  # what rosbags itself says of the text
        get_types_from_msg(text, "tf2_msgs/msg/TFMessage")
    path = _ros1_tf_log(tmp_path / "ros1.mcap", text, b"\x00\x00\x00\x00")
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    library = str(info.value)
    assert len(library) > 1000  # the premise: the definition quoted whole
    quoted = " ".join(library[:200].split())
    assert err == (f"error: {path}: topic /tf: cannot parse ROS 1 definition of 'tf2_msgs/msg/TFMessage' "
                   f"({type(info.value).__name__}: {quoted}... ({len(library)} characters))\n")


def _cut_tf_cases() -> dict[str, tuple[bytes, str]]:
    one = _tf_bytes(_ros1_store(), [("torso_1", (1.0, 2.0, 3.0))])
    # ROS 1 packs fields: count at 0, seq at 4, stamp at 8, frame_id's length at 16 ("world" at 20..25),
    # child_frame_id's at 25 ("torso_1" at 29..36), the seven doubles from 36 to the end (92 bytes in all)
    assert len(one) == 92 and one[16:20] == struct.pack("<I", 5) and one[25:29] == struct.pack("<I", 7)
    return {
        "in the translation": (one[:60], struct_error("<7d", one[:60], 36)),
        "before frame_id": (one[:10], struct_error("<I", one[:10], 16)),
    }


@pytest.mark.parametrize("case", ["before frame_id", "in the translation"])  # store built in the test
def test_a_cut_ros1_tf_message_is_one_line_saying_it_runs_past_the_end(tmp_path, monkeypatch, capsys, case) -> None:
    """The fast ROS 1 TFMessage reader (the standard definition) names the cut and struct's own words."""
    data, reason = _cut_tf_cases()[case]
    text = _ros1_store().generate_msgdef("tf2_msgs/msg/TFMessage", ros_version=1)[0]
    path = _ros1_tf_log(tmp_path / "cut.mcap", text, data)
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    assert err == (f"error: {path}: topic /tf message 0 does not match schema {TF} "
                   f"(ROS 1 TFMessage runs past the end of the message ({reason}))\n")
