"""How the clips here were made from their sources (see README.md); not run by the tests.

``python make_corpus.py SOURCE OUT [--first K] [--frames N] [--rotations-only]``: the HIERARCHY kept as
the source writes it, the MOTION block cut to ``N`` frames from frame ``K`` (the frame lines verbatim);
``--rotations-only`` drops the position channels of every joint but the root (MakeHuman's pose files
write six channels per joint, whose zero positions would replace the offsets under BVH's rule).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("source", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--frames", type=int, default=None)
    parser.add_argument("--rotations-only", action="store_true")
    args = parser.parse_args()
    text = args.source.read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip("\r\n").splitlines()
    frame_time = next(line for line in lines if line.lower().startswith("frame time"))
    rows = [line for line in lines[2:] if line.strip()]
    rows = rows[args.first:] if args.frames is None else rows[args.first:args.first + args.frames]
    if args.rotations_only:
        head, keep = _rotations_only(head)
        rows = [" ".join(v for k, v in enumerate(row.split()) if k in keep) for row in rows]
    out = head + "MOTION\n" + f"Frames: {len(rows)}\n" + frame_time.strip() + "\n" + "\n".join(rows) + "\n"
    args.out.write_text(out)


def _rotations_only(head: str) -> tuple[str, set[int]]:
    keep: set[int] = set()
    column, first = 0, True
    out = []
    for line in head.splitlines(keepends=True):
        match = re.match(r"(\s*)CHANNELS\s+(\d+)\s+(.*)", line)
        if not match:
            out.append(line)
            continue
        names = match.group(3).split()
        kept = [k for k, name in enumerate(names) if first or name.lower().endswith("rotation")]
        keep.update(column + k for k in kept)
        column += len(names)
        first = False
        out.append(f"{match.group(1)}CHANNELS {len(kept)} {' '.join(names[k] for k in kept)}\n")
    return "".join(out), keep


if __name__ == "__main__":
    main()
