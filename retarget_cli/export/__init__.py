"""`retarget export`: the customised robot trajectory out of the tool, to drive a robot or train a policy.

``trajectory`` turns replay's commanded trajectory into samples within every limit (numpy, ruckig;
no I/O); ``tables`` writes CSV and Parquet, ``lerobot`` a LeRobot v3.0 dataset (pyarrow); the ROS
writers (MCAP, rosbag2, ROS 1 bag) live in ``logs.joint_export``, the one package that imports mcap.
``write`` picks the writer by format. Every writer writes to a temporary path and renames it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import RetargetError

#: format -> what it writes (for --help and errors)
FORMATS = {
    "mcap": "ROS 2 sensor_msgs/msg/JointState in MCAP (.mcap)",
    "foxglove": "Foxglove JointStates (protobuf) in MCAP, with the Foxglove SDK (pip install 'retarget-cli[foxglove]')",
    "rosbag2": "ROS 2 sensor_msgs/msg/JointState in a rosbag2 folder (a bare SQLite file with --out NAME.db3)",
    "ros1": "ROS 1 sensor_msgs/JointState in a .bag",
    "csv": "one row per sample: time, joints, flags (.csv)",
    "parquet": "the CSV's columns in Parquet, provenance in the schema metadata (.parquet)",
    "lerobot": "a LeRobot v3.0 dataset folder (one episode per session)",
}
#: extension -> format, for --out (and replay --export)
BY_SUFFIX = {".mcap": "mcap", ".db3": "rosbag2", ".bag": "ros1", ".csv": "csv", ".parquet": "parquet"}
#: Formats that hold one session; ``lerobot`` holds a corpus.
SINGLE = ("mcap", "foxglove", "rosbag2", "ros1", "csv", "parquet")


def resolve_format(out: Path, given: str | None) -> str:
    """The format: ``--format``, else told by ``out``'s extension; a one-line error if neither says."""
    if given is not None:
        name = given.lower()
        if name not in FORMATS:
            raise RetargetError(f"--format {given}: unknown format; valid: {', '.join(FORMATS)}")
        return name
    suffix = Path(out).suffix.lower()
    if suffix in BY_SUFFIX:
        return BY_SUFFIX[suffix]
    raise RetargetError(f"--out {out}: cannot tell the format from the extension {suffix or '(none)'!r}; "
                        f"give --format ({', '.join(FORMATS)}) or an extension ({', '.join(BY_SUFFIX)})")


def write(fmt: str, out: Path, tracks: Sequence[Any], provenance: dict[str, Any], *, fps: float | None = None,
          topic: str = "/joint_states", joint_trajectory: bool = False, task: str = "", robot_type: str = "") -> None:
    """Write ``tracks`` (``trajectory.Track``) to ``out`` in ``fmt``."""
    if fmt == "lerobot":
        from .lerobot import write_lerobot

        write_lerobot(out, tracks, fps, task, robot_type, provenance)
        return
    if len(tracks) != 1:
        raise RetargetError(f"--format {fmt} holds one session; {len(tracks)} given (a corpus goes to --format lerobot)")
    track = tracks[0]
    if fmt in ("csv", "parquet"):
        from .tables import write_csv, write_parquet

        write_csv(out, track) if fmt == "csv" else write_parquet(out, track, provenance)
        return
    from ..logs.joint_export import write_bag, write_foxglove, write_mcap

    args = (track.times_ns, track.positions, track.joint_names, provenance)
    if fmt == "foxglove":
        write_foxglove(out, *args, topic=topic)
    elif fmt == "mcap":
        write_mcap(out, *args, topic=topic, trajectory=joint_trajectory)
    else:
        kind = "ros1" if fmt == "ros1" else ("db3" if Path(out).suffix.lower() == ".db3" else "rosbag2")
        write_bag(out, kind, *args, topic=topic, trajectory=joint_trajectory)
