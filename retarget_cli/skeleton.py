"""Operator arm angles from skeleton positions (CONVENTIONS section 3), and its inverse arm model.

Pure numpy, no I/O, vectorised over frames. Conventions:

- Positions ``(F, J, 3)`` float64 metres in the tracker's (sensor) frame, one row per name in
  ``joint_names`` (``session.SKELETON_JOINTS`` spelling), NaN = gap. The sensor sits at the
  origin of that frame; the frame's axis convention does not matter to the decomposition.
  ``operator_skeleton`` writes openni_depth_frame's ROS convention (x out of the sensor, y left, z up).
- Body frame (columns of ``R_b``, in sensor coordinates): ``z_b = unit(neck - torso)`` up,
  ``y_b = unit(left_shoulder - right_shoulder)`` made orthogonal to ``z_b`` (the operator's left),
  ``x_b = y_b x z_b`` forward. If ``neck`` is missing the shoulders' midpoint stands in; if
  ``torso`` is missing, the hips' midpoint (trackers such as MediaPipe have neither).
- Left/right check: for an operator facing the sensor ``x_b`` points toward the sensor. When it
  points away in most frames the labels are swapped (openni_tracker versions disagree): every
  ``left_*``/``right_*`` pair is exchanged for the whole session, and ``ArmAngles.notes`` says so.
  Frames whose origin is near the spine (body-centred coordinates) cannot be judged; if none can,
  the labels are taken as given and a note says the check was inconclusive.
- Arm directions ``u = R_b^T (elbow - shoulder)``, ``v = R_b^T (hand - elbow)`` (unit, body frame).
  LEFT arm: the body y axis is mirrored (``u_y, v_y -> -u_y, -v_y``) so that a left arm moving
  out to the left gives the same angles as a right arm moving out to the right, and one robot
  convention (``R_0B``, priors) serves both arms.
- Angles ``x = (q1, q2, q3, q4)`` in ``config.OPERATOR_ANGLES`` order, radians, the WAM-spherical
  decomposition of ``a = R_0B u``, ``b = R_0B v``: ``a = Rz(q1) Ry(q2) e_z``,
  ``b = Rz(q1) Ry(q2) Rz(q3) Ry(q4) e_z``; ``config.angle_offsets`` are added to the raw
  decomposition and ``limits`` apply to the reported values. ``q4`` is the elbow angle
  ``arccos(u . v)`` (equal to CONVENTIONS' ``arccos(b2_z)`` wherever q1 is not held).
- Branches: ``(q1, q2, q3)`` and ``(q1 + pi, -q2, q3 + pi)`` give the same geometry. The reported
  branch is within the first three joints' limits; where both are, the one continuous with the
  previous frame. To keep tracker noise near a limit from flipping J1 and J3 by pi, a branch is
  kept until it leaves the limits by more than ``BRANCH_HYSTERESIS`` (frames in that margin are
  flagged ``outside_limits``; a departure from CONVENTIONS 3, which switches at the limit itself).
  ``q1`` and ``q3`` are reported modulo 2 pi in the window centred on their limits (HERB J1:
  0.5416..5.7416). A lone frame with nothing before it takes the branch within the limits.
- Singularities: ``sin q2 < SHOULDER_HOLD`` holds ``q1`` at its last well-observed value (blended in
  up to ``SHOULDER_EXACT``; ``q2`` is then signed along the held ``q1`` so the arm stays continuous
  through the J1 axis); ``sin q4 < ELBOW_HOLD`` holds ``q3`` (blended up to ``ELBOW_EXACT``). With
  no earlier value the first well-observed one is used, else the centre of the joint's limits.
  Above the ``*_EXACT`` thresholds the decomposition is exact.
- Streams: ``previous`` (the last reported angles) lets a caller decompose chunk by chunk with the
  same result as one call over all frames.
- Inverse: ``operator_skeleton(x)`` builds an operator facing the sensor whose driving arm has the
  angles ``x`` (``BodyModel`` segment lengths, ``SensorPlacement``); ``arm_angles`` of it returns ``x``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from .session import SKELETON_JOINTS, Session

if TYPE_CHECKING:  # type only: this module needs nothing from config at run time
    from .config import RobotConfig

SHOULDER_HOLD = 0.05  # sin q2 below this: q1 held (the upper arm is along the J1 axis)
SHOULDER_EXACT = 0.15  # sin q2 above this: q1 measured as is
ELBOW_HOLD = 0.15  # sin q4 below this: twist q3 held (the elbow is nearly straight)
ELBOW_EXACT = 0.25  # sin q4 above this: q3 measured as is
MIN_SEGMENT_M = 1e-3  # bones (or spine, shoulder span) no longer than this leave the frame undefined
MIN_SENSOR_DISTANCE_M = 0.3  # the left/right check needs the sensor at least this far off the spine
LIMIT_TOLERANCE = 1e-9  # rad; a branch this close to a limit counts as within it
BRANCH_HYSTERESIS = 0.15  # rad; a branch is kept until it is this far outside the limits

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ArmAngles:
    """The operator's arm angles per frame.

    - ``values``: ``(F, 4)`` radians in ``OPERATOR_ANGLES`` order, offsets added; NaN where undefined.
    - ``valid``: ``(F,)`` bool, the frames where ``values`` are defined.
    - ``labels_swapped``: the session's left/right labels were exchanged before decomposing.
    - ``notes``: one line each on what was recovered from (swaps, fallbacks, holds, limits).
    - ``shoulder_held`` / ``twist_held``: ``(F,)`` bool, frames where q1 / q3 are held or blended.
    - ``outside_limits``: ``(F,)`` bool, frames where no branch is within the limits of J1..J4.
    """

    values: np.ndarray
    valid: np.ndarray
    labels_swapped: bool
    notes: tuple[str, ...]
    shoulder_held: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    twist_held: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    outside_limits: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


# ----------------------------------------------------------------------------- public API


def arm_angles(session: Session, config: RobotConfig, limits: np.ndarray, previous: np.ndarray | None = None) -> ArmAngles:
    """Arm angles of ``session`` for ``config`` (a ``RobotConfig``); ``limits`` ``(n, 2)`` the robot's
    joint limits in ``config.arm_joints`` order, judged through the config's default prior
    (``operator_limits``): the branch choice and the ``outside_limits`` count are the robot's."""
    return arm_angles_from_positions(
        session.positions, session.joint_names, arm=config.operator_arm,
        base_rotation=config.base_rotation, angle_offsets=config.angle_offsets,
        limits=operator_limits(config, limits), previous=previous,
    )


def operator_limits(config: RobotConfig, limits: np.ndarray) -> np.ndarray:
    """``(4, 2)`` windows on the operator's angles q1..q4 whose image through the config's default
    prior lies within the robot's ``limits`` ``(n, 2)``.

    A robot joint the prior drives from one operator angle alone, ``q_j = g x_i + b_j``, bounds
    ``x_i`` to ``[(lo_j - b_j) / g, (hi_j - b_j) / g]`` (swapped for ``g < 0``: a Panda's J4, negative
    only, maps the elbow with gain -1, and its positive elbow angles are inside, not outside).
    An angle no such joint drives keeps robot joint i's limits (CONVENTIONS 3: gain +1).
    """
    limits = np.asarray(limits, dtype=float)
    windows = limits[:4].copy()
    spec = config.priors.get(config.default_prior) if hasattr(config, "priors") else None
    if spec is None:
        return windows
    matrix, bias = np.asarray(spec.matrix, float), np.asarray(spec.bias, float)
    for i in range(4):
        for j in range(min(matrix.shape[0], limits.shape[0])):
            row = matrix[j]
            if row[i] != 0.0 and np.count_nonzero(row) == 1:
                ends = (limits[j] - bias[j]) / row[i]
                windows[i] = np.sort(ends)
                break
    return windows


def arm_angles_from_positions(
    positions: np.ndarray,
    joint_names: tuple[str, ...] | list[str],
    arm: str = "right",
    base_rotation: np.ndarray | None = None,
    angle_offsets: np.ndarray | None = None,
    limits: np.ndarray | None = None,
    previous: np.ndarray | None = None,
) -> ArmAngles:
    """Decompose ``positions`` ``(F, J, 3)`` into arm angles (see the module docstring).

    ``previous`` ``(4,)``: the reported angles of the frame just before ``positions[0]`` (for
    processing a stream in chunks): branch and holds continue from it.
    """
    positions = np.asarray(positions, dtype=float)
    notes: list[str] = []
    joints = _named_joints(positions, tuple(joint_names), notes)

    frame, ok = body_frames(joints["neck"], joints["torso"], joints["left_shoulder"], joints["right_shoulder"])
    facing, decisive = _facing(frame, joints)
    judged = ok & decisive
    swapped = bool(np.count_nonzero(judged & ~facing) > np.count_nonzero(judged & facing))
    if swapped:
        joints = _swap_sides(joints)
        frame, ok = body_frames(joints["neck"], joints["torso"], joints["left_shoulder"], joints["right_shoulder"])
        facing, decisive = _facing(frame, joints)
        judged = ok & decisive
        notes.append(
            f"left/right labels look swapped: x_b pointed away from the sensor in "
            f"{np.count_nonzero(judged & facing)} of {np.count_nonzero(judged)} frames; exchanged left_*/right_* labels"
        )
    away = np.count_nonzero(judged & ~facing)
    if away:
        notes.append(f"{away} frames face away from the sensor (operator turned or labels flicker); decomposed as labelled")
    if ok.any() and not judged.any():
        notes.append("left/right check inconclusive: the positions' origin is not a sensor in front of the "
                     f"operator (within {MIN_SENSOR_DISTANCE_M:g} m of the spine); labels taken as given")

    u, v, defined = _arm_directions(frame, ok, joints, arm)
    result = angles_from_directions(u, v, defined, base_rotation, angle_offsets, limits, previous)
    return replace(result, labels_swapped=swapped, notes=tuple(notes) + result.notes)


def angles_from_directions(
    u: np.ndarray,
    v: np.ndarray,
    defined: np.ndarray | None = None,
    base_rotation: np.ndarray | None = None,
    angle_offsets: np.ndarray | None = None,
    limits: np.ndarray | None = None,
    previous: np.ndarray | None = None,
) -> ArmAngles:
    """Arm angles from body-frame unit directions ``u``, ``v`` ``(F, 3)`` (left arms already mirrored).

    ``defined`` ``(F,)`` marks the frames to decompose (default: all); the rest are gaps.
    """
    u, v = np.asarray(u, float), np.asarray(v, float)
    frames = u.shape[0]
    defined = np.ones(frames, bool) if defined is None else np.asarray(defined, bool)
    rotation = np.eye(3) if base_rotation is None else np.asarray(base_rotation, float)
    offsets = np.zeros(4) if angle_offsets is None else np.asarray(angle_offsets, float)
    a = _rotate(rotation, u)
    b = _rotate(rotation, v)
    index = np.flatnonzero(defined)
    pinned = None
    if previous is not None:
        pinned = np.asarray(previous, float).reshape(4) - offsets
        a0, b0 = wam_directions(pinned[None, :])
        a, b, index = np.concatenate([a0, a]), np.concatenate([b0, b]), np.concatenate([[-1], index]) + 1
    raw, held1, held3, outside = _decompose(a[index], b[index], _raw_limits(limits, offsets), pinned)
    if previous is not None:
        raw, held1, held3, outside, index = raw[1:], held1[1:], held3[1:], outside[1:], index[1:] - 1

    values = np.full((frames, 4), np.nan)
    values[index] = raw + offsets
    result = ArmAngles(
        values=values, valid=defined, labels_swapped=False, notes=(),
        shoulder_held=_scatter(held1, index, frames), twist_held=_scatter(held3, index, frames),
        outside_limits=_scatter(outside, index, frames),
    )
    return replace(result, notes=tuple(_summary_notes(result, frames)))


def body_frames(neck: np.ndarray, torso: np.ndarray, left_shoulder: np.ndarray,
                right_shoulder: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body frames ``(F, 3, 3)`` (columns x_b forward, y_b left, z_b up) and where defined ``(F,)``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        z = neck - torso
        z_norm = np.linalg.norm(z, axis=-1)
        z = z / z_norm[:, None]
        y = left_shoulder - right_shoulder
        y = y - np.sum(y * z, axis=-1, keepdims=True) * z
        y_norm = np.linalg.norm(y, axis=-1)
        y = y / y_norm[:, None]
    x = np.cross(y, z)
    frame = np.stack([x, y, z], axis=-1)
    ok = (z_norm > MIN_SEGMENT_M) & (y_norm > MIN_SEGMENT_M) & np.isfinite(frame).all(axis=(1, 2))
    return frame, ok


def wam_directions(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper-arm and forearm unit directions ``a, b`` ``(F, 3)`` in frame 0 from raw angles ``(F, 4)``."""
    q1, q2, q3, q4 = raw.T
    c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
    a = np.stack([c1 * s2, s1 * s2, c2], axis=-1)
    # b2 = Rz(q3) Ry(q4) e_z in the shoulder frame, then rotated by Rz(q1) Ry(q2).
    b2 = np.stack([np.cos(q3) * np.sin(q4), np.sin(q3) * np.sin(q4), np.cos(q4)], axis=-1)
    x = c2 * b2[:, 0] + s2 * b2[:, 2]
    z = -s2 * b2[:, 0] + c2 * b2[:, 2]
    b = np.stack([c1 * x - s1 * b2[:, 1], s1 * x + c1 * b2[:, 1], z], axis=-1)
    return a, b


# ----------------------------------------------------------------------------- the decomposition


def _decompose(a: np.ndarray, b: np.ndarray, limits: np.ndarray, pinned: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Raw angles ``(n, 4)`` of consecutive defined frames; also q1-held, q3-held, outside masks.

    Works in a lifted form first: q1 is the unwrapped direction (modulo pi) of the upper arm's
    J1-plane, q2 signed along it, so consecutive frames are continuous; the branch then only
    chooses the parity ``(q1 + pi, -q2, q3 + pi)``. ``pinned``: raw angles of the caller's previous
    frame, from which ``a[0], b[0]`` were built; frame 0 keeps the branch nearest them.
    """
    n = a.shape[0]
    empty = np.zeros(0, bool)
    if n == 0:
        return np.zeros((0, 4)), empty, empty, empty
    sin2 = np.hypot(a[:, 0], a[:, 1])
    line = np.mod(np.arctan2(a[:, 1], a[:, 0]), np.pi)
    w1 = np.clip((sin2 - SHOULDER_HOLD) / (SHOULDER_EXACT - SHOULDER_HOLD), 0.0, 1.0)
    held_line = _hold(line, w1 == 1.0, np.mod(_centre(limits[0]), np.pi))
    q1 = np.unwrap(held_line + w1 * _wrap(line - held_line, np.pi), period=np.pi)
    c1, s1 = np.cos(q1), np.sin(q1)
    q2 = np.arctan2(a[:, 0] * c1 + a[:, 1] * s1, a[:, 2])
    q4 = np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0))

    # b2 = (Rz(q1) Ry(q2))^T b: the forearm in the shoulder frame.
    c2, s2 = np.cos(q2), np.sin(q2)
    bx = c1 * b[:, 0] + s1 * b[:, 1]
    by = -s1 * b[:, 0] + c1 * b[:, 1]
    twist = np.arctan2(by, c2 * bx - s2 * b[:, 2])
    w3 = np.clip((np.sin(q4) - ELBOW_HOLD) / (ELBOW_EXACT - ELBOW_HOLD), 0.0, 1.0)
    held_twist = _hold(twist, w3 == 1.0, 0.0)
    q3 = held_twist + w3 * _wrap(twist - held_twist, _TWO_PI)

    lifted = np.stack([q1, q2, q3, q4], axis=1)
    other = lifted * np.array([1.0, -1.0, 1.0, 1.0]) + np.array([np.pi, 0.0, np.pi, 0.0])
    candidates = np.stack([lifted, other], axis=1)  # (n, 2 branches, 4)
    candidates[..., 0] = _into_window(candidates[..., 0], limits[0])
    candidates[..., 2] = _into_window(candidates[..., 2], limits[2])
    if not (w3 == 1.0).any():
        # The twist was never observed: its lifted value has no meaning on either branch, so it
        # takes the centre of its limits on whichever branch the shoulder alone chooses.
        candidates[..., 2] = _centre(limits[2])
    violation = _violation(candidates, limits)
    branch = _choose_branch(violation, candidates, limits, pinned)
    raw = candidates[np.arange(n), branch]
    outside = violation[np.arange(n), branch] > LIMIT_TOLERANCE
    return raw, w1 < 1.0, w3 < 1.0, outside


def _choose_branch(violation: np.ndarray, candidates: np.ndarray, limits: np.ndarray,
                   pinned: np.ndarray | None) -> np.ndarray:
    """Branch per frame: forced where only one is within limits, else kept from the previous frame.

    In the lifted form consecutive frames of one branch are continuous and the other branch is
    pi away in q1 and q3, so "nearest the previous frame" is "same branch as the previous frame";
    the scan over frames is then a forward-fill of the forced choices (backward-filled at the
    start), which numpy does without a Python loop. A frame forces a branch only when the other
    one is outside the limits by more than ``BRANCH_HYSTERESIS`` (and this one is not): tracker
    noise near a limit then leaves the branch alone (the small excess is reported and the robot
    clamps it) instead of flipping J1 and J3 by pi. ``pinned``: raw angles frame 0 must keep.
    """
    outside = violation > BRANCH_HYSTERESIS
    forced = outside[:, 0] != outside[:, 1]
    choice = np.where(outside[:, 0], 1, 0)
    both_out = outside.all(axis=1)
    forced |= both_out
    choice = np.where(both_out, np.argmin(violation, axis=1), choice)
    if pinned is not None:
        forced[0] = True
        distance = np.sum(_wrap(candidates[0, :, :3] - pinned[:3], _TWO_PI) ** 2, axis=1)
        choice[0] = int(np.argmin(distance))
    if not forced.any():
        # Nothing decides: the branch with less excess over the limits, then nearer their middle.
        centre = np.array([_centre(limits[j]) for j in range(3)])
        spread = np.mean(_wrap(candidates[..., :3] - centre, _TWO_PI) ** 2, axis=(0, 2))
        return np.full(len(choice), int(np.argmin(100.0 * violation.sum(axis=0) + spread)))
    return choice[_fill_index(forced)]


def _violation(candidates: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """``(n, 2)`` summed distance of each branch's q1..q4 outside the limits (0 when within)."""
    return np.abs(candidates - np.clip(candidates, limits[:4, 0], limits[:4, 1])).sum(axis=-1)


# ----------------------------------------------------------------------------- helpers


def _rotate(rotation: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``rotation @ v`` for each row of ``vectors`` ``(F, 3)`` (einsum: ``@`` is ~15x slower here)."""
    return np.einsum("ij,fj->fi", rotation, vectors)


def _hold(values: np.ndarray, observed: np.ndarray, default: float) -> np.ndarray:
    """Per frame the last observed value (the first observed one before it; ``default`` if none)."""
    if not observed.any():
        return np.full(values.shape, default)
    return values[_fill_index(observed)]


def _fill_index(mask: np.ndarray) -> np.ndarray:
    """Index of the last ``True`` at or before each position; the first ``True`` before any."""
    index = np.where(mask, np.arange(mask.shape[0]), -1)
    np.maximum.accumulate(index, out=index)
    index[index < 0] = int(np.argmax(mask))
    return index


def _wrap(x: np.ndarray, period: float) -> np.ndarray:
    """``x`` modulo ``period`` into ``[-period/2, period/2)``."""
    return np.mod(x + 0.5 * period, period) - 0.5 * period


def _centre(limit: np.ndarray) -> float:
    lower, upper = float(limit[0]), float(limit[1])
    if np.isfinite(lower) and np.isfinite(upper):
        return 0.5 * (lower + upper)
    if np.isfinite(lower):
        return lower + np.pi
    if np.isfinite(upper):
        return upper - np.pi
    return 0.0


def _into_window(x: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``x`` modulo 2 pi into the 2 pi window centred on the joint's limits."""
    centre = _centre(limit)
    return centre + _wrap(x - centre, _TWO_PI)


def _raw_limits(limits: np.ndarray | None, offsets: np.ndarray) -> np.ndarray:
    """Limits of the raw decomposition ``(4, 2)``: the robot's first four minus the offsets."""
    if limits is None:
        return np.array([[-np.inf, np.inf]] * 4)
    limits = np.asarray(limits, float)
    if limits.ndim != 2 or limits.shape[0] < 4 or limits.shape[1] != 2:
        raise ValueError(f"limits must be (n >= 4, 2), got {limits.shape}")
    return limits[:4] - offsets[:, None]


def _scatter(values: np.ndarray, index: np.ndarray, frames: int) -> np.ndarray:
    out = np.zeros(frames, bool)
    out[index] = values
    return out


def _named_joints(positions: np.ndarray, names: tuple[str, ...], notes: list[str]) -> dict[str, np.ndarray]:
    """``(F, 3)`` per canonical joint the decomposition uses (NaN if absent), with fallbacks."""
    frames = positions.shape[0]
    wanted = ("neck", "torso", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
              "left_hand", "right_hand", "left_hip", "right_hip")
    joints = {
        name: positions[:, names.index(name), :] if name in names else np.full((frames, 3), np.nan)
        for name in wanted
    }
    for name, pair in (("neck", ("left_shoulder", "right_shoulder")), ("torso", ("left_hip", "right_hip"))):
        missing = ~np.isfinite(joints[name]).all(axis=1)
        stand_in = 0.5 * (joints[pair[0]] + joints[pair[1]])
        usable = missing & np.isfinite(stand_in).all(axis=1)
        if usable.any():
            joints[name] = np.where(usable[:, None], stand_in, joints[name])
            notes.append(f"{name} missing in {np.count_nonzero(usable)} frames: used the midpoint of {pair[0]} and {pair[1]}")
    return joints


def _swap_sides(joints: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    swapped = {}
    for name, value in joints.items():
        if name.startswith("left_"):
            swapped["right_" + name[5:]] = value
        elif name.startswith("right_"):
            swapped["left_" + name[6:]] = value
        else:
            swapped[name] = value
    return swapped


def _facing(frame: np.ndarray, joints: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: x_b points toward the sensor (the origin), and whether that can be judged.

    Judged only where the origin lies at least ``MIN_SENSOR_DISTANCE_M`` from the spine line, i.e.
    in front of or behind the operator (not for body-centred coordinates such as MediaPipe's).
    """
    centre = 0.5 * (joints["left_shoulder"] + joints["right_shoulder"])
    to_sensor = -centre
    up = frame[:, :, 2]
    across = to_sensor - np.einsum("fi,fi->f", to_sensor, up)[:, None] * up
    decisive = np.linalg.norm(across, axis=1) >= MIN_SENSOR_DISTANCE_M
    return np.einsum("fi,fi->f", frame[:, :, 0], across) > 0.0, decisive


def _arm_directions(frame: np.ndarray, ok: np.ndarray, joints: dict[str, np.ndarray], arm: str
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit upper-arm and forearm directions ``(F, 3)`` in the body frame (left arm mirrored)."""
    if arm not in ("right", "left"):
        raise ValueError(f"arm must be 'right' or 'left', got {arm!r}")
    shoulder, elbow, hand = (joints[f"{arm}_{part}"] for part in ("shoulder", "elbow", "hand"))
    with np.errstate(invalid="ignore", divide="ignore"):
        upper = np.einsum("fji,fj->fi", frame, elbow - shoulder)  # R_b^T d per frame
        fore = np.einsum("fji,fj->fi", frame, hand - elbow)
        upper_len = np.linalg.norm(upper, axis=1)
        fore_len = np.linalg.norm(fore, axis=1)
        u = upper / upper_len[:, None]
        v = fore / fore_len[:, None]
    if arm == "left":
        u[:, 1] *= -1.0
        v[:, 1] *= -1.0
    defined = ok & (upper_len > MIN_SEGMENT_M) & (fore_len > MIN_SEGMENT_M) & np.isfinite(u).all(1) & np.isfinite(v).all(1)
    u[~defined] = np.nan
    v[~defined] = np.nan
    return np.nan_to_num(u), np.nan_to_num(v), defined


def _summary_notes(result: ArmAngles, frames: int) -> list[str]:
    notes = []
    gaps = frames - int(np.count_nonzero(result.valid))
    if gaps:
        notes.append(f"{gaps} of {frames} frames undefined (needed joints missing or degenerate): gaps")
    for mask, text in (
        (result.shoulder_held, "upper arm along the J1 axis (sin q2 < {:.2f}): q1 held or blended".format(SHOULDER_EXACT)),
        (result.twist_held, "elbow nearly straight (sin q4 < {:.2f}): twist q3 held or blended".format(ELBOW_EXACT)),
        (result.outside_limits, "outside the limits of J1..J4 on both branches: nearest branch reported"),
    ):
        count = int(np.count_nonzero(mask))
        if count:
            notes.append(f"{count} frames {text}")
    return notes


# ----------------------------------------------------------------------------- the inverse: a human arm model


@dataclass(frozen=True)
class BodyModel:
    """Segment lengths of the simulated operator, metres (openni_tracker-like joint placement)."""

    upper_arm: float = 0.29  # shoulder to elbow
    forearm: float = 0.27  # elbow to hand (openni's "hand" sits near the wrist)
    shoulder_width: float = 0.36  # between the shoulder joints
    torso_to_neck: float = 0.24  # torso (mid chest) up to the neck, at shoulder height
    neck_to_head: float = 0.20
    hip_width: float = 0.20
    torso_to_hips: float = 0.25
    thigh: float = 0.45
    shin: float = 0.45


@dataclass(frozen=True)
class SensorPlacement:
    """Where the operator stands in the sensor frame (x out of the sensor, y left, z up), metres."""

    distance: float = 2.2  # torso along the sensor's x axis
    lateral: float = 0.0  # torso along y
    height: float = 0.15  # torso above the sensor


#: Relaxed pose of the arm that does not drive the robot, in right-arm body terms (mirrored for left).
REST_UPPER_ARM = (0.10, -0.20, -0.97)
REST_FOREARM = (0.55, -0.05, -0.83)


def arm_directions_from_angles(values: np.ndarray, arm: str = "right", base_rotation: np.ndarray | None = None,
                               angle_offsets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame unit directions ``u`` (upper arm), ``v`` (forearm), ``(F, 3)``, of reported angles ``(F, 4)``."""
    rotation = np.eye(3) if base_rotation is None else np.asarray(base_rotation, float)
    offsets = np.zeros(4) if angle_offsets is None else np.asarray(angle_offsets, float)
    a, b = wam_directions(np.asarray(values, float).reshape(-1, 4) - offsets)
    u, v = _rotate(rotation.T, a), _rotate(rotation.T, b)
    if arm == "left":
        u[:, 1] *= -1.0
        v[:, 1] *= -1.0
    return u, v


def operator_skeleton(
    values: np.ndarray,
    arm: str = "right",
    base_rotation: np.ndarray | None = None,
    angle_offsets: np.ndarray | None = None,
    body: BodyModel = BodyModel(),
    placement: SensorPlacement = SensorPlacement(),
    body_yaw: np.ndarray | None = None,
    body_shift: np.ndarray | None = None,
) -> np.ndarray:
    """Positions ``(F, len(SKELETON_JOINTS), 3)`` in the sensor frame of an operator facing the sensor.

    ``values`` ``(F, 4)``: the driving arm's reported angles (same convention as ``arm_angles``, so
    ``arm_angles`` of the result returns them, up to the branch twin where both are within limits).
    ``body_yaw`` ``(F,)`` rad turns the operator about the vertical (0 = facing the sensor);
    ``body_shift`` ``(F, 3)`` m moves the torso (sway). The other arm hangs relaxed.
    """
    values = np.asarray(values, float).reshape(-1, 4)
    frames = values.shape[0]
    u, v = arm_directions_from_angles(values, arm, base_rotation, angle_offsets)
    rest_u = np.array(REST_UPPER_ARM) / np.linalg.norm(REST_UPPER_ARM)
    rest_v = np.array(REST_FOREARM) / np.linalg.norm(REST_FOREARM)
    side = 1.0 if arm == "right" else -1.0  # body y of the driving arm's side is -side * half width
    mirror = np.array([1.0, -1.0, 1.0])
    other_u = np.broadcast_to(rest_u if arm == "left" else rest_u * mirror, (frames, 3))
    other_v = np.broadcast_to(rest_v if arm == "left" else rest_v * mirror, (frames, 3))

    half = 0.5 * body.shoulder_width
    neck = np.array([0.0, 0.0, body.torso_to_neck])
    local = {
        "torso": np.zeros(3),
        "neck": neck,
        "head": neck + [0.0, 0.0, body.neck_to_head],
        "left_hip": np.array([0.0, 0.5 * body.hip_width, -body.torso_to_hips]),
        "right_hip": np.array([0.0, -0.5 * body.hip_width, -body.torso_to_hips]),
    }
    for hip in ("left", "right"):
        knee = local[f"{hip}_hip"] + [0.03, 0.0, -body.thigh]
        local[f"{hip}_knee"] = knee
        local[f"{hip}_foot"] = knee + [-0.03, 0.0, -body.shin]
    body_points = np.empty((frames, len(SKELETON_JOINTS), 3))
    for name, point in local.items():
        body_points[:, SKELETON_JOINTS.index(name)] = point
    drive, rest = ("right", "left") if arm == "right" else ("left", "right")
    for name, dirs_u, dirs_v, y in ((drive, u, v, -side * half), (rest, other_u, other_v, side * half)):
        shoulder = neck + [0.0, y, 0.0]
        elbow = shoulder + body.upper_arm * dirs_u
        body_points[:, SKELETON_JOINTS.index(f"{name}_shoulder")] = shoulder
        body_points[:, SKELETON_JOINTS.index(f"{name}_elbow")] = elbow
        body_points[:, SKELETON_JOINTS.index(f"{name}_hand")] = elbow + body.forearm * dirs_v

    # Facing the sensor: body x = -sensor x, body y = -sensor y, i.e. Rz(pi + yaw).
    yaw = np.zeros(frames) if body_yaw is None else np.asarray(body_yaw, float).reshape(frames)
    c, s = np.cos(np.pi + yaw), np.sin(np.pi + yaw)
    rotation = np.zeros((frames, 3, 3))
    rotation[:, 0, 0], rotation[:, 0, 1], rotation[:, 1, 0], rotation[:, 1, 1] = c, -s, s, c
    rotation[:, 2, 2] = 1.0
    centre = np.array([placement.distance, placement.lateral, placement.height])
    if body_shift is not None:
        centre = centre + np.asarray(body_shift, float).reshape(frames, 3)
    return np.matmul(body_points, rotation.transpose(0, 2, 1)) + np.broadcast_to(centre, (frames, 3))[:, None, :]
