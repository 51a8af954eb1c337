"""Paths a command reads and writes, checked before the work, each failure one line naming the
option and the path.

Inputs: a session log or model that is missing or is a folder says so (not "no such file" for a
folder). Outputs: a command that runs for seconds or minutes must not fail at the end because its
``--out`` is a folder, lies in a missing folder, or cannot be created.

``check_output`` raises a one-line ``RetargetError`` naming the option and the path; it probes the
folder by creating (and removing) a temporary file there, since ``os.access`` says "writable" to
root on read-only or special file systems. The writing itself stays with ``fileio.atomic_output``.
An output's name must end with the extension of what is written (``OUTPUT_KINDS``): other tools
and the Rerun viewer recognise a file by it, so ``replay --out run.mp4`` (a Rerun recording) or
``sweep --out results.csv`` (Parquet) is refused before the work, naming the extension expected.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from ..errors import RetargetError
from ..logs.formats import session_folder
from ..fileio import output_folder


def check_input(path: Path, what: str, option: str = "") -> None:
    """Fail in one line unless ``path`` is an existing file; ``what`` names it ("session log")."""
    path = Path(path)
    where = f"{option} {path}" if option else str(path)
    if not path.exists():
        raise RetargetError(f"{where}: no such {what}")
    if path.is_dir() and not (what == "session log" and session_folder(path)):  # the reader reads or explains these
        raise RetargetError(f"{where}: is a folder, not a {what}")


def is_file(path: object) -> bool:
    """Whether ``path`` names an existing file; False, not an ``OSError``, for a name the file system
    refuses (longer than it allows, a NUL in it): paths read from a model file or an option."""
    try:
        return Path(str(path)).is_file()
    except (OSError, ValueError):
        return False


def exists(path: object) -> bool:
    """``Path.exists`` that says False for a name the file system refuses (see ``is_file``)."""
    try:
        return Path(str(path)).exists()
    except (OSError, ValueError):
        return False


def bundled_sample_fallback(session: Path | None) -> Path | None:
    """The SESSION argument of every command: ``sample_logs/NAME`` that is not here names the
    bundled copy of that sample when there is one (after a non-editable ``pip install`` the
    README's ``sample_logs/...`` paths live inside the package); said in a note on stderr.
    Any other path is returned as given (a missing one is reported by ``check_input``)."""
    if session is None or Path(session).exists() or Path(session).parent.name not in ("sample_logs", ""):
        return session
    from ..config import bundled_data_dir

    bundled = bundled_data_dir("sample_logs") / Path(session).name
    if not bundled.is_file():
        return session
    print(f"note: {session} is not here; using the bundled sample {bundled}", file=sys.stderr)
    return bundled


#: What a file written by ``retarget`` holds, by the extension it must carry (``.yml`` too for YAML).
OUTPUT_KINDS = {".rrd": "a Rerun recording", ".mcap": "an MCAP session log", ".yaml": "a YAML model file",
                ".parquet": "a Parquet table"}
_ALSO = {".yml": ".yaml"}


def check_output(target: Path | None, option: str, example: str = "out") -> None:
    """Fail now, in one line, if ``target`` (a file to write) cannot be written; None is no output.

    ``example`` is the file name suggested when ``target`` is a folder (``run.rrd``); its extension,
    when it has one of ``OUTPUT_KINDS``, is what the file written holds, and ``target`` must end with it.
    """
    if target is None:
        return
    target = Path(target)
    folder = output_folder(target, option, example)  # a folder given, or a missing one: said first
    _check_extension(target, option, Path(example).suffix)
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise RetargetError(f"{option} {target}: cannot write in folder {folder} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def _check_extension(target: Path, option: str, expected: str) -> None:
    if expected not in OUTPUT_KINDS:
        return
    suffix = target.suffix.lower()
    if _ALSO.get(suffix, suffix) == expected:
        return
    from ..errors import clipped

    name = clipped(str(target), 200)
    found = f"ends in {clipped(target.suffix, 40)}" if target.suffix else "has no extension"
    raise RetargetError(f"{option} {name}: {found}, but {option} writes {OUTPUT_KINDS[expected]}; give a name "
                        f"ending in {expected}, e.g. {target.with_suffix(expected).name if target.name else 'out' + expected}")


def make_folder(folder: Path, option: str) -> None:
    """Create ``folder`` (and its parents) or fail in one line naming it."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise RetargetError(f"{option} {folder}: exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RetargetError(f"{option} {folder}: cannot create the folder ({exc.strerror})") from None
    check_output(folder / ".retarget-probe", option)


def figures_option(what: str) -> Any:
    """``--figures DIR``: the paper's figures of this command as PNG and SVG (``viz_figures``)."""
    import typer

    return typer.Option(None, "--figures", help=f"Folder to write the paper's figures into as PNG and SVG ({what}); "
                        "created if missing, each file written atomically.", show_default=False)
