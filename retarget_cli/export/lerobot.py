"""A LeRobot dataset (format v3.0, CONVENTIONS section 6) of exported tracks: one episode per session.

Layout written (a folder, built in a temporary folder beside the target and renamed into place)::

    meta/info.json                           codebase_version "v3.0", fps, features, paths, totals,
                                             and "retarget": the provenance (tool, model, config, sessions)
    meta/stats.json                          per feature: min, max, mean, std, count
    meta/tasks.parquet                       one task ("task" index, "task_index")
    meta/episodes/chunk-000/file-000.parquet one row per episode: episode_index, tasks, length,
                                             data/chunk_index, data/file_index, dataset_from_index,
                                             dataset_to_index, meta/episodes/*, stats/<feature>/<stat>,
                                             retarget/session, retarget/session_sha256
    data/chunk-000/file-000.parquet          one row per sample of every episode, in order

Data rows: ``observation.state`` float64 ``(4 + n,)`` = the operator's four arm angles (radians,
CONVENTIONS section 3; held through tracking gaps) followed by the robot's joints at the previous
sample (the first sample repeats its own); ``action`` float64 ``(n,)`` = the robot joints sent at
this sample (the exported, limit-respecting trajectory, URDF joint names); ``timestamp`` float64
seconds from the episode's first sample (``frame_index / fps``: the tracks are on a uniform grid);
``frame_index``, ``episode_index``, ``index`` (over the dataset), ``task_index`` int64. Float64
rather than LeRobot's usual float32 keeps the values exact (and hour-long timestamps to the
nanosecond); LeRobot's loader reads either, cast to float32 for a policy if it wants that.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RetargetError
from .trajectory import Track

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
OPERATOR_ANGLES = ("shoulder_yaw", "shoulder_pitch", "upper_arm_twist", "elbow")
_INDEX_FEATURES = ("frame_index", "episode_index", "index", "task_index")


def _features(joint_names: Sequence[str]) -> dict[str, Any]:
    state = [f"operator.{a}" for a in OPERATOR_ANGLES] + [f"robot.previous.{j}" for j in joint_names]
    features: dict[str, Any] = {
        "observation.state": {"dtype": "float64", "shape": [len(state)], "names": state},
        "action": {"dtype": "float64", "shape": [len(joint_names)], "names": list(joint_names)},
        "timestamp": {"dtype": "float64", "shape": [1], "names": None},
    }
    features.update({key: {"dtype": "int64", "shape": [1], "names": None} for key in _INDEX_FEATURES})
    return features


def _columns(tracks: Sequence[Track], fps: float) -> dict[str, np.ndarray]:
    """Every episode's rows, concatenated: the arrays of the data file."""
    state, action, timestamp, frame_index, episode_index = [], [], [], [], []
    for e, track in enumerate(tracks):
        previous = np.concatenate([track.positions[:1], track.positions[:-1]], axis=0)
        state.append(np.concatenate([track.observation, previous], axis=1))
        action.append(track.positions)
        frames = np.arange(track.positions.shape[0], dtype=np.int64)
        frame_index.append(frames)
        timestamp.append(frames / float(fps))
        episode_index.append(np.full(frames.shape, e, dtype=np.int64))
    columns = {"observation.state": np.concatenate(state), "action": np.concatenate(action),
               "timestamp": np.concatenate(timestamp), "frame_index": np.concatenate(frame_index),
               "episode_index": np.concatenate(episode_index)}
    columns["index"] = np.arange(columns["action"].shape[0], dtype=np.int64)
    columns["task_index"] = np.zeros(columns["action"].shape[0], dtype=np.int64)
    return columns


def _stats(values: np.ndarray) -> dict[str, list[float]]:
    values = values.reshape(values.shape[0], -1).astype(np.float64)
    return {"min": values.min(axis=0).tolist(), "max": values.max(axis=0).tolist(),
            "mean": values.mean(axis=0).tolist(), "std": values.std(axis=0).tolist(), "count": [int(values.shape[0])]}


def _arrow_column(values: np.ndarray):
    import pyarrow as pa

    if values.ndim == 2:
        flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=pa.float64())
        return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
    return pa.array(values)


def write_lerobot(out: Path, tracks: Sequence[Track], fps: float, task: str, robot_type: str,
                  provenance: dict[str, Any]) -> None:
    """Write the dataset folder ``out`` (replacing a previous dataset there, never anything else)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..logs.joint_export import parent_folder, replace_folder

    out = Path(out)
    if out.exists() and not (out / "meta" / "info.json").is_file():
        raise RetargetError(f"--out {out}: exists and is not a LeRobot dataset; choose a new folder name")
    folder = parent_folder(out)
    names = tracks[0].joint_names
    columns = _columns(tracks, fps)
    features = _features(names)
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", suffix=".partial", dir=folder) as work:
        root = Path(work) / "dataset"
        (root / "data" / "chunk-000").mkdir(parents=True)
        (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        data = pa.table({key: _arrow_column(columns[key]) for key in features})
        pq.write_table(data, root / DATA_PATH.format(chunk_index=0, file_index=0))
        episodes = _episodes_table(tracks, columns, provenance)
        pq.write_table(episodes, root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
        pq.write_table(_tasks_table(task), root / "meta" / "tasks.parquet")
        stats = {key: _stats(columns[key]) for key in features}
        (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=2))
        info = {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": robot_type,
            "total_episodes": len(tracks),
            "total_frames": int(columns["index"].shape[0]),
            "total_tasks": 1,
            "chunks_size": 1000,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 500,
            "fps": int(fps) if float(fps).is_integer() else float(fps),
            "splits": {"train": f"0:{len(tracks)}"},
            "data_path": DATA_PATH,
            "video_path": None,
            "features": features,
            "retarget": provenance,
        }
        (root / "meta" / "info.json").write_text(json.dumps(info, indent=2))
        replace_folder(root, out)


def _episodes_table(tracks: Sequence[Track], columns: dict[str, np.ndarray], provenance: dict[str, Any]):
    import pyarrow as pa

    lengths = np.array([t.positions.shape[0] for t in tracks], dtype=np.int64)
    ends = np.cumsum(lengths)
    starts = ends - lengths
    sessions = provenance.get("sessions") or [{}] * len(tracks)
    table: dict[str, Any] = {
        "episode_index": pa.array(np.arange(len(tracks), dtype=np.int64)),
        "tasks": pa.array([[provenance.get("task", "")]] * len(tracks), type=pa.list_(pa.string())),
        "length": pa.array(lengths),
        "data/chunk_index": pa.array(np.zeros(len(tracks), dtype=np.int64)),
        "data/file_index": pa.array(np.zeros(len(tracks), dtype=np.int64)),
        "dataset_from_index": pa.array(starts),
        "dataset_to_index": pa.array(ends),
        "meta/episodes/chunk_index": pa.array(np.zeros(len(tracks), dtype=np.int64)),
        "meta/episodes/file_index": pa.array(np.zeros(len(tracks), dtype=np.int64)),
    }
    for key in ("observation.state", "action", "timestamp", *_INDEX_FEATURES):
        per_episode = [_stats(columns[key][a:b]) for a, b in zip(starts.tolist(), ends.tolist())]
        for stat in ("min", "max", "mean", "std", "count"):
            kind = pa.int64() if stat == "count" else pa.float64()
            table[f"stats/{key}/{stat}"] = pa.array([s[stat] for s in per_episode], type=pa.list_(kind))
    table["retarget/session"] = pa.array([str(s.get("path", "")) for s in sessions], type=pa.string())
    table["retarget/session_sha256"] = pa.array([str(s.get("sha256", "")) for s in sessions], type=pa.string())
    return pa.table(table)


def _tasks_table(task: str):
    """``meta/tasks.parquet`` as pandas writes a DataFrame indexed by task (LeRobot reads it with pandas)."""
    import pyarrow as pa

    pandas_meta = {
        "index_columns": ["task"], "column_indexes": [], "pandas_version": "2.2.0", "creator": {"library": "pyarrow"},
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
    }
    result = pa.table({"task_index": pa.array([0], type=pa.int64()), "task": pa.array([task], type=pa.string())})
    return result.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
