"""read_session on skeleton streams as real trackers write them (one transform per message, users,
robot frames and gaps interleaved), and on other realistic variations of the two formats."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from mcap.writer import Writer
from mcap_ros2.writer import Writer as Ros2Writer

from retarget_cli.config import SessionDefaults, find_config, load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs import schemas
from retarget_cli.logs.reader import read_session
from retarget_cli.robot import joint_limits
from retarget_cli.session import SKELETON_JOINTS, Examples, Session
from retarget_cli.skeleton import arm_angles, operator_skeleton

T0 = 1_700_000_000_000_000_000
PERIOD = 33_333_333  # 30 Hz tracker
HERB = load_robot_config("herb")
ROBOT_FRAMES = ("/wam1", "/wam2", "/wam3")  # HERB's link names: on /tf beside the skeleton, not joints
J = len(SKELETON_JOINTS)


def truth(frames: int) -> np.ndarray:
    """Operator arm angles ``(F, 4)`` away from the decomposition's singularities."""
    s = np.arange(frames) / 12.0
    return np.column_stack([3.6 + 0.3 * np.sin(s), 0.9 + 0.2 * np.cos(s), 0.3 + 0.2 * np.sin(0.7 * s), 1.2 + 0.3 * np.sin(1.3 * s)])


def skeleton_of(values: np.ndarray) -> np.ndarray:
    return operator_skeleton(values, arm=HERB.operator_arm, base_rotation=HERB.base_rotation, angle_offsets=HERB.angle_offsets)


def with_session(**settings):
    return dataclasses.replace(HERB, session=dataclasses.replace(SessionDefaults(), **settings))


def openni_stream(positions: np.ndarray, seed: int = 0, second_user: range = range(0), missing=None):
    """openni_tracker's publishing: per tracker frame, per user, one transform per joint, each at its
    own time a few microseconds apart; the robot's tf messages in between.

    Yields ``(log_time, [(parent, child, xyz)])`` in time order plus the frames' first log times.
    ``missing``: ``{frame: joint indices not published}``. User 2 (a bystander 1 m to the side) is
    tracked in ``second_user`` frames, interleaved per joint with user 1.
    """
    rng = np.random.default_rng(seed)
    missing = missing or {}
    messages, firsts = [], []
    for k in range(positions.shape[0]):
        t = T0 + k * PERIOD + int(rng.integers(0, 2_000_000))  # tracker timing jitter
        firsts.append(t)
        for j in range(J):
            if j in missing.get(k, ()):
                continue
            users = (1, 2) if k in second_user else (1,)
            for user in users:
                xyz = positions[k, j] + (np.array([0.0, 1.0, 0.0]) if user == 2 else 0.0)
                messages.append((t, [("openni_depth_frame", f"{SKELETON_JOINTS[j]}_{user}", xyz)]))
                t += int(rng.integers(5_000, 60_000))  # 5 to 60 us between broadcasts
            if j % 5 == 4:  # robot_state_publisher's transforms arrive in between
                messages.append((t, [("/wam_base", name, np.zeros(3)) for name in ROBOT_FRAMES]))
                t += 3_000
        messages.append((firsts[-1] + 16_000_000, [("/wam_base", name, np.ones(3)) for name in ROBOT_FRAMES]))
    messages.sort(key=lambda m: m[0])
    return messages, np.array(firsts, dtype=np.int64)


def write_stream(path, messages, layout: str, examples=()) -> None:
    """Write ``messages`` as ROS 2 ``TFMessage`` (``ros2``), JSON ``foxglove.FrameTransform``
    (``json_single``) or one-transform JSON ``foxglove.FrameTransforms`` (``json_array``);
    ``examples``: ``[(log_time, {joint: position})]`` as JointState / JointStates."""
    with open(path, "wb") as handle:
        if layout == "ros2":
            writer = Ros2Writer(handle)
            tf_schema = writer.register_msgdef(schemas.TF_MESSAGE, schemas.TF_MESSAGE_MSGDEF)
            js_schema = writer.register_msgdef(schemas.JOINT_STATE, schemas.JOINT_STATE_MSGDEF)
            events = [(t, 0, m) for t, m in messages] + [(t, 1, e) for t, e in examples]
            for t, kind, payload in sorted(events, key=lambda e: (e[0], e[1])):
                stamp = (t - 3_000_000) // 10**9, (t - 3_000_000) % 10**9  # header stamp: send time, not log time
                header = {"stamp": {"sec": stamp[0], "nanosec": stamp[1]}, "frame_id": ""}
                if kind == 0:
                    transforms = [{"header": {**header, "frame_id": parent}, "child_frame_id": child,
                                   "transform": {"translation": dict(zip("xyz", map(float, xyz))), "rotation": {"w": 1.0}}}
                                  for parent, child, xyz in payload]
                    writer.write_message("/tf", tf_schema, {"transforms": transforms}, log_time=t, publish_time=t)
                else:
                    writer.write_message("/retarget/examples", js_schema,
                                         {"header": header, "name": list(payload), "position": list(payload.values())},
                                         log_time=t, publish_time=t)
            writer.finish()
            return
        writer = Writer(handle)
        writer.start()
        name = schemas.FRAME_TRANSFORM if layout == "json_single" else schemas.FRAME_TRANSFORMS
        tf_channel = writer.register_channel("/tf", "json", writer.register_schema(name, "jsonschema", b"{}"))
        js_channel = writer.register_channel("/retarget/examples", "json",
                                             writer.register_schema(schemas.JOINT_STATES, "jsonschema", b"{}"))
        events = [(t, 0, m) for t, m in messages] + [(t, 1, e) for t, e in examples]
        for t, kind, payload in sorted(events, key=lambda e: (e[0], e[1])):
            stamp = {"sec": t // 10**9, "nsec": t % 10**9}
            if kind == 0:
                transforms = [{"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": child,
                               "translation": dict(zip("xyz", map(float, xyz))), "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}
                              for parent, child, xyz in payload]
                if layout == "json_single":
                    for transform in transforms:
                        writer.add_message(tf_channel, log_time=t, publish_time=t, data=json.dumps(transform).encode())
                    continue
                data = {"transforms": transforms}
                writer.add_message(tf_channel, log_time=t, publish_time=t, data=json.dumps(data).encode())
            else:
                data = {"timestamp": stamp, "joints": [{"name": n, "position": p} for n, p in payload.items()]}
                writer.add_message(js_channel, log_time=t, publish_time=t, data=json.dumps(data).encode())
        writer.finish()


def wrapped(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2 * np.pi) - np.pi


# ----------------------------------------------------------------------------- one transform per message


@pytest.mark.parametrize("layout", ["ros2", "json_single", "json_array"])
def test_per_joint_log_reads_one_frame_per_tracker_frame_with_true_arm_angles(tmp_path, layout):
    frames = 90
    values = truth(frames)
    missing = {10: range(7, J), 11: range(0, 7), 40: (9, 11, 13)}  # 10/11 complementary: only the window splits them
    messages, firsts = openni_stream(skeleton_of(values), seed=1, second_user=range(30, 60), missing=missing)
    picks = [20, 45, 70]
    examples = [(int(firsts[k]) + 2_000_000, {"/j1": 0.1 * k, "/j2": -0.2}) for k in picks]  # labelled 2 ms later
    path = tmp_path / f"openni_{layout}.mcap"
    write_stream(path, messages, layout, examples)
    session = read_session(path, HERB)

    assert session.frame_count == frames
    np.testing.assert_array_equal(session.times_ns, firsts)  # frame time = its first message's log time
    np.testing.assert_array_equal(session.examples.frame_index, picks)
    assert any("using user 1" in w for w in session.warnings)
    assert any("/wam1" in w for w in session.warnings)  # robot frames: named as ignored, no frames of their own
    # gaps exactly where the tracker published nothing
    present = np.isfinite(session.positions).all(axis=2)
    expected = np.ones((frames, J), bool)
    for k, joints in missing.items():
        expected[k, list(joints)] = False
    np.testing.assert_array_equal(present, expected)
    np.testing.assert_array_equal(session.positions[expected], skeleton_of(values)[expected])  # user 1, not the bystander

    result = arm_angles(session, HERB, joint_limits(HERB))
    assert not result.valid[[10, 11]].any() and result.valid[np.setdiff1d(np.arange(frames), [10, 11])].all()
    error = np.abs(wrapped(result.values[result.valid] - values[result.valid]))
    assert error.max() < 1e-3


def test_window_zero_keeps_the_old_equal_log_time_rule(tmp_path):
    """frame_window_ms: 0 merges only equal log times: a per-joint log then falls apart into one-joint frames."""
    messages, _ = openni_stream(skeleton_of(truth(4)), seed=2)
    path = tmp_path / "w0.mcap"
    write_stream(path, messages, "ros2")
    assert read_session(path, with_session(frame_window_ms=0.0)).frame_count == 4 * J
    assert read_session(path, with_session(frame_window_ms=10.0)).frame_count == 4


def test_window_closes_a_frame_that_lost_its_last_joints_before_the_next_begins(tmp_path):
    """A frame is no longer than the window even when the next one starts with joints it lacked."""
    messages, firsts = openni_stream(skeleton_of(truth(6)), seed=3, missing={2: range(8, J), 3: range(0, 8)})
    path = tmp_path / "w.mcap"
    write_stream(path, messages, "json_single")
    session = read_session(path, with_session(frame_window_ms=10.0))
    np.testing.assert_array_equal(session.times_ns, firsts)
    with_long_window = read_session(path, with_session(frame_window_ms=40.0))
    assert with_long_window.frame_count == 5  # frames 2 and 3 wrongly joined: why the window must stay below the period


def test_aliases_of_one_joint_do_not_split_a_frame(tmp_path):
    """Azure Kinect publishes WRIST_RIGHT and HAND_RIGHT (one canonical joint): still one frame each."""
    messages = []
    for k in range(5):
        t = T0 + k * PERIOD
        for j, name in enumerate(("PELVIS", "SPINE_NAVEL", "NECK", "WRIST_RIGHT", "HAND_RIGHT")):
            messages.append((t + j * 20_000, [("depth_camera_link", name, np.array([float(k), float(j), 0.0]))]))
    path = tmp_path / "azure.mcap"
    write_stream(path, messages, "json_single")
    session = read_session(path)
    assert session.frame_count == 5
    np.testing.assert_array_equal(session.joint("right_hand")[:, 1], np.full(5, 4.0))  # the later one wins


def test_a_repeat_at_the_frames_own_log_time_stays_in_it(tmp_path):
    """Two writes of one joint at one log time cannot be two frames (times strictly increase): the later wins."""
    messages = [(T0, [("camera", "torso", np.array([1.0, 0, 0]))]), (T0, [("camera", "torso", np.array([2.0, 0, 0]))]),
                (T0 + PERIOD, [("camera", "torso", np.array([3.0, 0, 0]))])]
    path = tmp_path / "same.mcap"
    write_stream(path, messages, "json_array")
    session = read_session(path)
    np.testing.assert_array_equal(session.times_ns, [T0, T0 + PERIOD])
    np.testing.assert_array_equal(session.joint("torso")[:, 0], [2.0, 3.0])
    assert any("1 message repeats a joint of a frame at that frame's own log time" in w for w in session.warnings)


def test_whole_frame_logs_are_unchanged_by_the_window(tmp_path):
    """Frames 1 ms apart in whole-frame messages (a 1 kHz mocap) still give one frame per message."""
    positions = skeleton_of(truth(20))
    session = Session(source="fast", times_ns=T0 + np.arange(20, dtype=np.int64) * 1_000_000, joint_names=SKELETON_JOINTS,
                      positions=positions, examples=Examples.empty())
    from retarget_cli.logs.writer import write_session

    path = tmp_path / "fast.mcap"
    write_session(path, session, "ros2")
    read = read_session(path)
    np.testing.assert_array_equal(read.times_ns, session.times_ns)
    np.testing.assert_array_equal(read.positions, positions)


# ----------------------------------------------------------------------------- other variations


def test_an_operator_tracked_again_under_a_new_user_id_stays_one_session(tmp_path):
    """openni_tracker gives a person it lost and re-detects a new id: torso_1 in frames 0..29, torso_3
    from frame 35. Both tracks are the operator; a bystander (user 2) seen beside user 3 is not."""
    frames = 60
    positions = skeleton_of(truth(frames))
    messages = []
    for k in range(frames):
        t = T0 + k * PERIOD
        users = [1] if k < 30 else ([] if k < 35 else [3, 2] if k < 40 else [3])
        for j in range(J):
            for user in users:
                shift = np.array([0.0, 1.0, 0.0]) if user == 2 else 0.0
                messages.append((t, [("openni_depth_frame", f"{SKELETON_JOINTS[j]}_{user}", positions[k, j] + shift)]))
                t += 20_000
    path = tmp_path / "redetected.mcap"
    write_stream(path, messages, "ros2")
    session = read_session(path)
    assert session.frame_count == 55  # 30 of user 1, 25 of user 3; the 5 untracked frames have no message
    np.testing.assert_array_equal(session.positions[30:], positions[35:])  # user 3, not the bystander
    assert any("users 1, 3 are never tracked together" in w and "left out users seen beside them: 2" in w
               for w in session.warnings)


@pytest.mark.parametrize("layout", ["ros2", "json_single"])
def test_openni_frame_names_with_slashes_and_either_sensor_parent(tmp_path, layout):
    """ROS 1 style '/right_shoulder_1', tf_prefix '/kinect/torso_1', parents openni_depth_frame or camera_depth_frame."""
    positions = skeleton_of(truth(3))
    messages = []
    for k in range(3):
        t = T0 + k * PERIOD
        for j, joint in enumerate(SKELETON_JOINTS):
            name = [f"/{joint}_1", f"/kinect/{joint}_1", f"{joint}_1"][k]
            parent = ["/openni_depth_frame", "camera_depth_frame", "kinect/openni_depth_frame"][k]
            messages.append((t + 10_000 * j, [(parent, name, positions[k, j])]))
    path = tmp_path / "slash.mcap"
    write_stream(path, messages, layout)
    session = read_session(path)
    assert session.frame_count == 3 and session.warnings == ()
    np.testing.assert_array_equal(session.positions, positions)


def test_nested_joint_frames_are_composed_even_when_the_first_message_is_flat(tmp_path):
    """A per-joint tracker whose later joints hang from other joints holds relative translations: composed."""
    messages = [(T0, [("camera_depth_frame", "torso_1", np.array([1.0, 0, 0]))]),
                (T0 + 10_000, [("torso_1", "neck_1", np.array([0, 0, 0.4]))])]
    path = tmp_path / "nested.mcap"
    write_stream(path, messages, "ros2")
    session = read_session(path)
    np.testing.assert_array_equal(session.joint("neck")[0], [1.0, 0.0, 0.4])
    np.testing.assert_array_equal(session.joint("torso")[0], [1.0, 0.0, 0.0])


NAO_LINKS = (("base_link", "torso"), ("torso", "Neck"), ("Neck", "Head"), ("torso", "RShoulder"), ("RBicep", "RElbow"))
FLAT_LINKS = (("base", "head"), ("base", "torso"))  # joint-like names, but hanging from the robot's base


@pytest.mark.parametrize("links", [NAO_LINKS, FLAT_LINKS], ids=["nested", "flat"])
def test_robot_links_with_joint_names_on_tf_are_not_the_operator(tmp_path, links):
    """A humanoid's (NAO, Baxter) tf at 100 Hz beside openni's per-joint skeleton: its links neither open or
    split the operator's frames nor get chosen; nested ones are recognised from their parents."""
    frames = 30
    positions = skeleton_of(truth(frames))
    messages, firsts = openni_stream(positions, seed=4)
    robot = [(T0 - 5_000_000 + k * 10_000_000 + 777, [(parent, child, np.full(3, 0.5)) for parent, child in links])
             for k in range(frames * 4)]
    path = tmp_path / "humanoid.mcap"
    write_stream(path, sorted(messages + robot, key=lambda m: m[0]), "ros2")
    session = read_session(path)
    np.testing.assert_array_equal(session.times_ns, firsts)
    np.testing.assert_array_equal(session.positions, positions)
    expected = "ignored user(s) 0" if links is NAO_LINKS else "using user 1 as the operator"
    assert any(expected in w for w in session.warnings), session.warnings


def test_an_unused_joint_state_topic_cannot_break_the_read(tmp_path):
    """A robot's /joint_states with name[] longer than position[] is not the examples: no error, no cost.
    The same flaw on the examples topic is a one-line error naming the message."""
    path = tmp_path / "js.mcap"
    with open(path, "wb") as handle:
        writer = Ros2Writer(handle)
        tf_schema = writer.register_msgdef(schemas.TF_MESSAGE, schemas.TF_MESSAGE_MSGDEF)
        js_schema = writer.register_msgdef(schemas.JOINT_STATE, schemas.JOINT_STATE_MSGDEF)
        for k in range(3):
            t = T0 + k * PERIOD
            transform = {"header": {"frame_id": "openni_depth_frame"}, "child_frame_id": "torso_1",
                         "transform": {"translation": {"x": 1.0, "y": 0.0, "z": float(k)}, "rotation": {"w": 1.0}}}
            writer.write_message("/tf", tf_schema, {"transforms": [transform]}, log_time=t)
            bad = {"name": ["/j1", "/j2", "hand_finger"], "position": [0.1, 0.2]}  # the finger has no position
            writer.write_message("/joint_states", js_schema, bad, log_time=t + 1000)
            if k == 2:
                writer.write_message("/retarget/teach", js_schema, bad, log_time=t)
        writer.finish()
    session = read_session(path)
    assert session.frame_count == 3 and len(session.examples) == 0
    assert any("/joint_states" in w for w in session.warnings)
    with pytest.raises(RetargetError, match=r"topic /retarget/teach message 0 .*3 names but 2 positions"):
        read_session(path, with_session(example_topic="/retarget/teach"))


def test_frame_window_is_validated_in_the_config(tmp_path):
    raw = yaml.safe_load(find_config("herb").read_text())
    raw["urdf"] = str(find_config("herb").parent / raw["urdf"])
    assert load_robot_config("herb").session.frame_window_ms == 10.0
    raw["session"]["frame_window_ms"] = -5
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(RetargetError, match=r"'session.frame_window_ms' must be a finite number >= 0, got -5"):
        load_robot_config(path)


def test_messages_out_of_log_time_order_name_the_fix(tmp_path):
    """MCAP allows unsorted files (merged recordings); the reader reads file order and says how to sort."""
    path = tmp_path / "unsorted.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        channel = writer.register_channel("/skeleton", "json", writer.register_schema(schemas.FRAME_TRANSFORMS, "jsonschema", b"{}"))
        for t in (T0 + PERIOD, T0):
            data = {"transforms": [{"parent_frame_id": "camera", "child_frame_id": "torso", "translation": {"x": 1.0}}]}
            writer.add_message(channel, log_time=t, publish_time=t, data=json.dumps(data).encode())
        writer.finish()
    with pytest.raises(RetargetError, match=r"message 1: log time \d+ ns goes backwards .*`mcap sort FILE -o sorted.mcap`"):
        read_session(path)


FOXGLOVE_MSGS_FRAME_TRANSFORMS = """foxglove_msgs/FrameTransform[] transforms
================================================================================
MSG: foxglove_msgs/FrameTransform
builtin_interfaces/Time timestamp
string parent_frame_id
string child_frame_id
geometry_msgs/Vector3 translation
geometry_msgs/Quaternion rotation
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
"""


def test_foxglove_msgs_frame_transforms_in_ros2_cdr(tmp_path):
    """The Foxglove schema as a ROS 2 type (ros-foxglove-msgs) is read, not skipped as 'JSON only'."""
    positions = skeleton_of(truth(4))
    path = tmp_path / "foxglove_msgs.mcap"
    with open(path, "wb") as handle:
        writer = Ros2Writer(handle)
        schema = writer.register_msgdef(schemas.FOXGLOVE_ROS2_TRANSFORMS, FOXGLOVE_MSGS_FRAME_TRANSFORMS)
        for k in range(4):
            t = T0 + k * PERIOD
            transforms = [{"timestamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "parent_frame_id": "camera_depth_frame",
                           "child_frame_id": f"{joint}_1", "translation": dict(zip("xyz", map(float, positions[k, j]))),
                           "rotation": {"w": 1.0}} for j, joint in enumerate(SKELETON_JOINTS)]
            writer.write_message("/skeleton", schema, {"transforms": transforms}, log_time=t)
        writer.finish()
    session = read_session(path)
    assert session.skeleton_stream.schema == schemas.FOXGLOVE_ROS2_TRANSFORMS and session.skeleton_stream.encoding == "ros2msg"
    np.testing.assert_array_equal(session.positions, positions)


def test_json_of_ros2_messages_from_a_bridge(tmp_path):
    """rosbridge/foxglove_bridge JSON of TFMessage (parent in header.frame_id) and JointState is read;
    a nested skeleton is still recognised from header.frame_id."""
    def tf_message(t, child, parent, x):
        return {"transforms": [{"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": parent}, "child_frame_id": child,
                                "transform": {"translation": {"x": x, "y": 0.0, "z": 1.0}, "rotation": {"w": 1.0}}}]}

    def write(path, parent_of_neck):
        with open(path, "wb") as handle:
            writer = Writer(handle)
            writer.start()
            tf_channel = writer.register_channel("/tf", "json", writer.register_schema(schemas.TF_MESSAGE, "jsonschema", b"{}"))
            js_channel = writer.register_channel("/retarget/examples", "json", writer.register_schema(schemas.JOINT_STATE, "jsonschema", b"{}"))
            for k in range(3):
                t = T0 + k * PERIOD
                for j, (child, parent) in enumerate((("torso_1", "openni_depth_frame"), ("neck_1", parent_of_neck))):
                    data = json.dumps(tf_message(t, child, parent, float(k))).encode()
                    writer.add_message(tf_channel, log_time=t + j * 10_000, publish_time=t, data=data)
            example = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "name": ["/j1"], "position": [0.5]}
            writer.add_message(js_channel, log_time=T0 + PERIOD, publish_time=T0 + PERIOD, data=json.dumps(example).encode())
            writer.finish()

    write(tmp_path / "bridge.mcap", "openni_depth_frame")
    session = read_session(tmp_path / "bridge.mcap")
    assert session.frame_count == 3 and session.skeleton_stream.encoding == "json"
    np.testing.assert_array_equal(session.joint("neck")[:, 0], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(session.examples.frame_index, [1])
    write(tmp_path / "nested.mcap", "torso_1")  # a tree: the neck composed onto the torso (x: k + k, z: 1 + 1)
    nested = read_session(tmp_path / "nested.mcap")
    np.testing.assert_array_equal(nested.joint("neck"), [[2.0 * k, 0.0, 2.0] for k in range(3)])
