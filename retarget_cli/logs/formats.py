"""Which kind of session file a path is, by its content (not its name), and the readers' options.

Kinds: ``mcap`` (MCAP magic), ``bag`` (ROS 1, ``#ROSBAG V2.0``), ``rosbag2`` (a SQLite ``.db3`` or a
rosbag2 folder with ``metadata.yaml``), ``bvh`` (a BVH motion-capture clip: ``HIERARCHY`` first),
``folder`` (a folder without ``metadata.yaml``: ``reader`` reads the one recording inside, or says why not).
Anything else is read as MCAP, whose reader then says in one line what is wrong with it; ``not_a_session``
names the common cases first (an empty file by its extension, a Git LFS pointer, a URDF or xacro).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

KINDS = ("mcap", "bag", "rosbag2", "bvh", "folder")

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
        return "rosbag2" if (path / "metadata.yaml").is_file() else "folder"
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


#: What an empty file was meant to be, by its extension (lower case).
_EMPTY_KINDS = {".mcap": "an MCAP log", ".bag": "a ROS 1 bag", ".db3": "a rosbag2 database", ".bvh": "a BVH clip"}
#: The first line of a Git LFS pointer (what a clone without ``git lfs pull`` holds for each large file).
LFS_POINTER = b"version https://git-lfs.github.com/spec/v1"


def not_a_session(path: Path, head: bytes, size: int) -> str | None:
    """Why the file at ``path`` (first bytes ``head``, ``size`` bytes in all) is no session, for the
    kinds users bring by mistake; None when it is none of them (the MCAP reader then says what is wrong)."""
    suffix = path.suffix.lower()
    if size == 0:
        meant = _EMPTY_KINDS.get(suffix, "a session log")
        return f"empty file (0 bytes), not {meant}: nothing was recorded or the copy was cut"
    if head.startswith(LFS_POINTER):
        return (f"is a Git LFS pointer ({size} bytes), not the recording itself: run `git lfs pull` "
                "in its repository to fetch the file")
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if suffix in (".urdf", ".xacro") or (text.startswith(b"<") and b"<robot" in head):
        what = "a xacro robot description" if suffix == ".xacro" or b"xmlns:xacro" in head else "a URDF robot description"
        return (f"is {what}, not a session; a robot description goes in a robot config's `urdf:` "
                "(see configs/herb.yaml), the session is a .mcap, .bag, .db3 or .bvh recording")
    return None


#: File suffixes of session files (lower case); ``retarget sweep`` searches folders for these.
SESSION_SUFFIXES: tuple[str, ...] = (".mcap", ".bag", ".db3", ".bvh")


def session_files_in(folder: Path) -> list[Path]:
    """Session files directly inside ``folder`` (by suffix), sorted."""
    return sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in SESSION_SUFFIXES and p.is_file())


def session_folder(folder: Path) -> bool:
    """Whether a folder is for the session reader: a rosbag2 recording (``metadata.yaml``), or a folder
    holding session files (the reader reads the one, or names the several)."""
    try:
        return (Path(folder) / "metadata.yaml").is_file() or bool(session_files_in(folder))
    except OSError:
        return False
