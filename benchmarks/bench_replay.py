"""Benchmark `retarget replay` on a generated one-hour session (108,000 frames at 30 Hz).

Measured in the same run, each in a fresh child process (so peak memory is the step's own):

- floor: merely reading the log (``logs.reader.read_session``);
- replay: ``retarget replay``'s pipeline (read, arm angles, final + prior + stepwise predictions,
  batched FK, clamp/speed report, columnar Rerun recording with blueprint), in process;
- naive: on a slice of frames, per frame yourdfpy ``update_cfg`` + ``get_transform`` and one
  ``rr.log`` of a ``Transform3D`` per link (the pipeline the issue warns about), extrapolated per frame.
  It is compared per frame with the whole replay and with replay's own FK + recording stage (timed
  inside the same run), the part that does the naive pipeline's job.

Both wall and CPU (user + sys, all threads) times are printed: on a shared machine wall time mostly
measures the neighbours' load, CPU time the work.

Prints medians over ``--repeats`` runs and the ratios against the goals of issue 4: replay within 2x
of the floor, at least 30x faster per frame than naive, peak memory under 2 GB.

    /work/venv/bin/python benchmarks/bench_replay.py [--frames 108000] [--slice 1000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def generate(folder: Path, frames: int) -> tuple[Path, Path]:
    """A simulated HERB session (unnatural prior, 11 examples, a tracking gap) and a model trained on it."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.logs.writer import write_session
    from retarget_cli.model_io import make_provenance, save_model
    from retarget_cli.priors import LinearPrior
    from retarget_cli.retargeter import TrainingSettings, session_examples, train
    from retarget_cli.robot import joint_limits
    from retarget_cli.session import SKELETON_JOINTS, Examples, Session
    from retarget_cli.skeleton import arm_angles, operator_skeleton

    config = load_robot_config("herb_unnatural")
    rng = np.random.default_rng(0)
    t = np.arange(frames) / 30.0
    X = np.stack([np.pi + 0.5 * np.sin(0.05 * t) + 0.2 * np.sin(0.31 * t), 0.8 + 0.4 * np.sin(0.023 * t + 1),
                  0.3 * np.sin(0.017 * t), 0.9 + 0.5 * np.sin(0.043 * t)], axis=1)
    positions = operator_skeleton(X, config.operator_arm, config.base_rotation)
    positions += rng.normal(0.0, 0.005, positions.shape)
    positions[5000:5100, SKELETON_JOINTS.index("right_elbow")] = np.nan
    times = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    ex_frames = np.linspace(frames * 0.05, frames * 0.6, 11).astype(np.int64)
    examples = Examples(times[ex_frames], ex_frames, ("/j1", "/j2", "/j3", "/j4"), X[ex_frames])
    session = Session(source="bench", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
                      examples=examples, robot="herb_unnatural")
    log_path, model_path = folder / "hour.mcap", folder / "model.yaml"
    write_session(log_path, session)
    log = read_session(log_path, config)
    angles = arm_angles(log, config, joint_limits(config))
    result = train(session_examples(log, config, angles.values), LinearPrior.from_config(config),
                   TrainingSettings.from_kernel_defaults(config.kernel))
    save_model(model_path, result, config, make_provenance(config, log_path))
    return log_path, model_path


# ----------------------------------------------------------------------------- child measurements


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def child_floor(log: Path) -> dict[str, float]:
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session

    config = load_robot_config("herb_unnatural")
    start, cpu = time.perf_counter(), _cpu()
    session = read_session(log, config)
    return {"seconds": time.perf_counter() - start, "cpu": _cpu() - cpu, "frames": session.frame_count}


def child_replay(log: Path, model: Path, out: Path) -> dict[str, float]:
    import rerun  # noqa: F401  imports are not what is measured
    import yourdfpy  # noqa: F401

    from retarget_cli import robot, viz
    import typer

    from retarget_cli.cli import app

    # The stage that does what the naive pipeline does (FK + logging), timed inside the real run.
    stage = {"seconds": 0.0, "cpu": 0.0}

    def timed(function):
        def wrapper(*args, **kwargs):
            start, cpu = time.perf_counter(), _cpu()
            try:
                return function(*args, **kwargs)
            finally:
                stage["seconds"] += time.perf_counter() - start
                stage["cpu"] += _cpu() - cpu
        return wrapper

    robot.Robot.link_translations_quaternions = timed(robot.Robot.link_translations_quaternions)
    viz.write_replay = timed(viz.write_replay)
    start, cpu = time.perf_counter(), _cpu()
    # through the command line, so every option takes its default (the command gains options over time)
    typer.main.get_command(app).main(args=["replay", str(log), "--model", str(model), "--stepwise", "--out", str(out),
                                           "--json"], standalone_mode=False)
    return {"seconds": time.perf_counter() - start, "cpu": _cpu() - cpu, "bytes": out.stat().st_size,
            "stage_seconds": stage["seconds"], "stage_cpu": stage["cpu"]}


def child_naive(log: Path, model: Path, out: Path, frames: int) -> dict[str, float]:
    import rerun as rr
    import yourdfpy

    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.model_io import load_model
    from retarget_cli.robot import joint_limits
    from retarget_cli.skeleton import arm_angles

    config = load_robot_config("herb_unnatural")
    session = read_session(log, config)
    X = arm_angles(session, config, joint_limits(config)).values[:frames]
    Q = np.nan_to_num(load_model(model).predict(X))
    urdf = yourdfpy.URDF.load(str(config.urdf), load_meshes=False)
    links = [link.name for link in urdf.robot.links]
    rec = rr.RecordingStream("bench-naive", recording_id="naive")
    rec.save(out)
    start, cpu = time.perf_counter(), _cpu()
    for k in range(frames):  # the naive pipeline: one frame at a time
        urdf.update_cfg(dict(zip(config.arm_joints, Q[k])))
        rec.set_time("session_time", timestamp=np.datetime64(int(session.times_ns[k]), "ns"))
        for link in links:
            T = urdf.get_transform(link, config.base_link)
            rec.log(f"robot/{link.strip('/')}", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
    rec.flush()
    rec.disconnect()
    return {"seconds": time.perf_counter() - start, "cpu": _cpu() - cpu, "frames": frames}


def _child_main(argv: list[str]) -> None:
    kind, *args = argv
    if kind == "floor":
        result = child_floor(Path(args[0]))
    elif kind == "replay":
        result = child_replay(Path(args[0]), Path(args[1]), Path(args[2]))
    else:
        result = child_naive(Path(args[0]), Path(args[1]), Path(args[2]), int(args[3]))
    result["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print("RESULT " + json.dumps(result))


def measure(*args: str) -> dict[str, float]:
    proc = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True, text=True, check=True)
    line = next(line for line in proc.stdout.splitlines() if line.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=108_000)
    parser.add_argument("--slice", type=int, default=1000, help="frames of the naive pipeline")
    parser.add_argument("--repeats", type=int, default=3)
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        start = time.perf_counter()
        log, model = generate(folder, options.frames)
        print(f"generated {options.frames} frames ({log.stat().st_size / 1e6:.0f} MB log) in {time.perf_counter() - start:.1f} s")
        floor, replay, naive = [], [], []
        for _ in range(options.repeats):  # interleaved, so a burst of load on the machine hits all three
            floor.append(measure("floor", str(log)))
            replay.append(measure("replay", str(log), str(model), str(folder / "run.rrd")))
            naive.append(measure("naive", str(log), str(model), str(folder / "naive.rrd"), str(options.slice)))
    F = options.frames
    peak = max(r["peak_rss_mb"] for r in replay)
    print(f"medians of {options.repeats} runs; wall and CPU (user+sys) seconds of the measured section")
    for key, label in (("seconds", "wall"), ("cpu", "cpu")):
        floor_s = statistics.median(r[key] for r in floor)
        replay_s = statistics.median(r[key] for r in replay)
        naive_pf = statistics.median(r[key] / r["frames"] for r in naive)
        print(f"[{label}] floor  (read_session)     {floor_s:8.2f} s  {floor_s / F * 1e6:7.1f} us/frame")
        print(f"[{label}] replay (retarget replay)  {replay_s:8.2f} s  {replay_s / F * 1e6:7.1f} us/frame")
        print(f"[{label}] naive  ({options.slice} frames FK+log)  {naive_pf * options.slice:6.2f} s  {naive_pf * 1e6:7.1f} us/frame"
              f"  (x{F} frames: {naive_pf * F:.0f} s)")
        stage_s = statistics.median(r[f"stage_{key}"] for r in replay)
        print(f"[{label}]   of which FK + recording   {stage_s:8.2f} s  {stage_s / F * 1e6:7.1f} us/frame "
              "(2 robots, skeleton, 3 functions' plots, examples, events)")
        print(f"[{label}] replay / floor = {replay_s / floor_s:5.2f}x (goal <= 2)")
        print(f"[{label}] naive / replay per frame: whole pipeline {naive_pf / (replay_s / F):5.1f}x, "
              f"(read + naive) / replay {(floor_s / F + naive_pf) / (replay_s / F):5.1f}x, "
              f"naive FK+log / replay FK+recording {naive_pf / (stage_s / F):5.1f}x (goal >= 30)")
    print(f"output {replay[0]['bytes'] / 1e6:.0f} MB .rrd; peak memory of replay = {peak:.0f} MB (goal < 2048)")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _child_main(sys.argv[2:])
    else:
        main()
