"""Which tracked user drives the robot: two simulated people in one openni-style stream.

The operator (user 1) and a bystander (user 2) are built with the project's human-arm model at
known places in the sensor frame and written with the mcap library as openni_tracker names them
(``<joint>_<user>``); the bystander is always tracked longer, so the old rule (most joint
readings) picked the wrong person. Expected frames and positions are the constructed arrays.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from mcap.writer import Writer
from typer.testing import CliRunner

from retarget_cli import cli
from retarget_cli.cli import app
from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs import schemas
from retarget_cli.logs.formats import ReadOptions
from retarget_cli.logs.reader import read_session
from retarget_cli.session import SKELETON_JOINTS
from retarget_cli.skeleton import SensorPlacement, operator_skeleton

T0 = 3_000_000_000
PERIOD = 33_333_333
FRAMES = 450
OPERATOR_FRAMES = np.arange(100, 400)  # the bystander is tracked in every frame: 450 > 300
EXAMPLE_FRAMES = (150, 250, 350)
HERB = load_robot_config("herb")


def _angles(frames: int) -> np.ndarray:
    t = np.arange(frames) / 30.0
    return np.stack([np.pi + 0.3 * np.sin(0.4 * t), 0.7 + 0.3 * np.sin(0.3 * t + 1.0),
                     0.1 * np.sin(0.2 * t), 1.0 + 0.3 * np.sin(0.5 * t)], axis=1)


def _person(lateral: float, yaw: float = 0.0, seed: int = 0) -> np.ndarray:
    """Positions (FRAMES, J, 3) of a person whose torso is ``lateral`` m to the side, turned ``yaw``."""
    X = _angles(FRAMES) if seed == 0 else _angles(FRAMES)[::-1].copy()
    return operator_skeleton(X, HERB.operator_arm, HERB.base_rotation, placement=SensorPlacement(lateral=lateral),
                             body_yaw=np.full(FRAMES, yaw))


def _write(path, people: dict[int, tuple[np.ndarray, np.ndarray]], examples=EXAMPLE_FRAMES):
    """people: user -> (positions (FRAMES, J, 3), frames tracked). One FrameTransforms message per frame."""
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start()
        skeleton = writer.register_channel("/skeleton", "json", writer.register_schema(
            schemas.FRAME_TRANSFORMS, "jsonschema", b"{}"))
        joints = writer.register_channel("/retarget/examples", "json", writer.register_schema(
            schemas.JOINT_STATES, "jsonschema", b"{}"))
        for f in range(FRAMES):
            t = T0 + f * PERIOD
            transforms = [{"parent_frame_id": "openni_depth_frame", "child_frame_id": f"{name}_{user}",
                           "translation": dict(zip("xyz", map(float, positions[f, j])))}
                          for user, (positions, tracked) in people.items() if f in tracked
                          for j, name in enumerate(SKELETON_JOINTS)]
            writer.add_message(skeleton, log_time=t, publish_time=t, data=json.dumps({"transforms": transforms}).encode())
            if f in examples:
                data = {"joints": [{"name": "/j2", "position": 0.3}]}
                writer.add_message(joints, log_time=t, publish_time=t, data=json.dumps(data).encode())
        writer.finish()
    return path


EVERY = np.arange(FRAMES)
AWAY_AT_EXAMPLES = np.setdiff1d(EVERY, np.concatenate([np.arange(f - 10, f + 11) for f in EXAMPLE_FRAMES]))
CASES = {
    # the bystander faces the sensor 1.5 m to the side: the operator is nearer the centre
    "centre": (dict(lateral=0.0), dict(lateral=1.5), EVERY, "nearest the centre"),
    # the bystander stands in the middle, side-on (walking past); the operator faces the sensor 0.8 m aside
    "facing": (dict(lateral=0.8), dict(lateral=0.0, yaw=np.pi / 2), EVERY, "facing the sensor"),
    # the bystander faces the sensor in the middle but is never tracked when the examples are given
    "examples": (dict(lateral=0.8), dict(lateral=0.0), AWAY_AT_EXAMPLES, "present at more of the examples"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bystander_tracked_longer_does_not_drive_the_robot(tmp_path, case):
    operator_at, bystander_at, bystander_frames, reason = CASES[case]
    operator, bystander = _person(**operator_at), _person(**bystander_at, seed=1)
    path = _write(tmp_path / "two.mcap", {1: (operator, OPERATOR_FRAMES), 2: (bystander, bystander_frames)})
    session = read_session(path)
    np.testing.assert_array_equal(session.times_ns, T0 + OPERATOR_FRAMES * PERIOD)
    np.testing.assert_array_equal(session.positions, operator[OPERATOR_FRAMES])
    note = [w for w in session.warnings if "several tracked users" in w]
    assert len(note) == 1 and f"using user 1 as the operator ({reason}); choose another with --user N" in note[0]
    assert f"user 2 ({bystander_frames.size} frames" in note[0]  # the evidence for each user is named
    if case == "centre":  # the bystander's torso is 1.5 m aside at 2.2 m: atan(1.5 / 2.2) = 34 degrees
        assert "0 deg off its axis" in note[0] and f"{np.degrees(np.arctan2(1.5, 2.2)):.0f} deg off its axis" in note[0]
    # The examples label the operator's frames (indices into the operator's own frames).
    assert session.examples.frame_index.tolist() == [f - 100 for f in EXAMPLE_FRAMES]


def test_user_option_chooses_the_operator_and_unknown_users_are_named(tmp_path, monkeypatch):
    operator, bystander = _person(0.0), _person(1.5, seed=1)
    path = _write(tmp_path / "two.mcap", {1: (operator, OPERATOR_FRAMES), 2: (bystander, EVERY)})
    chosen = read_session(path, options=ReadOptions(user=2))
    np.testing.assert_array_equal(chosen.positions, bystander)
    assert any("using user 2 as the operator, chosen with --user; left out users 1" in w for w in chosen.warnings)
    with pytest.raises(RetargetError, match=r"--user 7: .*topic /skeleton tracks no user 7; users: 1 \(300 frames\), "
                                            r"2 \(450 frames\)"):
        read_session(path, options=ReadOptions(user=7))
    # Through the command line: train --user 2 trains on the bystander's arm angles at the examples.
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    other = runner.invoke(app, ["train", "two.mcap", "--json", "--user", "2", "--out", "m2.yaml"])
    assert other.exit_code == 0, other.output
    X = _angles(FRAMES)
    names = ("shoulder_yaw", "shoulder_pitch", "upper_arm_twist", "elbow")
    np.testing.assert_allclose([[row[n] for n in names] for row in json.loads(other.stdout)["examples"]],
                               X[::-1][list(EXAMPLE_FRAMES)], atol=1e-6)
    # Replay of the --user 2 model reads user 2 again, and its retrain command says --user 2.
    replayed = runner.invoke(app, ["replay", "--model", "m2.yaml", "--out", "r.rrd", "--json", "--suggest-example", "5"])
    assert replayed.exit_code == 0, replayed.output
    payload = json.loads(replayed.stdout)
    assert any("using user 2 as the operator, chosen with --user" in e["text"] for e in payload["events"])
    assert "--user 2" in payload["suggested_examples"]["command"]
    monkeypatch.setattr(sys, "argv", ["retarget", "inspect", "two.mcap", "--user", "7"])
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    assert exit_info.value.code == 2


def test_a_users_centre_is_the_shoulder_midpoint_else_the_torso_never_the_neck():
    """The centre judged for "nearest the centre": shoulders' midpoint where both are seen, else the
    torso (derived by hand: per-axis median of 3 shoulder midpoints and 4 torso points)."""
    from retarget_cli.logs.operator import user_evidence

    index = {name: SKELETON_JOINTS.index(name) for name in ("left_shoulder", "right_shoulder", "torso", "neck")}
    positions = np.full((7, len(SKELETON_JOINTS), 3), np.nan)
    positions[:3, index["left_shoulder"]] = (2.0, 0.2, 1.0)
    positions[:3, index["right_shoulder"]] = (2.0, -0.2, 1.0)  # midpoint (2, 0, 1)
    positions[:, index["torso"]] = (2.0, 0.5, 0.8)
    positions[:, index["neck"]] = (2.0, 0.5, 1.3)
    times = np.arange(7, dtype=np.int64) * 33_000_000
    evidence = user_evidence(1, positions, times, readings=7 * 4, example_times_ns=np.zeros(0, np.int64),
                             tolerance_ns=50_000_000)
    # x: all 2; y: [0, 0, 0, .5, .5, .5, .5] -> 0.5; z: [1, 1, 1, .8, .8, .8, .8] -> 0.8
    np.testing.assert_allclose(evidence.centre, [2.0, 0.5, 0.8], atol=1e-12)
