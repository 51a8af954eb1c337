"""Robots: URDF loading, forward kinematics against references, limits, speed checks, errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
import yourdfpy
from scipy.spatial.transform import Rotation

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.robot import (
    CHUNK_FRAMES,
    clamp_to_limits,
    joint_limits,
    load_robot,
    rotation_to_quaternion_xyzw,
)
from retarget_cli.session import SKELETON_JOINTS
from retarget_cli.skeleton import angles_from_directions, arm_angles, body_frames

SHARED = Path(__file__).resolve().parents[2] / "shared"
REFERENCE = SHARED / "reference"
ROBOTS = ("herb", "iiwa14")


def _random_configurations(limits: np.ndarray, count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(limits[:, 0], limits[:, 1], (count, len(limits)))


def _config_with(tmp_path: Path, base: str = "herb", **overrides) -> Path:
    """A copy of a bundled config with some top-level keys replaced, written to tmp_path."""
    source = load_robot_config(base)
    raw = yaml.safe_load(source.path.read_text())
    raw["urdf"] = str(source.urdf)  # absolute: the copy lives elsewhere
    raw.update(overrides)
    path = tmp_path / f"{base}_variant.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.skipif(not REFERENCE.is_dir(), reason="shared/reference not checked out beside the repo")
def test_herb_fk_matches_pinocchio_reference_poses():
    reference = json.loads((REFERENCE / "herb_wam_fk.json").read_text())
    robot = load_robot(load_robot_config("herb"))
    assert list(robot.joint_names) == reference["joint_order"]
    for name, case in reference["configs"].items():
        poses = robot.forward_kinematics(np.array([case["q"]]))[0]
        for link, pose in case["poses"].items():
            np.testing.assert_allclose(poses[robot.link_names.index(link)], pose, atol=1e-5, err_msg=f"{name} {link}")
        np.testing.assert_allclose(poses[robot.link_names.index("/wam_tool")], case["toolplate"], atol=1e-5)


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_matches_yourdfpy_on_random_configurations(name):
    config = load_robot_config(name)
    robot = load_robot(config)
    model = yourdfpy.URDF.load(str(config.urdf), load_meshes=False)
    Q = _random_configurations(robot.limits, 50, seed=7)
    poses = robot.forward_kinematics(Q)
    assert poses.shape == (50, len(robot.link_names), 4, 4)
    for frame, q in enumerate(Q):
        model.update_cfg(dict(zip(robot.joint_names, q)))
        for k, link in enumerate(robot.link_names):
            np.testing.assert_allclose(poses[frame, k], model.get_transform(link, config.base_link), atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_translations_and_xyzw_quaternions_agree_with_poses(name):
    robot = load_robot(load_robot_config(name))
    Q = _random_configurations(robot.limits, 200, seed=3)
    poses = robot.forward_kinematics(Q)
    translations, quaternions = robot.link_translations_quaternions(Q)
    np.testing.assert_allclose(translations, poses[..., :3, 3], atol=1e-12)
    assert np.all(quaternions[..., 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=-1), 1.0, atol=1e-12)
    as_matrices = Rotation.from_quat(quaternions.reshape(-1, 4)).as_matrix()  # scipy: xyzw
    np.testing.assert_allclose(as_matrices.reshape(poses.shape[:2] + (3, 3)), poses[..., :3, :3], atol=1e-12)


def test_long_sessions_spanning_several_chunks_give_the_same_poses_as_single_frames():
    robot = load_robot(load_robot_config("herb"))
    Q = _random_configurations(robot.limits, 2 * CHUNK_FRAMES + 37, seed=11)
    poses = robot.forward_kinematics(Q)
    translations, quaternions = robot.link_translations_quaternions(Q)
    for frame in (0, CHUNK_FRAMES - 1, CHUNK_FRAMES, 2 * CHUNK_FRAMES + 36):
        single = robot.forward_kinematics(Q[frame : frame + 1])[0]
        np.testing.assert_array_equal(poses[frame], single)
        t, q = robot.link_translations_quaternions(Q[frame : frame + 1])
        np.testing.assert_array_equal(translations[frame], t[0])
        np.testing.assert_array_equal(quaternions[frame], q[0])


def test_matrix_to_xyzw_quaternion_matches_scipy_including_half_turns():
    rotations = Rotation.random(500, random_state=2)
    half_turns = Rotation.from_rotvec(np.pi * np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.6, 0.8, 0]]))
    matrices = np.concatenate([rotations.as_matrix(), half_turns.as_matrix(), np.eye(3)[None]])
    expected = Rotation.from_matrix(matrices).as_quat()  # xyzw
    expected = np.where(expected[:, 3:] < 0, -expected, expected)
    got = rotation_to_quaternion_xyzw(matrices)
    # at w = 0 both q and -q are canonical: compare the rotations they make
    np.testing.assert_allclose(Rotation.from_quat(got).as_matrix(), matrices, atol=1e-12)
    np.testing.assert_allclose(got[:500], expected[:500], atol=1e-12)


@pytest.mark.skipif(not REFERENCE.is_dir(), reason="shared/reference not checked out beside the repo")
def test_reference_urdf_with_missing_meshes_loads_and_matches_its_poses(tmp_path):
    config = load_robot_config(_config_with(tmp_path, urdf=str(REFERENCE / "herb_wam.urdf")))
    robot = load_robot(config)
    meshes = [v for v in robot.visuals if v.shape == "mesh"]
    assert len(meshes) == 8 and meshes[0].mesh.startswith("package://")
    reference = json.loads((REFERENCE / "herb_wam_fk.json").read_text())
    for case in reference["configs"].values():
        poses = robot.forward_kinematics(np.array([case["q"]]))[0]
        for link, pose in case["poses"].items():
            np.testing.assert_allclose(poses[robot.link_names.index(link)], pose, atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_light_joint_limits_equal_urdf_limits_without_importing_yourdfpy(name):
    code = (
        "import sys; from retarget_cli.config import load_robot_config; "
        "from retarget_cli.robot import joint_limits; "
        f"print(joint_limits(load_robot_config({name!r})).tolist()); "
        "assert 'yourdfpy' not in sys.modules and 'trimesh' not in sys.modules"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    light = np.array(json.loads(out))
    config = load_robot_config(name)
    np.testing.assert_array_equal(light, load_robot(config).limits)
    model = yourdfpy.URDF.load(str(config.urdf), load_meshes=False, build_scene_graph=False)
    by_name = {j.name: j.limit for j in model.robot.joints}
    np.testing.assert_array_equal(light, [[by_name[j].lower, by_name[j].upper] for j in config.arm_joints])


def test_herb_limits_carry_the_plus_pi_offset_on_j1():
    limits = joint_limits(load_robot_config("herb"))
    np.testing.assert_allclose(limits[0], [np.pi - 2.6, np.pi + 2.6], atol=1e-12)


def test_clamp_moves_only_out_of_range_values_and_reports_them():
    robot = load_robot(load_robot_config("herb"))
    Q = np.tile(robot.limits.mean(axis=1), (4, 1))
    Q[1, 1] = 2.5  # J2 above 2.0
    Q[2, 3] = -1.5  # J4 below -0.9
    Q[3, 0] = np.nan  # a gap stays a gap
    clamped, mask = robot.clamp(Q)
    assert mask.tolist() == [[False] * 7, [False, True] + [False] * 5, [False] * 3 + [True] + [False] * 3, [False] * 7]
    assert clamped[1, 1] == 2.0 and clamped[2, 3] == -0.9 and np.isnan(clamped[3, 0])
    np.testing.assert_array_equal(clamped[~mask & ~np.isnan(Q)], Q[~mask & ~np.isnan(Q)])
    same, _ = clamp_to_limits(Q, robot.limits)
    np.testing.assert_array_equal(same, clamped)


def test_fk_of_a_gap_frame_is_nan_and_leaves_other_frames_alone():
    robot = load_robot(load_robot_config("herb"))
    Q = _random_configurations(robot.limits, 3, seed=1)
    Q[1, 3] = np.nan
    poses = robot.forward_kinematics(Q)
    assert np.isfinite(poses[[0, 2]]).all()
    moved = robot.link_names.index("/wam4")  # the link /j4 turns
    assert np.isfinite(poses[1, :moved]).all()
    assert np.isnan(poses[1, moved, :3, :2]).all()  # its rotation is unknown, its axis is not
    assert np.isnan(poses[1, moved + 1 :, :3, 3]).all()  # every link beyond it has no position


# --------------------------------------------------------------------------- errors


def test_a_urdf_that_does_not_parse_is_a_one_line_error(tmp_path):
    """Malformed XML gives expat's reason and place: the unclosed ``<joint`` starts line 2, column 0."""
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>\n<joint")
    config = load_robot_config(_config_with(tmp_path, urdf=str(broken)))
    for load in (joint_limits, load_robot):
        with pytest.raises(RetargetError) as caught:
            load(config)
        assert str(caught.value) == f"{broken}: URDF does not parse (unclosed token: line 2, column 0)"


@pytest.mark.parametrize(("pattern", "replacement", "loads", "message"), [
    (r'lower="[^"]*"', 'lower="low"', (joint_limits,), "joint '/j1': <limit> lower/upper 'low'"),
    (r'lower="([^"]*)" upper="([^"]*)"', r'lower="\2" upper="\1"', (joint_limits, load_robot),
     "joint '/j1': <limit> lower 5.74159 must not exceed upper 0.541593"),
    (r'<axis xyz="[^"]*"', '<axis xyz="0 0 0"', (load_robot,), "joint '/j1' has axis [0.0, 0.0, 0.0]"),
])
def test_unusable_joint_limits_and_axes_are_one_line_errors(tmp_path, pattern, replacement, loads, message):
    """A limit that is not a number, a lower above the upper (clipping would pin every value to the
    upper bound) or a zero axis (NaN poses) name the URDF and the joint."""
    import re

    urdf = load_robot_config("herb").urdf
    edited = tmp_path / "edited.urdf"
    edited.write_text(re.sub(pattern, replacement, urdf.read_text(), count=1))
    config = load_robot_config(_config_with(tmp_path, urdf=str(edited)))
    for load in loads:
        with pytest.raises(RetargetError) as caught:
            load(config)
        assert str(caught.value).startswith(f"{edited}: ") and message in str(caught.value)


HERB_LINKS = "/wam_base, /wam1, /wam2, /wam3, /wam4, /wam5, /wam6, /wam7, /wam_tool"  # the URDF's, in its order
HERB_JOINTS = "/j1, /j2, /j3, /j4, /j5, /j6, /j7"  # its movable joints (/wam_tool_plate is fixed)

# (config overrides, the whole one-line message; <config> is the edited config, <urdf> HERB's URDF):
# a config naming what the URDF does not have, or naming it in the wrong order, lists what is valid.
CONFIG_MISMATCHES = [
    (dict(arm_joints=["/j1", "/j2", "/j3", "/j4", "/j5", "/j6", "/j9"],
          priors={"natural": {"joints": {j: {"constant": 0.0} for j in ["/j1", "/j2", "/j3", "/j4", "/j5", "/j6", "/j9"]}}}),
     f"<config>: joint '/j9' not in <urdf>; valid joints: {HERB_JOINTS}"),
    (dict(end_effector_link="/wam8"), f"<config>: end_effector_link '/wam8' not in <urdf>; valid links: {HERB_LINKS}"),
    (dict(base_link="/world"), f"<config>: base_link '/world' not in <urdf>; valid links: {HERB_LINKS}"),
    (dict(arm_joints=["/j2", "/j1", "/j3", "/j4", "/j5", "/j6", "/j7"]),
     f"<config>: 'arm_joints' must list the chain's joints base to tip: {HERB_JOINTS}"),
]


@pytest.mark.parametrize("index", range(len(CONFIG_MISMATCHES)))
def test_a_config_that_does_not_match_its_urdf_lists_the_valid_names(tmp_path, index):
    overrides, message = CONFIG_MISMATCHES[index]
    config = load_robot_config(_config_with(tmp_path, **overrides))
    expected = message.replace("<config>", str(config.path)).replace("<urdf>", str(config.urdf))
    for load in (joint_limits, load_robot):
        with pytest.raises(RetargetError) as caught:
            load(config)
        assert str(caught.value) == expected


# --------------------------------------------------------------------------- natural priors


def _unit(*v: float) -> np.ndarray:
    v = np.array(v, dtype=float)
    return v / np.linalg.norm(v)


def _rz(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _ry(a: float) -> np.ndarray:
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _operator_angles(u: np.ndarray, v: np.ndarray, R_0B: np.ndarray) -> np.ndarray:
    """WAM-spherical angles of upper arm ``u`` and forearm ``v`` (body frame), CONVENTIONS 3 steps 3-5."""
    a, b = R_0B @ u, R_0B @ v
    q1, q2 = np.arctan2(a[1], a[0]), np.arctan2(np.hypot(a[0], a[1]), a[2])
    b2 = (_rz(q1) @ _ry(q2)).T @ b
    return np.array([q1, q2, np.arctan2(b2[1], b2[0]), np.arccos(np.clip(b2[2], -1, 1))])


# (upper arm, forearm) of the operator's right arm in the body frame (x forward, y left, z up).
OPERATOR_POSES = [
    (_unit(1, -0.3, -0.2), _unit(0.3, 0.2, 1)),  # reaching forward, forearm raised
    (_unit(0.2, -1, -0.5), _unit(1, 0, 0.1)),  # upper arm out to the side, forearm forward
    (_unit(0.5, -0.2, -1), _unit(1, 0.4, 0.3)),  # upper arm down and forward, forearm across
    (_unit(0.6, 0.3, 0.5), _unit(0.2, 0.9, 0.1)),  # arm raised across the chest
    (_unit(0, 0, -1), _unit(1, 0, 0)),  # upper arm hanging down, elbow at 90 degrees, forearm forward
    (_unit(0, -np.sin(0.6283), -np.cos(0.6283)), _unit(1, 0, 0)),  # ... and 36 degrees out to the side
    (_unit(0, -1, 0), _unit(1, 0, 0)),  # upper arm horizontal out to the side, forearm forward
    (_unit(0.3, -0.2, -1), _unit(0.2, 1, 0.3)),  # hand in front of the chest
    (_unit(0.2, -0.1, 1), _unit(0.2, 0.3, 1)),  # arm raised overhead
]
SAMPLE_SESSION = Path(__file__).resolve().parents[1] / "sample_logs" / "herb_natural.mcap"
BUNDLED_CONFIGS = tuple(sorted(p.stem for p in load_robot_config("herb").path.parent.glob("*.yaml")))
#: A frame-to-frame change faster than this is a jump (a branch flip or wrap of J1/J3: pi in one
#: 33 ms frame is ~94 rad/s), not the operator's motion (the sample operator peaks near 3.5 rad/s).
JUMP_RAD_S = 10.0


def _robot_arm_directions(robot, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame directions ``(F, 3)`` of the robot's upper arm (J3 axis) and forearm (J5 axis) at ``Q``."""
    poses = robot.forward_kinematics(Q)
    body = robot.body_from_base[:3, :3]
    upper = poses[:, robot.link_names.index(robot.joint_links[2][1]), :3, 2]  # turns about the upper arm
    fore = poses[:, robot.link_names.index(robot.joint_links[4][1]), :3, 2]  # turns about the forearm
    return upper @ body.T, fore @ body.T


def _natural(config, x: np.ndarray) -> np.ndarray:
    prior = config.priors["natural"]
    return x @ prior.matrix.T + prior.bias


def _each_pose_alone(config, limits: np.ndarray):
    """``angles_from_directions`` of every ``OPERATOR_POSES`` entry as a lone frame (no branch history)."""
    results = [angles_from_directions(u[None], v[None], None, config.base_rotation, config.angle_offsets, limits)
               for u, v in OPERATOR_POSES]
    return (np.concatenate([getattr(r, key) for r in results])
            for key in ("values", "outside_limits", "shoulder_held", "twist_held"))


@pytest.mark.parametrize("name", ROBOTS)
def test_natural_prior_points_the_robot_arm_where_the_operator_points(name):
    """FK of the natural prior: the robot's upper arm (J3 axis) and forearm (J5 axis) point along the
    operator's, seen in the operator's body frame, for CONVENTIONS' decomposition and for the branch
    the decomposition actually reports within the robot's limits. Fails if a prior gain has the wrong
    sign or the mount (base_axes) and the robot's frame 0 disagree."""
    config = load_robot_config(name)
    robot = load_robot(config)
    limits = joint_limits(config)
    u, v = (np.array(side) for side in zip(*OPERATOR_POSES))
    conventions = np.array([_operator_angles(a, b, config.base_rotation) for a, b in OPERATOR_POSES])
    reported = next(_each_pose_alone(config, limits))
    for x in (conventions + config.angle_offsets, reported):
        upper, fore = _robot_arm_directions(robot, _natural(config, x))
        np.testing.assert_allclose(upper, u, atol=1e-9)
        np.testing.assert_allclose(fore, v, atol=1e-9)


def test_iiwa_mount_keeps_the_operators_usual_poses_inside_its_limits():
    """The iiwa's mount (A1 forward, base x left): arm hanging down, reaching forward, out to the
    side, across the chest, overhead all decompose within A1..A4's limits, away from the shoulder
    singularity; hanging down with the forearm forward is (A1, A2, A3, A4) = (90, -90, 0, -90) deg."""
    config = load_robot_config("iiwa14")
    limits = joint_limits(config)
    values, outside, shoulder_held, _ = _each_pose_alone(config, limits)
    q = _natural(config, values)
    assert not outside.any() and not shoulder_held.any()
    assert ((q >= limits[:, 0]) & (q <= limits[:, 1])).all()
    np.testing.assert_allclose(q[4, :4], np.radians([90.0, -90.0, 0.0, -90.0]), atol=1e-9)


@pytest.fixture(scope="module")
def sample_session():
    if not SAMPLE_SESSION.is_file():
        pytest.skip("sample_logs/herb_natural.mcap not generated yet")
    from retarget_cli.logs.reader import read_session

    return read_session(SAMPLE_SESSION)


@pytest.mark.parametrize("name", ROBOTS)
def test_natural_prior_points_the_robot_arm_along_the_sample_operators_arm(name, sample_session):
    """The same FK check on the sample session's tracked frames (every 7th, where neither q1 nor q3
    is held): the arm directions measured from the skeleton, not constructed ones."""
    config = load_robot_config(name)
    robot = load_robot(config)
    angles = arm_angles(sample_session, config, joint_limits(config))
    frames = np.flatnonzero(angles.valid & ~angles.shoulder_held & ~angles.twist_held)[::7]
    assert len(frames) > 400
    joint = {n: sample_session.positions[frames, sample_session.joint_names.index(n)] for n in SKELETON_JOINTS}
    frame, ok = body_frames(joint["neck"], joint["torso"], joint["left_shoulder"], joint["right_shoulder"])
    assert ok.all()
    u = np.einsum("fji,fj->fi", frame, joint["right_elbow"] - joint["right_shoulder"])  # R_b^T d
    v = np.einsum("fji,fj->fi", frame, joint["right_hand"] - joint["right_elbow"])
    upper, fore = _robot_arm_directions(robot, _natural(config, angles.values[frames]))
    np.testing.assert_allclose(upper, u / np.linalg.norm(u, axis=1)[:, None], atol=1e-9)
    np.testing.assert_allclose(fore, v / np.linalg.norm(v, axis=1)[:, None], atol=1e-9)


@pytest.mark.parametrize("name", BUNDLED_CONFIGS)
def test_natural_prior_keeps_the_sample_operator_within_limits_without_jumps(name, sample_session):
    """Every bundled robot follows the same operator: the natural prior of the sample session's arm
    angles (decomposed for that robot's mount and limits) is within the robot's limits in at least
    90% of the tracked frames, and its clamped trajectory never jumps (faster than JUMP_RAD_S)
    between consecutive tracked frames. The upright iiwa failed both (3250 of 3607 frames clamped,
    126 rad/s: A1/A2 flipping between their limits with the arm hanging down)."""
    config = load_robot_config(name)
    limits = joint_limits(config)
    angles = arm_angles(sample_session, config, limits)
    q = _natural(config, angles.values)
    tracked = angles.valid
    inside = ((q >= limits[:, 0] - 1e-9) & (q <= limits[:, 1] + 1e-9)).all(axis=1)
    assert np.count_nonzero(inside & tracked) >= 0.9 * np.count_nonzero(tracked)
    clamped, _ = clamp_to_limits(q, limits)
    steps = tracked[1:] & tracked[:-1]  # a tracking gap in between is not a step
    speed = np.abs(np.diff(clamped, axis=0)).max(axis=1) / np.diff(sample_session.times_ns * 1e-9)
    assert speed[steps].max() < JUMP_RAD_S, f"{name}: {speed[steps].max():.1f} rad/s at frame {np.argmax(np.where(steps, speed, 0)) + 1}"


@pytest.mark.parametrize(
    "q4, upper, fore",
    [
        ((np.pi, np.pi / 2, 0.0, 0.0), (0, 0, -1), (0, 0, -1)),  # arm hanging down
        ((np.pi, 0.0, 0.0, 0.0), (1, 0, 0), (1, 0, 0)),  # arm straight forward
        # upper arm down and 36 degrees out to the (right) side, elbow at 90 degrees, forearm forward
        ((5.653, -np.pi / 2, 0.0, np.pi / 2), (0, -np.sin(0.6283), -np.cos(0.6283)), (1, 0, 0)),
    ],
)
def test_herb_anchor_poses_of_conventions_point_the_arm_as_described(q4, upper, fore):
    robot = load_robot(load_robot_config("herb"))
    pose = robot.forward_kinematics(np.array([list(q4) + [0.0, 0.0, 0.0]]))[0]
    body = robot.body_from_base[:3, :3]
    np.testing.assert_allclose(body @ pose[robot.link_names.index("/wam3"), :3, 2], upper, atol=2e-3)
    np.testing.assert_allclose(body @ pose[robot.link_names.index("/wam5"), :3, 2], fore, atol=2e-3)
    shoulder = robot.body_from_base @ pose[robot.link_names.index("/wam2")]
    np.testing.assert_allclose(shoulder[:3, 3], 0.0, atol=1e-12)  # the shoulder sits at the body origin


# --------------------------------------------------------------------------- other URDFs

SYNTHETIC_URDF = """<?xml version="1.0"?>
<robot name="odd">
  <link name="base"/><link name="l2"/><link name="mount"/><link name="l3"/>
  <link name="l4"/><link name="l5"/><link name="tip"/><link name="camera"/><link name="lens"/>
  <link name="l1">
    <visual><geometry><mesh filename="package://nowhere/l1.stl" scale="2 2 2"/></geometry></visual>
  </link>
  <joint name="yaw" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0 0.2" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="pitch" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.05 0.3" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="bolt" type="fixed"><parent link="l2"/><child link="mount"/>
    <origin xyz="0 0 0.1" rpy="1.5707963267948966 0 0.4"/></joint>
  <joint name="slide" type="prismatic"><parent link="mount"/><child link="l3"/>
    <origin xyz="0.02 0 0" rpy="0 0 0"/><axis xyz="0.6 0.8 0"/><limit lower="-0.2" upper="0.3"/></joint>
  <joint name="passive" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.1" rpy="0 0.3 0"/><axis xyz="1 0 0"/><limit lower="0.5" upper="1.0"/></joint>
  <joint name="roll" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0.6 -0.8 1.7"/><limit lower="-3" upper="3"/></joint>
  <joint name="flange" type="fixed"><parent link="l5"/><child link="tip"/><origin xyz="0 0 0.05"/></joint>
  <joint name="cam" type="fixed"><parent link="l2"/><child link="camera"/><origin xyz="0.05 0 0" rpy="0 1 0"/></joint>
  <joint name="cam_lens" type="fixed"><parent link="camera"/><child link="lens"/><origin xyz="0 0 0.02"/></joint>
</robot>
"""


def _synthetic_config(tmp_path: Path) -> Path:
    (tmp_path / "odd.urdf").write_text(SYNTHETIC_URDF)
    joints = ["yaw", "pitch", "slide", "roll"]
    raw = {
        "name": "odd", "urdf": "odd.urdf", "base_link": "base", "end_effector_link": "tip",
        "arm_joints": joints, "operator": {"base_axes": {"x": "forward", "y": "left", "z": "up"}},
        "priors": {"natural": {"joints": {j: {"constant": 0.0} for j in joints}}},
    }
    path = tmp_path / "odd.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_general_urdf_axes_prismatic_fixed_and_held_joints_match_yourdfpy(tmp_path):
    """Non-z axes (a revolute one not of unit length: URDF rotations normalise it), a prismatic and a continuous joint, fixed joints inside the chain and
    hanging off it, and a movable joint the config does not drive (held at the limit nearest 0)."""
    config = load_robot_config(_synthetic_config(tmp_path))
    robot = load_robot(config)
    assert robot.link_names == ("base", "l1", "l2", "mount", "l3", "l4", "l5", "tip", "camera", "lens")
    assert robot.link_parents == (-1, 0, 1, 2, 3, 4, 5, 6, 2, 8)
    assert robot.notes == ("joint passive is not in arm_joints: held at 0.5",)
    assert robot.limits[0].tolist() == [-np.inf, np.inf] and robot.limits[2].tolist() == [-0.2, 0.3]
    assert [(v.link, v.shape, v.size, v.mesh) for v in robot.visuals] == [
        ("l1", "mesh", (2.0, 2.0, 2.0), "package://nowhere/l1.stl")
    ]
    model = yourdfpy.URDF.load(str(config.urdf), load_meshes=False)
    Q = np.random.default_rng(5).uniform([-6, -2, -0.2, -3], [6, 2, 0.3, 3], (40, 4))
    poses = robot.forward_kinematics(Q)
    translations, quaternions = robot.link_translations_quaternions(Q)
    for frame, q in enumerate(Q):
        model.update_cfg({**dict(zip(robot.joint_names, q)), "passive": 0.5})
        for k, link in enumerate(robot.link_names):
            np.testing.assert_allclose(poses[frame, k], model.get_transform(link, "base"), atol=1e-9)
    rotations = Rotation.from_quat(quaternions.reshape(-1, 4)).as_matrix().reshape(poses.shape[:2] + (3, 3))
    np.testing.assert_allclose(rotations, poses[..., :3, :3], atol=1e-12)
    np.testing.assert_allclose(translations, poses[..., :3, 3], atol=1e-12)


def test_a_held_continuous_joint_without_a_limit_element_is_held_at_zero(tmp_path):
    """URDF: a continuous joint needs no <limit>; one the config does not drive is held at 0, unlimited."""
    held = ('<joint name="passive" type="continuous"><parent link="l3"/><child link="l4"/>\n'
            '    <origin xyz="0 0 0.1" rpy="0 0.3 0"/><axis xyz="1 0 0"/></joint>')
    text = re.sub(r'<joint name="passive".*?</joint>', held, SYNTHETIC_URDF, flags=re.S)
    assert "<limit" not in text.split('name="passive"')[1].split("</joint>")[0]
    config_path = _synthetic_config(tmp_path)
    (tmp_path / "odd.urdf").write_text(text)
    robot = load_robot(load_robot_config(config_path))
    assert robot.notes == ("joint passive is not in arm_joints: held at 0",)


def _synthetic_variant(tmp_path: Path, replacements: dict[str, str], joints: list[str] | None = None):
    """The synthetic robot with some joints rewritten (``{joint name: its whole new <joint>}``)."""
    config_path = _synthetic_config(tmp_path)
    text = SYNTHETIC_URDF
    for name, element in replacements.items():
        text, count = re.subn(rf'<joint name="{name}".*?</joint>', element, text, flags=re.S)
        assert count == 1, name
    (tmp_path / "odd.urdf").write_text(text)
    if joints is not None:
        raw = yaml.safe_load(config_path.read_text())
        raw["arm_joints"] = joints
        raw["priors"]["natural"]["joints"] = {j: {"constant": 0.0} for j in joints}
        config_path.write_text(yaml.safe_dump(raw))
    return load_robot_config(config_path)


def test_continuous_joints_with_a_limit_element_and_joints_without_one_are_unlimited(tmp_path):
    """URDF: a continuous joint has no position limits even when it carries <limit lower upper> (only
    effort and velocity apply); robot.py documents a joint without <limit> as [-inf, inf] too."""
    yaw = ('<joint name="yaw" type="continuous"><parent link="base"/><child link="l1"/>'
           '<origin xyz="0.1 0 0.2" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/>'
           '<limit lower="-1" upper="1" effort="10" velocity="2"/></joint>')
    passive = ('<joint name="passive" type="continuous"><parent link="l3"/><child link="l4"/>'
               '<origin xyz="0 0 0.1" rpy="0 0.3 0"/><axis xyz="1 0 0"/>'
               '<limit lower="0.5" upper="1.0" effort="10" velocity="2"/></joint>')
    roll = ('<joint name="roll" type="revolute"><parent link="l4"/><child link="l5"/>'
            '<origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0.6 -0.8 1.7"/></joint>')
    config = _synthetic_variant(tmp_path, {"yaw": yaw, "passive": passive, "roll": roll})
    expected = [[-np.inf, np.inf], [-2.0, 2.0], [-0.2, 0.3], [-np.inf, np.inf]]  # yaw, pitch, slide, roll
    assert joint_limits(config).tolist() == expected
    robot = load_robot(config)
    assert robot.limits.tolist() == expected
    # The continuous joint the config does not drive is held at 0, not at its <limit>'s 0.5.
    assert robot.notes == ("joint passive is not in arm_joints: held at 0",)


def test_an_arm_joint_off_the_chain_lists_every_movable_chain_joint(tmp_path):
    """A joint that exists but hangs off the base -> tip chain: the error lists the chain's movable
    joints, base to tip (fixed joints left out), so the user can pick one."""
    cam = ('<joint name="cam" type="revolute"><parent link="l2"/><child link="camera"/>'
           '<origin xyz="0.05 0 0" rpy="0 1 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>')
    config = _synthetic_variant(tmp_path, {"cam": cam}, joints=["yaw", "pitch", "cam", "roll"])
    # By hand from SYNTHETIC_URDF: base -yaw- l1 -pitch- l2 -bolt(fixed)- mount -slide- l3 -passive- l4
    # -roll- l5 -flange(fixed)- tip.
    message = (f"{config.path}: arm joint 'cam' is not on the chain base -> tip; "
               "valid joints: yaw, pitch, slide, passive, roll")
    for load in (joint_limits, load_robot):
        with pytest.raises(RetargetError) as caught:
            load(config)
        assert str(caught.value) == message


@pytest.mark.parametrize("name", ["herb", "iiwa14"])
def test_the_loaded_robot_carries_its_configs_joint_speed_limit(name):
    """replay's speed check reads the robot's max_joint_speed: the config file's limits.max_joint_speed
    (rad/s), read here from the YAML itself."""
    raw = yaml.safe_load((Path(__file__).resolve().parents[1] / "configs" / f"{name}.yaml").read_text())
    assert load_robot(load_robot_config(name)).max_joint_speed == raw["limits"]["max_joint_speed"]


def test_errors_quoting_urdf_names_stay_short(tmp_path):
    """A URDF with a 100,000-character link name and 400 other links: the error that lists the valid
    links and the one that quotes the long name stay within a few hundred characters (issue 20)."""
    from retarget_cli.robot import check_urdf

    long_name = "L" * 100_000
    links = "".join(f'<link name="link_{k:03d}_{"x" * 40}"/>' for k in range(400))
    urdf = tmp_path / "many.urdf"
    urdf.write_text(f'<robot name="r"><link name="{long_name}"/>{links}</robot>')
    with pytest.raises(RetargetError) as listed:
        check_urdf(load_robot_config(_config_with(tmp_path, urdf=str(urdf))))
    assert "valid links: LLL" in str(listed.value) and len(str(listed.value)) < 1000
    urdf.write_text(f'<robot name="r"><link name="{long_name}"/><link name="{long_name}"/></robot>')
    with pytest.raises(RetargetError, match="is defined twice") as twice:
        check_urdf(load_robot_config(_config_with(tmp_path, urdf=str(urdf))))
    assert len(str(twice.value)) < 1000


@pytest.mark.parametrize("edit, message", [
    (('<origin xyz="0 0 0"', '<origin xyz="1e308 0 0"'), r"<origin xyz> is '1e308 0 0': its components must be within \+-1e\+06 \(metres\)"),
    (('<cylinder radius="0.09" length="0.10"/>', '<box size="1e300 1 1"/>'), r"<box size> is '1e300 1 1': at most 1e\+06 metres"),
])
def test_urdf_numbers_that_float32_cannot_hold_are_refused(tmp_path, edit, message):
    """Finite but huge origins and sizes (1e308 m) would be infinite in the recording's float32."""
    from retarget_cli.robot import check_urdf

    text = (Path(load_robot_config("herb").urdf)).read_text()
    assert edit[0] in text
    urdf = tmp_path / "huge.urdf"
    urdf.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(RetargetError, match=message):
        check_urdf(load_robot_config(_config_with(tmp_path, urdf=str(urdf))))
