"""The replay summary against a hand-built trajectory that combines clamping, gaps and speeds (issue 14).

The expected numbers are worked out in the test with plain Python over the frames (hold each gap,
clip, difference): the held frames of a gap repeat a clamped pose but are not clamping events,
speeds and accelerations are of the commanded (held and clamped) trajectory, and the jump that
ends a gap is told apart from tracked motion.
"""

from __future__ import annotations

import numpy as np
import pytest

from retarget_cli.replay import plan_replay

JOINTS = ("/j1", "/j2")
LIMITS = np.array([[-1.0, 1.0], [-0.5, 0.5]])
MAX_SPEED = 4.0
# Non-uniform frame times (ns): 10 ms steps, one 20 ms step (2 -> 3), one 5 ms step (8 -> 9).
TIMES = np.array([0, 10, 20, 40, 50, 60, 70, 80, 90, 95, 105, 115], dtype=np.int64) * 1_000_000
NAN = np.nan
# Raw predictions (F, 2): frame 3 asks /j1 far above its limit (5.0 -> clamped to 1.0, and /j2 too);
# frames 4..6 are a gap right after it (held: they repeat the clamped pose); frame 7 resumes low.
RAW = np.array([
    [0.00, 0.00],
    [0.02, 0.01],
    [0.10, 0.02],
    [5.00, 0.90],   # both joints clamped
    [NAN, NAN],     # gap of 3 frames, held at frame 3's commanded pose
    [NAN, NAN],
    [NAN, NAN],
    [0.30, -0.10],  # resumes: the held pose snaps here
    [0.35, -0.60],  # /j2 clamped at its lower limit
    [0.40, -0.20],
    [0.45, -0.20],
    [0.50, -0.20],
])


def oracle():
    """Commanded trajectory, masks and rates by a plain loop (independent of replay.py)."""
    F, n = RAW.shape
    valid = [bool(np.isfinite(row).all()) for row in RAW]
    held, last = [], None
    first_valid = next(i for i in range(F) if valid[i])
    for k in range(F):
        if valid[k]:
            last = RAW[k]
        held.append(RAW[first_valid] if last is None else last)
    commanded = np.array([[min(max(v, LIMITS[j, 0]), LIMITS[j, 1]) for j, v in enumerate(row)] for row in held])
    clamped = np.array([[valid[k] and not (LIMITS[j, 0] <= RAW[k, j] <= LIMITS[j, 1]) for j in range(n)] for k in range(F)])
    t = (TIMES - TIMES[0]) * 1e-9
    speed = np.array([(commanded[k + 1] - commanded[k]) / (t[k + 1] - t[k]) for k in range(F - 1)])
    mid = [(t[k] + t[k + 1]) / 2 for k in range(F - 1)]
    accel = np.array([(speed[k + 1] - speed[k]) / (mid[k + 1] - mid[k]) for k in range(F - 2)])
    return np.array(valid), commanded, clamped, speed, accel


def _plan():
    return plan_replay(TIMES, {"final": RAW}, JOINTS, LIMITS, MAX_SPEED, "final", examples=2)


def test_commanded_trajectory_holds_gaps_then_clamps() -> None:
    valid, commanded, clamped, speed, accel = oracle()
    main = _plan().main
    np.testing.assert_array_equal(main.valid, valid)
    np.testing.assert_allclose(main.commanded, commanded, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(main.clamped, clamped)
    np.testing.assert_allclose(main.speed, speed, rtol=1e-12)
    np.testing.assert_allclose(main.accel, accel, rtol=1e-12)


def test_clamp_counts_exclude_held_gap_frames() -> None:
    summary = _plan().summary
    # Clamped where the prediction itself was outside: frame 3 (both joints) and frame 8 (/j2);
    # the gap frames 4..6 repeat frame 3's clamped pose but are held, not clamped.
    assert summary.clamped_frames == 2
    assert summary.clamped_joints == {"/j1": 1, "/j2": 2}
    assert summary.frames == 12 and summary.valid_frames == 9 and summary.examples == 2
    assert summary.duration_s == pytest.approx(0.115)


def test_speeds_and_accelerations_come_from_the_clamped_trajectory() -> None:
    valid, commanded, clamped, speed, accel = oracle()
    summary = _plan().summary
    # Commanded by hand: frame 3 is (1.0, 0.5) (asked 5.0, 0.9), held through frames 4..6, then
    # (0.3, -0.1). The largest step is that snap, 10 ms: /j1 -70 rad/s, /j2 -60 rad/s; from the
    # unclamped pose it would be -470 rad/s, and the step 2 -> 3 245 rad/s instead of 45.
    np.testing.assert_allclose(_plan().main.speed[2], [45.0, 24.0], rtol=1e-12)
    np.testing.assert_allclose(_plan().main.speed[6], [-70.0, -60.0], rtol=1e-12)
    assert summary.peak_speed.value == pytest.approx(70.0, rel=1e-12)
    assert (summary.peak_speed.joint, summary.peak_speed.frame) == ("/j1", 7)
    assert summary.peak_speed.time_s == pytest.approx(0.080)  # frame 7 is at 80 ms
    assert summary.peak_speed.after_gap == 3  # labelled: the snap ending a 3-frame gap
    peak_accel = np.abs(accel).max()
    row, col = np.unravel_index(np.argmax(np.abs(accel)), accel.shape)
    assert summary.peak_accel.value == pytest.approx(peak_accel, rel=1e-12)
    assert (summary.peak_accel.joint, summary.peak_accel.frame) == (JOINTS[col], row + 1)
    # Fast steps (> 4 rad/s in any joint): 1->2 (8), 2->3 (45), the snap 6->7, 7->8 (/j2 to its
    # clamped -0.5: 40), 8->9 (60 over 5 ms), 9->10 and 10->11 (/j1 5 rad/s): 7, one after the gap.
    fast_by_hand = sum(1 for k in range(len(speed)) if (np.abs(speed[k]) > MAX_SPEED).any())
    assert summary.fast_frames == fast_by_hand == 7
    assert summary.fast_frames_after_gap == 1


def test_the_jump_ending_a_gap_is_left_out_of_tracked_peaks() -> None:
    valid, commanded, clamped, speed, accel = oracle()
    summary = _plan().summary
    # Tracked steps: both ends tracked (0-1, 1-2, 2-3, 7-8, 8-9, 9-10, 10-11); the snap 6 -> 7 is not.
    tracked = [k for k in range(len(speed)) if valid[k] and valid[k + 1]]
    assert tracked == [0, 1, 2, 7, 8, 9, 10]
    # By hand: /j2 from its clamped -0.5 to -0.2 over the 5 ms step 8 -> 9 is 60 rad/s (unclamped: 80).
    assert summary.peak_speed_tracked.value == pytest.approx(60.0, rel=1e-12)
    assert (summary.peak_speed_tracked.frame, summary.peak_speed_tracked.joint) == (9, "/j2")
    assert summary.peak_speed_tracked.after_gap == 0
    # Accelerations over three consecutive tracked frames only.
    rows = [k for k in range(len(accel)) if valid[k] and valid[k + 1] and valid[k + 2]]
    best_a = max(((abs(accel[k, j]), k, j) for k in rows for j in range(2)))
    assert summary.peak_accel_tracked.value == pytest.approx(best_a[0], rel=1e-12)
    assert (summary.peak_accel_tracked.frame, summary.peak_accel_tracked.joint) == (best_a[1] + 1, JOINTS[best_a[2]])
    assert _plan().main.after_gap.tolist() == [0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 0]


def test_without_a_clamped_pose_in_the_gap_only_the_tracked_clamp_counts() -> None:
    plan = plan_replay(TIMES, {"final": np.where(np.arange(12)[:, None] == 3, 0.2, RAW)}, JOINTS, LIMITS,
                       MAX_SPEED, "final")
    summary = plan.summary
    # Frame 3 now asks (0.2, 0.2), inside the limits: the only clamp is /j2 at frame 8. The snap to
    # (0.3, -0.1) is 10 and 30 rad/s; the peak is 8 -> 9, /j2 0.3 rad in 5 ms = 60 rad/s.
    assert summary.clamped_frames == 1 and summary.clamped_joints == {"/j2": 1}
    assert summary.peak_speed.value == pytest.approx(60.0, rel=1e-12)
    assert summary.peak_speed.frame == 9 and summary.peak_speed.after_gap == 0


# ----------------------------------------------------------------------------- edges (mutation survivors)


def test_nearest_frames_by_hand_with_ties_to_the_earlier_frame() -> None:
    from retarget_cli.replay import nearest_frames

    frames = np.array([0, 10, 20, 30], dtype=np.int64)
    got = nearest_frames(frames, np.array([-5, 0, 4, 5, 6, 15, 29, 30, 99], dtype=np.int64))
    assert got.tolist() == [0, 0, 0, 0, 1, 1, 3, 3, 3]  # 5 and 15 are ties: the earlier frame
    two = np.array([0, 10], dtype=np.int64)
    assert nearest_frames(two, np.array([-1, 6, 50], dtype=np.int64)).tolist() == [0, 1, 1]
    assert nearest_frames(np.array([7], dtype=np.int64), np.array([0, 7, 9], dtype=np.int64)).tolist() == [0, 0, 0]


def test_summary_json_names_each_number() -> None:
    summary = _plan().summary
    d = summary.as_dict()
    assert d["peak_joint_speed"]["value"] == summary.peak_speed.value
    assert d["peak_joint_acceleration"]["value"] == summary.peak_accel.value
    assert d["peak_joint_speed_tracked"]["value"] == summary.peak_speed_tracked.value
    assert d["peak_joint_acceleration_tracked"]["value"] == summary.peak_accel_tracked.value
    assert (d["clamped_frames"], d["clamped_joints"]) == (2, {"/j1": 1, "/j2": 2})
    assert (d["frames_faster_than_max_joint_speed"], d["frames_faster_after_tracking_gap"]) == (7, 1)
    assert (d["frames"], d["valid_frames"], d["examples"], d["max_joint_speed"]) == (12, 9, 2, 4.0)


def test_floor_height_uses_either_foot() -> None:
    from retarget_cli.replay import floor_height

    pose = (np.eye(3), np.array([0.0, 0.0, 1.0]))
    positions = np.array([[[0.0, 0.0, -0.9], [0.5, 0.0, 0.3]]] * 3)
    assert floor_height(positions, ("left_foot", "head"), pose) == pytest.approx(0.1)
    assert floor_height(positions, ("right_foot", "head"), pose) == pytest.approx(0.1)
    assert floor_height(positions, ("left_knee", "head"), pose) is None


def test_a_leading_gap_is_no_jump_and_slow_motion_has_its_peak() -> None:
    from retarget_cli.replay import gap_ends, make_trajectory, speed_events

    # leading gap (held at the first tracked pose: no snap), an inner gap of 2, a trailing gap
    valid = np.array([False, False, True, True, False, False, True, False])
    assert gap_ends(valid).tolist() == [0, 0, 0, 0, 0, 2, 0]
    # a slow trajectory: 0.5 rad/s peak, under 1 rad/s, still reported
    times = np.arange(4, dtype=np.int64) * 100_000_000
    Q = np.array([[0.0], [0.05], [0.1], [0.12]])
    plan = plan_replay(times, {"final": Q}, ("/j1",), np.array([[-1.0, 1.0]]), 4.0, "final")
    assert plan.summary.peak_speed.value == pytest.approx(0.5, rel=1e-12)
    assert plan.summary.peak_speed.frame in (1, 2) and plan.summary.peak_speed.joint == "/j1"
    assert plan.summary.peak_accel.value == pytest.approx(3.0, rel=1e-9)  # (0.2 - 0.5) / 0.1 s
    # one frame: nothing to differentiate, no events, no traceback
    one = make_trajectory("final", np.zeros((1, 1)), np.zeros(1, dtype=np.int64), np.array([[-1.0, 1.0]]))
    events = speed_events(one, ("/j1",), 4.0)
    assert events.frames.size == 0 and events.texts == ()


def test_a_speed_exactly_at_max_joint_speed_is_not_fast() -> None:
    """``max_joint_speed`` is the fastest allowed speed: a step at exactly that speed is not a fast frame.

    2 Hz frames (0.5 s, exact in binary) and steps of 0.25 rad (exact): 0.25 / 0.5 = 0.5 rad/s exactly.
    """
    times = np.arange(4, dtype=np.int64) * 500_000_000
    Q = np.array([[0.0, 0.0], [0.25, -0.25], [0.5, -0.5], [1.0, -0.5]])  # last step: /j1 0.5 rad = 1 rad/s
    plan = plan_replay(times, {"final": Q}, JOINTS, np.array([[-2.0, 2.0], [-2.0, 2.0]]), 0.5, "final")
    assert plan.main.speed.tolist() == [[0.5, -0.5], [0.5, -0.5], [1.0, 0.0]]  # the premise: exact speeds
    assert plan.summary.fast_frames == 1  # only the 1 rad/s step; the two at exactly 0.5 rad/s are allowed
    assert plan.summary.fast_frames_after_gap == 0


def test_speed_event_sentences_in_full() -> None:
    """A run of fast tracked steps and a jump ending a tracking gap, their whole sentences by hand."""
    from retarget_cli.replay import speed_events

    times = np.arange(16, dtype=np.int64) * 100_000_000  # 10 Hz: 0.1 s steps
    q = [0.0, 0.0, 0.0, 0.0, 0.5, 1.2, 1.7, 2.2, 2.2, 2.2, NAN, NAN, NAN, 3.0, 3.0, 3.0]
    plan = plan_replay(times, {"final": np.array(q)[:, None]}, ("/j1",), np.array([[-10.0, 10.0]]), 4.0, "final")
    events = speed_events(plan.main, ("/j1",), 4.0)
    # Steps 3->4 .. 6->7 move 0.5, 0.7, 0.5, 0.5 rad in 0.1 s (5, 7, 5, 5 rad/s > 4): one run of 4 steps,
    # shown at the frame its first fast step arrives at (4), with the run's peak 7 rad/s. Frames 10..12
    # are a gap of 3 held at 2.2; the step 12 -> 13 snaps 0.8 rad, 8 rad/s, shown at frame 13.
    assert events.frames.tolist() == [4, 13]
    assert events.texts == (
        "final: /j1 moves at 7.00 rad/s (max_joint_speed 4) over 4 frames",
        "final: /j1 jumps at 8.00 rad/s (max_joint_speed 4) after a tracking gap of 3 frames: "
        "the held pose snaps to the resumed one",
    )


def _planar_kinematics(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A planar two-link arm (unit links, both joints about z): link frames' translations and xyzw
    quaternions ``(K, 3, ...)``, base first, by trigonometry."""
    a1, a12 = Q[:, 0], Q[:, 0] + Q[:, 1]
    zero = np.zeros_like(a1)
    elbow = np.stack([np.cos(a1), np.sin(a1), zero], axis=1)
    tip = elbow + np.stack([np.cos(a12), np.sin(a12), zero], axis=1)
    translations = np.stack([np.zeros_like(elbow), elbow, tip], axis=1)

    def about_z(angle: np.ndarray) -> np.ndarray:
        return np.stack([zero, zero, np.sin(angle / 2), np.cos(angle / 2)], axis=1)

    quaternions = np.stack([about_z(zero), about_z(a1), about_z(a12)], axis=1)
    return translations, quaternions


def test_build_replay_draws_every_trajectory_by_default() -> None:
    """``draw=None``: every trajectory gets link poses, those of its held and clamped commands."""
    from retarget_cli.replay import build_replay

    F = 5
    times = np.arange(F, dtype=np.int64) * 100_000_000
    X = np.linspace(0.0, 0.8, F)[:, None] * np.ones((1, 4))
    X[2] = np.nan  # a gap in the operator's angles: both predictions hold frame 1
    predictors = {  # (X, times) -> Q (F, 2)
        "prior": lambda x, t: x[:, :2],
        "final": lambda x, t: 2.0 * x[:, :2],  # 1.2 and 1.6 at frames 3, 4: clamped to (1.0, 0.5)
    }
    replay = build_replay(times, X, predictors, "final", JOINTS, LIMITS, 100.0, _planar_kinematics,
                          notes=("a note",))
    assert list(replay.poses) == ["final", "prior"]
    for name, gain in (("final", 2.0), ("prior", 1.0)):
        asked = gain * np.linspace(0.0, 0.8, F)
        asked[2] = asked[1]  # held
        commanded = np.stack([np.clip(asked, -1.0, 1.0), np.clip(asked, -0.5, 0.5)], axis=1)
        translations, quaternions = replay.poses[name]
        expected_t, expected_q = _planar_kinematics(commanded)
        np.testing.assert_allclose(translations, expected_t, rtol=0, atol=1e-15)
        np.testing.assert_allclose(quaternions, expected_q, rtol=0, atol=1e-15)
    # Only the named trajectories are drawn when ``draw`` is given.
    only = build_replay(times, X, predictors, "final", JOINTS, LIMITS, 100.0, _planar_kinematics, draw=("prior",))
    assert list(only.poses) == ["prior"]
    assert replay.events[0] == (0, "INFO", "a note") and replay.examples.numbers.size == 0
