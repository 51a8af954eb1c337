"""Files nobody here wrote: rosbag2's own test bags (``tests/data/world/bags``, see its README), damage in
bags counted as in MCAP, transform trees (Foxglove SDK, ROS 1), pre-Hydro ``tf/tfMessage``, and files that
are no session (empty, Git LFS pointers, robot descriptions, folders without metadata.yaml).

Expected counts come from each folder's ``metadata.yaml`` and from the storage read independently
(``sqlite3`` rows, the ``mcap`` library's reader); expected tree positions from scipy's Rotation."""

from __future__ import annotations

import json
import re
import shutil
import sqlite3
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation
from test_logs_bags import typestore, write_bag
from test_logs_realistic import HERB, PERIOD, T0, openni_stream, skeleton_of, truth, wrapped

from cli_run import run_cli
from retarget_cli.errors import RetargetError
from retarget_cli.logs.reader import read_log, read_session
from retarget_cli.robot import joint_limits
from retarget_cli.session import SKELETON_JOINTS
from retarget_cli.skeleton import arm_angles

DATA = Path(__file__).parent / "data" / "world" / "bags"
FOLDERS = sorted(p.relative_to(DATA).as_posix() for p in DATA.glob("*/*") if p.is_dir())


def metadata_counts(folder: Path) -> dict[str, int]:
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}


def storage_counts(folder: Path) -> dict[str, int]:
    """Messages per topic in the folder's storage files, counted without this project's reader."""
    counts: dict[str, int] = {}
    for db in sorted(folder.glob("*.db3")):
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
            rows = con.execute("SELECT t.name, count(m.id) FROM topics t LEFT JOIN messages m ON m.topic_id = t.id "
                               "GROUP BY t.id").fetchall()
        for name, n in rows:
            counts[name] = counts.get(name, 0) + n
    from mcap.reader import make_reader

    for path in sorted(folder.glob("*.mcap")):
        with open(path, "rb") as handle:
            reader = make_reader(handle)
            for channel in reader.get_summary().channels.values():
                counts.setdefault(channel.topic, 0)
            for _, channel, _ in reader.iter_messages():
                counts[channel.topic] += 1
    return counts


def counts_read(path: Path) -> dict[str, int]:
    """Messages per topic as the reader reports them: these bags hold no skeleton, so the one-line error
    lists every topic with its count (what a user sees)."""
    with pytest.raises(RetargetError, match="no skeleton stream found") as error:
        read_log(path)
    listing = str(error.value).split("topics present: ", 1)[1]
    return {topic: int(n) for topic, n in re.findall(r"(\S+) \([^,]+, (\d+) messages?\)", listing)}


@pytest.mark.parametrize("name", FOLDERS)
def test_every_message_of_rosbag2s_own_test_bags_is_read(name):
    folder = DATA / name
    expected = metadata_counts(folder)
    assert storage_counts(folder) == expected  # the bags are intact: metadata.yaml and storage agree
    assert counts_read(folder) == expected
    for db in folder.glob("*.db3"):  # each database alone: its own rows
        assert counts_read(db) == storage_counts_of_db(db)


def storage_counts_of_db(db: Path) -> dict[str, int]:
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
        return dict(con.execute("SELECT t.name, count(m.id) FROM topics t LEFT JOIN messages m ON m.topic_id = t.id "
                                "GROUP BY t.id").fetchall())


def test_the_talker_folder_reads_its_20_messages_although_the_qos_texts_differ():
    """The issue's case: rosbags' folder reader matches connections by QoS text and reads none."""
    folder = DATA / "sqlite3" / "talker"
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"] for t in info["topics_with_message_count"]}
    with sqlite3.connect(f"file:{folder / 'talker.db3'}?mode=ro", uri=True) as con:
        stored = dict(con.execute("SELECT name, offered_qos_profiles FROM topics").fetchall())
    assert listed["/topic"] != stored["/topic"]  # the premise, from the files themselves
    from rosbags.rosbag2 import Reader

    with Reader(folder) as reader:
        assert sum(1 for _ in reader.messages()) == 0  # what the folder path gave before
    read = counts_read(folder)
    assert sum(read.values()) == info["message_count"] == 20 and read["/topic"] == 10


# ----------------------------------------------------------------------------- damage in bags


def skeleton_folder(tmp_path: Path, frames: int = 20) -> tuple[Path, int]:
    messages, _ = openni_stream(skeleton_of(truth(frames)), seed=7)
    folder = tmp_path / "recording"
    write_bag(folder, messages, [], "rosbag2")
    return folder, len(messages)


def edit_metadata(folder: Path, edit) -> None:
    data = yaml.safe_load((folder / "metadata.yaml").read_text())
    edit(data["rosbag2_bagfile_information"])
    (folder / "metadata.yaml").write_text(yaml.safe_dump(data))


def tf_entry(info: dict) -> dict:
    return next(t for t in info["topics_with_message_count"] if t["topic_metadata"]["name"] == "/tf")


def test_qos_text_differing_from_the_database_loses_nothing(tmp_path):
    folder, count = skeleton_folder(tmp_path)
    reference = read_log(folder, HERB)
    edit_metadata(folder, lambda info: tf_entry(info)["topic_metadata"].update(
        offered_qos_profiles="- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"))
    contents = read_log(folder, HERB)
    assert {t.topic: t.messages for t in contents.topics}["/tf"] == count
    assert contents.session.damage is None
    np.testing.assert_array_equal(contents.session.positions, reference.session.positions)


def test_metadata_listing_more_messages_than_the_database_holds_is_damage(tmp_path, monkeypatch, capsys):
    folder, count = skeleton_folder(tmp_path)
    edit_metadata(folder, lambda info: tf_entry(info).update(message_count=count + 4))
    session = read_session(folder, HERB)
    assert session.damage is not None and session.damage.messages_lost == 4
    assert f"4 of the {count + 4} messages metadata.yaml lists on topic /tf were not found" in session.damage.details
    code, out, err = run_cli(monkeypatch, capsys, "inspect", folder, "--config", "herb", "--json")
    assert code == 0 and json.loads(out)["damage"]["messages_lost"] == 4
    assert [line for line in err.splitlines() if line.startswith("warning:") and "damaged:" in line] == [
        f"warning: {folder}: damaged: 4 messages, {session.damage.frames_lost} frames lost "
        f"(4 of the {count + 4} messages metadata.yaml lists on topic /tf were not found)"]
    code, out, err = run_cli(monkeypatch, capsys, "inspect", folder, "--config", "herb", "--strict")
    assert code == 2 and err.startswith(f"error: {folder}: damaged:") and len(err.strip().splitlines()) == 1


def test_metadata_listing_fewer_messages_is_a_disagreement(tmp_path):
    folder, count = skeleton_folder(tmp_path)
    edit_metadata(folder, lambda info: tf_entry(info).update(message_count=count - 3))
    session = read_session(folder, HERB)
    assert session.damage is not None and session.damage.messages_lost == 0
    assert f"topic /tf holds {count} messages, metadata.yaml lists {count - 3}" in session.damage.details


@pytest.mark.parametrize("target", ["folder", "db3"])
def test_db3_messages_naming_an_undefined_topic_id_are_counted_lost(tmp_path, target):
    folder, count = skeleton_folder(tmp_path)
    db = next(folder.glob("*.db3"))
    with sqlite3.connect(db) as con:
        tf_id = con.execute("SELECT id FROM topics WHERE name = '/tf'").fetchone()[0]
        con.execute("UPDATE messages SET topic_id = 99 WHERE id IN "
                    "(SELECT id FROM messages WHERE topic_id = ? ORDER BY timestamp DESC LIMIT 3)", (tf_id,))
    contents = read_log(folder if target == "folder" else db, HERB)
    damage = contents.session.damage
    assert damage is not None and damage.messages_lost == 3  # counted once, in the folder too
    assert any(f"3 messages in {db.name} name topic id 99, which its topics table does not define" in d for d in damage.details)
    assert {t.topic: t.messages for t in contents.topics}["/tf"] == count - 3


def test_a_storage_file_missing_from_the_folder_is_damage(tmp_path):
    folder, count = skeleton_folder(tmp_path)
    edit_metadata(folder, lambda info: info["relative_file_paths"].append("recording_1.db3"))
    session = read_session(folder, HERB)
    assert session.damage is not None and "recording_1.db3, listed in metadata.yaml, is missing" in session.damage.details


def chunk_info_counts(data: bytes) -> list[int]:
    """Byte offsets of each (connection id, count) pair of the chunk info records of a ROS 1 bag (the
    records after the index position the bag header names: connections op 7, chunk infos op 6)."""
    header_length = struct.unpack_from("<I", data, 13)[0]
    header = data[17:17 + header_length]
    index_pos = struct.unpack_from("<Q", header, header.index(b"index_pos=") + 10)[0]
    pos, pairs = index_pos, []
    while pos < len(data):
        length = struct.unpack_from("<I", data, pos)[0]
        fields = data[pos + 4:pos + 4 + length]
        body = pos + 4 + length
        body_length = struct.unpack_from("<I", data, body)[0]
        if fields[fields.index(b"op=") + 3] == 6:
            pairs += range(body + 4, body + 4 + body_length, 8)
        pos = body + 4 + body_length
    return pairs


def chunk_infos(data: bytes) -> list[tuple[int, dict[int, int]]]:
    """(chunk position, {connection id: count}) of each chunk info record of a ROS 1 bag."""
    found = []
    header_length = struct.unpack_from("<I", data, 13)[0]
    header = data[17:17 + header_length]
    pos = struct.unpack_from("<Q", header, header.index(b"index_pos=") + 10)[0]
    while pos < len(data):
        length = struct.unpack_from("<I", data, pos)[0]
        fields = data[pos + 4:pos + 4 + length]
        body = pos + 4 + length
        body_length = struct.unpack_from("<I", data, body)[0]
        if fields[fields.index(b"op=") + 3] == 6:
            chunk_pos = struct.unpack_from("<Q", fields, fields.index(b"chunk_pos=") + 10)[0]
            pairs = struct.unpack_from(f"<{body_length // 4}I", data, body + 4)
            found.append((chunk_pos, dict(zip(pairs[::2], pairs[1::2]))))
        pos = body + 4 + body_length
    return found


def test_a_ros1_bag_chunk_that_cannot_be_decompressed_is_damage_and_the_rest_is_read(tmp_path, monkeypatch):
    """Like a damaged MCAP chunk: counted, its messages lost as the bag's index lists them, the others read."""
    import test_logs_bags
    from rosbags.rosbag1 import Writer

    class SmallChunks(Writer):
        def __init__(self, path):
            super().__init__(path)
            self.chunk_threshold = 4_000
            self.set_compression(Writer.CompressionFormat.BZ2)

    monkeypatch.setattr(test_logs_bags, "Writer1", SmallChunks)
    path, count, tf_id = ros1_bag(tmp_path)
    data = bytearray(path.read_bytes())
    infos = chunk_infos(bytes(data))
    assert len(infos) > 4
    chunk_pos, counts = infos[2]
    header_length = struct.unpack_from("<I", data, chunk_pos)[0]
    body = chunk_pos + 4 + header_length
    body_length = struct.unpack_from("<I", data, body)[0]
    middle = body + 4 + body_length // 2
    data[middle:middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    contents = read_log(path, HERB)
    damage = contents.session.damage
    assert damage is not None and damage.chunks == 1 and damage.messages_lost == sum(counts.values())
    assert damage.details[0].startswith(f"byte {chunk_pos}: a chunk cannot be read")
    assert {t.topic: t.messages for t in contents.topics}["/tf"] == count - counts.get(tf_id, 0)


def ros1_bag(tmp_path: Path) -> tuple[Path, int, int]:
    messages, _ = openni_stream(skeleton_of(truth(12)), seed=8)
    path = tmp_path / "openni.bag"
    write_bag(path, messages, [], "bag")
    return path, len(messages), 0  # the /tf connection is the bag's first (id 0)


def test_a_ros1_bag_whose_index_lists_more_messages_is_damage(tmp_path):
    path, count, tf_id = ros1_bag(tmp_path)
    data = bytearray(path.read_bytes())
    pair = next(p for p in chunk_info_counts(bytes(data)) if struct.unpack_from("<I", data, p)[0] == tf_id)
    listed = struct.unpack_from("<I", data, pair + 4)[0]
    struct.pack_into("<I", data, pair + 4, listed + 2)
    path.write_bytes(bytes(data))
    session = read_session(path, HERB)
    assert session.damage is not None and session.damage.messages_lost == 2
    assert f"2 of the {count + 2} messages the bag's index lists on topic /tf were not found" in session.damage.details


def test_a_ros1_bag_index_naming_an_undefined_connection_is_damage(tmp_path):
    path, count, tf_id = ros1_bag(tmp_path)
    data = bytearray(path.read_bytes())
    pair = next(p for p in chunk_info_counts(bytes(data)) if struct.unpack_from("<I", data, p)[0] == tf_id)
    struct.pack_into("<I", data, pair, 9)
    path.write_bytes(bytes(data))
    session = read_session(path, HERB)
    assert session.damage is not None
    assert f"{count} messages the bag's index lists name connection 9, which the bag does not define" in session.damage.details


# ----------------------------------------------------------------------------- folders and file kinds


def test_a_folder_without_metadata_reads_its_one_database_with_a_note(tmp_path, monkeypatch, capsys):
    folder, count = skeleton_folder(tmp_path)
    (folder / "metadata.yaml").unlink()
    db = next(folder.glob("*.db3"))
    session = read_session(folder, HERB)
    assert session.frame_count == 20
    assert f"{folder}: no metadata.yaml; read {db.name}, the one recording inside, alone" in session.warnings[0]
    code, out, err = run_cli(monkeypatch, capsys, "audit", folder, "--config", "herb")  # every command reads it
    assert code == 0 and "is a folder" not in out + err and "Example audit" in out
    shutil.copy(db, folder / "second.db3")
    code, out, err = run_cli(monkeypatch, capsys, "inspect", folder, "--config", "herb")
    assert (code, out) == (2, "")
    assert err == (f"error: {folder}: a folder without metadata.yaml is not a rosbag2 recording (it holds {db.name}, "
                   "second.db3); name one session file in it instead\n")


LFS = b"version https://git-lfs.github.com/spec/v1\noid sha256:" + b"4" * 64 + b"\nsize 1048576\n"
URDF = b'<?xml version="1.0"?>\n<!-- a robot -->\n<robot name="arm">\n  <link name="base"/>\n</robot>\n'
XACRO = b'<?xml version="1.0"?>\n<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="arm">\n</robot>\n'
KINDS = {
    "empty.bag": (b"", "empty file (0 bytes), not a ROS 1 bag"),
    "empty.db3": (b"", "empty file (0 bytes), not a rosbag2 database"),
    "empty.mcap": (b"", "empty file (0 bytes), not an MCAP log"),
    "lfs.bag": (LFS, "is a Git LFS pointer (132 bytes), not the recording itself: run `git lfs pull`"),
    "lfs.mcap": (LFS, "is a Git LFS pointer (132 bytes)"),
    "arm.urdf": (URDF, "is a URDF robot description, not a session"),
    "arm.xml": (URDF, "is a URDF robot description, not a session"),
    "arm.urdf.xacro": (XACRO, "is a xacro robot description, not a session"),
}


@pytest.mark.parametrize("name", sorted(KINDS))
def test_files_that_are_no_session_are_named_in_one_line(tmp_path, monkeypatch, capsys, name):
    content, reason = KINDS[name]
    path = tmp_path / name
    path.write_bytes(content)
    assert len(LFS) == 132
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path)
    assert (code, out) == (2, "")
    assert err.startswith(f"error: {path}: {reason}") and err.count("\n") == 1


# ----------------------------------------------------------------------------- tf before Hydro


def test_a_pre_hydro_tf_tfmessage_bag_reads_like_tf2_msgs(tmp_path):
    """openni_tracker before ROS Hydro published ``tf/tfMessage`` (the same definition) on /tf."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import get_types_from_msg

    values = truth(15)
    messages, firsts = openni_stream(skeleton_of(values), seed=9)
    store = typestore("bag")
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf/msg/tfMessage"))
    T = store.types
    path = tmp_path / "fuerte.bag"
    with Writer(path) as writer:
        tf = writer.add_connection("/tf", "tf/msg/tfMessage", typestore=store)
        for t, transforms in messages:
            message = T["tf/msg/tfMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
                                                frame_id=parent),
                child_frame_id=child, transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))) for parent, child, p in transforms])
            writer.write(tf, t, store.serialize_ros1(message, "tf/msg/tfMessage"))
    from rosbags.rosbag1 import Reader

    with Reader(path) as reader:
        assert [c.msgtype for c in reader.connections] == ["tf/msg/tfMessage"]  # stored as tf/tfMessage
    session = read_session(path, HERB)
    np.testing.assert_array_equal(session.times_ns, firsts)
    result = arm_angles(session, HERB, joint_limits(HERB))
    assert result.valid.all() and np.abs(wrapped(result.values - values)).max() < 1e-3


# ----------------------------------------------------------------------------- transform trees

#: A tracker's joints as a tree (parent first): the chain head -> neck -> torso -> shoulder ... of tf users.
TREE = {"torso": "tracker_origin", "neck": "torso", "head": "neck", "left_shoulder": "neck", "left_elbow": "left_shoulder",
        "left_hand": "left_elbow", "right_shoulder": "neck", "right_elbow": "right_shoulder", "right_hand": "right_elbow",
        "left_hip": "torso", "left_knee": "left_hip", "left_foot": "left_knee", "right_hip": "torso",
        "right_knee": "right_hip", "right_foot": "right_knee"}
STATIC = ("camera", "tracker_origin", np.array([0.1, -0.2, 0.3]), Rotation.from_euler("zyx", [20, -5, 3], degrees=True))


def tree_locals(positions: np.ndarray, seed: int) -> list[dict[str, tuple[np.ndarray, Rotation]]]:
    """Per frame, each joint's (translation, rotation) in its parent frame, for sensor-frame ``positions``
    (F, J, 3) and seeded random joint orientations; the parent of ``torso`` is the static frame."""
    rng = np.random.default_rng(seed)
    _, _, origin_t, origin_r = STATIC
    frames = []
    for k in range(positions.shape[0]):
        world = {"tracker_origin": (origin_t, origin_r)}
        world.update({name: (positions[k, SKELETON_JOINTS.index(name)], Rotation.random(random_state=rng)) for name in TREE})
        local = {}
        for child, parent in TREE.items():
            (pt, pr), (ct, cr) = world[parent], world[child]
            local[child] = (pr.inv().apply(ct - pt), pr.inv() * cr)
        frames.append(local)
    return frames


def composed_by_scipy(local: dict[str, tuple[np.ndarray, Rotation]]) -> dict[str, np.ndarray]:
    """Each joint's position in the root frame, composing the published transforms with scipy."""
    _, _, origin_t, origin_r = STATIC

    def pose(name):
        if name == "tracker_origin":
            return origin_t, origin_r
        pt, pr = pose(TREE[name])
        t, r = local[name]
        return pr.apply(t) + pt, pr * r

    return {name: pose(name)[0] for name in TREE}


def write_foxglove_tree(path: Path, frames: list[dict], per_joint: bool) -> np.ndarray:
    import foxglove
    from foxglove.channels import FrameTransformChannel, FrameTransformsChannel
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Vector3

    def message(parent, child, t, r):
        q = r.as_quat()  # x, y, z, w
        return FrameTransform(parent_frame_id=parent, child_frame_id=child,
                              translation=Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                              rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))

    context = foxglove.Context()
    writer = foxglove.open_mcap(str(path), context=context)
    static = FrameTransformsChannel("/tf_static", context=context)
    parent, child, t, r = STATIC
    static.log(FrameTransforms(transforms=[message(parent, child, t, r)]), log_time=T0 - PERIOD)
    tf = FrameTransformChannel("/tf", context=context) if per_joint else FrameTransformsChannel("/tf", context=context)
    firsts = T0 + PERIOD * np.arange(len(frames), dtype=np.int64)
    order = list(reversed(TREE))  # children before their parents: the parent comes later in the same frame
    for k, local in enumerate(frames):
        transforms = [message(TREE[name], name, *local[name]) for name in order]
        if per_joint:
            for i, transform in enumerate(transforms):
                tf.log(transform, log_time=int(firsts[k]) + 20_000 * i)
        else:
            tf.log(FrameTransforms(transforms=transforms), log_time=int(firsts[k]))
    writer.close()
    return firsts


@pytest.mark.parametrize("per_joint", [False, True], ids=["whole_frame", "per_joint"])
def test_a_skeleton_published_as_a_tf_tree_is_composed_to_the_sensor_frame(tmp_path, per_joint):
    frames = 30
    values = truth(frames)
    # the body in the root (camera) frame; the published tree hangs it from the static mount, joint by joint
    body = skeleton_of(values)
    frames_local = tree_locals(body, seed=11)
    path = tmp_path / "tree.mcap"
    firsts = write_foxglove_tree(path, frames_local, per_joint)
    session = read_session(path, HERB)
    np.testing.assert_array_equal(session.times_ns, firsts)
    expected = np.array([[composed_by_scipy(local)[name] for name in SKELETON_JOINTS] for local in frames_local])
    np.testing.assert_allclose(session.positions, expected, atol=1e-9)
    np.testing.assert_allclose(session.positions, body, atol=1e-9)  # and the positions the tree was built from
    assert any("transform tree" in w and "'camera'" in w and "/tf_static" in w for w in session.warnings)
    result = arm_angles(session, HERB, joint_limits(HERB))
    assert result.valid.all() and np.abs(wrapped(result.values - values)).max() < 1e-6


def test_a_tree_without_its_static_transform_leaves_no_joint_misplaced(tmp_path):
    """Without /tf_static the root is ``tracker_origin`` itself: positions are then in that frame
    (the static mount undone), never a mixture."""
    body = skeleton_of(truth(5))
    frames_local = tree_locals(body, seed=12)
    path = tmp_path / "tree.mcap"
    write_foxglove_tree(path, frames_local, per_joint=False)
    _, _, origin_t, origin_r = STATIC
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(path, "rb") as source, open(tmp_path / "no_static.mcap", "wb") as out:
        reader = make_reader(source)
        writer = Writer(out)
        writer.start()
        ids = {}
        for schema, channel, message in reader.iter_messages():  # every message but the static channel's
            if channel.topic == "/tf_static":
                continue
            if channel.id not in ids:
                schema_id = writer.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schema_id)
            writer.add_message(ids[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    session = read_session(tmp_path / "no_static.mcap", HERB)
    in_origin = origin_r.inv().apply(body.reshape(-1, 3) - origin_t).reshape(body.shape)
    np.testing.assert_allclose(session.positions, in_origin, atol=1e-9)
    assert any("'tracker_origin'" in w for w in session.warnings)


# ----------------------------------------------------------------------------- bounds


def json_mcap(path: Path, messages: list[tuple[int, dict]], topic: str = "/skeleton") -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        channel = writer.register_channel(topic, "json", writer.register_schema("foxglove.FrameTransforms", "jsonschema", b"{}"))
        for t, message in messages:
            writer.add_message(channel, log_time=t, data=json.dumps(message).encode(), publish_time=0)
        writer.finish()
    return path


def frame(names: list[str]) -> dict:
    return {"transforms": [{"parent_frame_id": "camera", "child_frame_id": n, "translation": {"x": 1.0}} for n in names]}


def test_a_log_time_past_int64_is_one_line_naming_the_message(tmp_path, monkeypatch, capsys):
    path = json_mcap(tmp_path / "late.mcap", [(T0, frame(["torso"])), (1 << 63, frame(["torso"]))])
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path)
    assert (code, out) == (2, "")
    assert err == (f"error: {path}: topic /skeleton message 1: log time {1 << 63} ns is 2^63 ns or later (after the "
                   "year 2262), beyond the int64 nanoseconds times are read as\n")


def test_long_frame_and_topic_names_are_quoted_clipped(tmp_path, monkeypatch, capsys):
    long = "x" * 100_000
    path = json_mcap(tmp_path / "long.mcap", [(T0, frame([long + "a", long + "b"]))], topic="/" + long)
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path)
    assert code == 2 and err.count("\n") == 1 and "no skeleton stream found" in err
    assert len(err) < 2_000 and "(100001 characters)" in err


@pytest.mark.parametrize("kind", ["bag", "rosbag2"])
def test_long_frame_names_in_a_bag_are_quoted_clipped(tmp_path, monkeypatch, capsys, kind):
    """The issue's 420,527-character line: a bag whose frames have 100,000-character names."""
    long = "y" * 100_000
    path = tmp_path / ("long.bag" if kind == "bag" else "long")
    write_bag(path, [(T0 + k * PERIOD, [("camera", f"{long}{j}", (1.0, 0.0, 0.0)) for j in range(4)]) for k in range(3)],
              [], kind)
    code, out, err = run_cli(monkeypatch, capsys, "inspect", path, "--config", "herb")
    assert code == 2 and err.count("\n") == 1 and "holds no skeleton joint" in err
    assert len(err) < 2_000 and "(100001 characters)" in err


def test_tree_readings_whose_chain_reaches_no_root_are_not_resolved():
    """``tftree.compose`` by hand: a cycle, a parent not yet published, a zero quaternion on the way."""
    from retarget_cli.logs.tftree import compose

    identity = [0.0, 0.0, 0.0, 1.0]
    quarter = Rotation.from_euler("z", 90, degrees=True).as_quat().tolist()
    #            child parent  local (translation, quaternion)     message horizon
    readings = [(1, 0, [1.0, 0.0, 0.0, *quarter], 0, 0),  # 1 under root 0, turned 90 deg about z
                (2, 1, [1.0, 0.0, 0.0, *identity], 0, 0),  # 2 under 1: (1, 0, 0) + Rz90 (1, 0, 0) = (1, 1, 0)
                (3, 4, [0.0, 0.0, 1.0, *identity], 0, 0),  # 3 under 4, which comes only in message 1
                (4, 0, [0.0, 0.0, 1.0, *identity], 1, 1),
                (5, 6, [0.0, 0.0, 1.0, *identity], 1, 1),  # 5 and 6 hang from each other
                (6, 5, [0.0, 0.0, 1.0, *identity], 1, 1),
                (7, 0, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0], 1, 1),  # a zero quaternion
                (8, 7, [0.0, 0.0, 1.0, *identity], 1, 1)]  # below it
    child, parent, local, message, horizon = (np.array(column) for column in zip(*readings))
    tree = compose(child, parent, np.array(local), message, horizon)
    np.testing.assert_array_equal(tree.resolved, [True, True, False, True, False, False, False, False])
    np.testing.assert_allclose(tree.positions[1], [1.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(tree.root[:2], [0, 0])
    assert np.isnan(tree.positions[~tree.resolved]).all()


@pytest.mark.parametrize("mode", ["file", "message"])
def test_zstd_compressed_folders_read_like_the_plain_one(tmp_path, mode):
    """rosbag2's compression, per file (``x.db3.zstd``) or per message, made here with zstandard."""
    import zstandard

    folder, _ = skeleton_folder(tmp_path)
    reference = read_session(folder, HERB)
    db = next(folder.glob("*.db3"))
    if mode == "file":
        (folder / f"{db.name}.zstd").write_bytes(zstandard.ZstdCompressor().compress(db.read_bytes()))
        db.unlink()
        edit_metadata(folder, lambda info: info.update(relative_file_paths=[f"{db.name}.zstd"], compression_format="zstd",
                                                       compression_mode="FILE"))
    else:
        compress = zstandard.ZstdCompressor().compress
        with sqlite3.connect(db) as con:
            rows = con.execute("SELECT id, data FROM messages").fetchall()
            con.executemany("UPDATE messages SET data = ? WHERE id = ?", [(compress(data), i) for i, data in rows])
        edit_metadata(folder, lambda info: info.update(compression_format="zstd", compression_mode="MESSAGE"))
    session = read_session(folder, HERB)
    assert session.damage is None
    np.testing.assert_array_equal(session.positions, reference.positions)
