"""A BVH motion-capture clip (CMU, LAFAN1, Mixamo, ...) read as a session: an actor playing the operator.

Parser: our own, small and vectorised (``HIERARCHY`` into joints with offsets and channels, the
``MOTION`` block into one ``(F, C)`` float array by a single ``np.fromstring(text, sep=" ")``). The PyPI
libraries were checked: ``pybvh`` 0.9 (vectorised FK) requires matplotlib as a hard dependency for
its plots, and ``bvhio`` builds a Python object per joint per frame (PyGLM), not arrays.

Forward kinematics (vectorised over frames, one step per joint in file order): a joint's local
rotation is the product of its rotation channels in the order listed (``Zrotation Xrotation
Yrotation`` -> ``Rz Rx Ry``, degrees; a point in the joint's frame maps to its parent's as
``R p + t``); its local translation is ``OFFSET``, replaced by its position channels where it has
them (the root's). World: ``R_w = R_w,parent R``, ``p = p_parent + R_w,parent t``.

Tracker joints (``head``, ``neck``, ``torso``, shoulders, elbows, hands, hips, knees, feet) are found
by structure, not by a name list: ``logs/rig.py`` reads the hierarchy and the rest and moving geometry
(the arm and leg chains, zero-length and twist bones skipped, names only for left and right), so
CMU's two layouts, Mixamo/LAFAN1, Biovision/MocapBank, Daz/Poser, MakeHuman, H36M-style and PFNN
rigs read alike. A user's joint map (``logs/joint_map.py``, ``--joint-map FILE.yaml``) overrides it
joint by joint; a clip that is no human body (no two arm chains from a spine) is refused in one line
unless the map names its joints. Needed: torso, both shoulders and one arm's elbow and hand; the neck
may be missing (the skeleton uses the shoulders' midpoint), the head and the legs too.

Units (metres per BVH unit): ``--bvh-scale`` gives a number or one of ``UNITS``; by default the actor's
standing height is measured on the joints that define it (``stature``: the tree path from the feet to
the head or neck, pose-free, no end sites), and among the units giving a person of 1.0..2.4 m the one
nearest 1.7 m (on a log scale) wins; a note says which and the height. No unit giving a human height
is an error asking for ``--bvh-scale``. ``cmu`` is the CMU database's BVH unit (1/0.45 inch), ``dm``
MakeHuman's.

Placement (the frame convention): the clip's up axis is the body's: the median over frames of the
torso-to-neck line (else torso to head, else to the shoulders' midpoint; the body frame's own z),
never the zero-rotation pose (rigs whose bones lie along local X are not upright there). The actor is turned about it so that its median facing direction
(``left x up``, left from the right to the left shoulder) points at the sensor, and moved so that
its median torso stands 2.2 m in front of the sensor and 0.15 m above it: positions are then in
the tracker's sensor frame (openni_depth_frame's ROS convention: x out of the sensor, y to the
sensor's left, z up), as a teleoperator facing a Kinect. One rigid transform for the whole clip:
the actor's own walking and turning are kept. Frame ``k`` is at ``k * Frame Time`` rounded to integer
nanoseconds; a Frame Time that cannot give distinct int64 times (under 1 ns, or a clip longer than
``MAX_CLIP_S``) is refused, so every session this reader returns has strictly increasing frame times.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import RetargetError, clipped, listed
from ..session import SKELETON_JOINTS, Examples, Session, StreamInfo
from .joint_map import format_joint_map
from .rig import NotHuman, RoleMap, find_roles

UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048, "cmu": 0.0254 / 0.45}
HEIGHT_M = 1.7  # the standing height units are judged by
HEIGHT_RANGE_M = (1.0, 2.4)
#: The fraction of a standing height that the measured tree path spans (ankle to the head joint
#: about 0.86 of stature along the leg and spine; to the neck 0.80; torso to head, neck, shoulders).
STATURE_FRACTION = {"foot-head": 0.86, "foot-neck": 0.80, "torso-head": 0.30, "torso-neck": 0.24, "torso-shoulder": 0.22}
JOINT_LIST_CHARS = 300  # an error's list of the clip's joints is clipped to this (with the count)
SENSOR_DISTANCE_M = 2.2  # the actor's median torso in front of the sensor (skeleton.SensorPlacement)
SENSOR_BELOW_TORSO_M = 0.15
#: The largest coordinate (an OFFSET or a position channel, file units) read: 1e9 mm is 1,000 km, so
#: no capture comes near it, and squares and sums of coordinates stay far from float64 overflow
#: (a 1e308 position would make the skeleton's lengths infinite).
MAX_COORDINATE = 1e9
MAX_CLIP_S = 2.0**62 / 1e9  # the longest clip whose frame times fit int64 nanoseconds (with room to spare)
SCHEMA = "BVH"
TOPIC = "(bvh motion)"

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class Clip:
    """A parsed BVH file: joints in file order (parents first), channels, and the motion array."""

    names: list[str]  # joints and end sites ("<parent>_end")
    parents: list[int]  # -1 for the root
    offsets: np.ndarray  # (N, 3) file units
    channels: list[list[str]]  # per joint, e.g. ["Xposition", ..., "Zrotation"]
    columns: list[int]  # per joint, its first column in ``motion``
    motion: np.ndarray  # (F, C)
    frame_time: float  # seconds
    is_end: list[bool] = field(default_factory=list)  # per entry of ``names``: an End Site

    def __post_init__(self) -> None:
        if not self.is_end:
            self.is_end = [False] * len(self.names)


def read_bvh(path: Path, scale: str | None = None,
             joint_map: Mapping[str, str | None] | None = None) -> tuple[Session, int]:
    """The clip at ``path`` as a ``Session`` (no examples) and the file's size in bytes; ``joint_map``
    (``logs/joint_map.py``) overrides the structural finder joint by joint."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RetargetError(f"{path}: cannot read ({exc.strerror})") from None
    clip = parse(text, path)
    notes: list[str] = []
    rest = forward_kinematics(clip, rest=True)[0]  # (N, 3)
    world = forward_kinematics(clip)  # (F, N, 3) file units
    roles = _roles(clip, rest, world, joint_map, path, notes)
    up = _up_axis(roles, world, path)
    metres = _scale(scale, *stature(clip, roles, world), path, notes)
    positions = np.full((world.shape[0], len(SKELETON_JOINTS), 3), np.nan)
    for j, joint in enumerate(SKELETON_JOINTS):
        if roles[joint] is not None:
            positions[:, j] = world[:, roles[joint]] * metres
    positions = _place(positions, up, path, notes)
    frames = positions.shape[0]
    times = np.rint(np.arange(frames) * clip.frame_time * 1e9).astype(np.int64)
    session = Session(
        source=str(path), times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
        examples=Examples.empty(), skeleton_stream=StreamInfo(TOPIC, SCHEMA, "bvh", frames),
        metadata={"bvh_scale_m": repr(metres),  # what the clip was read with: unit and joints
                  "bvh_joints": ", ".join(f"{j}={clip.names[k]}" for j, k in roles.items() if k is not None)},
        warnings=tuple(notes),
    )
    return session, path.stat().st_size


# ----------------------------------------------------------------------------- parsing

_TOKENS = re.compile(r"\S+")


def parse(text: str, path: Path) -> Clip:
    """Parse BVH text; one-line ``RetargetError`` naming the line on malformed input."""
    head, sep, motion_text = text.partition("MOTION")
    if not sep:
        raise RetargetError(f"{path}: not a BVH clip (no MOTION section)")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    is_end: list[bool] = []
    stack: list[int] = []
    pending: int | None = None
    lines = head.splitlines()
    width = 0
    columns: list[int] = []
    for number, line in enumerate(lines, start=1):
        words = line.split()
        if not words:
            continue
        key = words[0].upper()
        try:
            if key in ("ROOT", "JOINT", "END"):
                if key == "ROOT" and names:
                    raise ValueError("a second ROOT (only one skeleton per clip is read)")
                parent = stack[-1] if stack else -1
                if key != "ROOT" and parent < 0:
                    raise ValueError(f"{words[0]} outside a joint")
                name = f"{names[parent]}_end" if key == "END" else " ".join(words[1:])
                names.append(name)
                is_end.append(key == "END")
                parents.append(parent)
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                columns.append(width)
                pending = len(names) - 1
            elif key == "{":
                if pending is None:
                    raise ValueError("'{' without a joint")
                stack.append(pending)
                pending = None
            elif key == "}":
                if not stack:
                    raise ValueError("unbalanced '}'")
                stack.pop()
            elif key == "OFFSET":
                offset = [float(v) for v in words[1:4]]
                if len(offset) < 3 or not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE for v in offset):
                    raise ValueError(f"OFFSET needs three finite numbers within +-{MAX_COORDINATE:g}, "
                                     f"got {' '.join(words[1:4])!r}")
                offsets[stack[-1]] = offset
            elif key == "CHANNELS":
                if len(words) < 2 or not words[1].isdigit():
                    raise ValueError(f"CHANNELS needs the number of channels first, got {' '.join(words[1:2])!r}")
                count = int(words[1])
                listed = words[2:2 + count]
                if len(listed) != count or any(c[1:].lower() not in ("position", "rotation") or c[0].lower() not in _AXES
                                               for c in listed):
                    raise ValueError(f"CHANNELS {count} lists {' '.join(listed)!r}")
                joint = stack[-1]
                channels[joint] = listed
                columns[joint] = width
                width += count
            elif key != "HIERARCHY":
                raise ValueError(f"unexpected {words[0]!r}")
        except (ValueError, IndexError) as exc:
            raise RetargetError(f"{path}: line {number}: {exc}") from None
    if not names or stack:
        raise RetargetError(f"{path}: not a BVH clip (no complete HIERARCHY)")
    frames, frame_time, values = _motion(motion_text, path, len(lines) + 1)
    if values.size != frames * width:
        raise RetargetError(
            f"{path}: MOTION holds {values.size} numbers, but {frames} frames x {width} channels need {frames * width}"
        )
    if frames == 0:
        raise RetargetError(f"{path}: the clip has no frames")
    if not np.isfinite(values).all():
        raise RetargetError(f"{path}: MOTION frame {int(np.flatnonzero(~np.isfinite(values))[0]) // width} holds a non-finite value")
    motion = values.reshape(frames, width)
    _check_positions(motion, names, channels, columns, path)
    return Clip(names, parents, np.asarray(offsets, float), channels, columns, motion, frame_time, is_end)


def _check_positions(motion: np.ndarray, names: list[str], channels: list[list[str]], columns: list[int],
                     path: Path) -> None:
    """A position channel beyond ``MAX_COORDINATE`` is a one-line error naming its frame, joint and channel."""
    where = [(joint, channel, columns[joint] + k) for joint in range(len(names))
             for k, channel in enumerate(channels[joint]) if channel[1:].lower() == "position"]
    if not where:
        return
    beyond = np.abs(motion[:, [column for _, _, column in where]]) > MAX_COORDINATE
    if beyond.any():
        frame, k = (int(i) for i in np.argwhere(beyond)[0])
        joint, channel, column = where[k]
        raise RetargetError(f"{path}: MOTION frame {frame}: {names[joint]} {channel} is {motion[frame, column]:g}, "
                            f"beyond +-{MAX_COORDINATE:g} (file units)")


def _motion(text: str, path: Path, line: int) -> tuple[int, float, np.ndarray]:
    match = re.search(r"Frames:\s*(\d+)\s*Frame\s*Time:\s*(\S+)", text, flags=re.IGNORECASE)
    if match is None:
        raise RetargetError(f"{path}: line {line}: MOTION needs 'Frames: N' and 'Frame Time: seconds'")
    frames = int(match.group(1))
    try:
        frame_time = float(match.group(2))
    except ValueError:
        frame_time = math.nan
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise RetargetError(f"{path}: Frame Time {match.group(2)!r} must be a positive number of seconds")
    # Frame k is at round(k * Frame Time) ns (int64): a time under 1 ns gives frames one time, and a
    # clip longer than int64 nanoseconds (292 years) cannot be timed at all.
    if frame_time < 1e-9 or max(frames - 1, 0) * frame_time > MAX_CLIP_S:
        raise RetargetError(f"{path}: Frame Time {match.group(2)} s: {frames} frames would not have distinct "
                            f"times in nanoseconds (give seconds per frame, 1e-9 or more, the clip at most "
                            f"{MAX_CLIP_S:g} s long)")
    try:
        values = np.fromstring(text[match.end():], sep=" ")  # whitespace-separated text; a bad token raises
    except ValueError as exc:
        raise RetargetError(f"{path}: MOTION holds a value that is not a number ({exc})") from None
    return frames, frame_time, values


# ----------------------------------------------------------------------------- kinematics


def _turn(world_r: np.ndarray, axis: int, degrees: np.ndarray) -> None:
    """``world_r <- world_r @ R_axis(degrees)`` in place, for stacked ``(F, 3, 3)`` rotations.

    A rotation about a coordinate axis mixes only the other two columns, so this is four products
    of ``(F, 3)`` columns instead of a stacked 3x3 product (which cost three quarters of the read).
    """
    a = np.radians(degrees)[:, None]
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]  # R[i, i] = R[j, j] = c, R[i, j] = -s, R[j, i] = s
    col_i, col_j = world_r[:, :, i].copy(), world_r[:, :, j].copy()
    world_r[:, :, i] = col_i * c + col_j * s
    world_r[:, :, j] = col_j * c - col_i * s


def forward_kinematics(clip: Clip, rest: bool = False) -> np.ndarray:
    """World positions ``(F, N, 3)`` (file units) of every joint and end site; ``rest``: the rest
    pose (offsets only, no channels) as ``(1, N, 3)``."""
    frames = 1 if rest else clip.motion.shape[0]
    count = len(clip.names)
    positions = np.empty((frames, count, 3))
    rotations: dict[int, np.ndarray] = {}
    has_children = set(clip.parents)
    eye = np.broadcast_to(np.eye(3), (frames, 3, 3))
    for joint in range(count):
        local_t = np.broadcast_to(clip.offsets[joint], (frames, 3)).copy()
        parent = clip.parents[joint]
        parent_r = eye if parent < 0 else rotations[parent]
        world_r = parent_r.copy() if joint in has_children else None  # a leaf's rotation moves nothing
        for k, channel in enumerate([] if rest else clip.channels[joint]):
            values = clip.motion[:, clip.columns[joint] + k]
            axis = _AXES[channel[0].lower()]
            if channel[1:].lower() == "position":
                if k == 0 or clip.channels[joint][k - 1][1:].lower() != "position":
                    local_t[:] = 0.0  # position channels replace the offset
                local_t[:, axis] = values
            elif world_r is not None:
                _turn(world_r, axis, values)
        if parent < 0:
            positions[:, joint] = local_t
        else:
            positions[:, joint] = positions[:, parent] + np.einsum("fij,fj->fi", parent_r, local_t)
        if world_r is not None:
            rotations[joint] = world_r
    return positions


# ----------------------------------------------------------------------------- tracker joints


def clip_joints(clip: Clip) -> list[int]:
    """The clip's joints (not its end sites), in file order."""
    return [k for k in range(len(clip.names)) if not clip.is_end[k]]


def _finder_input(clip: Clip, rest: np.ndarray, world: np.ndarray) -> tuple[dict, dict, dict]:
    joints = clip_joints(clip)
    names = {k: clip.names[k] for k in joints}
    parents = {names[k]: (names[clip.parents[k]] if clip.parents[k] >= 0 else None) for k in joints}
    return (parents, {names[k]: rest[k] for k in joints}, {names[k]: world[:, k] for k in joints})


def find_clip_roles(clip: Clip, rest: np.ndarray, world: np.ndarray, path: Path | str) -> RoleMap:
    """The structural finder (``logs/rig.py``) on the clip; ``NotHuman`` names the file and the clip's joints."""
    try:
        return find_roles(*_finder_input(clip, rest, world))
    except NotHuman as exc:
        raise NotHuman(f"{path}: {exc}; joints in the clip: {_joint_list(clip)}; map them with --joint-map FILE.yaml "
                       "(`retarget inspect CLIP --joint-map -` prints one to edit)") from None


def _joint_list(clip: Clip) -> str:
    names = [clip.names[k] for k in clip_joints(clip)]
    return f"{clipped(', '.join(names), JOINT_LIST_CHARS)} ({len(names)} joints)"


def _roles(clip: Clip, rest: np.ndarray, world: np.ndarray, joint_map: Mapping[str, str | None] | None,
           path: Path, notes: list[str]) -> dict[str, int | None]:
    """Tracker joint -> clip joint index (None: absent); the user's map overrides the finder joint by joint."""
    index = {clip.names[k]: k for k in reversed(clip_joints(clip))}  # a repeated name: its first joint
    try:
        found = find_clip_roles(clip, rest, world, path)
        names = dict(found.joints)
        notes.extend(f"BVH skeleton: {note}" for note in found.notes)
    except NotHuman:
        if not joint_map:
            raise
        names = {joint: None for joint in SKELETON_JOINTS}
    if joint_map:
        unknown = sorted({v for v in joint_map.values() if v is not None and v not in index})
        if unknown:
            raise RetargetError(f"{path}: the joint map names joints the clip lacks: {clipped(', '.join(unknown), JOINT_LIST_CHARS)}; "
                                f"joints in the clip: {_joint_list(clip)}")
        names.update(joint_map)
    roles = {joint: (None if names.get(joint) is None else index[names[joint]]) for joint in SKELETON_JOINTS}
    notes.append("BVH joints" + (" (joint map applied)" if joint_map else " (found by structure)") + ": "
                 + ", ".join(f"{j} {clip.names[k]}" for j, k in roles.items() if k is not None)
                 + "; none for " + (", ".join(j for j, k in roles.items() if k is None) or "-"))
    lacking = [j for j in ("torso", "left_shoulder", "right_shoulder") if roles[j] is None]
    arms = [s for s in ("left", "right") if all(roles[f"{s}_{p}"] is not None for p in ("shoulder", "elbow", "hand"))]
    if not arms:
        lacking += [f"{s}_{p}" for s in ("left", "right") for p in ("elbow", "hand") if roles[f"{s}_{p}"] is None]
    if lacking:
        raise RetargetError(f"{path}: tracker joints not found: {', '.join(lacking)}; joints in the clip: {_joint_list(clip)}; "
                            "map them with --joint-map FILE.yaml (`retarget inspect CLIP --joint-map -` prints one to edit)")
    return roles


def suggest_joint_map(path: Path, joint_map: Mapping[str, str | None] | None = None) -> str:
    """A ready-to-edit map file for the clip at ``path``: what the finder found (or nulls where it found
    no human), with ``joint_map``'s entries applied; the clip's joints in a comment."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RetargetError(f"{path}: cannot read ({exc.strerror})") from None
    clip = parse(text, path)
    rest = forward_kinematics(clip, rest=True)[0]
    notes: tuple[str, ...] = ()
    try:
        found = find_roles(*_finder_input(clip, rest, forward_kinematics(clip)))
        roles, notes = dict(found.joints), found.notes
    except NotHuman as exc:
        roles = {joint: None for joint in SKELETON_JOINTS}
        notes = (f"{exc}: fill in every joint you can (torso, both shoulders and an arm at least)",)
    roles.update(joint_map or {})
    return format_joint_map(roles, [clip.names[k] for k in clip_joints(clip)], path.name, notes)


def _up_axis(roles: dict[str, int | None], world: np.ndarray, path: Path) -> np.ndarray:
    """Unit vector (file coordinates): the median over frames of torso to neck (else head, else the
    shoulders' midpoint), the body frame's own z (``skeleton.body_frames``): from the body, never from
    the zero-rotation pose, and the same whether the joints came from the finder or a map."""
    top_joint = roles["neck"] if roles["neck"] is not None else roles["head"]
    if top_joint is not None:
        top = world[:, top_joint]
    else:
        top = (world[:, roles["left_shoulder"]] + world[:, roles["right_shoulder"]]) / 2
    rise = np.median(top - world[:, roles["torso"]], axis=0)
    norm = float(np.linalg.norm(rise))
    if not norm > 0:
        raise RetargetError(f"{path}: the torso is at the neck (or the shoulders' midpoint) in the median frame; "
                            "cannot find the clip's up axis")
    return rise / norm


def _path_length(clip: Clip, bones: np.ndarray, a: int, b: int) -> float:
    """Sum of bone lengths on the tree path from joint ``a`` to joint ``b`` (``bones[k]``: joint k to its parent)."""
    up_a = [a]
    while clip.parents[up_a[-1]] >= 0:
        up_a.append(clip.parents[up_a[-1]])
    seen = set(up_a)
    total, k = 0.0, b
    while k not in seen:
        total += bones[k]
        k = clip.parents[k]
    return total + sum(bones[j] for j in up_a[:up_a.index(k)])


def stature(clip: Clip, roles: dict[str, int | None], world: np.ndarray) -> tuple[float, str]:
    """The actor's standing height in file units and what it was measured on: the tree path from each
    foot (ankle) to the head (else the neck), over median bone lengths (pose-free: raised arms, a bent
    rest pose and end sites change nothing), divided by the fraction of a standing height that path
    spans (``STATURE_FRACTION``); without feet, hips-to-head over its fraction."""
    bones = np.zeros(len(clip.names))
    has_parent = np.asarray(clip.parents) >= 0
    lengths = np.linalg.norm(world[:, has_parent] - world[:, np.asarray(clip.parents)[has_parent]], axis=2)
    bones[has_parent] = np.median(lengths, axis=0)
    top_role = "head" if roles["head"] is not None else "neck" if roles["neck"] is not None else None
    feet = [roles[f] for f in ("left_foot", "right_foot") if roles[f] is not None]
    if top_role is not None and feet:
        span = float(np.mean([_path_length(clip, bones, foot, roles[top_role]) for foot in feet]))
        return span / STATURE_FRACTION[f"foot-{top_role}"], f"feet to {top_role}"
    top = roles[top_role] if top_role is not None else roles["left_shoulder"]
    part = top_role or "shoulder"
    return _path_length(clip, bones, roles["torso"], top) / STATURE_FRACTION[f"torso-{part}"], f"torso to {part}"


def _scale(scale: str | None, height: float, measured_on: str, path: Path, notes: list[str]) -> float:
    if scale is not None:
        text = str(scale).strip().lower()
        if text in UNITS:
            return UNITS[text]
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not (math.isfinite(value) and value > 0):
            raise RetargetError(f"--bvh-scale {scale!r}: give metres per BVH unit (e.g. 0.01) or one of {', '.join(UNITS)}")
        return value
    plausible = [u for u in UNITS if HEIGHT_RANGE_M[0] <= height * UNITS[u] <= HEIGHT_RANGE_M[1]]
    if not plausible:
        options = ", ".join(f"{height * UNITS[u]:.3g} m in {u}" for u in UNITS)
        raise RetargetError(
            f"{path}: cannot tell the BVH unit: the actor is {height:.4g} units tall ({measured_on}), which no unit makes "
            f"a person of {HEIGHT_RANGE_M[0]}-{HEIGHT_RANGE_M[1]} m ({options}); pass --bvh-scale (metres per unit, "
            f"or one of {', '.join(UNITS)})")
    unit = min(plausible, key=lambda u: abs(math.log(height * UNITS[u] / HEIGHT_M)))
    notes.append(f"BVH unit: {unit} ({UNITS[unit]:g} m per unit), chosen from the actor's height of {height:.4g} units "
                 f"({measured_on}) = {height * UNITS[unit]:.2f} m; --bvh-scale overrides")
    return UNITS[unit]


def _place(positions: np.ndarray, up: np.ndarray, path: Path, notes: list[str]) -> np.ndarray:
    """Rigidly move the actor (file axes, metres) into the sensor frame, facing the sensor."""
    j = {name: k for k, name in enumerate(SKELETON_JOINTS)}
    left = positions[:, j["left_shoulder"]] - positions[:, j["right_shoulder"]]  # (F, 3)
    left -= (left @ up)[:, None] * up
    forward = np.cross(left, up)  # body x = y x z
    heading = np.nanmedian(forward, axis=0)
    heading -= (heading @ up) * up
    if not np.isfinite(heading).all() or np.linalg.norm(heading) < 1e-9:
        raise RetargetError(f"{path}: cannot tell which way the actor faces (shoulders on the up axis)")
    heading /= np.linalg.norm(heading)
    lateral = np.cross(up, heading)  # the actor's left
    # Rows: file vector -> sensor coordinates. Actor forward -> -x (towards the sensor), left -> -y, up -> z.
    rotation = np.stack([-heading, -lateral, up])
    placed = positions @ rotation.T
    torso = np.nanmedian(placed[:, j["torso"]], axis=0)
    placed += np.array([SENSOR_DISTANCE_M, 0.0, SENSOR_BELOW_TORSO_M]) - torso
    notes.append(f"BVH actor placed facing the sensor: median torso {SENSOR_DISTANCE_M} m in front of it, "
                 f"{SENSOR_BELOW_TORSO_M} m above (sensor frame: x out of the sensor, y left, z up)")
    return placed
