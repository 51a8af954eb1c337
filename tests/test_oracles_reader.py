"""The log reader's frame window, on a hand-written per-joint log (issue 14).

The file is written here with the ``mcap`` library itself (one JSON ``foxglove.FrameTransforms``
message per joint, as openni_tracker publishes), with log times chosen at the edges of the
documented rule (README "What it reads"): a frame collects consecutive messages until a joint
repeats or more than ``session.frame_window_ms`` (default 10 ms) has passed since the frame's
*first* message; the frame's time is that first message's log time. The expected frames are
written out by hand.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from retarget_cli.logs.reader import read_session
from retarget_cli.session import SKELETON_JOINTS

T0 = 1_000_000_000  # ns
MS = 1_000_000

# (log time offset in ns from T0, joint): one message each. Frames by hand (window 10 ms):
MESSAGES = [
    # frame 0 opens at 0 ms; the message at exactly 10 ms is inside the window (not "more than")
    (0, "head"), (2 * MS, "neck"), (4 * MS, "torso"), (6 * MS, "left_shoulder"), (8 * MS, "left_elbow"),
    (10 * MS, "left_hand"),
    # frame 1: joints frame 0 lacks, 20 ms after frame 0's first message: only the window splits them
    (20 * MS, "right_shoulder"), (22 * MS, "right_elbow"), (24 * MS, "right_hand"),
    # frame 2 opens at 40 ms; messages 3 ms apart: 49 ms is 9 ms after the first, in
    (40 * MS, "head"), (43 * MS, "neck"), (46 * MS, "torso"), (49 * MS, "left_shoulder"),
    # frame 3: 52 ms is 12 ms after frame 2's first message (but only 3 ms after its last): a new frame
    (52 * MS, "right_shoulder"), (53 * MS, "right_elbow"),
    # frame 4 opens at 80 ms; 10 ms + 1 ns after it is out: frame 5
    (80 * MS, "head"), (90 * MS + 1, "neck"),
]
FRAMES = [  # (first log time offset, joints)
    (0, {"head", "neck", "torso", "left_shoulder", "left_elbow", "left_hand"}),
    (20 * MS, {"right_shoulder", "right_elbow", "right_hand"}),
    (40 * MS, {"head", "neck", "torso", "left_shoulder"}),
    (52 * MS, {"right_shoulder", "right_elbow"}),
    (80 * MS, {"head"}),
    (90 * MS + 1, {"neck"}),
]


def _xyz(index: int) -> list[float]:
    """A distinct position per message (metres), so each reading can be traced to its message."""
    return [0.5 + 0.01 * index, -0.2 + 0.003 * index, 1.0 + 0.007 * index]


def _write(path: Path) -> None:
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        schema = writer.register_schema("foxglove.FrameTransforms", "jsonschema", b"{}")
        channel = writer.register_channel("/tf", "json", schema)
        for i, (dt, joint) in enumerate(MESSAGES):
            t = T0 + dt
            transform = {"timestamp": {"sec": t // 10**9, "nsec": t % 10**9}, "parent_frame_id": "openni_depth_frame",
                         "child_frame_id": f"{joint}_1", "translation": dict(zip("xyz", _xyz(i))),
                         "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
            writer.add_message(channel, log_time=t, publish_time=t,
                               data=json.dumps({"transforms": [transform]}).encode())
        writer.finish()


def test_frames_are_measured_from_their_first_message_with_the_window_edge_inclusive(tmp_path: Path) -> None:
    path = tmp_path / "per_joint.mcap"
    _write(path)
    session = read_session(path)
    np.testing.assert_array_equal(session.times_ns, [T0 + first for first, _ in FRAMES])
    names = list(session.joint_names)
    for k, (first, joints) in enumerate(FRAMES):
        present = {name for name in names if np.isfinite(session.positions[k, names.index(name)]).all()}
        assert present == joints, f"frame {k}"
    # Each reading is the position its own message carried.
    frame_of = {}
    for i, (dt, joint) in enumerate(MESSAGES):
        k = max(j for j, (first, _) in enumerate(FRAMES) if first <= dt)
        frame_of[i] = k
        np.testing.assert_allclose(session.positions[k, names.index(joint)], _xyz(i), rtol=0, atol=1e-12)
    assert set(names) <= set(SKELETON_JOINTS)


def test_a_log_without_a_skeleton_topic_says_what_was_looked_for_and_what_is_there(tmp_path: Path) -> None:
    """No skeleton topic and none asked for (README "What it reads": topics are found by schema): the
    one-line error names the skeleton schemas looked for and lists every topic with its schema and count."""
    from retarget_cli.errors import RetargetError

    path = tmp_path / "no_skeleton.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        joints = writer.register_channel("/joint_states", "json",
                                         writer.register_schema("foxglove.JointStates", "jsonschema", b"{}"))
        image = writer.register_channel("/camera/image", "json",
                                        writer.register_schema("foxglove.CompressedImage", "jsonschema", b"{}"))
        for k in range(3):
            data = json.dumps({"timestamp": {"sec": 1, "nsec": k}, "joints": [{"name": "/j1", "position": 0.1 * k}]})
            writer.add_message(joints, log_time=T0 + k * MS, publish_time=T0 + k * MS, data=data.encode())
        writer.add_message(image, log_time=T0, publish_time=T0, data=b"{}")
        writer.finish()
    with pytest.raises(RetargetError) as caught:
        read_session(path)
    # The skeleton schemas of README "What it reads": Foxglove's FrameTransforms (and FrameTransform)
    # and ROS 2's TFMessage and foxglove_msgs FrameTransforms.
    assert str(caught.value) == (
        f"{path}: no skeleton stream found: looked for a foxglove.FrameTransforms or foxglove.FrameTransform "
        "or tf2_msgs/msg/TFMessage or foxglove_msgs/msg/FrameTransforms topic; "
        "topics present: /joint_states (foxglove.JointStates, 3 messages), /camera/image (foxglove.CompressedImage, 1 message)"
    )


PERIOD = 33 * MS  # skeleton frame spacing; the example tolerance (default 10 ms) is well under it


def _examples_log(path: Path, example_times: list[int]) -> None:
    """Three whole-frame skeleton messages (T0, T0 + PERIOD, T0 + 2 PERIOD) and one
    ``foxglove.JointStates`` example per entry of ``example_times``, example m giving ``/j1`` the
    position ``0.1 * (m + 1)`` rad, written in the order given."""
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        skeleton = writer.register_channel("/skeleton", "json",
                                           writer.register_schema("foxglove.FrameTransforms", "jsonschema", b"{}"))
        examples = writer.register_channel("/retarget/examples", "json",
                                           writer.register_schema("foxglove.JointStates", "jsonschema", b"{}"))
        for f in range(3):
            t = T0 + f * PERIOD
            transforms = [{"parent_frame_id": "camera", "child_frame_id": joint, "translation": dict(zip("xyz", _xyz(f))),
                           "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}} for joint in ("torso", "head")]
            writer.add_message(skeleton, log_time=t, publish_time=t, data=json.dumps({"transforms": transforms}).encode())
        for m, t in enumerate(example_times):
            data = {"timestamp": {"sec": t // 10**9, "nsec": t % 10**9}, "joints": [{"name": "/j1", "position": 0.1 * (m + 1)}]}
            writer.add_message(examples, log_time=t, publish_time=t, data=json.dumps(data).encode())
        writer.finish()


def test_two_examples_with_equal_log_times_are_both_read(tmp_path: Path) -> None:
    """Only a *decrease* of log time is refused (README "What it reads"): two examples logged at the
    same instant (an operator confirming one pose twice) label the same frame and are both kept."""
    path = tmp_path / "equal_times.mcap"
    times = [T0, T0 + PERIOD, T0 + PERIOD, T0 + 2 * PERIOD]  # examples 1 and 2 share a log time
    _examples_log(path, times)
    examples = read_session(path).examples
    np.testing.assert_array_equal(examples.times_ns, times)
    np.testing.assert_array_equal(examples.frame_index, [0, 1, 1, 2])  # frame f is at T0 + f * PERIOD
    np.testing.assert_array_equal(examples.numbering(), [0, 1, 2, 3])
    assert examples.joint_names == ("/j1",)
    np.testing.assert_allclose(examples.targets[:, 0], [0.1, 0.2, 0.3, 0.4], rtol=0, atol=1e-15)


def test_an_example_logged_before_the_previous_one_is_refused_by_index_and_times(tmp_path: Path) -> None:
    """A log time that decreases on the example topic: the one-line error names the file, topic,
    message index, both log times and how to sort the file."""
    from retarget_cli.errors import RetargetError

    path = tmp_path / "backwards.mcap"
    _examples_log(path, [T0, T0 + 2 * PERIOD, T0 + PERIOD])  # message 2 is earlier than message 1
    with pytest.raises(RetargetError) as caught:
        read_session(path)
    assert str(caught.value) == (
        f"{path}: topic /retarget/examples message 2: log time {T0 + PERIOD} ns goes backwards "
        f"(previous message at {T0 + 2 * PERIOD} ns); MCAP allows unsorted files: "
        "`mcap sort FILE -o sorted.mcap` (MCAP CLI) writes them in log-time order"
    )


@pytest.mark.parametrize("setting, valid", [
    ("skeleton_topic", "foxglove.FrameTransforms, foxglove.FrameTransform, tf2_msgs/msg/TFMessage, "
                       "foxglove_msgs/msg/FrameTransforms"),
    ("example_topic", "foxglove.JointStates, sensor_msgs/msg/JointState"),
])
def test_a_named_topic_of_the_wrong_schema_names_it_and_the_valid_schemas(tmp_path: Path, setting, valid) -> None:
    """A topic the config names (session.skeleton_topic / example_topic) whose schema is not one the
    reader decodes for that role (README "What it reads") is one line: the topic, its schema, the valid ones."""
    import dataclasses

    from retarget_cli.config import SessionDefaults, load_robot_config
    from retarget_cli.errors import RetargetError

    path = tmp_path / "wrong_schema.mcap"
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        image = writer.register_channel("/camera/image", "json",
                                        writer.register_schema("foxglove.CompressedImage", "jsonschema", b"{}"))
        writer.add_message(image, log_time=T0, publish_time=T0, data=b"{}")
        writer.finish()
    herb = load_robot_config("herb")
    config = dataclasses.replace(herb, session=dataclasses.replace(SessionDefaults(), **{setting: "/camera/image"}))
    with pytest.raises(RetargetError) as caught:
        read_session(path, config)
    assert str(caught.value) == f"{path}: topic /camera/image has schema 'foxglove.CompressedImage'; valid: {valid}"
