"""CSV and Parquet: one row per sample of a ``trajectory.Track`` (pyarrow).

Columns, in order: ``time_ns`` (int64, the sample's time in nanoseconds, as the session's), ``time_s``
(float64 seconds from the first sample), one float64 column per robot joint named as in the URDF
(radians), then flags: ``held`` (a tracking gap: the last tracked pose is held), ``clamped`` (a joint
was clamped to its position limit), ``retimed`` (a joint differs from the command to stay within
the speed/acceleration limits), and ``clamped_joints`` / ``retimed_joints`` (the joints, separated
by ``;``). CSV floats are written in the shortest form that reads back to the same double.
Parquet carries the provenance and the report as JSON in its schema metadata under ``retarget``;
CSV has no place for metadata (use Parquet or a bag when provenance must travel with the file).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_output
from .trajectory import Track

METADATA_KEY = b"retarget"


def _joined(mask: np.ndarray, names: tuple[str, ...]) -> list[str]:
    """Per row, the names whose flag is set, joined by ``;`` (computed once per distinct row pattern)."""
    if not mask.any():
        return [""] * mask.shape[0]
    weights = (1 << np.arange(mask.shape[1], dtype=np.int64))
    codes = mask.astype(np.int64) @ weights
    unique, inverse = np.unique(codes, return_inverse=True)
    texts = np.array([";".join(n for j, n in enumerate(names) if code >> j & 1) for code in unique.tolist()], dtype=object)
    return texts[inverse].tolist()


def table(track: Track, metadata: dict[str, Any] | None = None):
    """The pyarrow table of ``track`` (see the module docstring)."""
    import pyarrow as pa

    columns: dict[str, Any] = {
        "time_ns": pa.array(track.times_ns, type=pa.int64()),
        "time_s": pa.array((track.times_ns - track.times_ns[0]) * 1e-9, type=pa.float64()),
    }
    for j, name in enumerate(track.joint_names):
        columns[name] = pa.array(np.ascontiguousarray(track.positions[:, j]), type=pa.float64())
    columns["held"] = pa.array(track.held, type=pa.bool_())
    columns["clamped"] = pa.array(track.clamped.any(axis=1), type=pa.bool_())
    columns["retimed"] = pa.array(track.retimed.any(axis=1), type=pa.bool_())
    columns["clamped_joints"] = pa.array(_joined(track.clamped, track.joint_names), type=pa.string())
    columns["retimed_joints"] = pa.array(_joined(track.retimed, track.joint_names), type=pa.string())
    result = pa.table(columns)
    if metadata is not None:
        result = result.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()})
    return result


def write_parquet(path: Path, track: Track, metadata: dict[str, Any]) -> None:
    import pyarrow.parquet as pq

    with atomic_output(path) as tmp:
        pq.write_table(table(track, metadata), tmp, compression="zstd")


def write_csv(path: Path, track: Track) -> None:
    import pyarrow.csv as pacsv

    with atomic_output(path) as tmp:
        pacsv.write_csv(table(track), tmp)
