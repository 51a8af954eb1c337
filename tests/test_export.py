"""`retarget export` (issue 24): every format read back with its own library equals replay's commanded
trajectory; the limits hold at every sample; gaps are held; resampling is exact at the frames.

The reference trajectory is the one `retarget replay` draws, computed through replay's own path
(``commands.replay._replay`` -> ``replay.build_replay``). Bounds in the limit tests are checked by
finite differences written out here, not by the exporter's functions.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cli_run import run_cli
from retarget_cli.errors import RetargetError

ROOT = Path(__file__).resolve().parents[1]
SESSION = ROOT / "sample_logs" / "herb_unnatural.mcap"
JOINTS = ("/j1", "/j2", "/j3", "/j4", "/j5", "/j6", "/j7")


@pytest.fixture(scope="module")
def fast_robot(tmp_path_factory) -> dict[str, Path]:
    """HERB with speed limits far above anything the sample asks (so nothing is re-timed), a model
    trained on the sample with it, and replay's commanded trajectory of that model."""
    folder = tmp_path_factory.mktemp("export")
    urdf = (ROOT / "configs" / "robots" / "herb_wam.urdf").read_text()
    (folder / "fast.urdf").write_text(urdf.replace('velocity="0.75"', 'velocity="1000"')
                                      .replace('velocity="2.0"', 'velocity="1000"').replace('velocity="2.5"', 'velocity="1000"'))
    config = folder / "fast.yaml"
    config.write_text("extends: herb_unnatural\nurdf: fast.urdf\nlimits: {max_joint_speed: 1000}\n")
    model = folder / "model.yaml"
    from retarget_cli.cli import main

    try:
        main(["train", str(SESSION), "--config", str(config), "--out", str(model), "--json"])
    except SystemExit as exc:  # pragma: no cover - train failing is reported by its own tests
        assert exc.code == 0
    return {"folder": folder, "config": config, "model": model}


def _replays_commanded(config: Path, model: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(times_ns, commanded)`` of the solid robot of `retarget replay SESSION --model --config`."""
    from retarget_cli.commands.common import read_options
    from retarget_cli.commands.replay import _replay, _resolve

    inputs = _resolve(SESSION, model, str(config), False, False, (), None, read_options(), False)
    result, _ = _replay(inputs, False, False)
    return result.plan.times_ns, result.plan.main.commanded


@pytest.fixture(scope="module")
def reference(fast_robot) -> tuple[np.ndarray, np.ndarray]:
    return _replays_commanded(fast_robot["config"], fast_robot["model"])


def _export(monkeypatch, capsys, fast_robot, out: Path, *extra) -> str:
    code, stdout, stderr = run_cli(monkeypatch, capsys, "export", SESSION, "--model", fast_robot["model"],
                                   "--config", fast_robot["config"], "--out", out, *extra)
    assert code == 0, stderr
    return stdout


def _check_provenance(provenance: dict, fast_robot) -> None:
    from retarget_cli.fileio import sha256_of_file

    assert provenance["model"]["sha256"] == sha256_of_file(fast_robot["model"])
    assert provenance["config"]["sha256"] == sha256_of_file(fast_robot["config"])
    assert provenance["sessions"][0]["sha256"] == sha256_of_file(SESSION)
    assert provenance["tool"].startswith("retarget ")
    assert provenance["function"] == "final"


def _same(times, positions, reference) -> None:
    ref_times, ref_q = reference
    assert np.array_equal(np.asarray(times, dtype=np.int64), ref_times)
    assert np.asarray(positions).shape == ref_q.shape
    assert np.max(np.abs(np.asarray(positions) - ref_q)) <= 1e-9


# ----------------------------------------------------------------------------- round trips


def test_mcap_read_back_with_mcap_ros2_equals_replays_trajectory(monkeypatch, capsys, fast_robot, reference, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / "trajectory.mcap"
    _export(monkeypatch, capsys, fast_robot, out, "--joint-trajectory")
    with open(out, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        stream.seek(0)
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        states, trajectory = [], []
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=["/joint_states", "/joint_trajectory"]):
            (states if channel.topic == "/joint_states" else trajectory).append((schema.name, message, decoded))
    assert {s for s, _, _ in states} == {"sensor_msgs/msg/JointState"}
    assert all(tuple(d.name) == JOINTS for _, _, d in states)
    stamps = [d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec for _, _, d in states]
    assert stamps == [m.log_time for _, m, _ in states]
    _same(stamps, [list(d.position) for _, _, d in states], reference)
    (name, message, whole), = trajectory
    assert name == "trajectory_msgs/msg/JointTrajectory" and tuple(whole.joint_names) == JOINTS
    offsets = [p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec for p in whole.points]
    _same(np.array(offsets) + reference[0][0], [list(p.positions) for p in whole.points], reference)
    _check_provenance(json.loads(metadata["retarget_export"]["provenance"]), fast_robot)


@pytest.mark.parametrize("suffix", ["bag", "db3", "folder"])
def test_bags_read_back_with_rosbags_equal_replays_trajectory(monkeypatch, capsys, fast_robot, reference, tmp_path, suffix):
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2
    from rosbags.typesys import Stores, get_typestore

    out = tmp_path / ("trajectory_bag" if suffix == "folder" else f"trajectory.{suffix}")
    _export(monkeypatch, capsys, fast_robot, out, "--joint-trajectory", *(["--format", "rosbag2"] if suffix == "folder" else []))
    ros1 = suffix == "bag"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    deserialize = store.deserialize_ros1 if ros1 else store.deserialize_cdr
    times, positions, provenance = [], [], None
    with (Reader1(out) if ros1 else Reader2(out)) as reader:
        for connection, timestamp, raw in reader.messages():
            message = deserialize(raw, connection.msgtype)
            if connection.topic == "/retarget/provenance":
                provenance = json.loads(message.data)
                continue
            if connection.topic == "/joint_trajectory":
                assert tuple(message.joint_names) == JOINTS and timestamp == reference[0][0]
                offsets = [p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec for p in message.points]
                _same(np.array(offsets) + timestamp, [p.positions for p in message.points], reference)
                continue
            assert connection.topic == "/joint_states" and connection.msgtype == "sensor_msgs/msg/JointState"
            assert tuple(message.name) == JOINTS
            assert message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec == timestamp
            times.append(timestamp)
            positions.append(np.array(message.position))
    _same(times, positions, reference)
    _check_provenance(provenance, fast_robot)
    if suffix == "folder":
        assert "retarget_export" in (out / "metadata.yaml").read_text()


def test_parquet_and_csv_read_back_equal_replays_trajectory(monkeypatch, capsys, fast_robot, reference, tmp_path):
    import pyarrow.parquet as pq

    _export(monkeypatch, capsys, fast_robot, tmp_path / "t.parquet")
    _export(monkeypatch, capsys, fast_robot, tmp_path / "t.csv")
    table = pq.read_table(tmp_path / "t.parquet")
    _same(table["time_ns"].to_numpy(), np.stack([table[j].to_numpy() for j in JOINTS], axis=1), reference)
    _check_provenance(json.loads(table.schema.metadata[b"retarget"]), fast_robot)
    with open(tmp_path / "t.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    _same([int(r["time_ns"]) for r in rows], [[float(r[j]) for j in JOINTS] for r in rows], reference)
    # The sample has one tracking gap of 30 frames: flagged held in both files, and nothing else.
    assert sum(r["held"] == "true" for r in rows) == 30 == int(np.sum(table["held"].to_numpy(zero_copy_only=False)))
    assert not any(r["retimed"] == "true" or r["clamped"] == "true" for r in rows)


def test_lerobot_corpus_follows_the_v3_layout_and_holds_replays_trajectory(monkeypatch, capsys, fast_robot, reference,
                                                                           tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "dataset"
    other = ROOT / "sample_logs" / "herb_natural.mcap"
    code, _, stderr = run_cli(monkeypatch, capsys, "export", SESSION, other, "--model", fast_robot["model"],
                              "--config", fast_robot["config"], "--out", out, "--format", "lerobot")
    assert code == 0, stderr
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30 and info["total_episodes"] == 2
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["splits"] == {"train": "0:2"}
    features = info["features"]
    assert features["action"]["shape"] == [7] and features["action"]["names"] == list(JOINTS)
    assert features["observation.state"]["shape"] == [11]
    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert set(data.column_names) == set(features)
    assert data.num_rows == info["total_frames"]
    action = np.array(data["action"].to_pylist())
    state = np.array(data["observation.state"].to_pylist())
    episode = data["episode_index"].to_numpy()
    frame = data["frame_index"].to_numpy()
    assert np.array_equal(data["index"].to_numpy(), np.arange(data.num_rows))
    assert np.allclose(data["timestamp"].to_numpy(), frame / 30.0, rtol=0, atol=1e-12)
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["episode_index"] for e in episodes] == [0, 1]
    assert [e["retarget/session"] for e in episodes] == [str(SESSION), str(other)]
    for e in episodes:
        rows = np.flatnonzero(episode == e["episode_index"])
        assert (e["dataset_from_index"], e["dataset_to_index"], e["length"]) == (rows[0], rows[-1] + 1, rows.size)
        assert np.array_equal(frame[rows], np.arange(rows.size))
        # the observation's robot part is the previous sample's action
        assert np.array_equal(state[rows[1:], 4:], action[rows[:-1]])
    tasks = pq.read_table(out / "meta" / "tasks.parquet")
    assert tasks["task_index"].to_pylist() == [0] and json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert np.allclose(stats["action"]["min"], action.min(axis=0)) and np.allclose(stats["action"]["std"], action.std(axis=0))
    _check_provenance(info["retarget"], fast_robot)
    # At 30 Hz the samples that fall on the session's frames carry replay's commanded pose there.
    times, commanded = reference
    grid = times[0] + np.round(frame[episode == 0] * (1e9 / 30)).astype(np.int64)
    on_frame, hit = np.isin(grid, times), np.isin(times, grid)
    assert hit.sum() >= times.size - 2  # the sample has a dropped frame and one off its 30 Hz grid
    assert np.max(np.abs(action[episode == 0][on_frame] - commanded[hit])) <= 1e-9


def test_replay_export_shortcut_writes_the_same_trajectory(monkeypatch, capsys, fast_robot, reference, tmp_path):
    import pyarrow.parquet as pq

    code, _, stderr = run_cli(monkeypatch, capsys, "replay", SESSION, "--model", fast_robot["model"], "--config",
                              fast_robot["config"], "--out", tmp_path / "run.rrd", "--export", tmp_path / "t.parquet")
    assert code == 0, stderr
    table = pq.read_table(tmp_path / "t.parquet")
    _same(table["time_ns"].to_numpy(), np.stack([table[j].to_numpy() for j in JOINTS], axis=1), reference)


# ----------------------------------------------------------------------------- limits


def _rates(t: np.ndarray, q: np.ndarray) -> tuple[list[float], list[float]]:
    """Finite-difference speeds and accelerations (over midpoint times), by a plain loop."""
    speeds = [(q[k + 1] - q[k]) / (t[k + 1] - t[k]) for k in range(len(t) - 1)]
    mids = [(t[k] + t[k + 1]) / 2 for k in range(len(t) - 1)]
    accels = [(speeds[k + 1] - speeds[k]) / (mids[k + 1] - mids[k]) for k in range(len(speeds) - 1)]
    return speeds, accels


@pytest.mark.parametrize("jitter", [False, True])
def test_a_trajectory_too_fast_and_too_sudden_is_followed_within_both_bounds_at_every_sample(jitter):
    """A 1.2 rad step, a sine at 3 rad/s and 30 rad/s^2 and a stop: all beyond 1 rad/s and 5 rad/s^2."""
    from retarget_cli.export.trajectory import follow_within_limits

    rng = np.random.default_rng(4)
    steps = np.full(599, 0.01) + (rng.uniform(-0.003, 0.003, 599) if jitter else 0.0)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    q = np.where(t < 1.0, 0.1 * t, 1.2) + np.where((t > 3.0) & (t < 4.5), 0.5 * np.sin(6.0 * (t - 3.0)), 0.0)
    vmax, amax = 1.0, 5.0
    speeds, accels = _rates(t, q)
    assert max(map(abs, speeds)) > 3 * vmax and max(map(abs, accels)) > 3 * amax  # the input violates both
    out = follow_within_limits(t, q, vmax, amax)
    assert out.shape == q.shape  # no sample dropped
    speeds, accels = _rates(t, out)
    assert max(map(abs, speeds)) <= vmax * (1 + 1e-9)
    assert max(map(abs, accels)) <= amax * (1 + 1e-9)
    # Before the step the command is within limits and is passed through bit for bit; after the
    # motion the follower is back on the command exactly.
    assert np.array_equal(out[t < 0.95], q[t < 0.95])
    assert np.array_equal(out[t > 5.5], q[t > 5.5])
    # Time-optimal, by hand: from the last sample before the step (moving at 0.1 rad/s), speed up to
    # vmax at amax, cruise, brake to rest at amax on 1.2 rad; the first sample at or after that
    # moment is on the new level.
    start = np.flatnonzero(t < 1.0)[-1]
    v0, distance = 0.1, 1.2 - q[start]
    ramp_up, ramp_down = (vmax - v0) / amax, vmax / amax
    cruise = (distance - (v0 + vmax) / 2 * ramp_up - vmax / 2 * ramp_down) / vmax
    done = t[start] + ramp_up + cruise + ramp_down
    arrived = t[np.argmax(np.abs(out - 1.2) < 1e-9)]
    assert done - 1e-9 <= arrived <= done + steps.max()


def test_speed_alone_is_followed_when_no_acceleration_limit_is_set():
    from retarget_cli.export.trajectory import follow_within_limits

    t = np.arange(200) * 0.01
    q = np.where(t < 0.5, 0.0, 1.0)
    out = follow_within_limits(t, q, 2.0, np.inf)
    speeds, _ = _rates(t, out)
    assert max(map(abs, speeds)) <= 2.0 * (1 + 1e-9)
    # at 2 rad/s a 1 rad step takes 0.5 s: 50 samples of 0.02 rad
    moving = np.flatnonzero(np.diff(out) != 0)
    assert moving.size == 50 and np.allclose(np.diff(out)[moving], 0.02)


def test_gaps_are_held_and_flagged_and_resampling_is_exact_on_frames_and_pchip_between():
    """Resampled at 100 Hz from 30 Hz: exact at the frames, scipy's PCHIP inside a tracked run, the
    held pose (not an interpolation) across the gap, flagged held; position limits keep holding."""
    from scipy.interpolate import PchipInterpolator

    from retarget_cli.export.trajectory import Limits, build_track
    from retarget_cli.replay import make_trajectory

    F = 90
    times = 1_000_000_000 + np.round(np.arange(F) * 1e9 / 30).astype(np.int64)
    t = (times - times[0]) * 1e-9
    raw = np.stack([0.4 * np.sin(2 * t), 0.9 * np.cos(1.5 * t)], axis=1)
    raw[40:50] = np.nan  # a tracking gap of 10 frames
    limits = np.array([[-1.0, 1.0], [-0.8, 0.8]])  # /j2 asks up to 0.9: clamped
    trajectory = make_trajectory("final", raw, times, limits)
    X = np.column_stack([raw[:, :1]] * 4)
    bounds = Limits(limits, np.full(2, 100.0), np.full(2, np.inf))
    track = build_track("s", times, trajectory, X, ("a", "b"), bounds, 100.0)
    ts = (track.times_ns - times[0]) * 1e-9
    on_frame = np.isin(track.times_ns, times)
    frame_of = np.searchsorted(times, track.times_ns[on_frame])
    assert np.array_equal(track.positions[on_frame], trajectory.commanded[frame_of])
    inside = (ts > t[2]) & (ts < t[37])  # away from the run's ends, where the end rules differ
    pchip = PchipInterpolator(t[:40], trajectory.commanded[:40], axis=0)(ts[inside])
    assert np.max(np.abs(track.positions[inside] - pchip)) < 1e-12
    in_gap = (ts >= t[39]) & (ts < t[50])
    assert np.all(track.positions[in_gap] == trajectory.commanded[39])
    assert np.array_equal(track.held, in_gap & ~((ts == t[39])))
    assert np.all(track.positions[:, 1] <= 0.8) and track.clamped[:, 1].any()


# ----------------------------------------------------------------------------- bad input and config


@pytest.mark.parametrize("args, message", [
    (["--out", "t.txt"], "cannot tell the format from the extension '.txt'"),
    (["--out", "t.mcap", "--format", "rosbag3"], "--format rosbag3: unknown format; valid: mcap, foxglove, rosbag2"),
    (["--out", "t.csv", "--rate", "0"], "--rate 0: give a positive rate in Hz"),
    (["--out", "t.mcap", "--stepwise", "--prior-only"], "cannot be combined with --stepwise"),
])
def test_bad_options_are_one_line_errors_with_exit_2_and_nothing_written(monkeypatch, capsys, tmp_path, args, message):
    monkeypatch.chdir(tmp_path)
    prior = [] if "--prior-only" in args else ["--prior-only"]
    code, _, stderr = run_cli(monkeypatch, capsys, "export", SESSION, *prior, *args)
    assert code == 2 and stderr.count("\n") == 1 and message in stderr, stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_several_sessions_into_one_file_and_a_dataset_over_a_folder_are_refused(monkeypatch, capsys, tmp_path):
    code, _, stderr = run_cli(monkeypatch, capsys, "export", SESSION, SESSION, "--prior-only", "--out", tmp_path / "t.mcap")
    assert code == 2 and "holds one session; 2 given" in stderr
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "keep.txt").write_text("mine")
    code, _, stderr = run_cli(monkeypatch, capsys, "export", SESSION, "--prior-only", "--format", "lerobot",
                              "--out", tmp_path / "notes")
    assert code == 2 and "is not a LeRobot dataset" in stderr
    assert [p.name for p in (tmp_path / "notes").iterdir()] == ["keep.txt"]


@pytest.mark.parametrize("value, ok", [("40", True), ("null", True), ("-1", False), ("fast", False), (".inf", False)])
def test_max_joint_acceleration_is_validated_on_load(tmp_path, value, ok):
    from retarget_cli.config import load_robot_config

    path = tmp_path / "robot.yaml"
    path.write_text(f"extends: herb\nlimits: {{max_joint_acceleration: {value}}}\n")
    if ok:
        config = load_robot_config(path)
        assert config.max_joint_acceleration == (None if value == "null" else float(value))
    else:
        with pytest.raises(RetargetError, match="limits.max_joint_acceleration"):
            load_robot_config(path)


def test_the_urdfs_velocity_limits_are_read_per_joint():
    from retarget_cli.config import load_robot_config
    from retarget_cli.robot import joint_velocity_limits

    # configs/robots/herb_wam.urdf: <limit ... velocity="0.75"/> on /j1, /j2; 2.0 on /j3, /j4; 2.5 on /j5../j7
    assert joint_velocity_limits(load_robot_config("herb")).tolist() == [0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5]


@pytest.mark.parametrize("ros1", [False, True])
def test_vectorised_joint_states_are_byte_identical_to_rosbags_serialisers(ros1):
    from rosbags.typesys import Stores, get_typestore

    from retarget_cli.logs.joint_export import joint_state_messages

    names = ("shoulder", "elbow_joint", "w")  # names of 8, 11 and 1 bytes: every CDR padding case
    times = np.array([0, 1_767_261_600_033_333_333, 4_000_000_001], dtype=np.int64)
    positions = np.random.default_rng(1).normal(size=(3, 3))
    rows = joint_state_messages(times, positions, names, ros1=ros1)
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = store.types
    for k in range(3):
        stamp = T["builtin_interfaces/msg/Time"](sec=int(times[k] // 10**9), nanosec=int(times[k] % 10**9))
        header = T["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="") if ros1 else \
            T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
        message = T["sensor_msgs/msg/JointState"](header=header, name=list(names), position=positions[k],
                                                  velocity=np.zeros(0), effort=np.zeros(0))
        expected = (store.serialize_ros1 if ros1 else store.serialize_cdr)(message, "sensor_msgs/msg/JointState")
        assert rows[k].tobytes() == bytes(expected)


def test_the_stepwise_export_is_replays_stepwise_trajectory(monkeypatch, capsys, fast_robot, tmp_path):
    import pyarrow.parquet as pq

    from retarget_cli.commands.common import read_options
    from retarget_cli.commands.replay import _replay, _resolve

    inputs = _resolve(SESSION, fast_robot["model"], str(fast_robot["config"]), False, True, (), None, read_options(), False)
    result, _ = _replay(inputs, False, True)
    stepwise = result.plan.trajectories["stepwise"].commanded
    assert np.max(np.abs(stepwise - result.plan.main.commanded)) > 0.01  # not the final function's
    _export(monkeypatch, capsys, fast_robot, tmp_path / "s.parquet", "--stepwise")
    table = pq.read_table(tmp_path / "s.parquet")
    assert json.loads(table.schema.metadata[b"retarget"])["function"] == "stepwise"
    _same(table["time_ns"].to_numpy(), np.stack([table[j].to_numpy() for j in JOINTS], axis=1),
          (result.plan.times_ns, stepwise))


def test_with_herbs_own_speed_limits_every_sample_of_the_file_is_within_them(monkeypatch, capsys, tmp_path):
    """HERB's URDF allows 0.75-2.5 rad/s; the sample asks up to 14.5 (the snap after its gap). Read back,
    the file's finite-difference speeds are within the URDF's (parsed here) at every sample, and every
    sample not flagged retimed is replay's commanded pose."""
    import xml.etree.ElementTree as ET

    import pyarrow.parquet as pq

    urdf = ET.parse(ROOT / "configs" / "robots" / "herb_wam.urdf").getroot()
    vmax = np.array([float(urdf.find(f"joint[@name='{j}']/limit").get("velocity")) for j in JOINTS])
    code, _, stderr = run_cli(monkeypatch, capsys, "export", SESSION, "--prior-only", "--config", "herb_unnatural",
                              "--out", tmp_path / "t.parquet")
    assert code == 0, stderr
    table = pq.read_table(tmp_path / "t.parquet")
    t = table["time_ns"].to_numpy()
    q = np.stack([table[j].to_numpy() for j in JOINTS], axis=1)
    for j in range(len(JOINTS)):
        speeds, _ = _rates((t - t[0]) * 1e-9, q[:, j])
        assert max(map(abs, speeds)) <= vmax[j] * (1 + 1e-9)
    from retarget_cli.commands.common import read_options
    from retarget_cli.commands.replay import _replay, _resolve

    inputs = _resolve(SESSION, None, "herb_unnatural", True, False, (), None, read_options(), False)
    commanded = _replay(inputs, True, False)[0].plan.main.commanded
    retimed = table["retimed"].to_numpy(zero_copy_only=False)
    assert 0 < retimed.sum() < len(retimed)
    assert np.array_equal(q[~retimed], commanded[~retimed])


def test_foxglove_joint_states_read_back_with_the_sdks_protobuf_schemas(monkeypatch, capsys, fast_robot, reference,
                                                                          tmp_path):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = tmp_path / "trajectory.mcap"
    _export(monkeypatch, capsys, fast_robot, out, "--format", "foxglove")
    with open(out, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        stream.seek(0)
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert {(s.name, s.encoding, c.topic) for s, c, _, _ in decoded} == {("foxglove.JointStates", "protobuf", "/joint_states")}
    assert all(tuple(j.name for j in d.joints) == JOINTS for _, _, _, d in decoded)
    stamps = [d.timestamp.seconds * 1_000_000_000 + d.timestamp.nanos for _, _, _, d in decoded]
    assert stamps == [m.log_time for _, _, m, _ in decoded]
    _same(stamps, [[j.position for j in d.joints] for _, _, _, d in decoded], reference)
    _check_provenance(json.loads(metadata["retarget_export"]["provenance"]), fast_robot)


@pytest.mark.parametrize("fmt", ["lerobot", "rosbag2"])
def test_a_folder_export_replaces_the_previous_one_whole(monkeypatch, capsys, tmp_path, fmt):
    out = tmp_path / "out"
    for rate in ("30", "10"):
        code, _, stderr = run_cli(monkeypatch, capsys, "export", SESSION, "--prior-only", "--format", fmt,
                                  "--rate", rate, "--out", out)
        assert code == 0, stderr
    if fmt == "lerobot":
        assert json.loads((out / "meta" / "info.json").read_text())["fps"] == 10
    else:
        from rosbags.rosbag2 import Reader

        with Reader(out) as reader:  # 121.5 s at 10 Hz: 1216 samples, and the provenance message
            assert reader.message_count == 1216 + 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing left beside it


def test_the_readmes_figures_for_the_sample_are_what_export_reports(monkeypatch, capsys, tmp_path):
    """README, `retarget export`: on the quick start's model, 1,615 of 3,641 samples re-timed and the
    worst speed from 14.5 rad/s to the limit; measured here with the quick start's own commands."""
    monkeypatch.chdir(tmp_path)
    assert run_cli(monkeypatch, capsys, "train", SESSION)[0] == 0
    code, stdout, stderr = run_cli(monkeypatch, capsys, "export", "--out", "trajectory.mcap", "--json")
    assert code == 0, stderr
    report = json.loads(stdout)["provenance"]["sessions"][0]["report"]
    readme = " ".join((ROOT / "README.md").read_text().split())
    claim = (f"{report['retimed_samples']:,} of its {report['samples']:,} samples are re-timed and the worst speed "
             f"goes from {report['speed_before']['value']:.1f} rad/s")
    assert claim in readme, claim
    assert report["speed_after"]["ratio"] <= 1 + 1e-9


def test_replay_export_without_a_known_extension_fails_before_the_replay(monkeypatch, capsys, tmp_path):
    code, _, stderr = run_cli(monkeypatch, capsys, "replay", SESSION, "--prior-only", "--out", tmp_path / "run.rrd",
                              "--export", tmp_path / "dataset")
    assert code == 2 and stderr.count("\n") == 1
    assert "--export " in stderr and "give a file name ending in .mcap, .db3, .bag, .csv, .parquet" in stderr
    assert list(tmp_path.iterdir()) == []
