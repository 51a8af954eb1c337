"""Which kind of session file a path is, by its content (not its name), and the readers' options.

Kinds: ``mcap`` (MCAP magic), ``bag`` (ROS 1, ``#ROSBAG V2.0``), ``rosbag2`` (a SQLite ``.db3`` or a
rosbag2 folder with ``metadata.yaml``), ``bvh`` (a BVH motion-capture clip: ``HIERARCHY`` first).
Anything else is read as MCAP, whose reader then says in one line what is wrong with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

KINDS = ("mcap", "bag", "rosbag2", "bvh")

_MAGIC = {
    b"\x89MCAP0\r\n": "mcap",
    b"#ROSBAG V2.0\n": "bag",
    b"SQLite format 3\x00": "rosbag2",
}


@dataclass(frozen=True)
class ReadOptions:
    """Options for kinds that need them (commands share one declaration: ``commands/common.py``).

    - ``bvh_scale``: metres per BVH unit as text (``"0.01"``) or a unit name (``cm``, ``in``, ...;
      ``logs/bvh.py`` UNITS), or ``None`` to infer the unit from the actor's standing height.
    - ``user``: the tracked user who is the operator (``--user``; openni's ``_<user>`` suffix, 0 for
      none), or ``None`` for ``logs.operator``'s choice.
    - ``joint_map``: a user's joint map (``--joint-map``; ``logs/joint_map.py``) as ``(tracker joint,
      clip joint or None)`` pairs, or ``None`` (then the robot config's ``session.joint_map``, if any).
    """

    bvh_scale: str | None = None
    user: int | None = None
    joint_map: tuple[tuple[str, str | None], ...] | None = None


def kind_of(path: Path) -> str:
    """The file kind of ``path`` (``mcap`` for anything unrecognised or unreadable)."""
    path = Path(path)
    if path.is_dir():
        return "rosbag2" if (path / "metadata.yaml").is_file() else "mcap"
    try:
        with open(path, "rb") as handle:
            head = handle.read(64)
    except OSError:
        return "mcap"
    for magic, kind in _MAGIC.items():
        if head.startswith(magic):
            return kind
    if head.lstrip(b"\xef\xbb\xbf \t\r\n").upper().startswith(b"HIERARCHY"):
        return "bvh"
    return "mcap"
