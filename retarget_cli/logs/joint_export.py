"""Write a robot joint trajectory as ROS messages: MCAP (ROS 2), rosbag2 (``.db3``/folder), ROS 1 ``.bag``.

Input: ``times_ns`` ``(S,)`` int64 nanoseconds (each sample's stamp and log time), ``positions``
``(S, n)`` radians, ``joint_names`` ``(n,)`` (the URDF's), and ``provenance`` (a JSON-able dict).
Every ROS file holds, on ``topic`` (default ``/joint_states``), one ``sensor_msgs/JointState`` per
sample (``header.stamp`` = log time = the sample's time, ``name`` = the joints, ``position`` = the
sample; ``velocity`` and ``effort`` empty), and optionally, on ``/joint_trajectory`` at the first
sample's time, one ``trajectory_msgs/JointTrajectory`` of the whole motion (``time_from_start`` of
each point from the first sample). Provenance: MCAP's metadata record ``retarget_export``
(string values; ``provenance`` is its JSON); rosbag2 and ROS 1 bags a ``std_msgs/String`` message
on ``/retarget/provenance`` with the same JSON at the first sample's time (rosbag2 folders also
in ``metadata.yaml``'s ``custom_data``). ``write_foxglove`` writes Foxglove ``JointStates`` (protobuf)
instead, with the Foxglove SDK. Files are written to a temporary path and renamed.

The JointState messages of a whole trajectory are serialised at once with numpy
(``joint_state_messages``: mcap_ros2's per-message encoder costs about 200 us a message, most of an
hour's export); the one JointTrajectory message goes through rosbags' serialisers.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RetargetError
from ..fileio import atomic_output, output_folder
from . import schemas

METADATA_NAME = "retarget_export"
PROVENANCE_TOPIC = "/retarget/provenance"
TRAJECTORY_TOPIC = "/joint_trajectory"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
_NS = 1_000_000_000
_SEP = "=" * 80

JOINT_TRAJECTORY_MSGDEF = f"""std_msgs/Header header
string[] joint_names
JointTrajectoryPoint[] points
{_SEP}
MSG: trajectory_msgs/JointTrajectoryPoint
float64[] positions
float64[] velocities
float64[] accelerations
float64[] effort
builtin_interfaces/Duration time_from_start
{_SEP}
MSG: builtin_interfaces/Duration
int32 sec
uint32 nanosec
{schemas.HEADER_DEPS}"""  # the Header and Time definitions, as JointState's (one text in schemas.py)


def _stamps(times_ns: np.ndarray) -> tuple[list[int], list[int]]:
    times = np.asarray(times_ns, dtype=np.int64)
    return (times // _NS).tolist(), (times % _NS).tolist()


def _points(times_ns: np.ndarray, positions: np.ndarray) -> list[tuple[list[float], int, int]]:
    offsets = np.asarray(times_ns, dtype=np.int64) - int(times_ns[0])
    return list(zip(positions.tolist(), (offsets // _NS).tolist(), (offsets % _NS).tolist()))


# ----------------------------------------------------------------------------- serialisation, vectorised


def joint_state_messages(times_ns: np.ndarray, positions: np.ndarray, joint_names: tuple[str, ...],
                         ros1: bool = False) -> np.ndarray:
    """Every sample's ``sensor_msgs/JointState`` serialised at once: ``(S, L)`` uint8, one row per message.

    The messages differ only in their stamp (and ROS 1's ``header.seq``) and positions, so one
    template is laid out (ROS 2: CDR little endian with its 4-byte encapsulation header, alignment
    counted after it; ROS 1: packed little endian) and those fields are written into a tiled copy.
    ``frame_id`` is empty, ``velocity`` and ``effort`` are empty arrays. The tests decode these bytes
    with mcap_ros2's and rosbags' own deserialisers.
    """
    template, seq_at, stamp_at, position_at = (_ros1_layout if ros1 else _cdr_layout)(joint_names)
    S, n = positions.shape
    rows = np.tile(np.frombuffer(template, dtype=np.uint8), (S, 1))
    times = np.asarray(times_ns, dtype=np.int64)
    stamps = np.empty((S, 2), dtype="<u4")  # sec (int32 in ROS 2, uint32 in ROS 1; both >= 0 here), nanosec
    stamps[:, 0] = times // _NS
    stamps[:, 1] = times % _NS
    rows[:, stamp_at:stamp_at + 8] = stamps.view(np.uint8).reshape(S, 8)
    if seq_at is not None:
        rows[:, seq_at:seq_at + 4] = np.arange(S, dtype="<u4").view(np.uint8).reshape(S, 4)
    rows[:, position_at:position_at + 8 * n] = np.ascontiguousarray(positions, dtype="<f8").view(np.uint8).reshape(S, 8 * n)
    return rows


def _cdr_layout(joint_names: tuple[str, ...]) -> tuple[bytes, None, int, int]:
    body = bytearray()

    def align(size: int) -> None:
        body.extend(b"\0" * ((-len(body)) % size))

    stamp_at = len(body)
    body += b"\0" * 8  # builtin_interfaces/Time: int32 sec, uint32 nanosec
    body += struct.pack("<I", 1) + b"\0"  # frame_id "": length 1 with its NUL
    align(4)
    body += struct.pack("<I", len(joint_names))
    for name in joint_names:
        align(4)
        text = name.encode()
        body += struct.pack("<I", len(text) + 1) + text + b"\0"
    align(4)
    body += struct.pack("<I", len(joint_names))
    align(8)
    position_at = len(body)
    body += b"\0" * (8 * len(joint_names))
    for _ in ("velocity", "effort"):
        align(4)
        body += struct.pack("<I", 0)
    return b"\x00\x01\x00\x00" + bytes(body), None, 4 + stamp_at, 4 + position_at


def _ros1_layout(joint_names: tuple[str, ...]) -> tuple[bytes, int, int, int]:
    body = bytearray(struct.pack("<I", 0))  # header.seq
    body += b"\0" * 8  # time: uint32 secs, uint32 nsecs
    body += struct.pack("<I", 0)  # frame_id "" (ROS 1 strings carry no NUL)
    body += struct.pack("<I", len(joint_names))
    for name in joint_names:
        text = name.encode()
        body += struct.pack("<I", len(text)) + text
    body += struct.pack("<I", len(joint_names))
    position_at = len(body)
    body += b"\0" * (8 * len(joint_names))
    body += struct.pack("<I", 0) + struct.pack("<I", 0)  # velocity[], effort[]
    return bytes(body), 0, 4, position_at


# ----------------------------------------------------------------------------- MCAP (ROS 2)


def write_mcap(path: Path, times_ns: np.ndarray, positions: np.ndarray, joint_names: tuple[str, ...],
               provenance: dict[str, Any], topic: str = "/joint_states", trajectory: bool = False) -> None:
    """ROS 2 ``sensor_msgs/msg/JointState`` messages in MCAP (``cdr``, schema ``ros2msg``), zstd chunks."""
    from mcap.writer import CompressionType, Writer

    messages = joint_state_messages(times_ns, positions, joint_names)
    times = np.asarray(times_ns, dtype=np.int64).tolist()
    with atomic_output(path) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library=f"retarget {provenance.get('tool', '')}".strip())
        writer.add_metadata(METADATA_NAME, _metadata(provenance))
        schema = writer.register_schema(schemas.JOINT_STATE, "ros2msg", schemas.JOINT_STATE_MSGDEF.encode())
        channel = writer.register_channel(topic, "cdr", schema)
        if trajectory:
            from rosbags.typesys import Stores, get_typestore

            store = get_typestore(Stores.ROS2_HUMBLE)
            whole = writer.register_schema(JOINT_TRAJECTORY, "ros2msg", JOINT_TRAJECTORY_MSGDEF.encode())
            data = store.serialize_cdr(_trajectory_msg(store, False, times_ns, positions, list(joint_names)), JOINT_TRAJECTORY)
            writer.add_message(writer.register_channel(TRAJECTORY_TOPIC, "cdr", whole), log_time=times[0],
                               data=bytes(data), publish_time=times[0], sequence=0)
        add = writer.add_message
        for k, t in enumerate(times):
            add(channel, log_time=t, data=messages[k].tobytes(), publish_time=t, sequence=k)
        writer.finish()


def _metadata(provenance: dict[str, Any]) -> dict[str, str]:
    """MCAP metadata is string to string: the top-level keys a reader wants at a glance, and the whole JSON."""
    record = {"format": "retarget-export/1", "provenance": json.dumps(provenance, sort_keys=True)}
    for key in ("tool", "function"):
        if key in provenance:
            record[key] = str(provenance[key])
    for key in ("config", "model"):
        if isinstance(provenance.get(key), dict):
            record[f"{key}_sha256"] = str(provenance[key].get("sha256", ""))
    sessions = provenance.get("sessions") or []
    record["session_sha256"] = ",".join(str(s.get("sha256", "")) for s in sessions)
    return record


# ----------------------------------------------------------------------------- Foxglove (protobuf)


def write_foxglove(path: Path, times_ns: np.ndarray, positions: np.ndarray, joint_names: tuple[str, ...],
                   provenance: dict[str, Any], topic: str = "/joint_states") -> None:
    """Foxglove ``foxglove.JointStates`` (protobuf) in MCAP, through the Foxglove SDK (the optional
    extra ``retarget-cli[foxglove]``): ``timestamp`` = log time = the sample's time, one
    ``{name, position}`` per joint; provenance in the metadata record ``retarget_export``."""
    try:
        import foxglove
        from foxglove.channels import JointStatesChannel
        from foxglove.messages import JointState, JointStates, Timestamp
    except ImportError:
        raise RetargetError("--format foxglove needs the Foxglove SDK: pip install 'retarget-cli[foxglove]' "
                            "(or foxglove-sdk)") from None
    secs, nsecs = _stamps(times_ns)
    times = np.asarray(times_ns, dtype=np.int64).tolist()
    names = list(joint_names)
    with atomic_output(path) as tmp:
        context = foxglove.Context()  # its own context: nothing else logged in this process reaches the file
        writer = foxglove.open_mcap(tmp, allow_overwrite=True, context=context)
        try:
            writer.write_metadata(METADATA_NAME, _metadata(provenance))
            channel = JointStatesChannel(topic, context=context)
            for k, row in enumerate(positions.tolist()):
                joints = [JointState(name=name, position=value) for name, value in zip(names, row)]
                channel.log(JointStates(timestamp=Timestamp(secs[k], nsecs[k]), joints=joints), log_time=times[k])
        finally:
            writer.close()


# ----------------------------------------------------------------------------- bags (rosbags)


def write_bag(path: Path, kind: str, times_ns: np.ndarray, positions: np.ndarray, joint_names: tuple[str, ...],
              provenance: dict[str, Any], topic: str = "/joint_states", trajectory: bool = False) -> None:
    """``kind`` ``ros1`` (a ``.bag`` file), ``rosbag2`` (a bag folder) or ``db3`` (the folder's
    SQLite file alone, for ``--out NAME.db3``)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    path = Path(path)
    folder = parent_folder(path)
    text = json.dumps(provenance, sort_keys=True)
    with tempfile.TemporaryDirectory(prefix=f".{path.name}.", suffix=".partial", dir=folder) as work:
        staged = Path(work) / ("out.bag" if kind == "ros1" else path.stem)
        if kind == "ros1":
            from rosbags.rosbag1 import Writer as Writer1

            writer = Writer1(staged)
            serialize = store.serialize_ros1
        else:
            from rosbags.rosbag2 import Writer as Writer2

            writer = Writer2(staged, version=9)
            serialize = store.serialize_cdr
        _fill_bag(writer, store, serialize, kind, times_ns, positions, joint_names, text, topic, trajectory)
        _place(staged, path, kind)


def _fill_bag(writer, store, serialize, kind: str, times_ns, positions, joint_names, text: str, topic: str,
              trajectory: bool) -> None:
    ros1 = kind == "ros1"
    messages = joint_state_messages(times_ns, positions, joint_names, ros1=ros1)
    times = np.asarray(times_ns, dtype=np.int64).tolist()
    writer.open()
    try:
        if not ros1:
            writer.set_custom_data("retarget_export", text)
        provenance = writer.add_connection(PROVENANCE_TOPIC, "std_msgs/msg/String", typestore=store)
        writer.write(provenance, times[0], serialize(store.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String"))
        if trajectory:
            connection = writer.add_connection(TRAJECTORY_TOPIC, JOINT_TRAJECTORY, typestore=store)
            message = _trajectory_msg(store, ros1, times_ns, positions, list(joint_names))
            writer.write(connection, times[0], serialize(message, JOINT_TRAJECTORY))
        connection = writer.add_connection(topic, "sensor_msgs/msg/JointState", typestore=store)
        write = writer.write
        for k, t in enumerate(times):
            write(connection, t, messages[k].tobytes())
    finally:
        writer.close()


def _trajectory_msg(store, ros1: bool, times_ns: np.ndarray, positions: np.ndarray, names: list[str]):
    """One ``trajectory_msgs/JointTrajectory`` of every sample (rosbags' message types)."""
    types = store.types
    Point, Duration = types["trajectory_msgs/msg/JointTrajectoryPoint"], types["builtin_interfaces/msg/Duration"]
    Header, Time = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    (sec,), (nsec,) = _stamps(times_ns[:1])
    stamp = Time(sec=sec, nanosec=nsec)
    header = Header(seq=0, stamp=stamp, frame_id="") if ros1 else Header(stamp=stamp, frame_id="")
    empty = np.zeros(0, dtype=np.float64)
    points = [Point(positions=np.asarray(row, dtype=np.float64), velocities=empty, accelerations=empty, effort=empty,
                    time_from_start=Duration(sec=s, nanosec=ns)) for row, s, ns in _points(times_ns, positions)]
    return types[JOINT_TRAJECTORY](header=header, joint_names=names, points=points)


def _place(staged: Path, target: Path, kind: str) -> None:
    """Move the finished bag onto ``target``: a file by rename, a folder by swapping it in."""
    if kind == "ros1":
        os.replace(staged, target)
    elif kind == "db3":
        db3 = next(staged.glob("*.db3"), None)
        if db3 is None:
            raise RetargetError(f"{target}: rosbags wrote no .db3 file")
        os.replace(db3, target)
    else:
        replace_folder(staged, target)


def parent_folder(target: Path) -> Path:
    """The existing folder ``target`` (a file or a folder to be replaced) goes into; one-line error if none."""
    return output_folder(Path(target).parent / f".{Path(target).name}", "--out")


def replace_folder(staged: Path, target: Path) -> None:
    """Rename the complete folder ``staged`` onto ``target``; an existing ``target`` folder is moved
    aside first and removed only once the new one is in place."""
    if target.exists() and not target.is_dir():
        raise RetargetError(f"{target}: exists and is not a folder")
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.{os.getpid()}.old")
        os.replace(target, old)
    try:
        os.replace(staged, target)
    except OSError:
        if old is not None:
            os.replace(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
