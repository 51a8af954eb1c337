"""ROS 1 ``.bag`` and rosbag2 ``.db3`` sessions written with rosbags' own writers: openni_tracker's
``/tf`` (one TFMessage per joint, ``<joint>_<user>`` names, a bystander, robot links between) and
``sensor_msgs/JointState`` examples, read like the same messages in MCAP."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_logs_realistic import HERB, J, openni_stream, skeleton_of, truth, wrapped, write_stream

from retarget_cli.errors import RetargetError
from retarget_cli.logs.reader import read_log, read_session
from retarget_cli.robot import joint_limits
from retarget_cli.skeleton import arm_angles

TF_ROS1 = "geometry_msgs/TransformStamped[] transforms"  # noetic's bundled types lack tf2_msgs


def typestore(kind: str):
    if kind == "bag":
        store = get_typestore(Stores.ROS1_NOETIC)
        store.register(get_types_from_msg(TF_ROS1, "tf2_msgs/msg/TFMessage"))
        return store
    return get_typestore(Stores.ROS2_HUMBLE)


def write_bag(path, messages, examples, kind: str) -> None:
    """``messages``: ``[(log_time, [(parent, child, xyz)])]``; ``examples``: ``[(log_time, {joint: rad})]``."""
    store = typestore(kind)
    T = store.types
    TFMessage, TransformStamped = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/TransformStamped"]
    Header, Time, Transform = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"], T["geometry_msgs/msg/Transform"]
    Vector3, Quaternion, JointState = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"], T["sensor_msgs/msg/JointState"]

    def header(t: int, frame: str):
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        return Header(seq=0, stamp=stamp, frame_id=frame) if kind == "bag" else Header(stamp=stamp, frame_id=frame)

    if kind == "bag":
        writer = Writer1(path)
        serialize = store.serialize_ros1
    else:
        writer = Writer2(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
        serialize = store.serialize_cdr
    with writer:
        tf = writer.add_connection("/tf", TFMessage.__msgtype__, typestore=store)
        js = writer.add_connection("/retarget/examples", JointState.__msgtype__, typestore=store)
        events = [(t, 0, m) for t, m in messages] + [(t, 1, e) for t, e in examples]
        for t, what, payload in sorted(events, key=lambda e: (e[0], e[1])):
            if what == 0:
                message = TFMessage(transforms=[
                    TransformStamped(header=header(t, parent), child_frame_id=child, transform=Transform(
                        translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
                    for parent, child, p in payload])
                writer.write(tf, t, serialize(message, TFMessage.__msgtype__))
            else:
                empty = np.zeros(0)
                message = JointState(header=header(t, ""), name=list(payload), position=np.array(list(payload.values())),
                                     velocity=empty, effort=empty)
                writer.write(js, t, serialize(message, JointState.__msgtype__))


@pytest.mark.parametrize("kind", ["bag", "rosbag2"])
def test_openni_bag_reads_exact_frames_and_true_arm_angles_like_the_mcap(tmp_path, kind):
    frames = 80
    values = truth(frames)
    missing = {10: range(7, J), 11: range(0, 7), 40: (9, 11, 13)}
    messages, firsts = openni_stream(skeleton_of(values), seed=3, second_user=range(30, 50), missing=missing)
    picks = [15, 45, 70]
    examples = [(int(firsts[k]) + 2_000_000, {"/j1": 3.0 + 0.01 * k, "/j2": -0.2}) for k in picks]
    if kind == "bag":
        path = tmp_path / "openni.bag"
        write_bag(path, messages, examples, kind)
    else:
        folder = tmp_path / "openni_db3"
        write_bag(folder, messages, examples, kind)
        path = next(folder.glob("*.db3"))
    contents = read_log(path, HERB)
    session = contents.session

    assert session.frame_count == frames
    np.testing.assert_array_equal(session.times_ns, firsts)
    np.testing.assert_array_equal(session.examples.frame_index, picks)
    assert session.examples.joint_names == ("/j1", "/j2")
    np.testing.assert_array_equal(session.examples.targets, [[3.0 + 0.01 * k, -0.2] for k in picks])
    assert session.skeleton_stream.topic == "/tf"
    assert session.skeleton_stream.encoding == ("ros1msg" if kind == "bag" else "ros2msg")
    assert any("using user 1" in w for w in session.warnings)  # the bystander is left out
    tf_count = {t.topic: t.messages for t in contents.topics}["/tf"]
    assert tf_count == len(messages)
    present = np.isfinite(session.positions).all(axis=2)
    expected = np.ones((frames, J), bool)
    for k, joints in missing.items():
        expected[k, list(joints)] = False
    np.testing.assert_array_equal(present, expected)

    result = arm_angles(session, HERB, joint_limits(HERB))
    valid = np.setdiff1d(np.arange(frames), [10, 11])
    assert result.valid[valid].all()
    assert np.abs(wrapped(result.values[valid] - values[valid])).max() < 1e-3

    # the same messages in an MCAP (ROS 2 CDR) give the same session
    mcap = tmp_path / "openni.mcap"
    write_stream(mcap, messages, "ros2", examples)
    reference = read_session(mcap, HERB)
    np.testing.assert_array_equal(session.times_ns, reference.times_ns)
    np.testing.assert_array_equal(session.positions, reference.positions)
    np.testing.assert_array_equal(session.examples.targets, reference.examples.targets)
    assert session.warnings == tuple(w.replace(str(mcap), str(path)) for w in reference.warnings)


def test_a_rosbag2_folder_reads_like_its_db3(tmp_path):
    values = truth(12)
    messages, firsts = openni_stream(skeleton_of(values), seed=4)
    folder = tmp_path / "bag"
    write_bag(folder, messages, [], "rosbag2")
    session = read_session(folder, HERB)
    assert session.frame_count == 12
    np.testing.assert_array_equal(session.times_ns, firsts)


def test_a_damaged_bag_is_one_line(tmp_path):
    messages, _ = openni_stream(skeleton_of(truth(5)), seed=5)
    path = tmp_path / "cut.bag"
    write_bag(path, messages, [], "bag")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RetargetError, match=r"cut\.bag: (cannot open as a|damaged) ROS 1 bag \("):
        read_session(path, HERB)


def test_a_nonstandard_ros1_tf_definition_is_read_by_the_generic_decoder(tmp_path):
    """The fast ROS 1 TFMessage reader is used only for the standard layout; an extended one decodes
    with rosbags from the bag's own definition, to the same positions."""
    from retarget_cli.logs import ros1

    store = typestore("bag")
    text = store.generate_msgdef("tf2_msgs/msg/TFMessage", ros_version=1)[0]
    assert ros1.standard_tf("tf2_msgs/msg/TFMessage", text)
    extended = text.replace("string child_frame_id", "string child_frame_id\nuint8 quality")
    assert not ros1.standard_tf("tf2_msgs/msg/TFMessage", extended)
    xyz = skeleton_of(truth(1))[0]
    T = store.types
    message = T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](seq=3, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="openni_depth_frame"),
        child_frame_id=f"joint{j}_1", transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))) for j, p in enumerate(xyz)])
    data = store.serialize_ros1(message, "tf2_msgs/msg/TFMessage")
    names, flat, _ = ros1.skeleton("tf2_msgs/msg/TFMessage", text)(data)
    assert names == [f"joint{j}_1" for j in range(len(xyz))]
    np.testing.assert_array_equal(np.reshape(flat, (-1, 3)), xyz)
    with pytest.raises(ros1.DecodeError):
        ros1.read_tf_message(data[:-5])


def test_commands_take_a_rosbag2_folder_as_session(tmp_path, capsys):
    import json

    from retarget_cli.cli import main
    from retarget_cli.fileio import sha256_of_file

    messages, firsts = openni_stream(skeleton_of(truth(40)), seed=6)
    folder = tmp_path / "recording"
    write_bag(folder, messages, [(int(firsts[k]), {"/j1": 3.0, "/j2": 0.4}) for k in (10, 30)], "rosbag2")
    main(["inspect", str(folder), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 40 and len(report["examples"]) == 2
    digest = sha256_of_file(folder)
    assert report["provenance"]["source_sha256"] == digest == sha256_of_file(folder)  # folder hashed by content
    (folder / "metadata.yaml").write_text((folder / "metadata.yaml").read_text() + "\n")
    assert sha256_of_file(folder) != digest


@functools.cache
def _ros1_store():
    """The ROS 1 store, built once (half a second); the tests using it only read it."""
    return typestore("bag")


def _tf_bytes(store, frames: list[tuple[str, tuple[float, float, float]]]) -> bytes:
    """One ROS 1 TFMessage (rosbags' serializer) with ``(child_frame_id, xyz)`` transforms from ``world``."""
    T = store.types
    message = T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="world"),
        child_frame_id=child, transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))) for child, p in frames])
    return bytes(store.serialize_ros1(message, "tf2_msgs/msg/TFMessage"))


@pytest.mark.parametrize("msgtype", ["tf2_msgs/TFMessage", "tf2_msgs/msg/TFMessage"])
def test_a_ros1_type_decodes_under_either_spelling_with_same_package_fields(msgtype):
    """ROS 1 names types ``pkg/Type`` (a .bag's and MCAP's ros1msg schema name), rosbags ``pkg/msg/Type``:
    both decode a bag's own definition, including a field whose type is named relative to the message's
    package (``TFQuality`` = ``tf2_msgs/TFQuality``), through the generic decoder (not the standard layout)."""
    from retarget_cli.logs import ros1

    store = _ros1_store()
    standard = store.generate_msgdef("tf2_msgs/msg/TFMessage", ros_version=1)[0]
    sep = "=" * 80
    main_text, rest = standard.split("\n" + sep + "\n", 1)
    extended = f"{main_text}\nTFQuality quality\n{sep}\n{rest.rstrip()}\n{sep}\nMSG: tf2_msgs/TFQuality\nuint8 level\n"
    assert not ros1.standard_tf(msgtype, extended)
    frames = [("LeftHand_1", (0.25, -0.5, 1.0)), ("Head_1", (2.0, 0.125, 0.75))]
    data = _tf_bytes(store, frames) + bytes([7])  # quality.level = 7 follows the transforms
    names, flat, _ = ros1.skeleton(msgtype, extended)(data)
    assert names == ["LeftHand_1", "Head_1"]
    assert flat == [0.25, -0.5, 1.0, 2.0, 0.125, 0.75]
    assert ros1.message_decoder(msgtype, extended)(data).quality.level == 7
    assert ros1.parents(msgtype, extended)(data) == ["world", "world"]


def test_invalid_utf8_in_a_ros1_frame_name_reads_as_replacement_characters():
    """The fast TFMessage reader decodes names as UTF-8 with 'replace' (as the ROS 2 CDR reader and the BVH
    reader do): each maximal invalid byte run is one U+FFFD, the rest of the message reads normally. The
    generic path (rosbags' deserialize_ros1, strict UTF-8) refuses the same bytes instead, as a one-line
    DecodeError: the two differ only on malformed names, which match no tracker joint either way."""
    from retarget_cli.logs import ros1

    store = _ros1_store()
    text = store.generate_msgdef("tf2_msgs/msg/TFMessage", ros_version=1)[0]
    assert ros1.standard_tf("tf2_msgs/msg/TFMessage", text)
    good = _tf_bytes(store, [("h_nd_1", (1.0, 2.0, 3.0)), ("Neck_1", (0.5, 0.25, 0.125))])
    for bad, expected in [(b"h\xffnd_1", "h\ufffdnd_1"), (b"h\xe2\x82d_1", "h\ufffdd_1"), (b"\xc3(nd_1", "\ufffd(nd_1")]:
        data = good.replace(b"h_nd_1", bad)  # same length: nothing else moves
        assert len(bad) == 6 and len(data) == len(good)
        names, flat, _ = ros1.skeleton("tf2_msgs/msg/TFMessage", text)(data)
        assert names == [expected, "Neck_1"]
        assert flat == [1.0, 2.0, 3.0, 0.5, 0.25, 0.125]
        with pytest.raises(ros1.DecodeError, match=r"^ROS 1 decoding failed \(SerdeError: .*'utf-8' codec can't decode"):
            ros1.message_decoder("tf2_msgs/msg/TFMessage", text)(data)
