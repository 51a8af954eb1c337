"""`retarget inspect SESSION.mcap [--config NAME] [--json] [--examples FILE.yaml]`: summarise a session log.

``--joint-map -`` (a BVH clip) prints only the clip's joint map file to stdout (``logs/joint_map.py``:
the tracker joints the structural finder found, the config's ``session.joint_map`` applied), ready to
edit and pass back as ``--joint-map FILE.yaml``; ``--joint-map FILE.yaml`` reads the clip with it.

Parses options and delegates to ``logs.reader.read_log`` and ``logs.summary.summarize``; prints
tables (or JSON on stdout with ``--json``). With ``--examples FILE.yaml`` the side file's examples
are merged after the log's as train and replay merge them (``common.add_examples``: same numbers,
same skips) and listed with them; each example says where it came from (``source``: ``log`` or the
file's path) and the JSON carries the file's path and SHA-256 (``examples_file``). A truncated file is reported with what was recovered
and a warning, exit code 0. Without ``--config`` the config the log names is used (its recorded
path, else its robot's name on the search path); if it is found nowhere, the default robot, with a
warning saying so.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional, List

import typer

from .paths import bundled_sample_fallback
from rich.markup import escape

from .. import __version__
from ..config import DEFAULT_CONFIG, load_robot_config, logged_config
from ..console import config_label, console, emit_json, print_table
from ..fileio import sha256_of_file
from .common import (BVH_SCALE, JOINT_MAP, USER, add_examples, check_damage, examples_option, examples_provenance, read_options,
                     strict_option)
from .common import XACRO_ARG


def run(
    session: Path = typer.Argument(..., metavar="SESSION.mcap", callback=bundled_sample_fallback, help="Session log (.mcap) to summarise."),
    config: Optional[str] = typer.Option(None, "--config", "-c", help="Robot config name or YAML path (default: the log's robot, else herb)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    bvh_scale: Optional[str] = BVH_SCALE,
    joint_map: Optional[str] = JOINT_MAP,
    user: Optional[int] = USER,
    strict: bool = strict_option(),
    examples_file: Optional[Path] = examples_option(),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    from ..logs.reader import read_log
    from ..logs.summary import summarize

    robot = load_robot_config(DEFAULT_CONFIG if config is None else config)  # --config "" is an error, not herb
    if joint_map == "-":
        _print_joint_map(session, robot)
        return
    options = read_options(bvh_scale, user, joint_map)
    contents = read_log(session, robot, options)
    notes: tuple[str, ...] = ()
    if config is None:
        # The config the log names (its recorded path, else its robot's name on the search path).
        # A log naming a robot whose config is nowhere stays inspectable with the default config,
        # and the report says so.
        found, notes = logged_config(contents.session.robot, contents.session.metadata)
        if found is None and notes:
            notes = (f"{notes[0]}; inspected with {robot.name} instead (its limits and arm mount), "
                     "pass --config NAME or --config PATH",)
        elif found is not None:
            first, robot = robot, found
            if robot.session != first.session:  # its own read settings (confidence, topics): read again
                contents = read_log(session, robot, options)
    check_damage(contents.session, strict, session)
    from_log = len(contents.session.examples)
    if examples_file is not None:  # merged as the commands that train merge them: they count what train uses
        from dataclasses import replace

        contents = replace(contents, session=add_examples(contents.session, robot, examples_file))
    report = summarize(contents, robot)
    for k, example in enumerate(report["examples"]):  # merge_examples puts the log's first, then the file's
        example["source"] = "log" if k < from_log else str(examples_file)
    report["examples_file"] = examples_provenance(examples_file)
    # "config" is the preset file read (herb_unnatural), as the table's label says; "robot" its robot.
    preset = Path(str(robot.path)).stem
    report["config"] = preset
    report["robot"] = robot.name
    report["warnings"] = [*notes, *report["warnings"]]
    report["config_label"] = config_label(robot)
    report["provenance"] = {
        "tool": f"retarget {__version__}",
        "config": preset,
        "robot": robot.name,
        "config_path": str(robot.path),
        "config_sha256": robot.sha256,
        "source": str(session),
        "source_sha256": sha256_of_file(session),
    }
    if json_out:
        emit_json(report)
    _print(report, json_out)


def _print_joint_map(session: Path, robot: Any) -> None:
    """``--joint-map -``: the clip's map file on stdout (the finder's joints, the config's
    ``session.joint_map`` applied), nothing else, so that ``> map.yaml`` gives a file to edit."""
    import sys

    from ..errors import RetargetError
    from ..logs.bvh import suggest_joint_map
    from ..logs.formats import kind_of
    from .paths import check_input

    check_input(session, "session log")
    if kind_of(session) != "bvh":
        raise RetargetError(f"{session}: --joint-map -: joint maps are for BVH clips; this is a {kind_of(session)} log")
    sys.stdout.write(suggest_joint_map(session, dict(robot.session.joint_map or ())))
    sys.stdout.flush()


def _print(report: dict[str, Any], json_mode: bool) -> None:
    out = console(json_mode)
    duration = report["duration_s"]
    rate = report["rate_hz"]
    # The file is a row, not the title: rich folds a title to the table's width, splitting long paths.
    print_table("Session", ("quantity", "value"), [
        ("file", report["file"]),
        ("robot (log / config)", f"{report['robot_in_log'] or '-'} / {report.get('config_label', report['config'])}"),
        ("duration", f"{duration:.2f} s"),
        ("frames", report["frames"]),
        ("rate", "-" if rate is None else f"{rate:.2f} Hz"),
        ("dropped frames", f"{report['dropped_frames']} in {report['gaps']} gaps"),
        ("incomplete frames", report["incomplete_frames"]),
        ("examples", _examples_text(report)),
        ("joints never seen", ", ".join(report["joints_never_seen"]) or "-"),
        ("truncated", "yes" if report["truncated"] else "no"),
        ("damaged", _damage_text(report["damage"])),
    ], json_mode)
    roles = {info["topic"]: role for role, info in report["streams"].items() if info}
    print_table("Topics", ("topic", "schema", "encoding", "messages", "read as"), [
        (t["topic"], t["schema"], t["message_encoding"], t["messages"], roles.get(t["topic"], "-"))
        for t in report["topics"]
    ], json_mode)
    if report["examples"]:
        print_table("Examples", ("#", "time (s)", "frame", "joints", "from"), [
            (e["index"], f"{e['time_s']:.3f}", e["frame"], ", ".join(e["joints"]) or "(none)", e["source"])
            for e in report["examples"]
        ], json_mode)
    angles = report["arm_angles"]
    if angles is not None:
        print_table(f"Arm angles ({angles['valid_frames']} valid frames)", ("angle", "min (rad)", "max (rad)", "min (deg)", "max (deg)"), [
            (name, _num(r["min_rad"]), _num(r["max_rad"]), _num(r["min_rad"], True), _num(r["max_rad"], True))
            for name, r in angles["ranges"].items()
        ], json_mode)
    for warning in report["warnings"]:
        out.print(f"[yellow]warning:[/yellow] {escape(warning)}", highlight=False)


def _examples_text(report: dict[str, Any]) -> str:
    """``14`` or, with --examples, ``14 (11 from the log, 3 from FILE)``."""
    examples = report["examples"]
    if report["examples_file"] is None:
        return str(len(examples))
    from_log = sum(1 for e in examples if e["source"] == "log")
    return f"{len(examples)} ({from_log} from the log, {len(examples) - from_log} from {report['examples_file']['path']})"


def _damage_text(damage: dict[str, Any] | None) -> str:
    if damage is None:
        return "no"
    frames = "unknown" if damage["frames_lost"] is None else damage["frames_lost"]
    return f"{damage['chunks']} chunks, {frames} frames lost"


def _num(value: float | None, degrees: bool = False) -> str:
    if value is None:
        return "-"
    return f"{math.degrees(value):.1f}" if degrees else f"{value:.3f}"
