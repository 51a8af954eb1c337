"""Write a robot joint trajectory as ROS messages: MCAP (ROS 2), rosbag2 (``.db3``/folder), ROS 1 ``.bag``.

Input: ``times_ns`` ``(S,)`` int64 nanoseconds (each sample's stamp and log time), ``positions``
``(S, n)`` radians, ``joint_names`` ``(n,)`` (the URDF's), and ``provenance`` (a JSON-able dict).
Every file holds, on ``topic`` (default ``/joint_states``), one ``sensor_msgs/JointState`` per
sample (``header.stamp`` = log time = the sample's time, ``name`` = the joints, ``position`` = the
sample; ``velocity`` and ``effort`` empty), and optionally, on ``/joint_trajectory`` at the first
sample's time, one ``trajectory_msgs/JointTrajectory`` of the whole motion (``time_from_start`` of
each point from the first sample). Provenance: MCAP's metadata record ``retarget_export``
(string values; ``provenance`` is its JSON); rosbag2 and ROS 1 bags a ``std_msgs/String`` message
on ``/retarget/provenance`` with the same JSON at the first sample's time (rosbag2 folders also
in ``metadata.yaml``'s ``custom_data``). Files are written to a temporary path and renamed.
"""

from __future__ import annotations

import json
import os
import shutil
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
{_SEP}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def _stamps(times_ns: np.ndarray) -> tuple[list[int], list[int]]:
    times = np.asarray(times_ns, dtype=np.int64)
    return (times // _NS).tolist(), (times % _NS).tolist()


def _points(times_ns: np.ndarray, positions: np.ndarray) -> list[tuple[list[float], int, int]]:
    offsets = np.asarray(times_ns, dtype=np.int64) - int(times_ns[0])
    return list(zip(positions.tolist(), (offsets // _NS).tolist(), (offsets % _NS).tolist()))


# ----------------------------------------------------------------------------- MCAP (ROS 2)


def write_mcap(path: Path, times_ns: np.ndarray, positions: np.ndarray, joint_names: tuple[str, ...],
               provenance: dict[str, Any], topic: str = "/joint_states", trajectory: bool = False) -> None:
    """ROS 2 ``sensor_msgs/msg/JointState`` messages in MCAP (cdr), zstd chunks."""
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    names = list(joint_names)
    secs, nsecs = _stamps(times_ns)
    times = np.asarray(times_ns, dtype=np.int64).tolist()
    with atomic_output(path) as tmp, open(tmp, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.add_metadata(METADATA_NAME, _metadata(provenance))
        schema = writer.register_msgdef(schemas.JOINT_STATE, schemas.JOINT_STATE_MSGDEF)
        if trajectory:
            trajectory_schema = writer.register_msgdef(JOINT_TRAJECTORY, JOINT_TRAJECTORY_MSGDEF)
            writer.write_message(TRAJECTORY_TOPIC, trajectory_schema, _trajectory_dict(times_ns, positions, names),
                                 log_time=times[0], publish_time=times[0], sequence=0)
        for k, (row, t) in enumerate(zip(positions.tolist(), times)):
            message = {"header": {"stamp": {"sec": secs[k], "nanosec": nsecs[k]}, "frame_id": ""},
                       "name": names, "position": row, "velocity": [], "effort": []}
            writer.write_message(topic, schema, message, log_time=t, publish_time=t, sequence=k)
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


def _trajectory_dict(times_ns: np.ndarray, positions: np.ndarray, names: list[str]) -> dict[str, Any]:
    sec, nsec = _stamps(times_ns[:1])
    return {
        "header": {"stamp": {"sec": sec[0], "nanosec": nsec[0]}, "frame_id": ""},
        "joint_names": names,
        "points": [{"positions": row, "velocities": [], "accelerations": [], "effort": [],
                    "time_from_start": {"sec": s, "nanosec": ns}} for row, s, ns in _points(times_ns, positions)],
    }


# ----------------------------------------------------------------------------- bags (rosbags)


def write_bag(path: Path, kind: str, times_ns: np.ndarray, positions: np.ndarray, joint_names: tuple[str, ...],
              provenance: dict[str, Any], topic: str = "/joint_states", trajectory: bool = False) -> None:
    """``kind`` ``ros1`` (a ``.bag`` file), ``rosbag2`` (a bag folder) or ``db3`` (the folder's
    SQLite file alone, for ``--out NAME.db3``)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    path = Path(path)
    folder = output_folder(path)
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
    types = store.types
    Header, Time = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    JointState, String = types["sensor_msgs/msg/JointState"], types["std_msgs/msg/String"]
    ros1 = kind == "ros1"
    names = list(joint_names)
    empty = np.zeros(0, dtype=np.float64)
    secs, nsecs = _stamps(times_ns)
    times = np.asarray(times_ns, dtype=np.int64).tolist()

    def header(k: int, sec: int, nsec: int):
        return Header(seq=k, stamp=Time(sec=sec, nanosec=nsec), frame_id="") if ros1 else \
            Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="")

    writer.open()
    try:
        if not ros1:
            writer.set_custom_data("retarget_export", text)
        provenance = writer.add_connection(PROVENANCE_TOPIC, "std_msgs/msg/String", typestore=store)
        writer.write(provenance, times[0], serialize(String(data=text), "std_msgs/msg/String"))
        if trajectory:
            connection = writer.add_connection(TRAJECTORY_TOPIC, JOINT_TRAJECTORY, typestore=store)
            writer.write(connection, times[0], serialize(_trajectory_msg(types, header(0, secs[0], nsecs[0]), names,
                                                                         times_ns, positions), JOINT_TRAJECTORY))
        connection = writer.add_connection(topic, "sensor_msgs/msg/JointState", typestore=store)
        for k, t in enumerate(times):
            message = JointState(header=header(k, secs[k], nsecs[k]), name=names,
                                 position=np.ascontiguousarray(positions[k], dtype=np.float64), velocity=empty, effort=empty)
            writer.write(connection, t, serialize(message, "sensor_msgs/msg/JointState"))
    finally:
        writer.close()


def _trajectory_msg(types, header, names: list[str], times_ns: np.ndarray, positions: np.ndarray):
    Point, Duration = types["trajectory_msgs/msg/JointTrajectoryPoint"], types["builtin_interfaces/msg/Duration"]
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
