"""Examples given after the fact: a YAML file of corrections merged with a session's own examples.

Format (``retarget train SESSION --examples corrections.yaml``; ``retarget replay --suggest-example T``
prints entries in it)::

    examples:
      - t: 12.3            # seconds from the session's first frame
        joints:            # robot joint (URDF name, leading '/' optional) -> target angle in radians
          /j2: 0.41
          /j4: 1.2

- ``t``: a finite number >= 0, seconds from the first skeleton frame. The example labels the frame
  nearest that time; one with no frame within ``session.example_tolerance_ms`` (a tracker dropout,
  or past the session's end) is skipped with a warning naming it, as a log's examples are.
- ``joints``: a non-empty mapping; an example constrains only the joints it names (the others keep
  the function's value there). Unknown joints are refused with the valid names; NaN and inf are
  refused alike (a file can be fixed; a log's non-finite example positions are left out with a
  warning instead, see ``reader``), and so are targets beyond +-``numbers.MAX_ANGLE_RAD`` (10^4 rad).
- ``t`` too large for int64 nanoseconds (``1.0e+10`` s) is past the session's end: skipped with the
  same warning, never cast.
- Numbers: the file's examples follow the log's (log examples keep their numbers), in file order:
  with 11 examples in the log, the file's first is example 11 (``--drop 11`` leaves it out).

Every problem is one ``RetargetError`` line naming the file, the example index (0-based, in file
order) and the key or joint. ``read_examples_file`` does no session I/O, so ``retarget convert``
can reuse it; ``merge_examples`` aligns the parsed examples to a decoded ``Session``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RetargetError, short_repr
from ..numbers import INT64_MAX, MAX_ANGLE_RAD, finite_float, ms_to_ns, seconds_to_ns
from ..session import Examples, Session, nearest_frames

TOP_KEYS = ("examples",)
EXAMPLE_KEYS = ("t", "joints")
FORMAT_HINT = "examples: [{t: <seconds from the first frame>, joints: {<joint>: <rad>}}]"


@dataclass(frozen=True)
class FileExamples:
    """Examples read from a file, not yet aligned to a session.

    - ``t_s``: ``(K,)`` float64 seconds from the session's first frame, in file order.
    - ``joint_names``: the joints named (union, first-seen order; spelled as ``joints`` spells
      them when given to ``read_examples_file``).
    - ``targets``: ``(K, len(joint_names))`` float64 radians, NaN where an example names no value.
    """

    path: Path
    t_s: np.ndarray
    joint_names: tuple[str, ...]
    targets: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def load_yaml(path: Path) -> Any:
    """The file's YAML document (the one place examples files are parsed): ``safe_yaml``'s bounded
    safe loader with the limits for hand-written side files."""
    from ..safe_yaml import CONFIG_LIMITS, load_yaml as bounded

    return bounded(path, "examples", CONFIG_LIMITS)


def read_examples_file(path: str | os.PathLike[str], joints: Sequence[str] | None = None) -> FileExamples:
    """Parse and validate an examples file (format: module docstring).

    ``joints``: the robot's joint names (``config.arm_joints``); when given, every joint the file
    names must be one of them (a leading '/' optional on either side) and is spelled as there.
    """
    path = Path(path)
    if not path.exists():
        raise RetargetError(f"--examples {path}: no such examples file")
    if path.is_dir():
        raise RetargetError(f"--examples {path}: is a folder, not an examples file")
    doc = load_yaml(path)
    if not isinstance(doc, dict):
        raise RetargetError(f"{path}: expected a mapping with key 'examples' ({FORMAT_HINT}), got {_kind(doc)}")
    unknown = [str(k) for k in doc if k not in TOP_KEYS]
    if unknown:
        raise RetargetError(f"{path}: unknown key {short_repr(unknown[0])}; valid: {', '.join(TOP_KEYS)}")
    if "examples" not in doc:
        raise RetargetError(f"{path}: missing key 'examples' ({FORMAT_HINT})")
    entries = doc["examples"]
    if not isinstance(entries, list):
        raise RetargetError(f"{path}: key 'examples' must be a list ({FORMAT_HINT}), got {_kind(entries)}")
    if not entries:
        raise RetargetError(f"{path}: key 'examples' holds no example ({FORMAT_HINT})")
    spelling = _spelling(joints)
    times: list[float] = []
    rows: list[dict[str, float]] = []
    for index, entry in enumerate(entries):
        where = f"{path}: example {index}"
        if not isinstance(entry, dict):
            raise RetargetError(f"{where}: expected a mapping with keys t, joints, got {_kind(entry)}")
        extra = [str(k) for k in entry if k not in EXAMPLE_KEYS]
        if extra:
            raise RetargetError(f"{where}: unknown key {short_repr(extra[0])}; valid: {', '.join(EXAMPLE_KEYS)}")
        for key in EXAMPLE_KEYS:
            if key not in entry:
                what = "seconds from the first frame" if key == "t" else "{<joint>: <rad>}"
                raise RetargetError(f"{where}: missing key {short_repr(key)} ({what})")
        t = _number(entry["t"], f"{where}, key t", "seconds from the first frame")
        if t < 0:
            raise RetargetError(f"{where}, key t: {t:g} is before the first frame; t is seconds from it (>= 0)")
        times.append(t)
        rows.append(_joints(entry["joints"], where, spelling, joints))
    names: dict[str, int] = {}
    for row in rows:
        for name in row:
            names.setdefault(name, len(names))
    targets = np.full((len(rows), len(names)), np.nan)
    for k, row in enumerate(rows):
        for name, value in row.items():
            targets[k, names[name]] = value
    return FileExamples(path=path, t_s=np.asarray(times, dtype=np.float64), joint_names=tuple(names), targets=targets)


def merge_examples(session: Session, extra: FileExamples, tolerance_ms: float) -> Session:
    """``session`` with ``extra``'s examples after its own (numbers and skips: module docstring).

    Each file example labels the frame nearest ``t_s`` after the first frame and takes that
    frame's log time. Skipped ones are added to ``session.warnings`` and ``examples.skipped``.
    Raises RetargetError when every one of the file's examples is skipped (nothing of it is used).
    """
    own = session.examples
    frames = np.asarray(session.times_ns, dtype=np.int64)
    t0 = int(frames[0])
    # Times past the session's end by more than int64 ns can hold (t: 1e10 s) are skipped like any
    # time past the end; they are never cast (numpy's cast of them gave the first frame).
    offset_ns, fits = seconds_to_ns(extra.t_s, INT64_MAX - max(t0, 0))
    index, ok, distance = nearest_frames(t0 + offset_ns, frames, ms_to_ns(tolerance_ms, "session.example_tolerance_ms"))
    ok &= fits
    base = len(own) + len(own.skipped)
    if len(own):
        base = max(base, int(own.numbering().max()) + 1)
    skipped = tuple(
        f"{extra.path} example {k} (number {base + k}) at t={extra.t_s[k]:.3f} s skipped: no skeleton frame within "
        f"{tolerance_ms:g} ms" + (f" (nearest {int(distance[k]) / 1e6:.1f} ms away: a tracker dropout?)"
                                  if extra.t_s[k] <= session.duration_s and fits[k] else
                                  f" (the session ends at {session.duration_s:.3f} s)")
        for k in np.flatnonzero(~ok)
    )
    if not ok.any():
        raise RetargetError(f"{extra.path}: none of its {len(extra)} examples has a skeleton frame near it: "
                            + "; ".join(skipped[:3]) + ("; ..." if len(skipped) > 3 else ""))
    keep = np.flatnonzero(ok)
    # Columns: the log's joint names, then the file's new ones ('/j1' in the log and 'j1' in the file are one joint).
    columns = list(own.joint_names)
    key = {name.lstrip("/"): c for c, name in enumerate(columns)}
    file_columns = []
    for name in extra.joint_names:
        if name.lstrip("/") not in key:
            key[name.lstrip("/")] = len(columns)
            columns.append(name)
        file_columns.append(key[name.lstrip("/")])
    targets = np.full((len(own) + keep.size, len(columns)), np.nan)
    # (n, J) even for a log without examples, whose targets are (0, 0) (reshape(0, -1) cannot infer that)
    targets[: len(own), : len(own.joint_names)] = np.asarray(own.targets, dtype=float).reshape(len(own), len(own.joint_names))
    targets[len(own):, file_columns] = extra.targets[keep]
    examples = Examples(
        times_ns=np.concatenate([np.asarray(own.times_ns, dtype=np.int64), frames[index[keep]]]),
        frame_index=np.concatenate([np.asarray(own.frame_index, dtype=np.int64), index[keep]]),
        joint_names=tuple(columns),
        targets=targets,
        numbers=np.concatenate([own.numbering(), base + keep]).astype(np.int64),
        skipped=own.skipped + skipped,
    )
    return replace(session, examples=examples, warnings=session.warnings + skipped)


# ----------------------------------------------------------------------------- helpers


def _spelling(joints: Sequence[str] | None) -> dict[str, str] | None:
    return None if joints is None else {name.lstrip("/"): name for name in joints}


def _joints(value: Any, where: str, spelling: dict[str, str] | None, joints: Sequence[str] | None) -> dict[str, float]:
    if not isinstance(value, dict) or not value:
        got = "an empty mapping" if isinstance(value, dict) else _kind(value)
        raise RetargetError(f"{where}, key joints: expected a mapping {{<joint>: <rad>}} naming at least one joint, got {got}")
    row: dict[str, float] = {}
    for name, angle in value.items():
        if not isinstance(name, str):
            raise RetargetError(f"{where}, key joints: joint name {short_repr(name)} is not text")
        if spelling is not None:
            if name.lstrip("/") not in spelling:
                raise RetargetError(f"{where}: unknown joint {short_repr(name)}; valid: {', '.join(joints or ())}")
            name = spelling[name.lstrip("/")]
        if name in row:
            raise RetargetError(f"{where}: joint {short_repr(name)} given twice")
        row[name] = _number(angle, f"{where}, joint {name}", "radians")
        if abs(row[name]) > MAX_ANGLE_RAD:
            raise RetargetError(f"{where}, joint {name}: {row[name]:g} rad is out of range; a joint target must be "
                                f"within +-{MAX_ANGLE_RAD:g} rad (numbers.MAX_ANGLE_RAD)")
    return row


def _number(value: Any, where: str, unit: str) -> float:
    """A finite float (``numbers.finite_float``); YAML's ``.nan``/``.inf`` (and 'nan', 'inf' text) are
    refused alike, and so is an integer too large for a float (``t: 1e400`` written out)."""
    if isinstance(value, (dict, list)) or value is None:
        raise RetargetError(f"{where}: expected a number ({unit}), got {_kind(value)}")
    return finite_float(value, where, unit=unit)


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (empty)"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:37]}..."
