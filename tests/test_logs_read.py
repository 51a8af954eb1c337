"""read_session: round trips, what the formats allow from other writers, stream choice, recovery."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from retarget_cli.config import SessionDefaults, load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs import cdr, schemas
from retarget_cli.logs.reader import check_example_joints, read_log, read_session
from retarget_cli.logs.summary import frame_timing, summarize
from retarget_cli.logs.writer import write_session
from retarget_cli.skeleton import operator_skeleton
from retarget_cli.session import SKELETON_JOINTS, Examples, Session

ARM = tuple(f"/j{i}" for i in range(1, 8))
T0 = 5_000_000_000
PERIOD = 33_333_333


def make_session(frames: int = 150, seed: int = 0) -> Session:
    rng = np.random.default_rng(seed)
    times = T0 + np.arange(frames, dtype=np.int64) * PERIOD
    # A real operator pose (so the left/right check has a definite answer) plus tracker-like noise.
    angles = np.array([3.6, 0.9, 0.3, 1.2]) + 0.05 * np.sin(np.arange(frames) / 10.0)[:, None]
    herb = load_robot_config("herb")
    positions = operator_skeleton(angles, arm="right", base_rotation=herb.base_rotation)
    positions = positions + rng.normal(scale=0.005, size=positions.shape)
    positions[20:25, SKELETON_JOINTS.index("right_hand")] = np.nan  # a stretch of gaps
    targets = np.array([[0.1, np.nan, 0.5], [0.3, -0.4, np.nan], [np.nan, 0.2, 0.1]])
    examples = Examples(times[[10, 60, 61]], np.array([10, 60, 61]), ("/j1", "/j2", "/j4"), targets)
    return Session(
        source="synthetic", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
        examples=examples, intended=rng.normal(size=(frames, 7)), intended_joint_names=ARM, robot="herb",
    )


def config_with(**session_settings):
    config = load_robot_config("herb")
    return dataclasses.replace(config, session=dataclasses.replace(SessionDefaults(), **session_settings))


def write_json_log(path, channels, metadata=None):
    """channels: [(topic, schema name, [(log_time, dict payload), ...])] written as JSON."""
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        for topic, schema_name, messages in channels:
            schema = writer.register_schema(schema_name, "jsonschema", b"{}")
            channel = writer.register_channel(topic, "json", schema)
            for t, payload in messages:
                data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
                writer.add_message(channel, log_time=t, publish_time=t, data=data)
        if metadata:
            writer.add_metadata("retarget", metadata)
        writer.finish()


def tf(name, x, y, z, **extra):
    return {"parent_frame_id": "camera", "child_frame_id": name,
            "translation": {"x": x, "y": y, "z": z}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}, **extra}


# ----------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("encoding", ["json", "ros2"])
def test_round_trip_preserves_arrays_gaps_examples_and_intent(tmp_path, encoding):
    original = make_session()
    path = tmp_path / f"s_{encoding}.mcap"
    write_session(path, original, encoding)
    session = read_session(path)
    assert session.joint_names == SKELETON_JOINTS
    np.testing.assert_array_equal(session.times_ns, original.times_ns)
    np.testing.assert_array_equal(session.positions, original.positions)  # NaN gaps stay NaN
    assert np.isnan(session.joint("right_hand")[20:25]).all()
    # columns come in first-seen order (example 0 names /j1 and /j4), values match by name
    assert session.examples.joint_names == ("/j1", "/j4", "/j2")
    for k, name in enumerate(original.examples.joint_names):
        column = session.examples.joint_names.index(name)
        np.testing.assert_array_equal(session.examples.targets[:, column], original.examples.targets[:, k])
    np.testing.assert_array_equal(session.examples.times_ns, original.examples.times_ns)
    np.testing.assert_array_equal(session.examples.frame_index, [10, 60, 61])
    np.testing.assert_array_equal(session.intended, original.intended)
    assert session.intended_joint_names == ARM
    assert session.robot == "herb" and not session.truncated and session.warnings == ()
    expected = "json" if encoding == "json" else "ros2msg"
    assert session.skeleton_stream.encoding == session.example_stream.encoding == expected
    assert session.skeleton_stream.messages == 150 and session.example_stream.messages == 3


def test_hand_written_cdr_reader_agrees_with_mcap_ros2(tmp_path):
    path = tmp_path / "s.mcap"
    write_session(path, make_session(frames=80), "ros2")
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == "/skeleton":
                names, xyz = cdr.read_tf_message(message.data)
                assert names == [t.child_frame_id for t in decoded.transforms]
                assert xyz == [v for t in decoded.transforms for v in (
                    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z)]
            else:
                names, positions = cdr.read_joint_state(message.data)
                assert (names, list(positions)) == (decoded.name, decoded.position)


def test_standard_layout_check_ignores_comments_and_spelling_but_not_fields():
    text = "# tf\n" + schemas.TF_MESSAGE_MSGDEF.replace("geometry_msgs/TransformStamped[]", "geometry_msgs/msg/TransformStamped[]")
    assert cdr.standard_layout(schemas.TF_MESSAGE, text)
    assert not cdr.standard_layout(schemas.TF_MESSAGE, text.replace("float64 x\nfloat64 y", "float32 x\nfloat64 y"))


# ----------------------------------------------------------------------------- other writers


def test_reads_frame_transforms_as_other_tools_write_them(tmp_path):
    """Extra fields, {sec, nanosec} stamps, any joint order, openni names, old nesting, confidences."""
    frames = []
    for k in range(4):
        t = T0 + k * PERIOD
        stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
        transforms = [
            tf("torso_1", 0.0, 0.0, float(k), timestamp=stamp, extra="ignored"),
            tf("right_elbow_1", 1.0, 2.0, 3.0, timestamp=stamp, confidence=0.9 if k != 2 else 0.1),
            {"parent_frame_id": "camera", "child_frame_id": "neck_1", "timestamp": stamp,
             "transform": {"translation": {"x": 5.0, "y": 6.0, "z": 7.0}}},  # pre-2022 nesting
            {**tf("head_1", 0, 0, 0), "translation": {"x": 0.5, "y": 0.5}},  # z omitted
        ]
        frames.append((t, {"transforms": transforms[::-1] if k % 2 else transforms, "source": "kinect"}))
    path = tmp_path / "other.mcap"
    write_json_log(path, [("/body", "foxglove.FrameTransforms", frames)])
    session = read_session(path)
    assert session.frame_count == 4
    np.testing.assert_array_equal(session.joint("torso")[:, 2], [0, 1, 2, 3])
    np.testing.assert_array_equal(session.joint("neck")[1], [5, 6, 7])
    np.testing.assert_array_equal(session.joint("head")[0], [0.5, 0.5, 0.0])  # missing axis = 0
    assert np.isnan(session.joint("right_elbow")[2]).all()  # confidence 0.1 < 0.5: a gap
    np.testing.assert_array_equal(session.joint("right_elbow")[3], [1, 2, 3])
    assert np.isnan(session.joint("left_hand")).all()


def test_aliases_from_azure_kinect_and_mediapipe_styles(tmp_path):
    transforms = [tf("SHOULDER_RIGHT", 1, 0, 0), tf("body/WRIST_LEFT", 2, 0, 0), tf("SPINE_NAVEL", 3, 0, 0),
                  tf("right_ankle", 4, 0, 0), tf("LeftElbow", 5, 0, 0), tf("camera_link", 9, 9, 9)]
    path = tmp_path / "alias.mcap"
    write_json_log(path, [("/skeleton", "foxglove.FrameTransforms", [(T0, {"transforms": transforms})])])
    session = read_session(path)
    found = {n: session.joint(n)[0, 0] for n in ("right_shoulder", "left_hand", "torso", "right_foot", "left_elbow")}
    assert found == {"right_shoulder": 1, "left_hand": 2, "torso": 3, "right_foot": 4, "left_elbow": 5}
    assert any("camera_link" in w for w in session.warnings)


def test_ros2_joint_states_with_headers_empty_positions_and_extra_joints(tmp_path):
    path = tmp_path / "ros.mcap"
    with open(path, "wb") as handle:
        writer = Ros2Writer(handle)
        tf_schema = writer.register_msgdef(schemas.TF_MESSAGE, schemas.TF_MESSAGE_MSGDEF)
        js_schema = writer.register_msgdef(schemas.JOINT_STATE, schemas.JOINT_STATE_MSGDEF)
        for k in range(5):
            t = T0 + k * PERIOD
            header = {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "openni_depth_frame"}
            transforms = [{"header": header, "child_frame_id": f"{n}_1",
                           "transform": {"translation": {"x": float(k), "y": 0.0, "z": 1.0}, "rotation": {"w": 1.0}}}
                          for n in ("torso", "neck", "right_hand")]
            writer.write_message("/tf", tf_schema, {"transforms": transforms}, log_time=t)
            writer.write_message("/joint_states", js_schema, {"header": header, "name": ["/j1"], "position": [0.0]}, log_time=t)
        ex = {"header": {"stamp": {"sec": 5, "nanosec": 0}, "frame_id": "base"},
              "name": ["/j1", "/j2", "gripper"], "position": [0.1, 0.2, 0.03], "velocity": [], "effort": []}
        writer.write_message("/retarget/examples", js_schema, ex, log_time=T0 + PERIOD)
        writer.write_message("/retarget/examples", js_schema, {"header": ex["header"], "name": ["/j3"]}, log_time=T0 + 2 * PERIOD)
        writer.finish()
    session = read_session(path)
    assert session.skeleton_stream.topic == "/tf" and session.frame_count == 5
    np.testing.assert_array_equal(session.joint("right_hand")[:, 0], np.arange(5.0))
    assert session.examples.joint_names == ("/j1", "/j2", "gripper", "/j3")  # kept as written
    np.testing.assert_array_equal(session.examples.targets[0, :3], [0.1, 0.2, 0.03])
    assert np.isnan(session.examples.targets[1]).all()  # empty position array: constrains nothing
    np.testing.assert_array_equal(session.examples.frame_index, [1, 2])
    assert any("/joint_states" in w for w in session.warnings)  # not mistaken for examples
    with pytest.raises(RetargetError, match=r"example 0 names joint 'gripper'; valid: /j1, /j2"):
        check_example_joints(session.examples, ARM)


def test_tf_split_into_one_message_per_joint_merges_by_log_time(tmp_path):
    messages = [(T0 + k * PERIOD, {"transforms": [tf(f"{n}_1", float(k), 0, 0)]})
                for k in range(3) for n in ("torso", "neck", "left_shoulder")]
    path = tmp_path / "split.mcap"
    write_json_log(path, [("/tf", "foxglove.FrameTransforms", messages)])
    session = read_session(path)
    assert session.frame_count == 3
    assert np.isfinite(session.joint("left_shoulder")).all()


def test_several_people_choose_the_stream_and_user_with_most_frames(tmp_path):
    two = [(T0 + k * PERIOD, {"transforms": [tf("torso", 2.0, 0, 0)]}) for k in range(3)]
    one = [(T0 + k * PERIOD, {"transforms": [tf("torso", 1.0, 0, 0)]}) for k in range(6)]
    path = tmp_path / "people.mcap"
    write_json_log(path, [("/skeleton/2", "foxglove.FrameTransforms", two), ("/skeleton/1", "foxglove.FrameTransforms", one)])
    session = read_session(path)
    assert session.skeleton_stream.topic == "/skeleton/1" and session.frame_count == 6
    assert any("several skeleton topics" in w for w in session.warnings)

    users = [(T0 + k * PERIOD, {"transforms": [tf("torso_1", 1.0, 0, 0)] * (k < 2) + [tf("torso_2", 2.0, 0, 0)]})
             for k in range(5)]
    path = tmp_path / "users.mcap"
    write_json_log(path, [("/skeleton", "foxglove.FrameTransforms", users)])
    session = read_session(path)
    assert session.frame_count == 5 and (session.joint("torso")[:, 0] == 2.0).all()
    assert any("using user 2" in w for w in session.warnings)


def test_examples_snap_to_nearest_frame_within_tolerance(tmp_path):
    skeleton = [(T0 + k * PERIOD, {"transforms": [tf("torso", 0, 0, 0)]}) for k in range(10)]
    near = [(T0 + 3 * PERIOD + 5_000_000, {"timestamp": {"sec": 0, "nsec": 0}, "joints": [{"name": "/j1", "position": 1.0}]})]
    path = tmp_path / "near.mcap"
    write_json_log(path, [("/skeleton", "foxglove.FrameTransforms", skeleton), ("/retarget/examples", "foxglove.JointStates", near)])
    assert read_session(path).examples.frame_index.tolist() == [3]
    strict = read_session(path, config_with(example_tolerance_ms=2.0))  # 5 ms away: skipped, with a warning
    assert len(strict.examples) == 0 and len(strict.examples.skipped) == 1
    assert "example 0 at 0.105 s skipped: no skeleton frame within 2 ms (nearest 5.0 ms away" in strict.examples.skipped[0]
    assert strict.examples.skipped[0] in strict.warnings


def test_topics_from_config_override_discovery(tmp_path):
    skeleton = [(T0 + k * PERIOD, {"transforms": [tf("torso", float(k), 0, 0)]}) for k in range(4)]
    other = [(T0 + k * PERIOD, {"transforms": [tf("torso", 9.0, 0, 0)]}) for k in range(8)]
    labels = [(T0 + PERIOD, {"joints": [{"name": "/j2", "position": 0.5}]})]
    path = tmp_path / "cfg.mcap"
    write_json_log(path, [("/people/a", "foxglove.FrameTransforms", skeleton), ("/people/b", "foxglove.FrameTransforms", other),
                          ("/teach", "foxglove.JointStates", labels)])
    session = read_session(path, config_with(skeleton_topic="/people/a", example_topic="/teach"))
    assert session.skeleton_stream.topic == "/people/a" and session.frame_count == 4
    assert session.examples.joint_names == ("/j2",)
    with pytest.raises(RetargetError, match=r"example topic '/nope' not found; topics present: /people/a"):
        read_session(path, config_with(example_topic="/nope"))


# ----------------------------------------------------------------------------- recovery and summary


def test_truncated_file_recovers_every_complete_chunk(tmp_path):
    original = make_session(frames=3000)
    path = tmp_path / "full.mcap"
    write_session(path, original)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: int(path.stat().st_size * 0.6)])
    session = read_session(cut)
    assert session.truncated and any("truncated" in w for w in session.warnings)
    assert session.robot == "herb"  # the metadata record comes first
    recovered = session.frame_count
    assert 0.3 * 3000 < recovered < 3000
    np.testing.assert_array_equal(session.times_ns, original.times_ns[:recovered])
    np.testing.assert_array_equal(session.positions, original.positions[:recovered])


def test_summary_counts_dropped_and_incomplete_frames(tmp_path):
    original = make_session(frames=100)
    keep = np.setdiff1d(np.arange(100), [40, 41, 42, 70])  # 3 + 1 frames dropped, in 2 gaps
    session = dataclasses.replace(original, times_ns=original.times_ns[keep], positions=original.positions[keep],
                                  intended=None, intended_joint_names=(), examples=Examples.empty())
    path = tmp_path / "drops.mcap"
    write_session(path, session)
    config = load_robot_config("herb")
    report = summarize(read_log(path, config), config)
    assert (report["dropped_frames"], report["gaps"]) == (4, 2)
    assert report["incomplete_frames"] == 5  # right_hand missing in frames 20..24
    assert abs(report["rate_hz"] - 30.0) < 0.01
    assert report["streams"]["skeleton"]["format"] == "foxglove.FrameTransforms (JSON)"
    assert frame_timing(np.array([0, 10, 20, 45], dtype=np.int64))["dropped_frames"] == 2


def test_a_tracker_without_neck_and_torso_has_no_incomplete_frames_for_them(tmp_path):
    """MediaPipe-like skeletons lack neck and torso; the arm angles use the shoulders' and hips'
    midpoints instead, so inspect counts a frame incomplete only when those are missing too."""
    original = make_session(frames=100)
    positions = original.positions.copy()
    names = original.joint_names
    positions[:, [names.index("neck"), names.index("torso")]] = np.nan
    positions[60:63, names.index("left_hip")] = np.nan  # torso and its stand-in missing: incomplete
    session = dataclasses.replace(original, positions=positions, intended=None, intended_joint_names=(),
                                  examples=Examples.empty())
    path = tmp_path / "mediapipe_like.mcap"
    write_session(path, session)
    config = load_robot_config("herb")
    report = summarize(read_log(path, config), config)
    assert report["incomplete_frames"] == 5 + 3  # right_hand missing in frames 20..24, hips in 60..62
    assert report["arm_angles"]["valid_frames"] == 100 - 8


def test_single_frame_transform_messages_group_into_frames(tmp_path):
    messages = [(T0 + k * PERIOD, tf(name, float(k), 1.0, 2.0)) for k in range(3) for name in ("torso", "neck")]
    path = tmp_path / "single.mcap"
    write_json_log(path, [("/tf", "foxglove.FrameTransform", messages)])
    session = read_session(path)
    assert session.frame_count == 3
    np.testing.assert_array_equal(session.joint("neck")[:, 0], [0.0, 1.0, 2.0])


def test_nonstandard_ros2_schema_uses_the_generic_decoder(tmp_path):
    """A TFMessage schema with an extra field is decoded with the schema in the file, not the fast path."""
    text = schemas.TF_MESSAGE_MSGDEF.replace("string child_frame_id\n", "string child_frame_id\nuint8 quality\n")
    assert not cdr.standard_layout(schemas.TF_MESSAGE, text)
    path = tmp_path / "custom.mcap"
    with open(path, "wb") as handle:
        writer = Ros2Writer(handle)
        schema = writer.register_msgdef(schemas.TF_MESSAGE, text)
        for k in range(3):
            transform = {"child_frame_id": "left_hand_1", "quality": 7,
                         "transform": {"translation": {"x": float(k), "y": 2.0, "z": 3.0}, "rotation": {"w": 1.0}}}
            writer.write_message("/tf", schema, {"transforms": [transform]}, log_time=T0 + k * PERIOD)
        writer.finish()
    session = read_session(path)
    np.testing.assert_array_equal(session.joint("left_hand"), [[0, 2, 3], [1, 2, 3], [2, 2, 3]])


def test_big_endian_cdr_joint_state():
    import struct

    def pad(buffer: bytes, align: int) -> bytes:
        return buffer + bytes(-(len(buffer) - 4) % align)

    def string(buffer: bytes, text: str) -> bytes:
        raw = text.encode() + b"\x00"
        return pad(buffer, 4) + struct.pack(">I", len(raw)) + raw

    data = b"\x00\x00\x00\x00" + struct.pack(">iI", 1, 2)
    data = string(data, "base")
    data = pad(data, 4) + struct.pack(">I", 2)
    data = string(string(data, "/j1"), "/j22")
    data = pad(data, 4) + struct.pack(">I", 2)
    data = pad(data, 8) + struct.pack(">2d", 0.25, -1.5)
    data = pad(data, 4) + struct.pack(">II", 0, 0)
    assert cdr.read_joint_state(data) == (["/j1", "/j22"], (0.25, -1.5))


def test_inspect_json_reports_formats_examples_angles_and_provenance(tmp_path, monkeypatch, capsys):
    import sys

    from retarget_cli import cli

    path = tmp_path / "s.mcap"
    write_session(path, make_session(), "ros2")
    monkeypatch.setattr(sys, "argv", ["retarget", "inspect", str(path), "--json"])
    cli.main()
    report = json.loads(capsys.readouterr().out)
    assert report["streams"]["skeleton"]["format"] == "tf2_msgs/msg/TFMessage (ROS 2 CDR)"
    assert report["streams"]["examples"]["topic"] == "/retarget/examples"
    assert [e["frame"] for e in report["examples"]] == [10, 60, 61]
    assert report["examples"][0]["joints"] == ["/j1", "/j4"]
    assert report["frames"] == 150 and report["incomplete_frames"] == 5
    assert set(report["arm_angles"]["ranges"]) == {"shoulder_yaw", "shoulder_pitch", "upper_arm_twist", "elbow"}
    assert len(report["provenance"]["source_sha256"]) == 64 and report["provenance"]["config"] == "herb"


def test_incomplete_frames_follow_the_corrected_labels(tmp_path):
    """Swapped left/right labels do not change which frames count as incomplete."""
    frames = 60
    rng = np.random.default_rng(5)
    base = {  # sensor frame: x out of the sensor, y left, z up; operator facing it 2.2 m away
        "torso": (2.2, 0.0, 0.15), "neck": (2.2, 0.0, 0.6), "head": (2.2, 0.0, 0.8),
        "left_shoulder": (2.2, -0.2, 0.55), "right_shoulder": (2.2, 0.2, 0.55),
        "left_elbow": (2.2, -0.25, 0.25), "right_elbow": (2.1, 0.3, 0.3),
        "left_hand": (2.1, -0.25, 0.0), "right_hand": (1.9, 0.35, 0.35),
    }
    positions = np.full((frames, len(SKELETON_JOINTS), 3), np.nan)
    for name, xyz in base.items():
        positions[:, SKELETON_JOINTS.index(name)] = np.array(xyz) + rng.normal(scale=0.005, size=(frames, 3))
    positions[30:37, SKELETON_JOINTS.index("right_hand")] = np.nan  # the driving (right) hand lost
    swap = [SKELETON_JOINTS.index(n.replace("left_", "#").replace("right_", "left_").replace("#", "right_"))
            for n in SKELETON_JOINTS]
    config = load_robot_config("herb")
    counts = []
    for label, data in (("as_is", positions), ("swapped", positions[:, swap])):
        session = Session(source=label, times_ns=T0 + np.arange(frames, dtype=np.int64) * PERIOD,
                          joint_names=SKELETON_JOINTS, positions=data, examples=Examples.empty())
        path = tmp_path / f"{label}.mcap"
        write_session(path, session)
        report = summarize(read_log(path, config), config)
        counts.append((report["incomplete_frames"], report["arm_angles"]["labels_swapped"]))
    assert counts == [(7, False), (7, True)]


def test_more_messages_than_the_statistics_state_is_damage_like_fewer(tmp_path):
    """Counts disagreeing with the file's own Statistics are damage either way (as a bag's index and a
    rosbag2 folder's metadata.yaml): fewer is messages lost, more a disagreement; ``--strict`` refuses both."""
    import struct

    frames = [(T0 + k * PERIOD, {"transforms": [tf("torso", 0.0, 0.0, 2.0)]}) for k in range(6)]
    path = tmp_path / "stats.mcap"
    write_json_log(path, [("/skeleton", schemas.FRAME_TRANSFORMS, frames)])
    data = bytearray(path.read_bytes())
    with open(path, "rb") as handle:
        stats = make_reader(handle).get_summary().statistics
    assert stats.channel_message_counts == {1: 6}
    # the Statistics record: opcode 0x0b, its length, then message_count (6) ...; the per-channel map ends it
    at = next(i for i in range(len(data) - 17) if data[i] == 0x0B and struct.unpack_from("<Q", data, i + 9)[0] == 6
              and struct.unpack_from("<H", data, i + 17)[0] == 1)
    length = struct.unpack_from("<Q", data, at + 1)[0]
    count_at = at + 9 + length - 8  # the last pair's uint64 count
    assert struct.unpack_from("<Q", data, count_at)[0] == 6
    for stated, lost in ((4, 0), (9, 3)):
        struct.pack_into("<Q", data, count_at, stated)
        path.write_bytes(bytes(data))
        session = read_session(path)
        assert session.frame_count == 6 and session.damage is not None
        assert session.damage.messages_lost == lost
        if stated < 6:
            assert session.damage.details == ("2 more message(s) on channel 1 than the file's statistics state (4)",)
