"""Arm angles from skeletons (CONVENTIONS section 3), checked against the WAM's own DH kinematics.

Skeletons are built here from the Barrett DH table (CONVENTIONS section 2), independently of the
code under test: shoulder at frame 0, elbow d3 along z2, hand d5 along z4, mapped into the body
frame with HERB's R_0B and into a sensor frame the operator faces.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from retarget_cli.config import load_robot_config
from retarget_cli.session import SKELETON_JOINTS, Examples, Session
from retarget_cli.skeleton import BRANCH_HYSTERESIS, arm_angles, arm_angles_from_positions, operator_skeleton

HERB_LIMITS = np.array([[0.5416, 5.7416], [-2.0, 2.0], [-2.8, 2.8], [-0.9, 3.1],
                        [-4.76, 1.24], [-1.6, 1.6], [-3.0, 3.0]])
HERB_R0B = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
REFERENCE_FK = Path(__file__).resolve().parents[2] / "shared" / "reference" / "herb_wam_fk.json"
DH = [(0.0, -np.pi / 2, 0.0), (0.0, np.pi / 2, 0.0), (0.045, -np.pi / 2, 0.55), (-0.045, np.pi / 2, 0.0)]


def _dh(q: float, a: float, alpha: float, d: float) -> np.ndarray:
    """Standard DH T = Rz(q) Tz(d) Tx(a) Rx(alpha)."""
    cq, sq, ca, sa = np.cos(q), np.sin(q), np.cos(alpha), np.sin(alpha)
    return np.array([[cq, -sq * ca, sq * sa, a * cq], [sq, cq * ca, -cq * sa, a * sq], [0, sa, ca, d], [0, 0, 0, 1]])


def wam_arm_points(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and hand points ``(F, 3)`` in WAM frame 0 (shoulder at the origin) by DH FK."""
    elbows, hands = [], []
    for row in q:
        frames = [np.eye(4)]
        for qi, (a, alpha, d) in zip(row, DH):
            frames.append(frames[-1] @ _dh(qi, a, alpha, d))
        elbow = frames[2][:3, 2] * 0.55  # on the J3 axis, before the 0.045 elbow offset
        elbows.append(elbow)
        hands.append(elbow + 0.30 * frames[4][:3, 2])  # d5 along z4 (the forearm)
    return np.array(elbows), np.array(hands)


def skeleton_from_wam(q: np.ndarray, arm: str = "right", yaw: float = 0.3) -> np.ndarray:
    """(F, J, 3) sensor-frame skeleton whose ``arm`` points the way the WAM at ``q`` does."""
    return skeleton_from_points(*wam_arm_points(q), arm=arm, yaw=yaw)


def skeleton_from_points(elbow0: np.ndarray, hand0: np.ndarray, arm: str = "right", yaw: float = 0.3) -> np.ndarray:
    """(F, J, 3) skeleton with ``arm``'s elbow and hand at these frame-0 points (shoulder at 0)."""
    mirror = np.diag([1.0, -1.0 if arm == "left" else 1.0, 1.0])
    elbow_b, hand_b = elbow0 @ HERB_R0B @ mirror, hand0 @ HERB_R0B @ mirror  # R_0B^T p, then mirror y
    facing = np.array([[np.cos(np.pi + yaw), -np.sin(np.pi + yaw), 0], [np.sin(np.pi + yaw), np.cos(np.pi + yaw), 0], [0, 0, 1]])
    centre = np.array([2.0, 0.3, 0.1])
    side = -0.18 if arm == "right" else 0.18
    body = {
        "torso": [0, 0, 0], "neck": [0, 0, 0.25], "head": [0, 0, 0.45],
        "left_shoulder": [0, 0.18, 0.25], "right_shoulder": [0, -0.18, 0.25],
        "left_elbow": [0.05, 0.2, -0.05], "right_elbow": [0.05, -0.2, -0.05],
        "left_hand": [0.3, 0.2, -0.1], "right_hand": [0.3, -0.2, -0.1],
        "left_hip": [0, 0.1, -0.25], "right_hip": [0, -0.1, -0.25],
        "left_knee": [0, 0.1, -0.7], "right_knee": [0, -0.1, -0.7],
        "left_foot": [0, 0.1, -1.15], "right_foot": [0, -0.1, -1.15],
    }
    points = np.broadcast_to(np.array([body[n] for n in SKELETON_JOINTS], float), (len(elbow0), len(SKELETON_JOINTS), 3)).copy()
    shoulder = np.array([0.0, side, 0.25])
    points[:, SKELETON_JOINTS.index(f"{arm}_elbow")] = shoulder + elbow_b
    points[:, SKELETON_JOINTS.index(f"{arm}_hand")] = shoulder + hand_b
    return points @ facing.T + centre


def twin(q: np.ndarray) -> np.ndarray:
    return q * [1, -1, 1, 1] + [np.pi, 0, np.pi, 0]


def wrap(x: np.ndarray) -> np.ndarray:
    return np.mod(x + np.pi, 2 * np.pi) - np.pi


def within(q: np.ndarray, margin: float = 1e-12) -> np.ndarray:
    """Rows whose q1 (modulo 2 pi), q2, q3 (modulo 2 pi) and q4 are inside HERB's limits (+ margin)."""
    q1 = np.mod(q[:, 0], 2 * np.pi)
    lo, hi = HERB_LIMITS[:4, 0] - margin, HERB_LIMITS[:4, 1] + margin
    q3 = wrap(q[:, 2])
    return ((q1 >= lo[0]) & (q1 <= hi[0]) & (q[:, 1] >= lo[1]) & (q[:, 1] <= hi[1])
            & (q3 >= lo[2]) & (q3 <= hi[2]) & (q[:, 3] >= lo[3]) & (q[:, 3] <= hi[3]))


def decompose(points: np.ndarray, arm: str = "right", names=SKELETON_JOINTS, previous=None):
    return arm_angles_from_positions(points, names, arm=arm, base_rotation=HERB_R0B, limits=HERB_LIMITS, previous=previous)


def random_configs(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(*HERB_LIMITS[i], size=n) for i in range(4)])
    keep = (np.abs(np.sin(q[:, 1])) > 0.3) & (np.sin(q[:, 3]) > 0.3)
    return q[keep]


@pytest.mark.parametrize("arm", ["right", "left"])
def test_dh_round_trip_recovers_wam_angles_to_1e6(arm: str) -> None:
    q = random_configs(2000, seed=1)
    result = decompose(skeleton_from_wam(q, arm), arm)
    assert result.valid.all() and not result.labels_swapped
    error_self = np.abs(wrap(result.values - q)).max(axis=1)
    error_twin = np.abs(wrap(result.values - twin(q))).max(axis=1)
    # Same geometry: the recovered angles are q itself or its branch twin, to 1e-6.
    assert np.minimum(error_self, error_twin).max() < 1e-6
    # Where q's twin is clearly outside HERB's limits the branch is forced: it must be q itself.
    forced = ~within(twin(q), margin=BRANCH_HYSTERESIS)
    assert forced.sum() > 100
    assert error_self[forced].max() < 1e-6
    # Consecutive random frames keep their branch unless forced, never beyond the hysteresis.
    assert within(result.values, margin=BRANCH_HYSTERESIS).all()
    assert (result.values[:, 0] >= 0.5416 - BRANCH_HYSTERESIS).all() and (result.values[:, 0] <= 5.7416 + BRANCH_HYSTERESIS).all()


def test_single_frames_take_the_branch_within_limits() -> None:
    q = random_configs(300, seed=4)
    points = skeleton_from_wam(q)
    values = np.vstack([decompose(points[k:k + 1]).values for k in range(len(q))])
    assert within(values).all()  # a lone frame is never left outside when a branch fits
    only_q = ~within(twin(q))
    assert only_q.sum() > 20
    assert np.abs(wrap(values[only_q] - q[only_q])).max() < 1e-6


@pytest.mark.skipif(not REFERENCE_FK.is_file(), reason="shared/reference not checked out beside the repo")
def test_herb_reference_poses_from_pinocchio_decompose_to_their_joint_angles() -> None:
    # HERB's own URDF, FK by pinocchio (shared reference): link /wam(k+1) is DH frame k, so the upper
    # arm runs along z of /wam3 and the forearm along z of /wam5, in /wam_base (= frame 0).
    reference = json.loads(REFERENCE_FK.read_text())
    checked = 0
    for name, case in reference["configs"].items():
        if not case["within_urdf_limits"]:
            continue
        q = np.array(case["q"][:4])
        poses = {link: np.array(pose) for link, pose in case["poses"].items()}
        upper, fore = poses["/wam3"][:3, 2], poses["/wam5"][:3, 2]
        values = decompose(skeleton_from_points((0.55 * upper)[None], (0.55 * upper + 0.3 * fore)[None])).values[0]
        if np.sin(q[3]) < 0.25:  # straight elbow: the twist is unobservable, compare the rest
            values, q = values[[0, 1, 3]], q[[0, 1, 3]]
            assert np.abs(wrap(values - q)).max() < 1e-4, name
        else:
            error = min(np.abs(wrap(values - q)).max(), np.abs(wrap(values - twin(q[None])[0])).max())
            assert error < 1e-4, name
        checked += 1
    assert checked == 3


def test_anchors_of_conventions() -> None:
    # Hanging down: (pi, pi/2, *, 0); straight forward: (pi, 0, 0, 0); down and 36 deg out, forearm forward.
    hanging_q = np.array([[np.pi, np.pi / 2, 0.0, 0.0]])
    hanging = decompose(skeleton_from_wam(hanging_q)).values[0]
    assert np.allclose(hanging[[0, 1, 3]], [np.pi, np.pi / 2, 0.0], atol=1e-9)
    forward = decompose(skeleton_from_wam(np.array([[np.pi, 0.0, 0.0, 0.0]]))).values[0]
    assert np.allclose(forward, [np.pi, 0.0, 0.0, 0.0], atol=1e-9)
    # Built from body geometry directly, not from angles: upper arm down, 36 deg out to the right,
    # forearm forward. Body axes in the sensor frame for skeleton_from_wam's yaw of 0.3 rad.
    points = skeleton_from_wam(hanging_q).copy()
    shoulder = points[0, SKELETON_JOINTS.index("right_shoulder")]
    forward_b, left_b, up_b = np.array([-np.cos(0.3), -np.sin(0.3), 0]), np.array([np.sin(0.3), -np.cos(0.3), 0]), np.array([0, 0, 1.0])
    out = np.deg2rad(36.0)
    elbow = shoulder + 0.3 * (-np.sin(out) * left_b - np.cos(out) * up_b)
    points[0, SKELETON_JOINTS.index("right_elbow")] = elbow
    points[0, SKELETON_JOINTS.index("right_hand")] = elbow + 0.25 * forward_b
    values = decompose(points).values[0]
    assert np.allclose(values, [5.653, -np.pi / 2, 0.0, np.pi / 2], atol=3e-3)


def test_swapped_labels_are_detected_and_undone() -> None:
    q = random_configs(300, seed=2)
    points = skeleton_from_wam(q)
    swapped_names = tuple(n.replace("left_", "tmp_").replace("right_", "left_").replace("tmp_", "right_") for n in SKELETON_JOINTS)
    reference = decompose(points)
    result = decompose(points, names=swapped_names)
    assert result.labels_swapped and not reference.labels_swapped
    # every frame whose facing could be judged faced away before the exchange and faces the sensor after
    (note,) = [note for note in result.notes if "swapped" in note]
    found = re.fullmatch(r"left/right labels look swapped: x_b pointed away from the sensor in (\d+) of (\d+) "
                         r"frames; exchanged left_\*/right_\* labels", note)
    assert found and found[1] == found[2] and 0 < int(found[2]) <= 300
    assert np.allclose(result.values, reference.values, atol=1e-12)


def _path(frames: int) -> np.ndarray:
    """A smooth path from a forced region (twin outside limits) into one where both branches fit."""
    t = np.linspace(0.0, 1.0, frames)
    start, end = np.array([5.2, -1.0, 0.1, 1.0]), np.array([4.2, -1.2, 1.6, 1.4])
    return start + (end - start) * (0.5 - 0.5 * np.cos(np.pi * t))[:, None]


def test_branch_stays_continuous_along_a_path() -> None:
    q = _path(400)
    assert within(twin(q)).mean() > 0.5 and not within(twin(q[:1])).any()
    result = decompose(skeleton_from_wam(q))
    assert np.abs(wrap(result.values - q)).max() < 1e-6
    assert np.abs(wrap(np.diff(result.values, axis=0))).max() < 0.05


def test_path_through_the_shoulder_singularity_has_no_jump() -> None:
    # Upper arm swings from forward-up through straight forward (sin q2 = 0) to forward-down.
    q2 = np.linspace(-0.6, 0.6, 241)
    q = np.column_stack([np.full_like(q2, np.pi), q2, np.full_like(q2, 0.4), np.full_like(q2, 1.2)])
    result = decompose(skeleton_from_wam(q))
    assert result.shoulder_held.any()
    steps = np.abs(wrap(np.diff(result.values, axis=0)))
    assert steps.max() < 0.05  # no branch flip (pi) anywhere
    assert np.abs(wrap(result.values - q)).max() < 1e-6


def test_gaps_stay_gaps() -> None:
    q = _path(100)
    points = skeleton_from_wam(q)
    points[40:45, SKELETON_JOINTS.index("right_elbow")] = np.nan
    points[70, SKELETON_JOINTS.index("torso")] = np.nan  # and no hips either in that frame
    points[70, SKELETON_JOINTS.index("left_hip")] = np.nan
    result = decompose(points)
    gap = np.zeros(100, bool)
    gap[40:45] = gap[70] = True
    assert (result.valid == ~gap).all()
    assert np.isnan(result.values[gap]).all()
    assert np.abs(wrap(result.values[~gap] - q[~gap])).max() < 1e-6


def test_missing_neck_and_torso_fall_back_to_shoulders_and_hips() -> None:
    q = random_configs(50, seed=3)
    points = skeleton_from_wam(q)
    names = tuple(n for n in SKELETON_JOINTS if n not in ("neck", "torso"))
    keep = [SKELETON_JOINTS.index(n) for n in names]
    full = decompose(points).values
    result = decompose(points[:, keep], names=names)
    assert np.allclose(result.values, full, atol=1e-9)
    assert any("neck missing" in note for note in result.notes)


def test_chunked_decomposition_continues_from_previous() -> None:
    q = _path(300)
    points = skeleton_from_wam(q)
    whole = decompose(points).values
    first = decompose(points[:150]).values
    second = decompose(points[150:], previous=first[-1]).values
    assert np.allclose(np.vstack([first, second]), whole, atol=1e-12)


def test_arm_angles_on_session_uses_config_and_round_trips_operator_skeleton() -> None:
    config = load_robot_config("herb")
    x = _path(120)
    positions = operator_skeleton(x, arm=config.operator_arm, base_rotation=config.base_rotation,
                                  angle_offsets=config.angle_offsets, body_yaw=0.1 * np.sin(np.arange(120) / 20))
    session = Session(source="test", times_ns=np.arange(120, dtype=np.int64) * 33_333_333,
                      joint_names=SKELETON_JOINTS, positions=positions, examples=Examples.empty())
    result = arm_angles(session, config, HERB_LIMITS)
    assert result.values.shape == (120, 4) and result.valid.all()
    assert np.abs(wrap(result.values - x)).max() < 1e-9


def test_body_centred_coordinates_make_the_left_right_check_inconclusive() -> None:
    # MediaPipe-style world coordinates: origin between the hips, no sensor in front to judge by.
    q = random_configs(100, seed=6)
    points = skeleton_from_wam(q)
    hips = 0.5 * (points[:, SKELETON_JOINTS.index("left_hip")] + points[:, SKELETON_JOINTS.index("right_hip")])
    centred = points - hips[:, None, :]
    result = decompose(centred)
    assert not result.labels_swapped
    assert any("inconclusive" in note for note in result.notes)
    assert np.allclose(result.values, decompose(points).values, atol=1e-9)


def test_the_left_right_check_judges_each_frame_by_its_own_distance_from_the_spine() -> None:
    """Frames from a sensor 2 m in front are judged; frames whose origin lies only 0.1 m behind the
    operator's spine are not (below MIN_SENSOR_DISTANCE_M = 0.3 m), however many they are: one
    session with both is not swapped, and no frame is reported as facing away."""
    q = random_configs(80, seed=8)[:40]
    points = skeleton_from_wam(q)  # yaw 0.3: the operator's forward is Rz(pi + 0.3) e_x in the sensor frame
    forward = np.array([np.cos(np.pi + 0.3), np.sin(np.pi + 0.3), 0.0])
    shoulders = 0.5 * (points[:, SKELETON_JOINTS.index("left_shoulder")] + points[:, SKELETON_JOINTS.index("right_shoulder")])
    near = points - shoulders[:, None, :] + 0.1 * forward  # the origin 0.1 m behind the shoulders' midpoint
    mixed = np.concatenate([points[:10], near[10:]])  # 10 judged frames facing the sensor, 30 unjudged behind
    result = decompose(mixed)
    assert not result.labels_swapped
    assert not any("face away" in note or "swapped" in note or "inconclusive" in note for note in result.notes)
    np.testing.assert_allclose(result.values, decompose(points).values, atol=1e-9)  # a shift moves no angle
    # the premise: alone, the near frames cannot be judged
    assert any("inconclusive" in note for note in decompose(near[10:]).notes)


def test_joint_limits_are_judged_through_the_prior_not_on_raw_angles(tmp_path: Path) -> None:
    """Issue 19: a Panda's J4 is negative only and its prior maps the elbow with gain -1. Judged on the
    raw (positive) elbow angle against J4's limits every frame was 'outside'; through the prior only
    the frames whose -elbow leaves [-3.0, -0.07] are: here the 15 frames with an elbow of 0.03 rad."""
    config_path = tmp_path / "panda_like.yaml"
    config_path.write_text("extends: herb\npriors:\n  natural:\n    joints:\n      /j4: {elbow: -1.0}\n")
    config = load_robot_config(str(config_path))
    limits = np.array([[0.5416, 5.7416], [-2.0, 2.0], [-2.8, 2.8], [-3.0, -0.07], [-4.76, 1.24], [-1.6, 1.6], [-3.0, 3.0]])
    frames = 250
    X = np.tile([np.pi, 0.8, 0.2, 1.2], (frames, 1))
    X[100:115, 3] = 0.03  # elbow nearly straight: -0.03 rad on J4 is above its upper limit -0.07
    positions = operator_skeleton(X, config.operator_arm, config.base_rotation)
    session = Session(source="constructed", times_ns=np.arange(frames, dtype=np.int64) * 33_000_000,
                      joint_names=SKELETON_JOINTS, positions=positions, examples=Examples.empty(), robot="herb")
    result = arm_angles(session, config, limits)
    assert int(result.outside_limits.sum()) == 15
    assert result.outside_limits[100:115].all()
    assert any(note.startswith("15 frames outside the limits of J1..J4") for note in result.notes)
    np.testing.assert_allclose(result.values[:100], X[:100], atol=1e-9)  # the branch kept is the operator's own
