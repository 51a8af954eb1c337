"""`retarget convert IN --out OUT.mcap [--examples FILE.yaml]`: any readable session written as this project's native MCAP.

Reads IN with the reader every command uses (MCAP in any encoding read, ROS 1 ``.bag``, rosbag2
``.db3``, BVH clip; ``--config`` for its session settings, ``--bvh-scale`` for BVH) and writes the
decoded ``Session`` with ``logs.writer.write_session`` (JSON ``foxglove.FrameTransforms`` /
``foxglove.JointStates``): frame times, joint positions with their gaps, examples, intended poses
and the log's metadata are kept exactly, so reading OUT gives the same Session. Provenance goes in
the metadata record: the tool version, the source's file name and sha256, its kind and the
skeleton stream it was read from. ``--examples FILE.yaml`` (the side file train and replay take)
adds its examples to the log's, written on the example topic in time order. Nothing depends on the
clock: the same input gives the same bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, List

import typer

from .. import __version__
from ..console import console, emit_json, print_table
from ..errors import RetargetError
from .common import BVH_SCALE, JOINT_MAP, examples_option, examples_provenance, read_options, read_with_config
from .common import XACRO_ARG


def run(
    source: Path = typer.Argument(..., metavar="IN", help="Session to convert: .mcap, ROS 1 .bag, rosbag2 .db3 or .bvh "
                                  "(the kind is told by content).", show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="The MCAP file to write (replaced atomically).", show_default=False),
    config: Optional[str] = typer.Option(
        None, "--config", "-c", show_default=False,
        help="Robot config whose session settings read IN (topics, confidence, frame window). Default: the robot "
        "the log names, else herb."),
    examples_file: Optional[Path] = examples_option(),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    bvh_scale: Optional[str] = BVH_SCALE,
    joint_map: Optional[str] = JOINT_MAP,
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    """Write IN as a native session MCAP that every command reads; lossless for what IN holds."""
    from ..fileio import sha256_of_file
    from ..logs.formats import kind_of
    from ..logs.reader import read_session
    from ..logs.writer import write_session
    from .paths import check_output

    check_output(out, "--out", "session.mcap")
    if out.exists() and source.exists() and out.resolve() == source.resolve():
        raise RetargetError(f"--out {out}: is the input; write the conversion to another file")
    session, robot = read_with_config(source, config, read_session, examples_file, options=read_options(bvh_scale, joint_map=joint_map))
    stream = session.skeleton_stream
    metadata = {
        **session.metadata,
        "converted_by": f"retarget {__version__}",
        "converted_from": source.name,
        "converted_from_sha256": sha256_of_file(source) if source.is_file() else "",
        "converted_from_kind": kind_of(source),
        "converted_from_stream": f"{stream.topic} ({stream.schema}, {stream.encoding})" if stream else "",
    }
    added = examples_provenance(examples_file)
    if added is not None:  # the examples file's are written beside the log's, on the same example topic
        metadata.update({"converted_examples_file": Path(added["path"]).name, "converted_examples_sha256": added["sha256"]})
    for key in ("format", "robot"):  # the writer records these itself
        metadata.pop(key, None)
    write_session(out, session, "json", metadata)
    out_console = console(json_out)
    for warning in session.warnings:
        out_console.print(f"note: {warning}", markup=False)
    summary = {
        "tool": f"retarget {__version__}", "source": str(source), "source_kind": metadata["converted_from_kind"],
        "source_sha256": metadata["converted_from_sha256"], "out": str(out), "out_bytes": out.stat().st_size,
        "out_sha256": sha256_of_file(out), "frames": session.frame_count, "duration_s": session.duration_s,
        "examples": len(session.examples), "intended": session.intended is not None, "robot": session.robot,
    }
    if json_out:
        emit_json(summary)
        return
    print_table("Converted", ("quantity", "value"), [
        ("from", f"{source} ({summary['source_kind']})"), ("to", str(out)), ("frames", summary["frames"]),
        ("duration", f"{summary['duration_s']:.2f} s"), ("examples", summary["examples"]),
        ("bytes", summary["out_bytes"]), ("sha256", summary["out_sha256"][:16]),
    ])
