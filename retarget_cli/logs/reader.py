"""Read an MCAP session log into a ``Session`` (shapes and units: see ``retarget_cli.session``).

One streaming pass over the file's records (``mcap_records.iter_records``, which counts damaged and
missing chunks instead of dropping them in silence): it works on
files whose summary lacks schemas or channels, reads unchunked files, and on a truncated file
yields every complete chunk before the cut (``Session.truncated`` and a warning say so). Skeleton
messages are decoded as they arrive, with the schema stored in the file (``decoders``), into flat
lists; arrays ``(F, J, 3)`` are built once at the end.
Why not the indexed reader: these logs interleave every topic in every chunk, so the index saves
no reading; its log-time heap is pure overhead (the whole read_session runs faster than indexed
iteration plus ``json.loads``, see ``benchmarks/bench_read.py``); and one code path then covers
indexed, summary-less (112 of the 416 conformance files) and truncated files alike. Message
counts per topic come from the same pass. Log times are checked per topic in file order.

Streams:
- skeleton: channels with schema ``foxglove.FrameTransforms`` / ``foxglove.FrameTransform`` (json or
  protobuf, the Foxglove SDK's default, decoded by ``protobuf.py``),
  ``tf2_msgs/msg/TFMessage`` (cdr) or ``foxglove_msgs/msg/FrameTransforms`` (cdr or json), or
  ``config.session.skeleton_topic``. Several (``/skeleton/<id>``) -> the one with most
  frames, with a warning. Messages holding no skeleton joint (robot links, cameras on ``/tf``) are
  skipped: they neither make nor split frames.
  Frames: a tracker may send a whole frame per message (this project's writer, Foxglove) or one
  transform per message (openni_tracker: a ``TransformBroadcaster`` call per joint, each stamped
  with its own ``now()``, so one frame's 15 joints arrive microseconds to a millisecond apart).
  Both are read with one rule, per tracked user: a user's frame collects consecutive messages
  with that user's joints until one repeats a joint frame name already in the frame
  (``right_hand_1``; names, not canonical joints, so a tracker's ``WRIST_RIGHT`` and
  ``HAND_RIGHT`` stay one frame) or comes more than ``config.session.frame_window_ms`` after the
  frame's first message; then that message opens the user's next frame. So users interleaved
  joint by joint do not split each other's frames, a frame with missing joints still ends at the
  window, and whole-frame messages at the tracker's rate each make a frame. **Frame time = MCAP
  ``log_time`` of the frame's first message.** Messages at the frame's own log time always stay in
  it (a repeated joint is then overwritten by the later one and counted in a warning, so frame
  times strictly increase). An empty message is a frame without joints (the tracker saw nobody)
  and ends every open frame. Header stamps inside messages are not used: log time is the one
  clock every topic shares.
  Users (openni ``_<user>`` suffix; none = user 0): the operator is the user present at the
  examples, facing the sensor and nearest the centre, else tracked longest (``logs.operator``;
  ``--user N`` chooses), plus users whose time spans never overlap it (openni's new id for a
  person lost and re-detected); a user tracked at the same time (a bystander) is left out, with a
  warning that names each user's evidence. A
  joint-like frame name hanging from another joint-like frame (a nested skeleton's relative
  translations, or a humanoid robot's links: NAO's ``Head`` under ``Neck``) is not a joint; its
  user is passed over while another exists; otherwise the skeleton is a transform tree (tf or Foxglove
  users publishing ``torso -> neck -> head``): the file is read a second time keeping the skeleton's
  messages, and each transform is composed along its parent chain to the tree's root, the sensor frame,
  with static transforms (topics ending ``tf_static``, latched) (``logs.tftree``); the names are then
  matched on the composed positions. Flat skeletons are read in one pass, as before.
- examples: ``config.session.example_topic``, else ``/retarget/examples``, else a joint-state
  topic whose name contains "example". Each labels the skeleton frame with the same log time,
  else the nearest within ``config.session.example_tolerance_ms``; an example with no frame that
  near (a tracker dropout) is skipped with a warning naming it, and the others keep their numbers
  (message index on the topic). A joint position that is NaN or infinite is left out of its
  example (it then does not constrain that joint), with a warning naming the example and joint.
  Joint-state channels are kept raw and decoded only if used, so a robot's ``/joint_states``
  costs no decoding and its quirks (``position[]`` shorter than ``name[]``) raise nothing.
- intended: ``/retarget/intended`` (simulated sessions), matched to frames the same way.

Gaps: a joint missing from a frame, or reported with confidence below
``config.session.min_confidence``, is NaN in that frame. User-caused problems (empty file, not
MCAP, corrupt records, no skeleton topic, a message not matching its schema, non-finite
skeleton or intended positions, log times going backwards, a log time of 2^63 ns or later on a stream
read: times are int64 ns) raise a one-line ``RetargetError``; names quoted from the file are clipped.
A median frame rate outside 1 Hz..1 kHz is a warning naming the likely unit mistake
(``session.rate_warnings``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from mcap.records import Channel, Message, Metadata, Schema

from ..config import RobotConfig, SessionDefaults
from ..errors import RetargetError, clipped, listed, short_repr
from ..numbers import MAX_ANGLE_RAD, MAX_POSITION_M, angles_out_of_range, positions_out_of_range
from ..session import (EXAMPLES_TOPIC, INTENDED_TOPIC, SKELETON_JOINTS, Examples, LogDamage, Session, StreamInfo, nearest_frames,
                       rate_warnings)
from . import decoders, formats, operator, protobuf, ros1, schemas
from .mcap_records import Damage, Truncated, iter_records
from .names import canonical_joint
from .writer import METADATA_NAME

_MAGIC = b"\x89MCAP0\r\n"
_JOINT_INDEX = {name: i for i, name in enumerate(SKELETON_JOINTS)}
_TIME_LIMIT = 1 << 63  # log times at or past this do not fit the int64 nanoseconds the reader keeps
_USERS = 1 << 16  # code = user * len(SKELETON_JOINTS) + joint; user 0 = no suffix
# MCAP does not require messages in log-time order (`mcap doctor` only warns); this reader reads in
# file order, which keeps one streaming pass for indexed, summary-less and truncated files alike.
_UNSORTED = "; MCAP allows unsorted files: `mcap sort FILE -o sorted.mcap` (MCAP CLI) writes them in log-time order"


@dataclass(frozen=True)
class TopicInfo:
    """A channel found in the file (for ``inspect`` and error messages)."""

    topic: str
    schema: str
    message_encoding: str
    messages: int


@dataclass
class LogContents:
    """Everything one pass found: the session plus the file's topics."""

    session: Session
    topics: list[TopicInfo]
    size_bytes: int


#: File suffixes ``read_session`` reads (lower case): MCAP, ROS 1 bags, rosbag2 SQLite files, BVH clips.
#: ``retarget sweep`` searches folders for these.
SESSION_SUFFIXES: tuple[str, ...] = formats.SESSION_SUFFIXES


def read_session(path: str | os.PathLike[str], config: RobotConfig | None = None,
                 options: formats.ReadOptions | None = None) -> Session:
    """Decode the session at ``path`` (MCAP, ROS 1 bag, rosbag2 or BVH, by content); ``config``
    supplies topic names, tolerance, confidence; ``options`` the settings of particular kinds and
    ``options.user`` (``--user``) the tracked user who is the operator (default: ``logs.operator``)."""
    return read_log(path, config, options).session


def read_log(path: str | os.PathLike[str], config: RobotConfig | None = None,
             options: formats.ReadOptions | None = None) -> LogContents:
    """Like ``read_session`` but also returns every topic in the file with its message count."""
    path = Path(path)
    settings = config.session if config is not None else SessionDefaults()
    kind = formats.kind_of(path)
    notes: list[str] = []
    if kind == "folder":  # no metadata.yaml: the one recording inside, with a note, or a one-line error
        path, kind, note = _recording_in_folder(path)
        notes.append(note)
    if kind == "bvh":  # motion capture: no topics, an actor as the operator (logs/bvh.py)
        from .bvh import read_bvh

        options = options or formats.ReadOptions()
        joint_map = options.joint_map if options.joint_map is not None else settings.joint_map
        session, size = read_bvh(path, options.bvh_scale, dict(joint_map) if joint_map else None)
        if notes:
            session = replace(session, warnings=(*notes, *session.warnings))
        stream = session.skeleton_stream
        return LogContents(session, [TopicInfo(stream.topic, stream.schema, stream.encoding, stream.messages)], size)
    user = (options or formats.ReadOptions()).user
    try:
        return _scan_and_assemble(path, kind, _Scan(path, settings, user=user, warnings=list(notes)))
    except _TreeNeeded:  # joints hang from joints: read again, keeping the skeleton's messages to compose the tree
        return _scan_and_assemble(path, kind, _Scan(path, settings, user=user, warnings=list(notes), tree=True))


def _scan_and_assemble(path: Path, kind: str, scan: _Scan) -> LogContents:
    if kind in ("bag", "rosbag2"):  # ROS bags: the same pass, fed by rosbags (logs/bags.py)
        from .bags import scan_bag

        size = scan_bag(path, kind, scan)
        return LogContents(scan.assemble(), scan.topics(), size)
    size = _check_file(path)
    with open(path, "rb") as handle:
        scan.run(handle, size)
    return LogContents(scan.assemble(), scan.topics(), size)


def check_example_joints(examples: Examples, arm_joints: tuple[str, ...], where: str = "session") -> None:
    """Raise if an example names a joint the robot lacks (a leading '/' is optional)."""
    valid = {joint.lstrip("/") for joint in arm_joints}
    for k, name in enumerate(examples.joint_names):
        if name.lstrip("/") in valid:
            continue
        used = np.flatnonzero(np.isfinite(examples.targets[:, k]))
        first = int(examples.numbering()[used[0]]) if used.size else 0
        raise RetargetError(f"{where}: example {first} names joint {_q(name)}; valid: {', '.join(arm_joints)}")


# ----------------------------------------------------------------------------- opening


def _recording_in_folder(folder: Path) -> tuple[Path, str, str]:
    """The one session file in a folder without ``metadata.yaml`` (a rosbag2 recording whose metadata
    was lost, or a folder holding one log), its kind and a note; else a one-line error."""
    if not folder.exists():
        raise RetargetError(f"{folder}: no such file")
    found = formats.session_files_in(folder)
    if len(found) != 1:
        held = ", ".join(clipped(p.name, 80) for p in found[:5]) or "no .mcap, .bag, .db3 or .bvh file"
        raise RetargetError(f"{folder}: a folder without metadata.yaml is not a rosbag2 recording (it holds {held}); "
                            "name one session file in it instead")
    inner = found[0]
    note = (f"{folder}: no metadata.yaml; read {inner.name}, the one recording inside, alone "
            "(its message counts are not checked against the folder's metadata)")
    return inner, formats.kind_of(inner), note


def _check_file(path: Path) -> int:
    if not path.exists():
        raise RetargetError(f"{path}: no such file")
    if not path.is_file():
        raise RetargetError(f"{path}: not a file")
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            head = handle.read(4096)  # enough to tell an LFS pointer or a URDF (formats.not_a_session)
    except OSError as exc:
        raise RetargetError(f"{path}: cannot read ({exc.strerror})") from exc
    if head[:len(_MAGIC)] != _MAGIC:
        reason = formats.not_a_session(path, head, size)
        raise RetargetError(f"{path}: {reason or 'not an MCAP file (no MCAP magic at the start)'}")
    return size


# ----------------------------------------------------------------------------- accumulators


@dataclass(frozen=True)
class _Names:
    """What a message's tuple of frame names means (computed once per distinct tuple)."""

    codes: list[int]  # per transform: user * J + joint, -1 for other frames (unknown or nested names)
    users: tuple[int, ...]  # users with a joint in the message, first-seen order
    joints: tuple[frozenset[str], ...]  # per user in ``users``: its joint frame names (for grouping)
    user_of: list[int]  # per transform: its user, -1 for other frames


class _SkeletonStream:
    """Decoded skeleton messages of one channel as flat lists (one entry per transform).

    Frames are grouped per tracked user (module docstring), so a user's frames are not opened or
    split by another user's messages, nor by robot links that happen to carry joint-like names.
    A frame name is classified once, when first seen: a joint frame hanging from another joint
    frame is nested (relative translations) and is not read as a joint; a user with nested frames
    is read only if no other user is available, and then as a transform tree (``compose_tree``, the second pass).
    """

    def __init__(
        self, path: Path, topic: str, schema: str, encoding: str, decode, parents, min_confidence: float, window_ns: int,
        poses=None,
    ) -> None:
        self.where = f"{path}: topic {clipped(topic, 200)}"
        self.topic, self.schema, self.encoding, self.decode = topic, schema, encoding, decode
        self.parents = parents  # decoded only for messages bringing a joint-like frame name not seen before
        # A transform tree (``poses``: the factory of the local-pose decoder): messages kept raw, nesting
        # not refused; ``compose_tree`` turns translations into root-frame positions before ``build``.
        self.poses = poses
        self.raw: list[bytes] = []
        self.min_confidence = min_confidence
        self.window_ns = window_ns
        self.codes: list[int] = []
        self.frames: list[int] = []  # per transform: frame index within its user's frames (0 for other frames)
        self.xyz: list = []
        self.confidence: list = []
        self.has_confidence = False
        self.message_starts: list[int] = []  # index into the per-transform lists, per message
        self.user_times: dict[int, list[int]] = {}  # per user: frame times (log time of each frame's first message)
        self.empty_times: list[int] = []  # empty messages: frames without joints (the tracker saw nobody)
        self.unknown_names: set[str] = set()
        self.nested: dict[int, tuple[int, str, str]] = {}  # user -> first (message, frame name, parent) nesting
        self.messages = 0
        self.last_time: int | None = None
        self.same_time_repeats = 0  # messages repeating a joint of a frame at that frame's log time
        self._code_of: dict[str, int] = {}
        self._names: dict[tuple, _Names] = {}
        # Open frame per user: [start log time, joint names in it, frame index]; cleared by an empty message.
        self._open: dict[int, list] = {}

    def add(self, log_time: int, data: bytes) -> None:
        index = self.messages
        self.messages += 1
        if self.poses is not None:
            self.raw.append(data)
        if self.last_time is not None and log_time < self.last_time:
            raise RetargetError(
                f"{self.where} message {index}: log time {log_time} ns goes backwards "
                f"(previous message at {self.last_time} ns){_UNSORTED}"
            )
        self.last_time = log_time
        try:
            names, xyz, confidence = self.decode(data)
            key = tuple(names)
            info = self._names.get(key)
            if info is None:
                info = self._describe(key, index, data)
        except (decoders.DecodeError, KeyError, TypeError, AttributeError, ValueError) as exc:
            raise RetargetError(f"{self.where} message {index} does not match schema {self.schema} ({_reason(exc)})") from None
        if len(xyz) != 3 * len(names):
            raise RetargetError(f"{self.where} message {index} does not match schema {self.schema} (translation count)")
        self.message_starts.append(len(self.codes))
        if not names:  # the tracker saw nobody: a frame without joints; every open frame ends here
            if not self.empty_times or self.empty_times[-1] != log_time:
                self.empty_times.append(log_time)
            self._open.clear()
            return
        users = info.users
        if not users:
            return  # only other frames (robot links, cameras): not part of any skeleton frame
        if len(users) == 1:
            frame = self._frame(users[0], log_time, info.joints[0])
            self.frames += [frame] * len(names)
        else:  # several users in one message (a whole-frame TFMessage of two people)
            frame_of = {u: self._frame(u, log_time, joints) for u, joints in zip(users, info.joints)}
            self.frames += [frame_of.get(u, 0) for u in info.user_of]
        self.codes += info.codes
        self.xyz += xyz
        if confidence is not None:
            self.has_confidence = True
            self.confidence += confidence
        else:
            self.confidence += [np.nan] * len(names)

    def _frame(self, user: int, log_time: int, joints: frozenset[str]) -> int:
        """Index of ``user``'s frame this message's joints belong to, opening a frame if needed.

        A message joins the user's open frame unless it repeats a joint frame name already there or
        comes more than the window after the frame's first message. A repeat at the frame's own log
        time stays in it (later wins): frame times strictly increase. One set test per message.
        """
        state = self._open.get(user)
        if state is not None:
            start = state[0]
            if log_time - start <= self.window_ns and (log_time == start or state[1].isdisjoint(joints)):
                if log_time == start and not state[1].isdisjoint(joints):
                    self.same_time_repeats += 1
                state[1].update(joints)
                return state[2]
        times = self.user_times.setdefault(user, [])
        if not times or times[-1] != log_time:  # (equal: reopened after an empty message at this log time)
            times.append(log_time)
        self._open[user] = [log_time, set(joints), len(times) - 1]
        return len(times) - 1

    def _describe(self, key: tuple, index: int, data: bytes) -> _Names:
        """Classify the frame names of a message; new joint-like names are checked against their parents."""
        new = [name for name in key if name not in self._code_of]
        if new:
            if any(not isinstance(name, str) for name in new):
                raise TypeError("child_frame_id is not a string")
            parent_of: dict = {}
            if self.poses is None and any(canonical_joint(name)[0] is not None for name in new):
                try:
                    parent_of = dict(zip(key, self.parents(data)))
                except (decoders.DecodeError, KeyError, TypeError, AttributeError, ValueError):
                    parent_of = {}
            for name in new:
                joint, user = canonical_joint(name)
                code = -1
                if joint is None:
                    self.unknown_names.add(name)
                else:
                    parent = parent_of.get(name)
                    if isinstance(parent, str) and canonical_joint(parent)[0] is not None:
                        self.nested.setdefault(user or 0, (index, name, parent))
                    else:
                        code = (user or 0) * len(SKELETON_JOINTS) + _JOINT_INDEX[joint]
                self._code_of[name] = code
        codes = [self._code_of[name] for name in key]
        user_of = [code // len(SKELETON_JOINTS) if code >= 0 else -1 for code in codes]
        users = tuple(dict.fromkeys(u for u in user_of if u >= 0))
        joints = tuple(frozenset(n for n, u in zip(key, user_of) if u == user) for user in users)
        info = _Names(codes, users, joints, user_of)
        if len(self._names) < 65536:  # bounded: whole-frame logs with gaps see many subsets
            self._names[key] = info
        return info

    def decode_poses(self) -> list[tuple[list, list, list]]:
        """Every message's local poses (a transform tree), one-line errors naming the message."""
        decode = self.poses()
        found = []
        for index, data in enumerate(self.raw):
            try:
                children, parents, values = decode(data)
            except (decoders.DecodeError, KeyError, TypeError, AttributeError, ValueError) as exc:
                raise RetargetError(f"{self.where} message {index} does not match schema {self.schema} ({_reason(exc)})") from None
            found.append((children, parents, values))
        return found

    def compose_tree(self, static: list[tuple[list, list, list]], static_topics: list[str]) -> list[str]:
        """Replace each joint reading's translation (relative to its parent) by its position in the tree's
        root frame (``logs.tftree``), with ``static`` transforms (latched, every time); readings whose chain
        reaches no root are left out (gaps). Returns notes."""
        from .tftree import compose

        names: dict[str, int] = {}
        ids = lambda seq: [names.setdefault(n if isinstance(n, str) else "", len(names)) for n in seq]  # noqa: E731
        children, parents, values, message = [], [], [], []
        counts = np.diff(np.asarray([*self.message_starts, len(self.codes)], dtype=np.int64))
        kept = []  # reading index of each entry of self.codes, in order
        for index, (child, parent, local) in enumerate(self.decode_poses()):
            if counts[index]:
                if len(child) != counts[index]:
                    raise RetargetError(f"{self.where} message {index} does not match schema {self.schema} (transform count)")
                kept.extend(range(len(children), len(children) + len(child)))
            children += ids(child)
            parents += ids(parent)
            values += local
            message += [index] * len(child)
        for child, parent, local in static:
            children += ids(child)
            parents += ids(parent)
            values += local
            message += [-1] * len(child)
        message_of = np.asarray(message, dtype=np.int64)
        horizon = message_of.copy()
        codes = np.asarray(self.codes, dtype=np.int64)
        kept_at = np.asarray(kept, dtype=np.int64)
        joint = codes >= 0
        if joint.any():  # a joint reading's parent may come later in the same tracker frame
            key = (codes[joint] // len(SKELETON_JOINTS)) * (int(np.max(self.frames)) + 1) + np.asarray(self.frames)[joint]
            groups, inverse = np.unique(key, return_inverse=True)
            last = np.full(groups.size, -1, dtype=np.int64)
            np.maximum.at(last, inverse, message_of[kept_at[joint]])
            horizon[kept_at[joint]] = last[inverse]
        try:
            local = np.asarray(values, dtype=np.float64).reshape(-1, 7)
        except (TypeError, ValueError, OverflowError):
            raise RetargetError(f"{self.where}: a transform's translation or rotation is not a number") from None
        tree = compose(np.asarray(children, dtype=np.int64), np.asarray(parents, dtype=np.int64), local, message_of, horizon)
        self.xyz = tree.positions[kept_at].reshape(-1).tolist()
        unresolved = joint & ~tree.resolved[kept_at]
        notes = []
        if unresolved.any():
            self.codes = np.where(unresolved, -1, codes).tolist()
            notes.append(f"{self.topic}: {int(unresolved.sum())} joint readings left out: their parent chain reaches no "
                         "root frame (a parent not yet published, a cycle, or a zero quaternion on the way)")
        frame_names = {v: k for k, v in names.items()}
        roots = sorted({frame_names[int(r)] for r in tree.root[kept_at[joint & tree.resolved[kept_at]]]})
        static_text = f", with static transforms from {', '.join(map(_q, static_topics))}" if static_topics else ""
        notes.append(f"{self.topic}: a transform tree: joint positions composed along their parent chains to the root "
                     f"frame {', '.join(_q(r) for r in roots[:3]) or 'none'}{static_text}")
        if len(roots) > 1:
            notes.append(f"{self.topic}: joints hang from {len(roots)} separate root frames; their positions are "
                         "not in one frame")
        return notes

    def skeleton_frames(self) -> int:
        """Frames of the busiest user (0: the stream holds no skeleton joint)."""
        return max((len(times) for times in self.user_times.values()), default=0)

    def build(self, example_times: np.ndarray | None = None, tolerance_ns: int = 0,
              user: int | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Frame times ``(F,)``, positions ``(F, J, 3)`` (NaN gaps), notes, for the operator's user(s);
        ``example_times`` (log times of the examples) and ``user`` (``--user``) help choose them."""
        notes: list[str] = []
        codes = np.asarray(self.codes, dtype=np.int64)
        frames = np.asarray(self.frames, dtype=np.int64)
        xyz = self._numbers(self.xyz, "translation").reshape(-1, 3)
        known = codes >= 0
        users = np.where(known, codes // len(SKELETON_JOINTS), -1)
        evidence = lambda pool, readings: self._evidence(pool, readings, users, codes, frames, xyz,  # noqa: E731
                                                         example_times, tolerance_ns)
        chosen = self._choose_users(users[known], notes, evidence, user, 0 if example_times is None else len(example_times))
        mine = np.isin(users, chosen) & known
        self._check_finite(xyz, mine, codes)
        if self.has_confidence:
            confidence = self._numbers(self.confidence, "confidence")
            low = mine & (confidence < self.min_confidence)
            if low.any():
                notes.append(f"{int(low.sum())} joint readings below confidence {self.min_confidence} made gaps")
            mine &= ~low
        user_times = {u: np.asarray(self.user_times[u], dtype=np.int64) for u in chosen.tolist()}
        times = np.unique(np.concatenate([*user_times.values(), np.asarray(self.empty_times, dtype=np.int64)]))
        positions = np.full((times.size, len(SKELETON_JOINTS), 3), np.nan)
        for user, own in user_times.items():
            rows = np.searchsorted(times, own)  # this user's frame f is row rows[f]
            take = mine & (users == user)
            positions[rows[frames[take]], codes[take] % len(SKELETON_JOINTS)] = xyz[take]
        if self.same_time_repeats:
            notes.append(
                f"{self.topic}: {self.same_time_repeats} {'message repeats' if self.same_time_repeats == 1 else 'messages repeat'} "
                "a joint of a frame at that frame's own log time "
                "(the later reading kept); if log times are not capture times (a coarse /clock), frames have been merged"
            )
        if self.unknown_names:
            shown = ", ".join(_q(n, False) for n in sorted(map(str, self.unknown_names))[:6])
            notes.append(f"{self.topic}: ignored {len(self.unknown_names)} frame names that are not skeleton joints ({shown})")
        return times, positions, notes

    def _evidence(self, pool: list[int], readings: dict, users: np.ndarray, codes: np.ndarray, frames: np.ndarray,
                  xyz: np.ndarray, example_times: np.ndarray | None, tolerance_ns: int) -> list:
        """``operator.UserEvidence`` of each user in ``pool`` from its own frames' positions."""
        found = []
        for u in pool:
            times = np.asarray(self.user_times[u], dtype=np.int64)
            take = (users == u) & (codes >= 0)
            positions = np.full((times.size, len(SKELETON_JOINTS), 3), np.nan)
            positions[frames[take], codes[take] % len(SKELETON_JOINTS)] = xyz[take]
            found.append(operator.user_evidence(
                u, positions, times, int(readings.get(u, 0)),
                np.zeros(0, np.int64) if example_times is None else example_times, tolerance_ns))
        return found

    def _choose_users(self, users: np.ndarray, notes: list[str], evidence=None, user: int | None = None,
                      examples: int = 0) -> np.ndarray:
        """The operator's user ids (sorted): the operator (``logs.operator``: present at the examples,
        facing the sensor, nearest the centre, tracked longest; or ``user``, from ``--user``), plus
        users never tracked beside it.

        - Joint readings, not frames, measure how long a user was tracked (a robot link with a
          joint-like name, published at 100 Hz, has many one-joint frames). Users with nested joint
          frames are a robot's links or a hierarchical skeleton: passed over while another user
          exists, read as a transform tree otherwise (``_TreeNeeded``: the reader's second pass).
        - openni_tracker gives a person it lost and found again a new id (``torso_1``, later
          ``torso_2``): users whose time spans do not overlap any taken user's are one operator's
          consecutive tracks and are read as one; a user tracked at the same time is another person
          (a bystander) and is left out.
        """
        spans = {u: (t[0], t[-1], len(t)) for u, t in self.user_times.items() if t}
        if not spans:
            return np.zeros(0, dtype=np.int64)
        readings = dict(zip(*np.unique(users, return_counts=True)))
        clean = [u for u in spans if u not in self.nested]
        pool = clean or list(spans)
        passed = sorted(u for u in spans if u not in pool)
        if passed:
            _, name, parent = self.nested[passed[0]]
            notes.append(f"{self.topic}: ignored user(s) {', '.join(map(str, passed))}: joint-like frames hang from other "
                         f"joint frames ({_q(name)} under {_q(parent)}), a robot's links or a nested skeleton, not a tracked person")
        if user is not None:
            if user not in spans:
                listing = ", ".join(f"{u} ({spans[u][2]} frames)" for u in sorted(spans))
                raise RetargetError(f"--user {user}: {self.where} tracks no user {user}; users: {listing}")
            order, reason = [user], "chosen with --user"
        elif len(pool) > 1:
            found = evidence(pool, readings)
            order, reason = operator.rank_users(found, examples)
            angles = operator.off_axis_angles(found)
            listing = "; ".join(operator.describe(e, angles, examples) for e in sorted(found, key=lambda e: e.user))
        else:
            order, reason = list(pool), ""
        taken = [order[0]]
        for u in ([] if user is not None else order[1:]):
            if all(spans[u][0] > spans[v][1] or spans[u][1] < spans[v][0] for v in taken):
                taken.append(u)
        if user is not None and len(spans) > 1:
            others = ", ".join(str(u) for u in sorted(spans) if u != user)
            notes.append(f"{self.topic}: using user {user} as the operator, chosen with --user; left out users {others}")
        elif len(pool) > 1:
            if len(taken) == 1:
                notes.append(f"{self.topic}: several tracked users: {listing}; using user {taken[0]} as the operator "
                             f"({reason}); choose another with --user N")
            else:
                others = [u for u in sorted(pool) if u not in taken]
                rest = f"; left out users seen beside them: {', '.join(map(str, others))}" if others else ""
                notes.append(f"{self.topic}: several tracked users ({listing}); users {', '.join(map(str, sorted(taken)))} "
                             f"are never tracked together, read as one operator tracked again under a new id{rest}")
        if any(u in self.nested for u in taken):  # no flat user to read instead: a transform tree, composed
            raise _TreeNeeded()
        return np.asarray(sorted(taken), dtype=np.int64)

    def _numbers(self, values: list, what: str) -> np.ndarray:
        array = np.asarray(values) if values else np.zeros(0)
        if array.dtype.kind in "fiu":
            return array.astype(np.float64, copy=False)
        for k, value in enumerate(values):  # error path only: find the offending message
            if not _is_float(value):
                per = 3 if what == "translation" else 1
                message = self._message_of(k // per)
                raise RetargetError(
                    f"{self.where} message {message} does not match schema {self.schema} "
                    f"({what} value {_short(value)} is not a number)"
                )
        return array.astype(np.float64)

    def _check_finite(self, xyz: np.ndarray, mine: np.ndarray, codes: np.ndarray) -> None:
        bad = mine & positions_out_of_range(xyz)  # non-finite, or beyond numbers.MAX_POSITION_M
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            joint = SKELETON_JOINTS[int(codes[k]) % len(SKELETON_JOINTS)]
            what = "a non-finite position" if not np.isfinite(xyz[k]).all() else (
                f"a position beyond {MAX_POSITION_M:g} m (numbers.MAX_POSITION_M)")
            raise RetargetError(f"{self.where} message {self._message_of(k)}: joint {joint} has {what} {xyz[k].tolist()}")

    def _message_of(self, transform: int) -> int:
        return int(np.searchsorted(np.asarray(self.message_starts), transform, side="right") - 1)


class _TreeNeeded(Exception):
    """The skeleton is a transform tree (joints under joints): the file is read again keeping its messages."""


class _JointStream:
    """Joint-state messages of one channel, kept raw and decoded only if the stream is used.

    A robot's own ``/joint_states`` (often 100-1000 Hz, sometimes with a driver's quirks) shares
    the file with the examples: it must cost neither decoding time nor an error when unused.
    """

    def __init__(self, path: Path, topic: str, schema: str, encoding: str, decode) -> None:
        self.where = f"{path}: topic {clipped(topic, 200)}"
        self.topic, self.schema, self.encoding, self.decode = topic, schema, encoding, decode
        self.times: list[int] = []
        self.data: list[bytes] = []
        self.messages = 0
        self.given = np.zeros((0, 0), dtype=bool)  # set by ``build``: (M, K) positions a message holds

    def add(self, log_time: int, data: bytes) -> None:
        self.messages += 1
        self.times.append(log_time)
        self.data.append(data)

    def _rows(self) -> list[tuple[list, object]]:
        """Decode every message (raising one-line errors naming the message); log times checked."""
        times = np.asarray(self.times, dtype=np.int64)
        back = np.flatnonzero(np.diff(times) < 0)
        if back.size:
            index = int(back[0]) + 1
            raise RetargetError(
                f"{self.where} message {index}: log time {int(times[index])} ns goes backwards "
                f"(previous message at {int(times[index - 1])} ns){_UNSORTED}"
            )
        rows = []
        for index, data in enumerate(self.data):
            try:
                names, positions = self.decode(data)
                if any(not isinstance(name, str) for name in names):
                    raise TypeError("a joint name is not a string")
            except (decoders.DecodeError, KeyError, TypeError, AttributeError, ValueError) as exc:
                raise RetargetError(f"{self.where} message {index} does not match schema {self.schema} ({_reason(exc)})") from None
            if len(positions) not in (0, len(names)):
                raise RetargetError(
                    f"{self.where} message {index} does not match schema {self.schema} "
                    f"({len(names)} names but {len(positions)} positions; the arrays must have equal length or be empty)"
                )
            rows.append((names, positions))
        return rows

    def build(self) -> tuple[np.ndarray, tuple[str, ...], np.ndarray, list[str]]:
        """Times ``(M,)``, joint names (first-seen order), values ``(M, K)`` (NaN: not given), notes."""
        notes: list[str] = []
        rows = self._rows()
        uniform = self._uniform(rows)
        if uniform is not None:
            return np.asarray(self.times, dtype=np.int64), uniform[0], uniform[1], notes
        order: dict[str, int] = {}
        for names, _ in rows:
            for name in names:
                order.setdefault(name, len(order))
        values = np.full((len(rows), len(order)), np.nan)
        self.given = np.zeros(values.shape, dtype=bool)  # positions the messages hold (finite or not)
        columns: dict[tuple, list[int]] = {}  # per distinct name list (most messages share one)
        for m, (names, positions) in enumerate(rows):
            if len(positions) == 0:
                if names:
                    notes.append(f"{self.topic} message {m} names joints but gives no positions")
                continue
            numbers = [np.nan if p is None else p for p in positions]
            if not all(type(p) is float or _is_float(p) for p in numbers):
                raise RetargetError(f"{self.where} message {m} does not match schema {self.schema} (a position is not a number)")
            key = tuple(names)
            if key not in columns:
                columns[key] = [order[name] for name in names]
            values[m, columns[key]] = numbers
            self.given[m, columns[key]] = True
        return np.asarray(self.times, dtype=np.int64), tuple(order), values, notes

    def _uniform(self, rows: list[tuple[list, object]]) -> tuple[tuple[str, ...], np.ndarray] | None:
        """The common case in one array: every message names the same distinct joints and gives a
        float for each (an intended stream of a one-hour session is 108,000 such messages; the general
        loop below took 2.9 s of a replay). None when any message differs: the loop handles it."""
        if not rows:
            return None
        names = rows[0][0]
        if len(set(names)) != len(names) or not names:
            return None
        float_type = {float}
        for row_names, positions in rows:  # C-level comparisons per message, no per-value Python code
            if row_names != names or len(positions) != len(names) or set(map(type, positions)) != float_type:
                return None
        values = np.array([positions for _, positions in rows], dtype=np.float64)
        self.given = np.ones(values.shape, dtype=bool)
        return tuple(names), values

    def refuse_infinite(self, values: np.ndarray) -> None:
        """One-line error naming the first message with an infinite position, or one beyond
        ``numbers.MAX_ANGLE_RAD`` (the intended stream: a 1.7e308 there overflowed the audit's norms)."""
        bad = np.flatnonzero(angles_out_of_range(values).any(axis=1))  # once for all messages, not per message
        if bad.size:
            raise RetargetError(f"{self.where} message {int(bad[0])}: a joint position is infinite or beyond "
                                f"{MAX_ANGLE_RAD:g} rad")


def _frame_names(stream: _SkeletonStream) -> str:
    """The frame names a skeleton-schema topic held, for the error when none is a joint."""
    names = [_q(n, False) for n in sorted(map(str, stream.unknown_names))[:7]]
    names += [f"{_q(name, False)} under {_q(parent, False)}" for _, name, parent in stream.nested.values()]
    return ", ".join(names[:6]) + (", ..." if len(names) > 6 else "") if names else "none"


def _q(name: object, quoted: bool = True) -> str:
    """A name from the file (frame, topic, joint, schema) as error text: at most 60 characters and its size."""
    text = repr(name) if quoted else str(name)
    return clipped(text, 60)


def _listing(items: list[str], limit: int = 20) -> str:
    """``a, b, c`` of at most ``limit`` items, then how many more (a file may hold thousands of topics)."""
    if not items:
        return "none"
    more = f", ... ({len(items) - limit} more)" if len(items) > limit else ""
    return ", ".join(items[:limit]) + more


def _is_float(value: object) -> bool:
    """A JSON number that a float holds (not a bool; not an integer beyond float range, which
    ``json`` reads exactly and numpy then refuses with an OverflowError)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def _reason(exc: Exception) -> str:
    if isinstance(exc, KeyError):
        return f"missing field {_q(exc.args[0])}"
    return clipped(str(exc), 400) or type(exc).__name__


# ----------------------------------------------------------------------------- the pass


@dataclass
class _Scan:
    path: Path
    settings: SessionDefaults
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    skeletons: dict[int, _SkeletonStream] = field(default_factory=dict)
    joints: dict[int, _JointStream] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    unread: list[str] = field(default_factory=list)  # candidate channels in encodings not read
    truncated: bool = False
    user: int | None = None  # --user: the tracked user who is the operator (None: logs.operator chooses)
    damage: Damage = field(default_factory=Damage)
    tree: bool = False  # the second pass of a transform-tree skeleton: skeleton messages kept to compose

    def run(self, handle, size: int) -> None:
        try:
            for record in iter_records(self.path, handle, size, self.damage):
                kind = type(record)
                if kind is Message:
                    self._message(record)
                elif kind is Channel:
                    self._channel(record)
                elif kind is Schema:
                    self.schemas[record.id] = record
                elif kind is Metadata and record.name == METADATA_NAME:
                    self.metadata.update({str(k): str(v) for k, v in record.metadata.items()})
        except Truncated:
            self.truncated = True
            self.warnings.append(
                f"{self.path}: file is truncated (ends inside a record after {size} bytes, no footer); "
                "read every complete chunk before the cut"
            )

    def _message(self, message: Message) -> None:
        self.feed(message.channel_id, message.log_time, message.data)

    def feed(self, channel_id: int, log_time: int, data: bytes) -> None:
        """One message of a channel (MCAP, or a bag's connection), in file order."""
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        stream = self.skeletons.get(channel_id) or self.joints.get(channel_id)
        if stream is not None:
            if log_time >= _TIME_LIMIT:  # MCAP's uint64; times of the streams read are int64 ns (numpy arrays)
                raise RetargetError(f"{stream.where} message {stream.messages}: log time {log_time} ns is 2^63 ns "
                                    "or later (after the year 2262), beyond the int64 nanoseconds times are read as")
            stream.add(log_time, data)

    def add_channel(self, channel: Channel, schema: Schema | None) -> None:
        """A channel with its schema, from a file that is not MCAP (``bags``: a bag's connection
        as MCAP would store it: ``ros1``/``ros1msg`` or ``cdr``/``ros2msg``)."""
        if schema is not None:
            self.schemas[schema.id] = schema
        self._channel(channel)

    def _channel(self, channel: Channel) -> None:
        if channel.id in self.channels:
            return  # channels may be repeated (summary section, chunks)
        self.channels[channel.id] = channel
        self.counts.setdefault(channel.id, 0)
        schema = self.schemas.get(channel.schema_id)
        name = _schema_name(schema)
        wanted_skeleton = self.settings.skeleton_topic
        if (name in schemas.SKELETON_SCHEMAS and wanted_skeleton in (None, channel.topic)) or channel.topic == wanted_skeleton:
            decode = self._decoder(channel, schema, "skeleton")
            if decode is not None:
                parents = _PARENTS[_encoding(channel)](schema)
                poses = (lambda: _POSES[_encoding(channel)](schema, name)) if self.tree else None
                self.skeletons[channel.id] = _SkeletonStream(
                    self.path, channel.topic, name, _encoding(channel), decode, parents, self.settings.min_confidence,
                    int(round(self.settings.frame_window_ms * 1e6)), poses,
                )
        elif name in schemas.JOINT_SCHEMAS or channel.topic in (self.settings.example_topic, INTENDED_TOPIC):
            decode = self._decoder(channel, schema, "joints")
            if decode is not None:
                self.joints[channel.id] = _JointStream(self.path, channel.topic, name, _encoding(channel), decode)

    def _decoder(self, channel: Channel, schema: Schema | None, kind: str):
        """The stream's message decoder, or None (noted in ``unread``) for a layout not read; a schema
        the decoding library cannot build is a one-line error naming the topic."""
        try:
            return self._schema_decoder(channel, schema, kind)
        except decoders.DecodeError as exc:
            raise RetargetError(f"{self.path}: topic {_q(channel.topic, False)}: {clipped(str(exc), 400)}") from None

    def _schema_decoder(self, channel: Channel, schema: Schema | None, kind: str):
        name = _schema_name(schema)
        expected = schemas.SKELETON_SCHEMAS if kind == "skeleton" else schemas.JOINT_SCHEMAS
        if name not in expected:
            if channel.topic in (self.settings.skeleton_topic, self.settings.example_topic):
                valid = ", ".join(expected)
                raise RetargetError(f"{self.path}: topic {_q(channel.topic, False)} has schema {_q(name)}; valid: {valid}")
            return None
        encoding = expected[name]
        if encoding == "ros2msg" and channel.message_encoding == "json":
            # A bridge's JSON of a ROS 2 type (rosbridge, foxglove_bridge): the JSON decoders read its
            # fields (``transforms[].transform.translation``, ``header.frame_id``; ``name[]``, ``position[]``).
            encoding = "json"
        if encoding == "json" and channel.message_encoding == protobuf.ENCODING:
            # The Foxglove SDK's default: the same schemas as protobuf, with the FileDescriptorSet in the file.
            if schema.encoding != protobuf.ENCODING:
                self.unread.append(f"{_q(channel.topic, False)}: {_q(name, False)} in protobuf with schema encoding {schema.encoding!r} is not read")
                return None
            return protobuf.joints(schema) if kind == "joints" else protobuf.skeleton(schema)
        if encoding == "json":
            if channel.message_encoding != "json":
                self.unread.append(f"{_q(channel.topic, False)}: {_q(name, False)} in {_q(channel.message_encoding)} encoding is not read (json or protobuf only)")
                return None
            if kind == "joints":
                return decoders.json_joints
            return decoders.json_transform if name == schemas.FRAME_TRANSFORM else decoders.json_skeleton
        if channel.message_encoding == ros1.MESSAGE_ENCODING and schema.encoding == ros1.SCHEMA_ENCODING:
            text = schema.data.decode("utf-8", "replace")
            return ros1.skeleton(name, text) if kind == "skeleton" else ros1.joints(name, text)
        if channel.message_encoding != "cdr" or schema.encoding != "ros2msg":
            self.unread.append(f"{_q(channel.topic, False)}: {_q(name, False)} as {_q(channel.message_encoding, False)}/{_q(schema.encoding, False)} is not read (cdr/ros2msg only)")
            return None
        return decoders.ros2_skeleton(schema) if kind == "skeleton" else decoders.ros2_joints(schema)

    # ------------------------------------------------------------------------- assembling

    def topics(self) -> list[TopicInfo]:
        return [
            TopicInfo(c.topic, _schema_name(self.schemas.get(c.schema_id)) or "(none)", c.message_encoding, self.counts.get(i, 0))
            for i, c in sorted(self.channels.items())
        ]

    def _no_skeleton(self) -> RetargetError:
        listing = _listing([f"{_q(t.topic, False)} ({_q(t.schema, False)}, {t.messages} message{'' if t.messages == 1 else 's'})"
                            for t in self.topics()])
        cut = " (file is truncated)" if self.truncated else ""
        wanted = self.settings.skeleton_topic
        looked = f"topic {wanted!r}" if wanted else f"a {' or '.join(schemas.SKELETON_SCHEMAS)} topic"
        unread = "".join(f"; {note}" for note in self.unread)
        # A topic of a skeleton schema whose messages name no tracked joint (a robot's /tf, a
        # tracker that saw nobody): say what it held, or "no skeleton stream" reads as a wrong schema.
        empty = "".join(
            f"; {_q(s.topic, False)} holds no skeleton joint (frame names: {_frame_names(s)}; read: torso, neck, "
            "right_shoulder, ... in openni_tracker, Azure Kinect or MediaPipe spelling, hanging from one sensor frame)"
            for s in self.skeletons.values() if s.skeleton_frames() == 0
        )
        return RetargetError(
            f"{self.path}: no skeleton stream found{cut}: looked for {looked}; topics present: {listing}{unread}{empty}"
        )

    def _skeleton(self) -> _SkeletonStream:
        frames = {id(s): s.skeleton_frames() for s in self.skeletons.values()}
        candidates = [s for s in self.skeletons.values() if frames[id(s)] > 0]
        if not self.tree and any(s.nested for s in self.skeletons.values()) and not candidates:
            raise _TreeNeeded()  # every joint hangs from another: a transform tree
        if self.tree:  # static transforms are the tree's fixed links, not the skeleton stream
            candidates = [s for s in candidates if not _is_static(s.topic)] or candidates
        if not candidates:
            raise self._no_skeleton()
        best = max(candidates, key=lambda s: frames[id(s)])
        if len(candidates) > 1:
            listing = _listing([f"{_q(s.topic, False)} ({frames[id(s)]} frames)" for s in candidates])
            self.warnings.append(f"several skeleton topics ({listing}); using {best.topic}, the one with most frames")
        return best

    def _joint_stream(self, wanted: str | None, fallback: str, contains: str | None) -> _JointStream | None:
        by_topic = {s.topic: s for s in self.joints.values()}
        for topic in (wanted, fallback):
            if topic is not None and topic in by_topic:
                return by_topic[topic]
        if contains is not None:
            matches = [s for t, s in by_topic.items() if contains in t.lower() and t != INTENDED_TOPIC]
            if matches:
                return matches[0]
        return None

    def assemble(self) -> Session:
        skeleton = self._skeleton()
        examples_stream = self._joint_stream(self.settings.example_topic, EXAMPLES_TOPIC, "example")
        example_times = np.asarray(examples_stream.times if examples_stream is not None else [], dtype=np.int64)
        if self.tree:
            static = [s for s in self.skeletons.values() if s is not skeleton and _is_static(s.topic)]
            self.warnings += skeleton.compose_tree([p for s in static for p in s.decode_poses()], [s.topic for s in static])
        times, positions, notes = skeleton.build(example_times, int(round(self.settings.example_tolerance_ms * 1e6)), self.user)
        self.warnings += notes
        if times.size == 0:
            raise self._no_skeleton()
        self.warnings += rate_warnings(times, skeleton.where)
        if self.settings.example_topic and examples_stream is None:
            listing = _listing([_q(t.topic, False) for t in self.topics()])
            raise RetargetError(f"{self.path}: example topic {_q(self.settings.example_topic)} not found; topics present: {listing}")
        examples = self._examples(examples_stream, times)
        intended_stream = self._joint_stream(None, INTENDED_TOPIC, None)
        intended, intended_names = self._intended(intended_stream, times)
        self.warnings += self.unread
        unused = [s.topic for s in self.joints.values() if s not in (examples_stream, intended_stream)]
        if unused:
            self.warnings.append(f"joint-state topics not used as examples: {_listing([_q(t, False) for t in unused])}")
        return Session(
            source=str(self.path),
            times_ns=times,
            joint_names=SKELETON_JOINTS,
            positions=positions,
            examples=examples,
            intended=intended,
            intended_joint_names=intended_names,
            robot=self.metadata.get("robot"),
            skeleton_stream=_info(skeleton),
            example_stream=_info(examples_stream) if examples_stream else None,
            intended_stream=_info(intended_stream) if intended_stream else None,
            metadata=dict(self.metadata),
            warnings=tuple(self.warnings),
            truncated=self.truncated,
            damage=self._damage(skeleton),
        )

    def _damage(self, skeleton: _SkeletonStream) -> LogDamage | None:
        """What ``mcap_records`` counted, with the skeleton frames lost estimated from its messages."""
        damage = self.damage
        if not damage.any:
            return None
        known = bool(damage.messages_lost) or damage.statistics is not None or damage.counted  # else: nothing says how many
        messages = sum(damage.messages_lost.values()) if known else None
        frames = None
        if known:
            channel = next((c for c, s in self.skeletons.items() if s is skeleton), None)
            lost = damage.messages_lost.get(channel, 0)
            per_message = skeleton.skeleton_frames() / skeleton.messages if skeleton.messages else 1.0
            frames = int(round(lost * per_message))
        return LogDamage(damage.damaged_chunks, messages, frames, tuple(damage.details))

    def _match(self, event_times: np.ndarray, frame_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest frame index per event and whether it is within the tolerance."""
        index, ok, _ = nearest_frames(event_times, frame_times, int(round(self.settings.example_tolerance_ms * 1e6)))
        return index, ok

    def _examples(self, stream: _JointStream | None, frame_times: np.ndarray) -> Examples:
        """The examples, numbered by message index on their topic. An example with no skeleton
        frame within the tolerance (a tracker dropout) is skipped with a warning naming it; a
        joint whose position is NaN or infinite is left out of its example (which then does not
        constrain it), with a warning naming the example and the joint: NaN and inf alike."""
        if stream is None or not stream.messages:
            return Examples.empty()
        times, names, targets, notes = stream.build()
        self.warnings += notes
        # NaN, inf or null where a position was given, or beyond numbers.MAX_ANGLE_RAD
        bad = stream.given & (~np.isfinite(targets) | angles_out_of_range(targets))
        for k, j in zip(*np.nonzero(bad)):
            what = "a non-finite" if not np.isfinite(targets[k, j]) else f"an out-of-range (beyond {MAX_ANGLE_RAD:g} rad)"
            self.warnings.append(f"{stream.topic} example {int(k)}: joint {_q(names[j], False)} has {what} position "
                                 f"({float(targets[k, j])}); left out (the example does not constrain it)")
        targets = np.where(bad, np.nan, targets)
        index, ok, distance = nearest_frames(times, frame_times, int(round(self.settings.example_tolerance_ms * 1e6)))
        skipped = tuple(
            f"{stream.topic} example {int(k)} at {(int(times[k]) - int(frame_times[0])) * 1e-9:.3f} s skipped: no skeleton "
            f"frame within {self.settings.example_tolerance_ms:g} ms (nearest {int(distance[k]) / 1e6:.1f} ms away: "
            "a tracker dropout?)"
            for k in np.flatnonzero(~ok)
        )
        self.warnings += skipped
        keep = np.flatnonzero(ok)
        return Examples(times_ns=times[keep], frame_index=index[keep].astype(np.int64), joint_names=names,
                        targets=targets[keep], numbers=keep.astype(np.int64), skipped=skipped)

    def _intended(self, stream: _JointStream | None, frame_times: np.ndarray) -> tuple[np.ndarray | None, tuple[str, ...]]:
        if stream is None or not stream.messages:
            return None, ()
        times, names, values, notes = stream.build()
        stream.refuse_infinite(values)
        self.warnings += notes
        index, ok = self._match(times, frame_times)
        intended = np.full((frame_times.size, len(names)), np.nan)
        intended[index[ok]] = values[ok]
        if not ok.all():
            self.warnings.append(f"{stream.topic}: {int((~ok).sum())} messages match no skeleton frame and were dropped")
        return intended, names


def _schema_name(schema: Schema | None) -> str:
    if schema is None:
        return ""
    return schemas.SCHEMA_ALIASES.get(schema.name, schema.name)


def _encoding(channel: Channel) -> str:
    if channel.message_encoding in ("json", protobuf.ENCODING):
        return channel.message_encoding
    return ros1.SCHEMA_ENCODING if channel.message_encoding == ros1.MESSAGE_ENCODING else "ros2msg"


def _is_static(topic: str) -> bool:
    """A topic of static transforms (``/tf_static``, latched: they hold at every time)."""
    return topic.rstrip("/").endswith("tf_static")


_POSES = {  # (schema, schema name) -> local-pose decoder, for transform trees
    "json": lambda schema, name: decoders.json_poses(single=name == schemas.FRAME_TRANSFORM),
    protobuf.ENCODING: lambda schema, name: protobuf.poses(schema),
    "ros2msg": lambda schema, name: decoders.ros2_poses(schema),
    ros1.SCHEMA_ENCODING: lambda schema, name: ros1.poses(name, schema.data.decode("utf-8", "replace")),
}

_PARENTS = {
    "json": lambda schema: decoders.json_parents,
    protobuf.ENCODING: protobuf.parents,
    "ros2msg": decoders.ros2_parents,
    ros1.SCHEMA_ENCODING: lambda schema: ros1.parents(_schema_name(schema), schema.data.decode("utf-8", "replace")),
}


def _info(stream: _SkeletonStream | _JointStream) -> StreamInfo:
    return StreamInfo(topic=stream.topic, schema=stream.schema, encoding=stream.encoding, messages=stream.messages)
