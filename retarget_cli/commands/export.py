"""`retarget export`: the robot's joint trajectory under the trained function, into files robots and trainers read.

Inputs are chosen as ``retarget replay`` chooses them (``commands.replay``: no SESSION = the model's
session, no ``--model`` = ./model.yaml if present, ``--prior-only``, ``--stepwise``, ``--config``),
and the trajectory is replay's own commanded one (``commands.replay.commanded_plan``: gaps held,
clamped to the URDF's position limits), then resampled and kept within the speed and acceleration
limits by ``export.trajectory`` (see there), and written by ``export.write``. Several sessions make
one LeRobot dataset with an episode each; the other formats take one session.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, List, Optional

import numpy as np
import typer

from .. import __version__
from ..errors import RetargetError
from .common import BVH_SCALE, USER, read_options, strict_option

FORMAT_HELP = ("Output format: mcap (ROS 2 sensor_msgs/msg/JointState in MCAP), foxglove (Foxglove JointStates, "
               "protobuf, in MCAP; needs the Foxglove SDK), rosbag2 (a rosbag2 folder, or "
               "a bare SQLite file when --out ends in .db3), ros1 (a ROS 1 .bag), csv, parquet, lerobot (a LeRobot "
               "v3.0 dataset folder; several sessions give one episode each). Default: told by --out's extension "
               "(.mcap .db3 .bag .csv .parquet).")


EPILOG = ("Limits: position from the URDF (clamped, counted); speed the smaller of the URDF's <limit velocity> and "
          "the config's limits.max_joint_speed; acceleration the config's limits.max_joint_acceleration (unset: not "
          "limited). Where the command asks for more, each joint follows it time-optimally within the limits "
          "(Ruckig) and rejoins it: no sample is dropped, those that differ are flagged 'retimed'; tracking gaps "
          "hold the last pose, flagged 'held'. The summary gives what was clamped, held and re-timed, with the "
          "worst speed and acceleration before and after. Provenance (tool, model, config and session SHA-256s) "
          "is in every file's metadata except CSV's.")


def run(
    sessions: Optional[List[Path]] = typer.Argument(
        None, metavar="SESSION", show_default=False,
        help="Session log(s) (.mcap, .bag, .db3, .bvh). Default: the session the model was trained on. "
        "Several sessions need --format lerobot (one episode each)."),
    out: Path = typer.Option(..., "--out", "-o", help="File (or folder, for rosbag2 and lerobot) to write; written "
                             "to a temporary name and renamed when complete."),
    fmt: Optional[str] = typer.Option(None, "--format", "-f", help=FORMAT_HELP, show_default=False),
    model: Optional[Path] = typer.Option(
        None, "--model", "-m", help="Trained model (model.yaml from `retarget train`). Default: ./model.yaml if it exists.",
        show_default=False),
    config: Optional[str] = typer.Option(
        None, "--config", "-c", help="Robot config name or path. Default: the model's robot, else the robot the log "
        "names, else herb. Its limits.max_joint_speed and limits.max_joint_acceleration bound the output.",
        show_default=False),
    rate: Optional[float] = typer.Option(
        None, "--rate", metavar="HZ", show_default=False,
        help="Resample to HZ samples per second (PCHIP cubic between tracked frames, the held pose across tracking "
        "gaps). Default: the session's own frames; for lerobot, the session's frame rate rounded to whole Hz."),
    stepwise: bool = typer.Option(
        False, "--stepwise", help="Export what the operator had while teaching: each frame uses the function "
        "trained on the examples before it (the model's online snapshots)."),
    prior_only: bool = typer.Option(
        False, "--prior-only", help="Export the untrained prior (the model's, or the config's default prior)."),
    joint_trajectory: bool = typer.Option(
        False, "--joint-trajectory", help="mcap, rosbag2 and ros1: also write one trajectory_msgs/JointTrajectory of the whole "
        "motion on /joint_trajectory (time_from_start from the first sample)."),
    topic: str = typer.Option("/joint_states", "--topic", help="mcap, foxglove, rosbag2 and ros1: the joint-state topic."),
    task: Optional[str] = typer.Option(
        None, "--task", show_default=False,
        help="lerobot: the task text of every episode. Default: 'follow the operator's <arm> arm (<robot>)'."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout (tables go to stderr)."),
    bvh_scale: Optional[str] = BVH_SCALE,
    user: Optional[int] = USER,
    strict: bool = strict_option(),
) -> None:
    """Export the robot's joint trajectory (URDF joint names, the session's times) within the robot's limits.

    Position limits come from the URDF (clamped, counted); speed from the URDF's <limit velocity> and the
    config's limits.max_joint_speed (the smaller), acceleration from limits.max_joint_acceleration. Where the
    command asks for more, each joint follows it time-optimally within the limits (Ruckig) and rejoins it; those
    samples are flagged 'retimed', gap samples 'held'. The summary gives the worst excess before and after.
    """
    from ..console import console, emit_json

    if prior_only and stepwise:
        raise RetargetError("--prior-only exports the untrained prior: it cannot be combined with --stepwise")
    if not topic.startswith("/") or len(topic) < 2:
        raise RetargetError(f"--topic {topic!r}: a ROS topic name starts with '/', e.g. /joint_states")
    if rate is not None and not (np.isfinite(rate) and 0 < rate <= 1e6):
        raise RetargetError(f"--rate {rate:g}: give a positive rate in Hz (at most 1e6)")
    from ..export import resolve_format

    kind = resolve_format(out, fmt)
    _check_out(out, kind)
    if joint_trajectory and kind not in ("mcap", "rosbag2", "ros1"):
        raise RetargetError(f"--joint-trajectory: a ROS message, for --format mcap, rosbag2 or ros1 (not {kind})")
    paths = list(sessions or [None])
    for path in paths:
        if path is not None and Path(path).exists() and Path(path).resolve() == Path(out).resolve():
            raise RetargetError(f"--out {out}: is the session being exported; give another name")
    if len(paths) > 1 and kind != "lerobot":
        raise RetargetError(f"--format {kind} holds one session; {len(paths)} given (a corpus goes to --format lerobot)")
    exported = []
    for path in paths:  # a dataset has one fps: without --rate, the first session's rate for all
        chosen = rate if rate is not None or not exported else exported[0]["rate"]
        exported.append(_export_one(path, model, config, prior_only, stepwise, chosen, kind, bvh_scale, user, strict,
                                    json_out))
    _check_same_robot(exported)
    tracks = [e["track"] for e in exported]
    first = exported[0]
    inputs = first["inputs"]
    text = task or f"follow the operator's {inputs.config.operator_arm} arm ({inputs.config.name})"
    provenance = export_provenance(exported, kind, first["rate"], text)
    from ..export import write

    write(kind, out, tracks, provenance, fps=first["rate"], topic=topic, joint_trajectory=joint_trajectory,
          task=text, robot_type=inputs.config.name)
    print_summary(exported, out, kind, json_out)
    if json_out:
        emit_json({"output": {"path": str(out), "format": kind}, "provenance": provenance})
    else:
        console(json_out).print(f"wrote {out} ({kind})", markup=False, highlight=False)


def _check_out(out: Path, kind: str) -> None:
    """Fail before the work if ``out`` cannot be written (folders for rosbag2 and lerobot)."""
    from ..fileio import output_folder
    from .paths import check_output

    folder_kind = kind == "lerobot" or (kind == "rosbag2" and out.suffix.lower() != ".db3")
    if not folder_kind:
        check_output(out, "--out", f"trajectory.{kind}")
        return
    if out.exists() and not out.is_dir():
        raise RetargetError(f"--out {out}: exists and is not a folder; --format {kind} writes a folder")
    if kind == "lerobot" and out.is_dir() and not (out / "meta" / "info.json").is_file():
        raise RetargetError(f"--out {out}: exists and is not a LeRobot dataset; choose a new folder name")
    if kind == "rosbag2" and out.is_dir() and not (out / "metadata.yaml").is_file():
        raise RetargetError(f"--out {out}: exists and is not a rosbag2 folder; choose a new folder name")
    check_output(output_folder(out.parent / f".{out.name}", "--out") / f".{out.name}", "--out")


def _export_one(path: Path | None, model: Path | None, config: str | None, prior_only: bool, stepwise: bool,
                rate: float | None, kind: str, bvh_scale: str | None, user: int | None, strict: bool,
                json_out: bool) -> dict[str, Any]:
    """One session: replay's inputs and commanded plan, then the track within limits."""
    from ..console import console
    from ..export.trajectory import build_track, robot_limits
    from .paths import bundled_sample_fallback
    from .replay import _resolve, commanded_plan

    inputs = _resolve(bundled_sample_fallback(path), model, config, prior_only, stepwise, (), None,
                      read_options(bvh_scale, user), strict)
    plan, angles, robot, notes = commanded_plan(inputs, prior_only, stepwise)
    for note in notes:
        console(json_out).print(f"note: {note}", markup=False, highlight=False, soft_wrap=True)
    chosen = rate if rate is not None else (nominal_rate(plan.times_ns) if kind == "lerobot" else None)
    if kind == "lerobot" and not float(chosen).is_integer():
        raise RetargetError(f"--rate {chosen:g}: a LeRobot dataset needs a whole number of frames per second")
    limits = robot_limits(inputs.config, robot.limits)
    track = build_track(str(inputs.session_path), plan.times_ns, plan.main, angles.values, plan.joint_names,
                        limits, chosen)
    return {"inputs": inputs, "plan": plan, "track": track, "rate": chosen}


def check_export_target(out: Path) -> None:
    """``retarget replay --export OUT``: the format from OUT's extension, checked before the replay runs."""
    from ..export import BY_SUFFIX

    kind = BY_SUFFIX.get(Path(out).suffix.lower())
    if kind is None:
        raise RetargetError(f"--export {out}: give a file name ending in {', '.join(BY_SUFFIX)} (the other formats, "
                            "foxglove and lerobot, and the rates and topics: `retarget export`)")
    _check_out(out, kind)


def export_replay(out: Path, inputs: Any, plan: Any, robot: Any, json_out: bool) -> None:
    """``retarget replay --export OUT``: the replay's own solid trajectory, exported as `retarget export` would."""
    from ..console import console
    from ..export import resolve_format, write
    from ..export.trajectory import build_track, robot_limits
    from ..skeleton import arm_angles

    kind = resolve_format(out, None)
    angles = arm_angles(inputs.log, inputs.config, robot.limits)
    rate = nominal_rate(plan.times_ns) if kind == "lerobot" else None
    track = build_track(str(inputs.session_path), plan.times_ns, plan.main, angles.values, plan.joint_names,
                        robot_limits(inputs.config, robot.limits), rate)
    exported = [{"inputs": inputs, "plan": plan, "track": track, "rate": rate}]
    text = f"follow the operator's {inputs.config.operator_arm} arm ({inputs.config.name})"
    write(kind, out, [track], export_provenance(exported, kind, rate, text), fps=rate, task=text,
          robot_type=inputs.config.name)
    print_summary(exported, out, kind, json_out)
    console(json_out).print(f"wrote {out} ({kind})", markup=False, highlight=False)


def nominal_rate(times_ns: np.ndarray) -> float:
    """The session's frame rate rounded to whole Hz (median frame interval), at least 1."""
    steps = np.diff(np.asarray(times_ns, dtype=np.int64))
    if steps.size == 0:
        return 1.0
    return float(max(1, round(1e9 / float(np.median(steps)))))


def _check_same_robot(exported: list[dict[str, Any]]) -> None:
    names = exported[0]["track"].joint_names
    for e in exported[1:]:
        if e["track"].joint_names != names:
            raise RetargetError(f"{e['inputs'].session_path}: its robot joints {', '.join(e['track'].joint_names)} differ "
                                f"from {exported[0]['inputs'].session_path}'s ({', '.join(names)}); one dataset holds one robot")


def export_provenance(exported: list[dict[str, Any]], kind: str, rate: float | None, task: str) -> dict[str, Any]:
    """What made the file: tool version, function, model, config and session hashes, options, reports."""
    first = exported[0]
    inputs, plan = first["inputs"], first["plan"]
    config, model = inputs.config, inputs.model
    return {
        "tool": f"retarget {__version__}",
        "function": plan.primary,
        "config": {"name": config.name, "path": str(config.path), "sha256": config.sha256},
        "model": None if model is None else {"path": str(model.path), "sha256": model.sha256},
        "sessions": [{"path": str(e["inputs"].session_path), "sha256": e["inputs"].session_sha256,
                      "report": e["track"].report.as_dict()} for e in exported],
        "options": {"format": kind, "rate_hz": rate},
        "task": task,
    }


def print_summary(exported: list[dict[str, Any]], out: Path, kind: str, json_out: bool) -> None:
    """One column per session: what was clamped, held and re-timed, worst excesses before and after."""
    from ..console import print_table

    reports = [e["track"].report for e in exported]

    def joints(counts: dict[str, int]) -> str:
        return ", ".join(f"{j} ({c})" for j, c in counts.items()) or "none"

    rows = [
        ("samples", *[f"{r.samples} over {r.duration_s:.1f} s" + (f" at {r.rate_hz:g} Hz" if r.rate_hz else "")
                      for r in reports]),
        ("clamped samples (joints)", *[f"{r.clamped_samples}: {joints(r.clamped_joints)}" for r in reports]),
        ("position excess before -> after (rad)",
         *[f"{r.position_excess_before:.3g} -> {r.position_excess_after:.3g}" for r in reports]),
        ("held samples (gaps)", *[f"{r.held_samples} ({r.gaps})" for r in reports]),
        ("retimed samples (joints)", *[f"{r.retimed_samples}: {joints(r.retimed_joints)}" for r in reports]),
        ("largest lag behind the command", *[r.max_lag.describe("rad") for r in reports]),
        ("worst speed before", *[r.speed_before.describe("rad/s") for r in reports]),
        ("worst speed after", *[r.speed_after.describe("rad/s") for r in reports]),
        ("worst acceleration before", *[r.accel_before.describe("rad/s^2") for r in reports]),
        ("worst acceleration after", *[r.accel_after.describe("rad/s^2") for r in reports]),
    ]
    sources = reports[0].limits["sources"]
    title = f"export -> {out} ({kind}); speed limit: {sources['velocity']}; acceleration: {sources['acceleration']}"
    print_table(title, ["", *[Path(e["track"].name).name for e in exported]], rows, json_mode=json_out)
