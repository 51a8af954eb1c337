"""What a recorded session holds, decoded once into arrays (no I/O here; ``logs/`` fills it).

Invariants, guaranteed by every producer of a ``Session``:

- ``times_ns``: shape ``(F,)``, int64 nanoseconds of MCAP ``log_time`` (= capture time), strictly
  increasing. Frame ``k`` of every per-frame array belongs to ``times_ns[k]``.
- ``positions``: shape ``(F, J, 3)``, float64 metres in the tracker's (sensor) frame, one row per
  name in ``joint_names``; NaN where the joint is missing or was reported with low confidence in
  that frame (a gap, never a zero). ``joint_names`` are canonical tracker names (``SKELETON_JOINTS``
  spelling: ``right_shoulder``, no user suffix).
- ``examples``: the operator's example correspondences in time order (see ``Examples``).
- ``intended``: for simulated sessions the robot pose the operator intended at every frame,
  shape ``(F, len(intended_joint_names))`` radians, NaN where not recorded; ``None`` for real logs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Canonical skeleton joint names (openni_tracker's, without the ``_<user>`` suffix).
SKELETON_JOINTS: tuple[str, ...] = (
    "head",
    "neck",
    "torso",
    "left_shoulder",
    "left_elbow",
    "left_hand",
    "right_shoulder",
    "right_elbow",
    "right_hand",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_foot",
    "right_foot",
)

#: Topic names the project writes (readers discover topics by schema, these are only defaults).
SKELETON_TOPIC = "/skeleton"
EXAMPLES_TOPIC = "/retarget/examples"
INTENDED_TOPIC = "/retarget/intended"


@dataclass(frozen=True)
class Examples:
    """Example correspondences ``(x_i, q_i)`` given by the operator: a log's in time order, then those
    of an ``--examples`` file (``logs.examples_file``) in file order.

    - ``times_ns``: ``(E,)`` int64, the example's MCAP log time.
    - ``frame_index``: ``(E,)`` int64, index of the labelled skeleton frame in the session
      (exact time match, else the nearest frame within the reader's tolerance).
    - ``joint_names``: robot joint names as written in the log (union over all examples,
      first-seen order).
    - ``targets``: ``(E, len(joint_names))`` float64 radians; NaN where an example did not name
      that joint (the example does not constrain it).
    - ``numbers``: ``(E,)`` int64, each example's number (what ``train`` prints and ``--drop``
      takes), or None for ``0..E-1``. A log's examples are numbered by their position in the
      example stream, so an example skipped while reading (no skeleton frame near it) leaves a
      hole rather than renumbering the rest; examples from an ``--examples`` file follow the log's.
    - ``skipped``: one line per example left out while reading or merging (tracker dropout).
    """

    times_ns: np.ndarray
    frame_index: np.ndarray
    joint_names: tuple[str, ...]
    targets: np.ndarray
    numbers: np.ndarray | None = None
    skipped: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.times_ns.shape[0])

    def numbering(self) -> np.ndarray:
        """``(E,)`` int64 example numbers (``numbers``, else ``0..E-1``)."""
        if self.numbers is None:
            return np.arange(len(self), dtype=np.int64)
        return np.asarray(self.numbers, dtype=np.int64)

    @staticmethod
    def empty() -> "Examples":
        return Examples(
            times_ns=np.zeros(0, dtype=np.int64),
            frame_index=np.zeros(0, dtype=np.int64),
            joint_names=(),
            targets=np.zeros((0, 0)),
        )


def nearest_frames(event_times_ns: np.ndarray, frame_times_ns: np.ndarray, tolerance_ns: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per event: the nearest frame's index, whether it lies within ``tolerance_ns``, and the
    distance to it in ns (all ``(M,)``; ties go to the earlier frame). ``frame_times_ns`` sorted."""
    events = np.asarray(event_times_ns, dtype=np.int64)
    frames = np.asarray(frame_times_ns, dtype=np.int64)
    if frames.size == 0:
        return np.zeros(events.size, np.int64), np.zeros(events.size, bool), np.full(events.size, np.iinfo(np.int64).max)
    right = np.clip(np.searchsorted(frames, events), 0, frames.size - 1)
    left = np.clip(right - 1, 0, frames.size - 1)
    nearer_left = np.abs(frames[left] - events) <= np.abs(frames[right] - events)
    index = np.where(nearer_left, left, right)
    distance = np.abs(frames[index] - events)
    return index.astype(np.int64), distance <= tolerance_ns, distance


#: Skeleton trackers run between these frame rates (Hz); outside them the log's time unit is suspect.
PLAUSIBLE_RATE_HZ = (1.0, 1000.0)


def rate_warnings(times_ns: np.ndarray, where: str) -> list[str]:
    """A warning when the median frame rate lies outside ``PLAUSIBLE_RATE_HZ``, naming the likely
    unit mistake: log times written in microseconds read as nanoseconds make a 30 Hz tracker a
    30 kHz one (x1000: microseconds; x1e6: milliseconds; x1e9: seconds)."""
    times = np.asarray(times_ns, dtype=np.int64)
    if times.size < 3:
        return []
    period = float(np.median(np.diff(times)))
    if period <= 0:
        return []
    rate = 1e9 / period
    low, high = PLAUSIBLE_RATE_HZ
    if low <= rate <= high:
        return []
    if rate > high:
        for factor, unit in ((1e3, "microseconds"), (1e6, "milliseconds"), (1e9, "seconds")):
            if rate / factor <= high:
                return [f"{where}: frame rate {rate:,.0f} Hz is implausible for a skeleton tracker (expected "
                        f"{low:g} Hz..{high / 1000:g} kHz); the log times look like {unit} written where MCAP expects "
                        f"nanoseconds ({rate / factor:.4g} Hz if they are {unit}); durations and speeds are "
                        f"{factor:g}x off"]
        return [f"{where}: frame rate {rate:,.0f} Hz is implausible for a skeleton tracker "
                f"(expected {low:g} Hz..{high / 1000:g} kHz); check the log times' unit (MCAP: nanoseconds)"]
    return [f"{where}: frame rate {rate:.3g} Hz is below {low:g} Hz, implausible for a skeleton tracker: "
            "frames are more than a second apart (tracker dropouts, or log times in a unit finer than "
            "nanoseconds, e.g. picoseconds: 1000x too slow)"]


@dataclass(frozen=True)
class StreamInfo:
    """Where a stream came from: topic, schema name and how it was decoded."""

    topic: str
    schema: str
    encoding: str  # "json", "protobuf", "ros2msg" (CDR), "ros1msg" (ROS 1 bag) or "bvh"
    messages: int


@dataclass(frozen=True)
class LogDamage:
    """Damage a reader found and read past (``logs/mcap_records.py``): never silent.

    - ``chunks``: chunks that failed their CRC, could not be decompressed or parsed, or are
      missing (the file's statistics list more), plus unreadable stretches between records;
    - ``messages_lost``: messages known to be lost (all topics), from the file's statistics or the
      message indexes of damaged chunks; ``None`` when the file records neither;
    - ``frames_lost``: skeleton frames lost (the skeleton topic's lost messages, scaled by the
      frames per message of what was read); ``None`` when unknown;
    - ``details``: the first few faults with their byte offsets.
    """

    chunks: int
    messages_lost: int | None
    frames_lost: int | None
    details: tuple[str, ...] = ()

    def describe(self) -> str:
        """``damaged: N chunks, M frames lost`` (the line inspect prints and every command warns); damage
        outside chunks (a bag's counts disagreeing with its index or metadata) has no chunk count:
        ``damaged: K messages, M frames lost``."""
        frames = "an unknown number of frames" if self.frames_lost is None else f"{self.frames_lost} frames"
        if self.chunks == 0 and self.messages_lost is not None:
            return f"damaged: {self.messages_lost} messages, {frames} lost"
        return f"damaged: {self.chunks} chunks, {frames} lost"


@dataclass(frozen=True)
class Session:
    """A decoded session; see the module docstring for shapes, units and frames."""

    source: str
    times_ns: np.ndarray
    joint_names: tuple[str, ...]
    positions: np.ndarray
    examples: Examples
    intended: np.ndarray | None = None
    intended_joint_names: tuple[str, ...] = ()
    robot: str | None = None  # robot config name recorded in the log's metadata, if any
    skeleton_stream: StreamInfo | None = None
    example_stream: StreamInfo | None = None
    intended_stream: StreamInfo | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()  # things the reader recovered from (truncation, swapped labels, ...)
    truncated: bool = False  # the file ended early; what is here is every complete chunk before it
    damage: LogDamage | None = None  # damaged or missing chunks the reader read past (None: none found)

    @property
    def frame_count(self) -> int:
        return int(self.times_ns.shape[0])

    @property
    def duration_s(self) -> float:
        if self.frame_count < 2:
            return 0.0
        return float(self.times_ns[-1] - self.times_ns[0]) * 1e-9

    def joint(self, name: str) -> np.ndarray:
        """Positions ``(F, 3)`` of one canonical joint (all NaN if the log never had it)."""
        if name not in self.joint_names:
            return np.full((self.frame_count, 3), np.nan)
        return self.positions[:, self.joint_names.index(name), :]
