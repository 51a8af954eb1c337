"""`retarget make-sample OUT_DIR [--seed N] [--duration S] [--config NAME] [--prior-error constant|local|gain]
[--operators N] [--json]`.

Writes three simulated sessions (``retarget_cli.simulate``) for one robot config, deterministic:
the same seed, duration and config give byte-identical files.

- ``<robot>_unnatural.mcap``: the operator repairs the unnatural prior UP (about 11 examples);
  the log names the UP preset ``<robot>_unnatural`` as its robot where that config exists (beside
  the config file, or on the search path); a config that is not bundled is also recorded by path and
  SHA-256 (``config_path``, ``config_sha256`` in the log's metadata) so later commands find it; JSON encoding (``foxglove.FrameTransforms`` / ``foxglove.JointStates``), seed ``N``;
- ``<robot>_natural.mcap``: the natural prior NP with a few far-left task-adaptation examples,
  JSON encoding, seed ``N + 1``;
- ``<robot>_ros2.mcap``: a UP session in ROS 2 encoding (``tf2_msgs/msg/TFMessage`` with
  openni_tracker frame names and left/right labels swapped as some openni_tracker builds report
  them; ``sensor_msgs/msg/JointState``), seed ``N + 2``.

``--prior-error local|gain`` makes the two UP sessions' prior wrong only in one region, or by a
pose-dependent gain (``simulate`` module docstring): the robot runs NP (the log's ``operator_prior`` is
``natural``, its ``prior_error`` metadata names the error) and the files are named
``<robot>_unnatural_<error>.mcap``, ``<robot>_ros2_<error>.mcap``; ``constant`` (the default) writes the
paper's UP sessions, byte for byte as before.

With ``--operators N`` it writes a corpus instead (for ``retarget sweep``): N simulated operators
(``simulate.operator_traits``: the study's operator model), each with a UP-repair and an
NP-adaptation session on each bundled robot, ``OUT_DIR/opNN/<robot>_<prior>.mcap``; the log metadata
names the operator (``operator``) and its traits.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, List

import typer

from .. import __version__
from ..config import DEFAULT_CONFIG, RobotConfig, config_exists, config_reference, load_robot_config
from ..console import config_label, emit_json, print_table, progress
from ..errors import RetargetError
from ..fileio import sha256_of_file
from .paths import make_folder
from .common import XACRO_ARG

#: The bundled robots a ``--operators`` corpus covers (each with both priors).
OPERATOR_ROBOTS = ("herb", "iiwa14")
MAX_OPERATORS = 1000


MIN_DURATION_S = 20.0
MAX_DURATION_S = 4 * 3600.0


def run(
    out_dir: Path = typer.Argument(..., metavar="OUT_DIR", help="Folder for the sample sessions (created if missing)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the first session; the others use seed+1 and seed+2."),
    duration: float = typer.Option(120.0, "--duration", help=f"Length of each session in seconds ({MIN_DURATION_S:g} or more)."),
    config: Optional[str] = typer.Option(None, "--config", "-c", help=f"Robot config name or YAML path (default {DEFAULT_CONFIG})."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    prior_error: str = typer.Option(
        "constant", "--prior-error", help="How the UP sessions' prior is wrong: constant (the paper's UP: one offset "
        "everywhere), local (the robot runs NP, wrong only near the middle of the visited workspace by UP's "
        "deviation) or gain (NP, wrong in proportion to the first arm angle). Not constant: the files are "
        "<robot>_unnatural_<error>.mcap and <robot>_ros2_<error>.mcap.", show_default=True),
    operators: Optional[int] = typer.Option(
        None, "--operators", help="Instead of the three samples: a corpus of N simulated operators (traits from "
        "the study's operator model), each with a UP-repair and an NP-adaptation session on each bundled robot "
        f"({', '.join(OPERATOR_ROBOTS)}; only --config's robot if given), in OUT_DIR/opNN/<robot>_<prior>.mcap.",
        show_default=False),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    from ..logs.writer import write_session
    from ..robot import joint_limits
    from ..simulate import SimulationOptions, simulate_session

    from ..simulate import PRIOR_ERRORS

    _check(out_dir, seed, duration)
    if prior_error not in PRIOR_ERRORS:
        raise RetargetError(f"--prior-error {prior_error!r}; valid: {', '.join(PRIOR_ERRORS)}")
    if operators is not None and prior_error != "constant":
        raise RetargetError("--prior-error applies to the three samples, not to an --operators corpus")
    if operators is not None:
        _write_operators(out_dir, operators, seed, duration, config, json_out)
        return
    robot = load_robot_config(DEFAULT_CONFIG if config is None else config)  # --config "" is an error, not herb
    limits = joint_limits(robot)
    make_folder(out_dir, "OUT_DIR")
    plan = sample_plan(robot.name, seed, prior_error)
    # A local or gain error runs NP on the robot: the natural config, which holds UP for the deviation.
    configs = {"natural": robot, "unnatural": _unnatural_config(robot) if prior_error == "constant" else robot}
    if "unnatural" not in robot.priors and prior_error != "constant":
        raise RetargetError(f"--prior-error {prior_error}: config {robot.name} has no unnatural prior to take the "
                            "deviation from")
    rows: list[dict[str, Any]] = []
    for name, scenario, encoding, file_seed, swap in progress(plan, len(plan), "writing samples", json_out):
        options = SimulationOptions(duration_s=duration, swap_labels=swap,
                                    prior_error=prior_error if scenario == "unnatural" else "constant")
        session = simulate_session(configs[scenario], limits, scenario, file_seed, options)
        path = out_dir / name
        # A config outside the bundled ones is recorded by path and hash, so train/replay/inspect
        # on this log find it again from anywhere (bundled ones by name: their samples keep their bytes).
        write_session(path, session, encoding=encoding, metadata={**session.metadata, **config_reference(configs[scenario])})
        rows.append(_row(path, session, scenario, encoding, file_seed, swap, configs[scenario].path.stem))
    summary = {"tool": f"retarget {__version__}", "config": robot.name, "config_path": str(robot.path),
               "config_label": config_label(robot), "config_sha256": robot.sha256,
               "out_dir": str(out_dir), "files": rows}
    if json_out:
        emit_json(summary)
    print_table(f"Sample sessions in {out_dir} (config {config_label(robot)}, retarget {__version__})",
                ("file", "robot", "encoding", "seed", "frames", "s", "examples", "kB", "sha256"),
                [(r["file"], r["robot"], r["encoding"], r["seed"], r["frames"], f"{r['duration_s']:.1f}",
                  r["examples"], f"{r['bytes'] / 1000:.0f}", r["sha256"][:8]) for r in rows], json_out)


def operator_plan(robots: tuple[str, ...], operators: int, seed: int) -> list[tuple[int, str, str, str, int]]:
    """(operator, robot, scenario, file name, seed) of every session of a ``--operators`` corpus;
    seeds ``seed + 4 * operator + k`` (k: robot x scenario), so files depend on (seed, operator) only."""
    plan = []
    for i in range(operators):
        for r, robot in enumerate(robots):
            for s, scenario in enumerate(("unnatural", "natural")):
                plan.append((i, robot, scenario, f"op{i:02d}/{robot}_{scenario}.mcap", seed + 4 * i + 2 * (r % 2) + s))
    return plan


def _write_operators(out_dir: Path, operators: int, seed: int, duration: float, config: str | None,
                     json_out: bool) -> None:
    """The ``--operators`` corpus: every operator's sessions, deterministic (same seed, same bytes)."""
    from dataclasses import replace

    from ..logs.writer import write_session
    from ..robot import joint_limits
    from ..simulate import operator_traits, simulate_session

    if not 1 <= operators <= MAX_OPERATORS:
        raise RetargetError(f"--operators must be between 1 and {MAX_OPERATORS}, got {operators}")
    robots = (config,) if config is not None else OPERATOR_ROBOTS
    loaded = {name: load_robot_config(name) for name in robots}
    configs = {name: {"natural": cfg, "unnatural": _unnatural_config(cfg)} for name, cfg in loaded.items()}
    limits = {name: joint_limits(cfg) for name, cfg in loaded.items()}
    traits = operator_traits(operators, seed)
    make_folder(out_dir, "OUT_DIR")
    plan = operator_plan(robots, operators, seed)
    rows: list[dict[str, Any]] = []
    for i, robot, scenario, name, file_seed in progress(plan, len(plan), "writing operator sessions", json_out):
        operator = traits[i]
        cfg = configs[robot][scenario]
        session = simulate_session(cfg, limits[robot], scenario, file_seed, operator.options(scenario, duration))
        session = replace(session, metadata={**session.metadata, **operator.metadata()})
        path = out_dir / name
        make_folder(path.parent, "OUT_DIR")
        write_session(path, session, encoding="json", metadata=session.metadata)
        row = _row(path, session, scenario, "json", file_seed, False, cfg.path.stem)
        rows.append({**row, "file": name, "operator": operator.name})
    summary = {"tool": f"retarget {__version__}", "operators": operators, "robots": list(robots),
               "out_dir": str(out_dir), "files": rows}
    if json_out:
        emit_json(summary)
    print_table(f"{operators} simulated operators' sessions in {out_dir} (retarget {__version__})",
                ("file", "operator", "robot", "seed", "frames", "s", "examples", "kB", "sha256"),
                [(r["file"], r["operator"], r["robot"], r["seed"], r["frames"], f"{r['duration_s']:.1f}",
                  r["examples"], f"{r['bytes'] / 1000:.0f}", r["sha256"][:8]) for r in rows], json_out)


def sample_plan(robot: str, seed: int, prior_error: str = "constant") -> list[tuple[str, str, str, int, bool]]:
    """(file name, scenario, encoding, seed, swapped labels) of each sample session; a prior error other
    than the paper's constant one is named in the UP files' names (``herb_unnatural_local.mcap``)."""
    tag = "" if prior_error == "constant" else f"_{prior_error}"
    return [
        (f"{robot}_unnatural{tag}.mcap", "unnatural", "json", seed, False),
        (f"{robot}_natural.mcap", "natural", "json", seed + 1, False),
        (f"{robot}_ros2{tag}.mcap", "unnatural", "ros2", seed + 2, True),
    ]


def _unnatural_config(robot: RobotConfig) -> RobotConfig:
    """The robot's UP preset (``<name>_unnatural``, default prior UP) if there is one, else the robot.

    Unnatural sessions name it as their robot, so ``retarget train`` on them trains UP by default.
    """
    preset = f"{robot.name}_unnatural"
    beside = robot.path.parent / f"{preset}.yaml"  # a config given by path brings its preset along
    if beside.is_file() or config_exists(preset):  # else on the search path, where train finds it by name
        candidate = load_robot_config(beside if beside.is_file() else preset)
        if candidate.arm_joints == robot.arm_joints and candidate.urdf == robot.urdf:
            return candidate
    return robot


def _check(out_dir: Path, seed: int, duration: float) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise RetargetError(f"{out_dir}: OUT_DIR exists and is not a folder")
    if seed < 0:
        raise RetargetError(f"--seed must be >= 0, got {seed}")
    if not MIN_DURATION_S <= duration <= MAX_DURATION_S:
        raise RetargetError(f"--duration must be between {MIN_DURATION_S:g} and {MAX_DURATION_S:g} s, got {duration:g}")


def _row(path: Path, session, scenario: str, encoding: str, seed: int, swap: bool, robot: str) -> dict[str, Any]:
    return {
        "file": path.name, "path": str(path), "robot": robot, "scenario": scenario, "encoding": encoding, "seed": seed,
        "labels_swapped": swap, "frames": session.frame_count, "duration_s": session.duration_s,
        "examples": len(session.examples), "bytes": path.stat().st_size, "sha256": sha256_of_file(path),
    }
