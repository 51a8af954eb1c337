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

Joint names (after dropping a ``namespace:`` prefix such as Mixamo's ``mixamorig:``; case-insensitive)
map to the tracker's joints by ``JOINT_MAP``, first match wins:

============== ===========================================================================
tracker joint  BVH names (CMU / LAFAN1 / Mixamo use the first of each)
============== ===========================================================================
head           Head
neck           Neck, Neck1
torso          Spine1, Spine, Chest, Spine2, Hips
left_shoulder  LeftArm, LeftUpperArm, l_shoulder   (``LeftShoulder`` is the clavicle there)
left_elbow     LeftForeArm, LeftLowerArm, l_elbow
left_hand      LeftHand, l_wrist
left_hip       LeftUpLeg, LeftThigh, l_hip
left_knee      LeftLeg, LeftShin, LeftLowLeg, l_knee
left_foot      LeftFoot, l_ankle
(right_*)      the same with Right / r_
============== ===========================================================================

Units (metres per BVH unit): ``--bvh-scale`` gives a number or one of ``UNITS``; by default the
unit that makes the rest pose's standing height (top to bottom along the up axis) nearest 1.7 m
(on a log scale) is chosen, and a note says which and the height it gives; a height outside
1.0..2.4 m with every unit is an error asking for ``--bvh-scale``. ``cmu`` is the CMU database's
BVH unit (1/0.45 inch).

Placement (the frame convention): the clip's up axis is the rest pose's hips-to-head direction
(Y in nearly all files). The actor is turned about it so that its median facing direction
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RetargetError, listed
from ..session import SKELETON_JOINTS, Examples, Session, StreamInfo

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}
HEIGHT_M = 1.7  # the standing height units are judged by
HEIGHT_RANGE_M = (1.0, 2.4)
SENSOR_DISTANCE_M = 2.2  # the actor's median torso in front of the sensor (skeleton.SensorPlacement)
SENSOR_BELOW_TORSO_M = 0.15
#: The largest coordinate (an OFFSET or a position channel, file units) read: 1e9 mm is 1,000 km, so
#: no capture comes near it, and squares and sums of coordinates stay far from float64 overflow
#: (a 1e308 position would make the skeleton's lengths infinite).
MAX_COORDINATE = 1e9
MAX_CLIP_S = 2.0**62 / 1e9  # the longest clip whose frame times fit int64 nanoseconds (with room to spare)
SCHEMA = "BVH"
TOPIC = "(bvh motion)"

_SIDES = {"left": ("Left", "l_"), "right": ("Right", "r_")}
_LIMB = {
    "shoulder": ("{s}Arm", "{s}UpperArm", "{p}shoulder"),
    "elbow": ("{s}ForeArm", "{s}LowerArm", "{p}elbow"),
    "hand": ("{s}Hand", "{p}wrist"),
    "hip": ("{s}UpLeg", "{s}Thigh", "{p}hip"),
    "knee": ("{s}Leg", "{s}Shin", "{s}LowLeg", "{p}knee"),
    "foot": ("{s}Foot", "{p}ankle"),
}
#: Tracker joint -> BVH joint names, first match wins (see the module docstring).
JOINT_MAP: dict[str, tuple[str, ...]] = {
    "head": ("Head",),
    "neck": ("Neck", "Neck1"),
    "torso": ("Spine1", "Spine", "Chest", "Spine2", "Hips"),
    **{f"{side}_{part}": tuple(n.format(s=s, p=p) for n in names)
       for side, (s, p) in _SIDES.items() for part, names in _LIMB.items()},
}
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


def read_bvh(path: Path, scale: str | None = None) -> tuple[Session, int]:
    """The clip at ``path`` as a ``Session`` (no examples) and the file's size in bytes."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RetargetError(f"{path}: cannot read ({exc.strerror})") from None
    clip = parse(text, path)
    notes: list[str] = []
    rest = forward_kinematics(clip, rest=True)[0]  # (N, 3)
    up = _up_axis(clip, rest, path)
    metres = _scale(scale, rest, up, path, notes)
    world = forward_kinematics(clip) * metres  # (F, N, 3)
    positions = _tracker_joints(clip, world, path)
    positions = _place(positions, up, path, notes)
    frames = positions.shape[0]
    times = np.rint(np.arange(frames) * clip.frame_time * 1e9).astype(np.int64)
    session = Session(
        source=str(path), times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
        examples=Examples.empty(), skeleton_stream=StreamInfo(TOPIC, SCHEMA, "bvh", frames),
        metadata={"bvh_scale_m": repr(metres)}, warnings=tuple(notes),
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
    return Clip(names, parents, np.asarray(offsets, float), channels, columns, motion, frame_time)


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


def _find(clip: Clip, joint: str) -> int | None:
    keyed = {name.rsplit(":", 1)[-1].lower(): k for k, name in enumerate(clip.names)}
    for candidate in JOINT_MAP[joint]:
        k = keyed.get(candidate.lower())
        if k is not None:
            return k
    return None


def _tracker_joints(clip: Clip, world: np.ndarray, path: Path) -> np.ndarray:
    found = {joint: _find(clip, joint) for joint in SKELETON_JOINTS}
    needed = ("neck", "torso", "left_shoulder", "right_shoulder")
    lacking = [j for j in needed if found[j] is None]
    arms = [s for s in ("left", "right") if all(found[f"{s}_{p}"] is not None for p in ("shoulder", "elbow", "hand"))]
    if lacking or not arms:
        names = listed(n for n in clip.names if not n.endswith("_end"))
        missing = lacking or ["an arm's shoulder, elbow and hand"]
        raise RetargetError(
            f"{path}: BVH joints for {', '.join(missing)} not found (joints in the clip: {names}); "
            "names read: CMU, LAFAN1, Mixamo (LeftArm, LeftForeArm, LeftHand, Neck, Spine1, ...), see logs/bvh.py JOINT_MAP"
        )
    positions = np.full((world.shape[0], len(SKELETON_JOINTS), 3), np.nan)
    for j, joint in enumerate(SKELETON_JOINTS):
        if found[joint] is not None:
            positions[:, j] = world[:, found[joint]]
    return positions


def _up_axis(clip: Clip, rest: np.ndarray, path: Path) -> np.ndarray:
    """Unit vector (file coordinates) from the hips (root) to the head in the rest pose."""
    top = _find(clip, "head")
    if top is None:
        top = _find(clip, "neck")
    if top is None:
        raise RetargetError(f"{path}: no Head or Neck joint to find the clip's up axis")
    rise = rest[top] - rest[0]
    norm = np.linalg.norm(rise)
    if norm == 0:
        raise RetargetError(f"{path}: the rest pose's head is at the root; cannot find the up axis")
    return rise / norm


def _scale(scale: str | None, rest: np.ndarray, up: np.ndarray, path: Path, notes: list[str]) -> float:
    height = float(np.ptp(rest @ up))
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
    unit = min(UNITS, key=lambda u: abs(math.log(max(height * UNITS[u], 1e-12) / HEIGHT_M)))
    metres = height * UNITS[unit]
    if not HEIGHT_RANGE_M[0] <= metres <= HEIGHT_RANGE_M[1]:
        raise RetargetError(
            f"{path}: cannot tell the BVH unit: the rest pose is {height:g} units tall ({metres:.2f} m in {unit}, "
            f"the nearest to a {HEIGHT_M} m person); pass --bvh-scale (metres per unit, or one of {', '.join(UNITS)})"
        )
    notes.append(f"BVH unit: {unit} ({UNITS[unit]:g} m per unit), chosen from the rest pose's height of {height:g} units "
                 f"= {metres:.2f} m; --bvh-scale overrides")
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
