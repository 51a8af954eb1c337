"""Skeletons and examples written by the Foxglove SDK itself (protobuf ``foxglove.FrameTransforms``,
``foxglove.FrameTransform``, ``foxglove.JointStates``) read into the same Session as the JSON path;
the wire-format reader for the SDK's layouts (``logs/protowire.py``) gives what protobuf's own parser
gives, bit for bit, for SDK messages and for damaged, extended and hand-encoded ones."""

from __future__ import annotations

import dataclasses
import struct

import foxglove
import numpy as np
import pytest
from foxglove.channels import FrameTransformChannel, FrameTransformsChannel, JointStatesChannel
from foxglove.messages import FrameTransform, FrameTransforms, JointState, JointStates, Quaternion, Timestamp, Vector3
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError as ProtobufDecodeError
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Schema
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs import protobuf, protowire
from retarget_cli.logs.decoders import DecodeError
from retarget_cli.logs.reader import read_log, read_session
from retarget_cli.logs.writer import write_session
from retarget_cli.robot import joint_limits
from retarget_cli.session import SKELETON_JOINTS, Examples, Session
from retarget_cli.skeleton import arm_angles, operator_skeleton

from cli_run import run_cli
from mcap_files import one_message_mcap

HERB = load_robot_config("herb")
T0 = 1_700_000_000_000_000_000
PERIOD = 33_333_333
J = len(SKELETON_JOINTS)


def truth(frames: int) -> np.ndarray:
    s = np.arange(frames) / 10.0
    return np.column_stack([3.5 + 0.3 * np.sin(s), 0.8 + 0.2 * np.cos(s), 0.2 + 0.2 * np.sin(0.7 * s), 1.1 + 0.3 * np.sin(1.3 * s)])


def skeleton_of(values: np.ndarray) -> np.ndarray:
    return operator_skeleton(values, arm=HERB.operator_arm, base_rotation=HERB.base_rotation, angle_offsets=HERB.angle_offsets)


def transform(name: str, xyz) -> FrameTransform:
    return FrameTransform(parent_frame_id="openni_depth_frame", child_frame_id=name,
                          translation=Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                          rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def write_sdk(path, positions, layout: str, examples=(), gaps=None) -> np.ndarray:
    """Write with the SDK: ``whole`` = one FrameTransforms per frame; ``per_joint`` = one FrameTransform
    per joint (openni_tracker's way), 20 us apart; ``examples``: ``[(frame, {joint: rad})]``. Returns
    the frames' first log times."""
    gaps = gaps or {}
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(path), context=context)
    if layout == "whole":
        skeleton = FrameTransformsChannel("/skeleton", context=context)
    else:
        skeleton = FrameTransformChannel("/tf", context=context)
    examples_channel = JointStatesChannel("/retarget/examples", context=context)
    labels = dict(examples)
    firsts = T0 + PERIOD * np.arange(positions.shape[0], dtype=np.int64)
    for k, t in enumerate(firsts.tolist()):
        names = [f"{SKELETON_JOINTS[j]}_1" for j in range(J) if j not in gaps.get(k, ())]
        xyz = [positions[k, j] for j in range(J) if j not in gaps.get(k, ())]
        if layout == "whole":
            skeleton.log(FrameTransforms(transforms=[transform(n, p) for n, p in zip(names, xyz)]), log_time=t)
        else:
            for i, (n, p) in enumerate(zip(names, xyz)):
                skeleton.log(transform(n, p), log_time=t + 20_000 * i)
        if k in labels:
            examples_channel.log(JointStates(joints=[JointState(name=n, position=v) for n, v in labels[k].items()]), log_time=t)
    writer.close()
    return firsts


def wrapped(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("layout", ["whole", "per_joint"])
def test_sdk_protobuf_skeleton_gives_exact_frames_and_true_arm_angles(tmp_path, layout):
    frames = 60
    values = truth(frames)
    gaps = {7: (0, 9, 10)}  # head and hips missing in one frame: absent from its message
    labels = [(12, {"/j1": 3.3, "/j2": 0.4}), (40, {"/j4": 1.5})]
    path = tmp_path / f"sdk_{layout}.mcap"
    firsts = write_sdk(path, skeleton_of(values), layout, labels, gaps)

    contents = read_log(path, HERB)
    session = contents.session
    assert session.frame_count == frames
    np.testing.assert_array_equal(session.times_ns, firsts)
    assert session.skeleton_stream.encoding == "protobuf"
    assert session.skeleton_stream.schema == ("foxglove.FrameTransforms" if layout == "whole" else "foxglove.FrameTransform")
    present = np.isfinite(session.positions).all(axis=2)
    assert not present[7, [0, 9, 10]].any() and present.sum() == frames * J - 3
    # examples: the frames they label, the joints they name, their values
    np.testing.assert_array_equal(session.examples.frame_index, [12, 40])
    assert session.examples.joint_names == ("/j1", "/j2", "/j4")
    np.testing.assert_array_equal(session.examples.targets, [[3.3, 0.4, np.nan], [np.nan, np.nan, 1.5]])

    result = arm_angles(session, HERB, joint_limits(HERB))
    assert result.valid.all()
    assert np.abs(wrapped(result.values - values)).max() < 1e-3


def test_sdk_protobuf_reads_the_same_session_as_the_json_log(tmp_path):
    frames = 40
    positions = skeleton_of(truth(frames))
    pb = tmp_path / "sdk.mcap"
    firsts = write_sdk(pb, positions, "whole", [(5, {"/j1": 3.0, "/j3": 0.25})])
    from_pb = read_session(pb, HERB)
    # the same skeleton and example as this project's JSON writer lays them out
    reference = Session(source="x", times_ns=firsts, joint_names=SKELETON_JOINTS, positions=positions,
                        examples=Examples(times_ns=firsts[[5]], frame_index=np.array([5]), joint_names=("/j1", "/j3"),
                                          targets=np.array([[3.0, 0.25]])))
    js = tmp_path / "project.mcap"
    write_session(js, reference, "json")
    from_json = read_session(js, HERB)
    np.testing.assert_array_equal(from_pb.times_ns, from_json.times_ns)
    np.testing.assert_array_equal(from_pb.positions, from_json.positions)
    np.testing.assert_array_equal(from_pb.examples.frame_index, from_json.examples.frame_index)
    np.testing.assert_array_equal(from_pb.examples.targets, from_json.examples.targets)
    assert from_pb.examples.joint_names == from_json.examples.joint_names
    a = arm_angles(from_pb, HERB, joint_limits(HERB)).values
    b = arm_angles(from_json, HERB, joint_limits(HERB)).values
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_a_damaged_protobuf_message_is_one_line_naming_topic_and_message(tmp_path):
    from mcap.writer import Writer
    from mcap.reader import make_reader

    good = tmp_path / "good.mcap"
    write_sdk(good, skeleton_of(truth(5)), "whole")
    with open(good, "rb") as handle:
        reader = make_reader(handle)
        items = list(reader.iter_messages())
        schema = items[0][0]
    bad = tmp_path / "bad.mcap"
    with open(bad, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        sid = writer.register_schema(schema.name, schema.encoding, schema.data)
        cid = writer.register_channel("/skeleton", "protobuf", sid)
        for k, (_, _, message) in enumerate(items):
            data = message.data if k != 3 else b"\xff\xff\xff"
            writer.add_message(cid, log_time=message.log_time, publish_time=message.log_time, data=data)
        writer.finish()
    with pytest.raises(RetargetError, match=r"topic /skeleton message 3 does not match schema foxglove.FrameTransforms"):
        read_session(bad, HERB)


def test_a_joint_given_without_position_constrains_nothing(tmp_path):
    # a second joint with no position (optional in the SDK's schema: absent, not 0.0)
    context = foxglove.Context()
    path2 = tmp_path / "sdk2.mcap"
    writer = foxglove.open_mcap(str(path2), context=context)
    skeleton = FrameTransformsChannel("/skeleton", context=context)
    examples = JointStatesChannel("/retarget/examples", context=context)
    positions = skeleton_of(truth(3))
    for k in range(3):
        t = T0 + k * PERIOD
        skeleton.log(FrameTransforms(transforms=[transform(f"{n}_1", positions[k, j]) for j, n in enumerate(SKELETON_JOINTS)]), log_time=t)
    examples.log(JointStates(joints=[JointState(name="/j1", position=3.1), JointState(name="/j2")]), log_time=T0 + PERIOD)
    writer.close()
    session = read_session(path2, HERB)
    assert session.examples.joint_names == ("/j1", "/j2")
    np.testing.assert_array_equal(session.examples.targets, [[3.1, np.nan]])


# ----------------------------------------------------------------------------- the wire-format reader
# protobuf.py reads the SDK's standard layouts with its own wire-format reader (logs/protowire.py).
# Expected values come from the SDK's inputs, from protobuf's own parser (mcap_protobuf's classes,
# read the way the old path read them) and from a tiny encoder written here; never from protowire.

SPECIAL = [np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, -1.7976931348623157e308, 1e-300]


def sdk_records(path, log) -> list:
    """``[(schema, message bytes)]`` of what ``log(context)`` writes with the SDK, in order."""
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(path), context=context)
    log(context)
    writer.close()
    with open(path, "rb") as handle:
        return [(schema, message.data) for schema, _, message in make_reader(handle).iter_messages()]


def bits(values) -> list[int]:
    return np.asarray(values, dtype=np.float64).view(np.uint64).tolist()


def upb_skeleton(schema):
    """protobuf's parse: (child ids, flat translations, parent ids), as the old path read them."""
    decode = DecoderFactory().decoder_for("protobuf", schema)

    def read(data):
        message = decode(data)
        transforms = [message] if schema.name == "foxglove.FrameTransform" else message.transforms
        xyz = [v for t in transforms for v in (t.translation.x, t.translation.y, t.translation.z)]
        return [t.child_frame_id for t in transforms], xyz, [t.parent_frame_id for t in transforms]

    return read


def upb_joints(schema):
    decode = DecoderFactory().decoder_for("protobuf", schema)

    def read(data):
        joints = decode(data).joints
        return [j.name for j in joints], [j.position if j.HasField("position") else np.nan for j in joints]

    return read


def sdk_skeleton_log(layout: str, frames: int = 90):
    """Skeleton messages as a tracker gives them: random rotations, timestamps from frame 50 on, a
    non-ASCII frame id, extreme and non-finite values, a transform without translation, an empty
    frame. Returns (log, expected [(names, xyz, parents)] from the inputs)."""
    rng = np.random.default_rng(7)
    expected = []

    def log(context):
        channel = FrameTransformsChannel("/skeleton", context=context) if layout == "whole" else FrameTransformChannel("/tf", context=context)
        for k in range(frames):
            names = [f"{n}_1" for n in SKELETON_JOINTS]
            if k % 10 == 3:
                names[0] = "tête_1"
            xyz = rng.normal(size=(J, 3))
            stamp = Timestamp(sec=1_700_000_000 + k, nsec=int(rng.integers(0, 10**9)))  # the frame's capture time
            if k in (20, 21):
                xyz.flat[k - 20 : k - 20 + len(SPECIAL)] = SPECIAL
            transforms = []
            for j, (name, p) in enumerate(zip(names, xyz)):
                fields = dict(parent_frame_id="openni_depth_frame" if j else "cámara", child_frame_id=name,
                              rotation=Quaternion(**dict(zip("xyzw", map(float, rng.normal(size=4))))))
                if k == 30 and j == 2:
                    p[:] = 0.0  # no translation at all: 0, 0, 0 as protobuf reads it
                else:
                    fields["translation"] = Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                if k >= 50:
                    fields["timestamp"] = stamp
                transforms.append((FrameTransform(**fields), name, p.tolist(), fields["parent_frame_id"]))
            if k == 40 and layout == "whole":
                transforms = []  # the tracker saw nobody
            if layout == "whole":
                channel.log(FrameTransforms(transforms=[t for t, _, _, _ in transforms]), log_time=T0 + k)
                expected.append(([n for _, n, _, _ in transforms], [v for _, _, p, _ in transforms for v in p],
                                 [q for _, _, _, q in transforms]))
            else:
                for t, n, p, q in transforms:
                    channel.log(t, log_time=T0 + k)
                    expected.append(([n], p, [q]))

    return log, expected


@pytest.mark.parametrize("layout", ["whole", "per_joint"])
def test_wire_reader_gives_protobufs_names_and_values_bit_for_bit_on_sdk_messages(tmp_path, layout):
    log, expected = sdk_skeleton_log(layout)
    records = sdk_records(tmp_path / "sdk.mcap", log)
    schema = records[0][0]
    decode, parents, reference = protobuf.skeleton(schema), protobuf.parents(schema), upb_skeleton(schema)
    assert decode.wire is not None  # the SDK's schema is the standard layout: the wire reader reads it
    assert len(records) == len(expected)
    for (_, data), (names, xyz, parent_ids) in zip(records, expected):
        got_names, got_xyz, confidence = decode(data)
        want_names, want_xyz, want_parents = reference(data)
        assert list(got_names) == want_names == names and confidence is None
        assert bits(got_xyz) == bits(want_xyz)
        np.testing.assert_array_equal(got_xyz, xyz)  # the inputs (the SDK writes -0.0 as 0.0: equal values)
        assert parents(data) == want_parents == parent_ids
    # most messages repeat an earlier one's layout (values, rotations and timestamps differ)
    assert decode.wire.hits > len(records) // 2


def test_wire_reader_keeps_negative_zero_and_nan_payloads_as_protobuf_writes_them(tmp_path):
    # The SDK drops -0.0 (proto3 default); protobuf's own serializer keeps it, and NaN payloads.
    schema = sdk_records(tmp_path / "sdk.mcap", lambda c: FrameTransformsChannel("/skeleton", context=c).log(
        FrameTransforms(transforms=[transform("a", (1.0, 2.0, 3.0))])))[0][0]
    message_class = type(DecoderFactory().decoder_for("protobuf", schema)(b""))
    payload_nan = struct.unpack("<d", struct.pack("<Q", 0x7FF0_0000_0000_0123))[0]
    values = [[-0.0, payload_nan, -np.nan], [np.inf, -0.0, 1.5], [-np.inf, 2.5, -0.0]]
    message = message_class()
    for n, v in enumerate(values):
        t = message.transforms.add(child_frame_id=f"j{n}", parent_frame_id="p")
        t.translation.x, t.translation.y, t.translation.z = v
    data = message.SerializeToString()
    decode = protobuf.skeleton(schema)
    for _ in range(2):  # the second time from the template of the first
        names, xyz, _ = decode(data)
        assert list(names) == ["j0", "j1", "j2"]
        assert bits(xyz) == bits(np.ravel(values)) == bits(upb_skeleton(schema)(data)[1])
    assert decode.wire.hits == 1


def test_wire_reader_gives_protobufs_joint_names_and_positions(tmp_path):
    rng = np.random.default_rng(3)
    expected = []

    def log(context):
        channel = JointStatesChannel("/joint_states", context=context)
        for k in range(40):
            joints, names, positions = [], [], []
            for j in range(7):
                name = "coude_é" if j == 3 else f"/wam/j{j}"
                fields = dict(name=name, velocity=float(rng.normal()), effort=float(rng.normal()))
                position = np.nan
                if not (k % 5 == 0 and j == 2):  # a joint given without a position: NaN
                    position = float(rng.normal()) if (k, j) != (7, 1) else -np.inf
                    fields["position"] = position
                joints.append(JointState(**fields))
                names.append(name)
                positions.append(position)
            stamp = {"timestamp": Timestamp(sec=1_700_000_000, nsec=k * 33_000_000)} if k % 2 else {}
            channel.log(JointStates(joints=joints, **stamp), log_time=T0 + k)
            expected.append((names, positions))

    records = sdk_records(tmp_path / "joints.mcap", log)
    schema = records[0][0]
    decode, reference = protobuf.joints(schema), upb_joints(schema)
    assert decode.wire is not None
    for (_, data), (names, positions) in zip(records, expected):
        got_names, got_positions = decode(data)
        want_names, want_positions = reference(data)
        assert list(got_names) == want_names == names
        assert bits(got_positions) == bits(want_positions)
        np.testing.assert_array_equal(got_positions, positions)
    assert decode.wire.hits > len(records) // 2


def other_layout(schema, change) -> bytes:
    """The SDK's FileDescriptorSet with ``change(FileDescriptorSet)`` applied (protobuf's descriptor_pb2)."""
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    change(files)
    return files.SerializeToString()


def _field(files, message, name):
    for file in files.file:
        for m in file.message_type:
            if m.name == message:
                return next(f for f in m.field if f.name == name)
    raise AssertionError(message)


def _child_is_7(files):
    _field(files, "FrameTransform", "child_frame_id").number = 7


def _x_is_float(files):
    _field(files, "Vector3", "x").type = descriptor_pb2.FieldDescriptorProto.TYPE_FLOAT


def _position_not_optional(files):
    field = _field(files, "JointState", "position")
    field.ClearField("proto3_optional")
    field.ClearField("oneof_index")
    for file in files.file:
        for m in file.message_type:
            if m.name == "JointState":
                del m.oneof_decl[0]
                for f in m.field:
                    if f.HasField("oneof_index"):
                        f.oneof_index -= 1


def classes_of(data: bytes, name: str):
    pool = descriptor_pool.DescriptorPool()
    files = {f.name: f for f in descriptor_pb2.FileDescriptorSet.FromString(data).file}
    added: set[str] = set()

    def add(file):
        for dependency in file.dependency:
            if dependency not in added:
                add(files[dependency])
        if file.name not in added:
            pool.Add(file)
            added.add(file.name)

    for file in files.values():
        add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


@pytest.mark.parametrize("change", [_child_is_7, _x_is_float])
def test_a_skeleton_schema_of_another_layout_goes_to_protobuf_and_reads_right(tmp_path, change):
    schema = sdk_records(tmp_path / "sdk.mcap", lambda c: FrameTransformsChannel("/skeleton", context=c).log(
        FrameTransforms(transforms=[transform("a", (1.0, 2.0, 3.0))])))[0][0]
    data = other_layout(schema, change)
    message_class = classes_of(data, "foxglove.FrameTransforms")
    frames = 6
    positions = skeleton_of(truth(frames))
    path = tmp_path / "other.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        channel = writer.register_channel("/skeleton", "protobuf", writer.register_schema(schema.name, "protobuf", data))
        for k in range(frames):
            message = message_class()
            for j, name in enumerate(SKELETON_JOINTS):
                t = message.transforms.add(parent_frame_id="openni_depth_frame", child_frame_id=f"{name}_1")
                t.translation.x, t.translation.y, t.translation.z = positions[k, j]
            writer.add_message(channel, log_time=T0 + k * PERIOD, publish_time=T0 + k * PERIOD, data=message.SerializeToString())
        writer.finish()
    with open(path, "rb") as handle:
        stored = next(iter(make_reader(handle).iter_messages()))[0]
    assert protobuf.skeleton(stored).wire is None
    session = read_session(path, HERB)
    expected = positions.copy()
    if change is _x_is_float:
        expected[..., 0] = expected[..., 0].astype(np.float32)  # a float field holds the nearest float32
    np.testing.assert_array_equal(session.positions, expected)


def test_a_joint_states_schema_without_position_presence_goes_to_protobuf(tmp_path):
    schema = sdk_records(tmp_path / "sdk.mcap", lambda c: JointStatesChannel("/x", context=c).log(
        JointStates(joints=[JointState(name="a", position=1.0)])))[0][0]
    message_class = classes_of(other_layout(schema, _position_not_optional), "foxglove.JointStates")
    stored = Schema(id=1, name=schema.name, encoding="protobuf", data=other_layout(schema, _position_not_optional))
    message = message_class()
    message.joints.add(name="/j1", position=0.5)
    message.joints.add(name="/j2")  # no presence: protobuf reads 0.0, not "not given"
    decode = protobuf.joints(stored)
    assert decode.wire is None
    names, positions = decode(message.SerializeToString())
    assert list(names) == ["/j1", "/j2"] and list(positions) == [0.5, 0.0]


def _name_is_7(files):
    _field(files, "JointState", "name").number = 7


def test_a_first_joint_states_message_without_joints_does_not_hide_position_presence(tmp_path):
    """Presence of the optional position is learnt from the first message with joints: a joint given
    without a position then reads NaN (not given), not protobuf's default 0.0, on the generic path."""
    schema = sdk_records(tmp_path / "sdk.mcap", lambda c: JointStatesChannel("/x", context=c).log(
        JointStates(joints=[JointState(name="a", position=1.0)])))[0][0]
    data = other_layout(schema, _name_is_7)  # another layout, position still optional
    message_class = classes_of(data, "foxglove.JointStates")
    decode = protobuf.joints(Schema(id=1, name=schema.name, encoding="protobuf", data=data))
    assert decode.wire is None
    assert [list(part) for part in decode(message_class().SerializeToString())] == [[], []]
    message = message_class()
    message.joints.add(name="/j1", position=0.5)
    message.joints.add(name="/j2")
    names, positions = decode(message.SerializeToString())
    assert list(names) == ["/j1", "/j2"] and positions[0] == 0.5 and np.isnan(positions[1])


def library_error(call, types) -> str:
    """``<type>: <message>`` of what ``call()`` raises, one of ``types`` (the library's own words)."""
    with pytest.raises(types) as info:
        call()
    return f"{type(info.value).__name__}: {info.value}"


def _missing_dependency() -> bytes:
    file = descriptor_pb2.FileDescriptorProto(name="a.proto", package="foxglove", dependency=["missing.proto"])
    return descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()


@pytest.mark.parametrize("case", ["corrupt", "type missing", "dependency missing"])
def test_a_protobuf_schema_that_cannot_be_built_is_one_line_naming_topic_and_library_error(tmp_path, monkeypatch, capsys, case):
    data = {"corrupt": b"\x00", "type missing": b"", "dependency missing": _missing_dependency()}[case]
    schema = Schema(id=1, name="foxglove.FrameTransforms", encoding="protobuf", data=data)
    reason = library_error(lambda: DecoderFactory().decoder_for("protobuf", schema), (ProtobufDecodeError, McapError, TypeError))
    path = tmp_path / "schema.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        channel = writer.register_channel("/skeleton", "protobuf", writer.register_schema(schema.name, "protobuf", data))
        writer.add_message(channel, log_time=T0, publish_time=T0, data=b"\x0a\x00")
        writer.finish()
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    assert err == f"error: {path}: topic /skeleton: cannot build protobuf schema 'foxglove.FrameTransforms' ({reason})\n"


def tracker_records(tmp_path) -> dict:
    """One message of each kind as a tracker writes them with the SDK (timestamps, rotations)."""
    stamp = Timestamp(sec=1_700_000_123, nsec=456_789_012)

    def one(name):
        return FrameTransform(timestamp=stamp, parent_frame_id="openni_depth_frame", child_frame_id=name,
                              translation=Vector3(x=0.25, y=-1.5, z=3.0), rotation=Quaternion(x=0.1, y=0.2, z=0.3, w=0.9))

    def log(context):
        FrameTransformsChannel("/skeleton", context=context).log(FrameTransforms(transforms=[one(f"{n}_1") for n in SKELETON_JOINTS[:4]]))
        FrameTransformChannel("/tf", context=context).log(one("héad_1"))
        JointStatesChannel("/joints", context=context).log(JointStates(timestamp=stamp, joints=[
            JointState(name="/j1", position=0.5, velocity=1.0), JointState(name="/j2", position=-0.25, effort=2.0)]))

    return {schema.name: (schema, data) for schema, data in sdk_records(tmp_path / "tracker.mcap", log)}


def _readers(schema, decoder=None):
    """(our decoder, protobuf's, the generic loop alone) for a schema, (names, values) as lists;
    ``decoder``: our decoder as protobuf.py gives it, if given."""
    if schema.name == "foxglove.JointStates":
        ours = decoder or protobuf.joints(schema)
        return (lambda d: tuple(map(list, ours(d)))), upb_joints(schema), protowire.parse_joint_states
    ours = decoder or protobuf.skeleton(schema)
    single = schema.name == "foxglove.FrameTransform"
    reference = upb_skeleton(schema)
    return (lambda d: tuple(map(list, ours(d)[:2]))), (lambda d: reference(d)[:2]), (lambda d: protowire.parse_transforms(d, single))


def same_or_both_refuse(data, ours, reference, loop) -> bool:
    """Our decoder gives protobuf's names and values bit for bit, or DecodeError where protobuf
    refuses the bytes; the generic loop alone never accepts what protobuf refuses. True: accepted."""
    try:
        want = reference(data)
    except Exception:
        with pytest.raises(DecodeError):
            ours(data)
        with pytest.raises(protowire.WireError):
            loop(data)
        return False
    names, values = ours(data)
    assert names == want[0] and bits(values) == bits(want[1])
    try:
        names, values = loop(data)
    except protowire.WireError:
        return True  # left to protobuf (groups, odd tags)
    assert list(names) == want[0] and bits(values) == bits(want[1])
    return True


@pytest.mark.parametrize("kind", ["foxglove.FrameTransforms", "foxglove.FrameTransform", "foxglove.JointStates"])
def test_a_message_cut_at_any_byte_is_a_decode_error_or_what_protobuf_reads(tmp_path, kind):
    schema, data = tracker_records(tmp_path)[kind]
    ours, reference, loop = _readers(schema)
    assert same_or_both_refuse(data, ours, reference, loop)  # and a template of the whole message
    accepted = [cut for cut in range(len(data)) if same_or_both_refuse(data[:cut], ours, reference, loop)]
    # only cuts between whole fields of the top-level message are messages
    assert 0 in accepted and len(accepted) < len(data) // 8


@pytest.mark.parametrize("kind", ["foxglove.FrameTransforms", "foxglove.FrameTransform", "foxglove.JointStates"])
def test_any_byte_one_up_or_down_reads_as_protobuf_reads_it_or_is_a_decode_error(tmp_path, kind):
    # every length, tag and value byte in turn: a length one short or long, a tag of a neighbour field
    schema, data = tracker_records(tmp_path)[kind]
    ours, reference, loop = _readers(schema)
    assert same_or_both_refuse(data, ours, reference, loop)
    outcomes = [same_or_both_refuse(data[:at] + bytes([(data[at] + step) % 256]) + data[at + 1 :], ours, reference, loop)
                for at in range(len(data)) for step in (1, -1)]
    assert 0 < sum(outcomes) < len(outcomes)


@pytest.mark.parametrize("layout", ["standard", "other"])
def test_a_truncated_protobuf_message_is_one_line_through_the_cli(tmp_path, monkeypatch, capsys, layout):
    """The whole line: file, topic, message index, schema and protobuf's own error (type: message),
    for the SDK's layout (wire reader, then protobuf) and another one (protobuf only)."""
    good = tmp_path / "good.mcap"
    write_sdk(good, skeleton_of(truth(6)), "whole")
    with open(good, "rb") as handle:
        items = list(make_reader(handle).iter_messages())
    schema_data = items[0][0].data if layout == "standard" else other_layout(items[0][0], _child_is_7)
    message_class = classes_of(schema_data, "foxglove.FrameTransforms")
    messages = [message_class.FromString(m.data) for _, _, m in items] if layout == "other" else None
    bad = tmp_path / "bad.mcap"
    with open(bad, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        channel = writer.register_channel("/skeleton", "protobuf", writer.register_schema(items[0][0].name, "protobuf", schema_data))
        for k, (_, _, message) in enumerate(items):
            data = message.data if messages is None else messages[k].SerializeToString()
            if k == 4:
                data = cut = data[: len(data) // 2 + 3]
            writer.add_message(channel, log_time=message.log_time, publish_time=message.log_time, data=data)
        writer.finish()
    reason = library_error(lambda: message_class.FromString(cut), ProtobufDecodeError)
    code, out, err = run_cli(monkeypatch, capsys, "inspect", bad, "--config", "herb")
    assert (code, out) == (2, "")
    assert err == (f"error: {bad}: topic /skeleton message 4 does not match schema foxglove.FrameTransforms "
                   f"(protobuf decoding failed ({reason}))\n")


# A tiny protobuf encoder (the wire format's own rules), for messages with fields the SDK never writes.


def varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def key(number: int, wire_type: int) -> bytes:
    return varint(number << 3 | wire_type)


def ld(number: int, payload: bytes) -> bytes:
    return key(number, 2) + varint(len(payload)) + payload


def f64(number: int, value: float) -> bytes:
    return key(number, 1) + struct.pack("<d", value)


#: One field the schema does not have, of each wire type (numbers 15 and 2047: one- and two-byte tags).
UNKNOWN = {
    "varint": key(15, 0) + varint(2**64 - 1),
    "64-bit": key(2047, 1) + b"\xff" * 8,
    "length-delimited": ld(15, b"\x0a\xff not a message"),
    "32-bit": key(15, 5) + b"\x01\x02\x03\x04",
    "group": key(2047, 3) + key(1, 0) + varint(7) + ld(2, b"x") + key(2047, 4),
}
#: Per message: a field of its own number with another wire type (protobuf: an unknown field).
OTHER_WIRE_TYPE = {
    "FrameTransforms": key(1, 0) + varint(3),  # transforms as a varint
    "FrameTransform": key(3, 5) + b"abcd",  # child_frame_id as 32-bit
    "translation": key(1, 0) + varint(9),  # x as a varint
    "rotation": key(4, 2) + varint(1) + b"q",
    "timestamp": key(1, 1) + b"\x00" * 8,
    "JointStates": key(2, 1) + b"\x00" * 8,  # joints as 64-bit
    "JointState": key(2, 0) + varint(5),  # position as a varint: not a position
}


def encoded_transforms(items, extras: dict) -> bytes:
    """FrameTransforms of ``(parent, child, xyz)`` with ``extras[level]`` at the start of each level's fields."""
    def one(parent, child, xyz):
        stamp = ld(1, extras.get("timestamp", b"") + key(1, 0) + varint(1_700_000_000) + key(2, 0) + varint(5))
        vector = ld(4, extras.get("translation", b"") + b"".join(f64(n, v) for n, v in enumerate(xyz, 1)))
        rotation = ld(5, extras.get("rotation", b"") + f64(4, 1.0))
        return ld(1, extras.get("FrameTransform", b"") + stamp + ld(2, parent.encode()) + ld(3, child.encode()) + vector + rotation)

    top = extras.get("FrameTransforms", b"")
    return top + b"".join(one(*item) for item in items) + top


def encoded_joints(items, extras: dict) -> bytes:
    body = b"".join(ld(2, extras.get("JointState", b"") + ld(1, name.encode()) + (f64(2, p) if p is not None else b""))
                    for name, p in items)
    stamp = ld(1, extras.get("timestamp", b"") + key(2, 0) + varint(7))
    return extras.get("JointStates", b"") + stamp + body


@pytest.mark.parametrize("wire_type", [*UNKNOWN, "own number, other wire type"])
def test_fields_the_reader_does_not_know_are_skipped_at_every_level(tmp_path, wire_type):
    records = tracker_records(tmp_path)
    transforms = [("openni_depth_frame", "head_1", (0.5, -1.25, 2.0)), ("cámara", "neck_1", (1e-300, np.inf, -3.0))]
    joints = [("/j1", 0.5), ("/j2", None), ("/j3", -2.0)]
    skeleton_schema, joint_schema = records["foxglove.FrameTransforms"][0], records["foxglove.JointStates"][0]
    levels = [("skeleton", level) for level in ("FrameTransforms", "FrameTransform", "translation", "rotation", "timestamp")]
    for kind, level in levels + [("joints", "JointStates"), ("joints", "JointState"), ("joints", "timestamp")]:
        extra = UNKNOWN.get(wire_type, OTHER_WIRE_TYPE[level])
        if kind == "joints":
            schema, expected = joint_schema, ([n for n, _ in joints], [np.nan if p is None else p for _, p in joints])
            data, plain = encoded_joints(joints, {level: extra}), encoded_joints(joints, {})
        else:
            schema, expected = skeleton_schema, ([c for _, c, _ in transforms], [v for _, _, p in transforms for v in p])
            data, plain = encoded_transforms(transforms, {level: extra}), encoded_transforms(transforms, {})
        ours, reference, loop = _readers(schema)
        assert data != plain
        for message in (plain, data, data):  # the last one from the template of the one before
            assert reference(message)[0] == expected[0] and bits(reference(message)[1]) == bits(expected[1])
            names, values = ours(message)
            assert names == expected[0] and bits(values) == bits(expected[1]), level
        if wire_type == "group":  # protobuf skips unknown groups; the loop leaves them to it
            with pytest.raises(protowire.WireError):
                loop(data)
        else:
            names, values = loop(data)
            assert list(names) == expected[0] and bits(values) == bits(expected[1]), level


def mutants(data: bytes, rng, count: int):
    """Seeded damage: bytes set or bit-flipped in place (same length: the templates' case), bytes
    inserted or deleted, a slice repeated, a field appended."""
    for _ in range(count):
        out = bytearray(data)
        for _ in range(int(rng.integers(1, 3))):
            op, at = int(rng.integers(0, 6)), int(rng.integers(0, len(out) + 1))
            if op == 0 and at < len(out):
                out[at] = int(rng.integers(0, 256))
            elif op == 1 and at < len(out):
                out[at] ^= 1 << int(rng.integers(0, 8))
            elif op == 2:
                out[at:at] = bytes(rng.integers(0, 256, size=int(rng.integers(1, 4))).tolist())
            elif op == 3:
                del out[at : at + int(rng.integers(1, 4))]
            elif op == 4:
                out[at:at] = out[int(rng.integers(0, len(out))) :][: int(rng.integers(1, 12))]
            else:
                out += UNKNOWN[list(UNKNOWN)[int(rng.integers(0, len(UNKNOWN)))]]
        yield bytes(out)


@pytest.mark.parametrize("kind", ["foxglove.FrameTransforms", "foxglove.FrameTransform", "foxglove.JointStates"])
def test_damaged_messages_read_as_protobuf_reads_them_or_are_decode_errors(tmp_path, kind):
    schema, data = tracker_records(tmp_path)[kind]
    decoder = protobuf.joints(schema) if kind == "foxglove.JointStates" else protobuf.skeleton(schema)
    ours, reference, loop = _readers(schema, decoder)
    rng = np.random.default_rng(11)
    outcomes = [same_or_both_refuse(data, ours, reference, loop)]
    outcomes += [same_or_both_refuse(m, ours, reference, loop) for m in mutants(data, rng, 400)]
    # both outcomes occur often, and templates served some of the damaged messages
    assert 40 < sum(outcomes) < 360 and decoder.wire.hits > 10


def test_a_template_serves_only_messages_whose_other_bytes_are_its_own(tmp_path):
    stamps = [Timestamp(sec=1_700_000_000, nsec=300_000_000), Timestamp(sec=1_700_000_001, nsec=400_000_000)]
    frames = [  # (names, translations, rotation, stamp): B differs from A in values only, C in one name
        (["head_1", "neck_1", "torso_1"], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]], (0.1, 0.2, 0.3, 0.9), stamps[0]),
        (["head_1", "neck_1", "torso_1"], [[1.1, -1.2, 1.3], [np.nan, 1.5, -np.inf], [1.7, 1.8, 1e300]], (0.5, 0.5, 0.5, 0.5), stamps[1]),
        (["head_1", "neck_2", "torso_1"], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]], (0.1, 0.2, 0.3, 0.9), stamps[0]),
    ]

    def log(context):
        channel = FrameTransformsChannel("/skeleton", context=context)
        for names, xyz, rotation, stamp in frames:
            channel.log(FrameTransforms(transforms=[FrameTransform(
                timestamp=stamp, parent_frame_id="openni_depth_frame", child_frame_id=n,
                translation=Vector3(x=p[0], y=p[1], z=p[2]), rotation=Quaternion(**dict(zip("xyzw", rotation))))
                for n, p in zip(names, xyz)]))
        # a translation axis of exactly 0.0 is omitted: never a template; more of them than the loop's budget
        for k in range(protowire._MAX_TEMPLATES + 6):
            channel.log(FrameTransforms(transforms=[transform("head_1", (0.0, k + 1.0, 1.0))]))

    records = sdk_records(tmp_path / "t.mcap", log)
    assert len({len(data) for _, data in records[:3]}) == 1
    decode = protobuf.skeleton(records[0][0])
    for (_, data), (names, xyz, _, _) in zip(records, frames):
        got_names, got_xyz, _ = decode(data)
        assert list(got_names) == names
        assert bits(got_xyz) == bits(np.ravel(xyz))
    assert decode.wire.hits == 1  # B (C's bytes differ outside the values)
    # A with the last byte of its first nanos varint continued: the timestamp runs past its end
    a = records[0][1]
    last = a.index(b"\x10" + varint(300_000_000)) + len(varint(300_000_000))
    broken = a[:last] + bytes([a[last] | 0x80]) + a[last + 1 :]
    with pytest.raises(Exception):
        upb_skeleton(records[0][0])(broken)
    with pytest.raises(DecodeError):
        decode(broken)
    for k, (_, data) in enumerate(records[3:]):
        names, xyz, _ = decode(data)
        assert list(names) == ["head_1"] and bits(xyz) == bits([0.0, k + 1.0, 1.0])
    assert decode.wire.hits == 1


def test_fields_given_twice_or_oddly_tagged_read_as_protobuf_reads_them(tmp_path):
    # Protobuf's rules: a singular field's last value wins, a submessage given twice merges, a tag
    # may be written in more bytes than it needs (read by its value).
    records = tracker_records(tmp_path)
    skeleton_schema, joint_schema = records["foxglove.FrameTransforms"][0], records["foxglove.JointStates"][0]
    overlong_child = b"\x9a\x80\x00"  # key(3, 2) in three bytes
    transform_body = (ld(3, b"first") + ld(4, f64(1, 1.0) + f64(3, 9.0)) + ld(2, b"p") + ld(4, f64(2, 2.0) + f64(1, 3.0))
                      + overlong_child + varint(6) + b"second")
    reversed_axes = ld(1, ld(3, b"head_1") + ld(4, f64(3, 3.0) + f64(2, 2.0) + f64(1, 1.0)))  # z, y, x
    cases = [
        (skeleton_schema, ld(1, transform_body) + ld(1, ld(3, b"other")), (["second", "other"], [3.0, 2.0, 9.0, 0.0, 0.0, 0.0])),
        (skeleton_schema, reversed_axes, (["head_1"], [1.0, 2.0, 3.0])),
        (joint_schema, ld(2, f64(2, 1.0) + ld(1, b"a") + f64(2, -4.0) + ld(1, b"b")) + ld(2, ld(1, b"c")), (["b", "c"], [-4.0, np.nan])),
    ]
    for schema, data, (names, values) in cases:
        ours, reference, loop = _readers(schema)
        assert reference(data)[0] == names and bits(reference(data)[1]) == bits(values)
        for read in (ours, ours, loop):  # the second time from a template, if the first made one
            got_names, got_values = read(data)
            assert list(got_names) == names and bits(got_values) == bits(values)


@pytest.mark.parametrize("tag, accepted", [
    (b"\x9a\x80\x80\x80\x00", True),  # key(3, 2) in five bytes: protobuf's longest tag
    (b"\x9a\x80\x80\x80\x80\x00", False),  # in six bytes: longer than a tag may be
    (b"\x9a\x80\x80\x80\x10", False),  # five bytes, but 2**32 + 26: beyond 32 bits
    (b"\x9a\x80\x80\x80\x70", False),
])
def test_a_tag_longer_than_five_bytes_or_32_bits_is_refused_as_protobuf_refuses_it(tmp_path, tag, accepted):
    schema = tracker_records(tmp_path)["foxglove.FrameTransforms"][0]
    data = ld(1, tag + varint(6) + b"head_1" + ld(4, f64(1, 1.0)))
    ours, reference, loop = _readers(schema)
    assert same_or_both_refuse(data, ours, reference, loop) is accepted
    if accepted:
        assert loop(data) == (["head_1"], [1.0, 0.0, 0.0])  # the generic loop reads it too


def test_a_protobuf_channel_whose_schema_is_not_protobuf_is_one_line_naming_topic_and_encoding(tmp_path, monkeypatch, capsys):
    path = one_message_mcap(tmp_path / "mixed.mcap", schema_encoding="jsonschema", message_encoding="protobuf",
                            schema_data=b"{}")
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert (code, out) == (2, "")
    assert err.endswith("topics present: /skeleton (foxglove.FrameTransforms, 1 message); /skeleton: "
                        "foxglove.FrameTransforms in protobuf with schema encoding 'jsonschema' is not read\n")
    # the reader never asks for such a decoder; asked directly, each says why it cannot build one
    for build in (protobuf.skeleton, protobuf.joints):
        with pytest.raises(DecodeError) as info:
            build(Schema(id=1, name="foxglove.FrameTransforms", encoding="jsonschema", data=b"{}"))
        assert str(info.value) == "schema 'foxglove.FrameTransforms' is not a protobuf schema (encoding 'jsonschema')"


@pytest.mark.parametrize("name", [b"\xff", b"head\xc0\x80", b"\xed\xa0\x80", b"\xf4\x90\x80\x80"])
def test_a_frame_id_or_joint_name_not_utf8_is_a_decode_error(tmp_path, name):
    # invalid byte, over-long NUL, a surrogate, beyond U+10FFFF: protobuf refuses each in a string field
    records = tracker_records(tmp_path)
    for schema, data in [(records["foxglove.FrameTransforms"][0], ld(1, ld(3, name) + ld(4, f64(1, 1.0)))),
                         (records["foxglove.FrameTransforms"][0], ld(1, ld(2, name) + ld(3, b"head_1"))),
                         (records["foxglove.JointStates"][0], ld(2, ld(1, name) + f64(2, 1.0)))]:
        ours, reference, loop = _readers(schema)
        assert not same_or_both_refuse(data, ours, reference, loop)
        with pytest.raises(protowire.WireError) as info:  # refused for the name itself, not some other fault
            loop(data)
        assert str(info.value) == "string field is not valid UTF-8"


def test_a_field_running_past_the_end_of_its_submessage_is_a_decode_error(tmp_path):
    # The bytes after the submessage would make a valid rest of the message: only the submessage's
    # own end says the field is cut (protobuf refuses each).
    schema = tracker_records(tmp_path)["foxglove.FrameTransforms"][0]
    after = b"\x10\x00"  # a varint field 2 (unknown at the top level)
    double = f64(1, 1.0)[:-1]  # the x double: its last byte would be the next field's tag
    cases = {
        "double": ld(1, ld(3, b"a") + ld(4, double)) + after,
        "string": ld(1, key(3, 2) + varint(4) + b"ab") + after,  # child_frame_id of 4 bytes, 2 inside
        "unknown 64-bit": ld(1, ld(3, b"a") + key(15, 1) + b"\x00" * 6) + after,
        "unknown length-delimited": ld(1, ld(3, b"a") + key(15, 2) + varint(3) + b"\x00") + after,
    }
    ours, reference, loop = _readers(schema)
    for case, data in cases.items():
        assert not same_or_both_refuse(data, ours, reference, loop), case
