"""Atomic output files: written to a temporary file beside the target and renamed when complete.

Guarantee: a target path either keeps its previous content or holds the complete new content;
an error (or Ctrl-C, or SIGTERM: ``cli.main`` turns it into an exit) during writing leaves no
partial file behind, and once a stop signal came (``interrupts.received``, even one a library
swallowed) no output is opened or renamed into place. A process killed outright (SIGKILL, power loss) cannot clean up: its partial
file is named ``.<target>.<pid>@<host>-<random>.partial``, and the first write of a later run into
the same folder removes such files whose process (on this host) is gone, or that are older than a
day (``remove_stale_partials``).
"""

from __future__ import annotations

import hashlib
import os
import re
import socket
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from . import interrupts
from .errors import RetargetError

#: A partial file of this tool: ``.<target name>.<pid>@<host>-<mkstemp random>.partial``.
_PARTIAL = re.compile(r"^\..+\.(\d+)@([A-Za-z0-9_.-]+)-[A-Za-z0-9_]+\.partial$")
_HOST = re.sub(r"[^A-Za-z0-9_.-]", "_", socket.gethostname())[:64] or "host"
_CLEANED: set[str] = set()  # folders already cleaned by this process (a sweep writes thousands of files)
#: Partial files older than this are stale whatever their process (pids are reused).
STALE_AFTER_S = 24 * 3600.0


def output_folder(target: str | os.PathLike[str], label: str = "", example: str = "out") -> Path:
    """The folder a new file ``target`` goes into; one-line error if it is a folder or has none.

    ``label`` names the option in the message (``--out``); ``example`` is the file name suggested
    when ``target`` is a folder.
    """
    target = Path(target)
    where = f"{label} {target}" if label else str(target)
    if target.is_dir():
        raise RetargetError(f"{where}: is a folder; give a file name such as {target / example}")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise RetargetError(f"{where}: cannot write there, folder {folder} does not exist")
    return folder


def partial_prefix(target: str | os.PathLike[str]) -> str:
    """The name prefix of ``target``'s partial files (``mkstemp(prefix=..., suffix=".partial")``)."""
    return f".{Path(target).name}.{os.getpid()}@{_HOST}-"


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # exists but is not ours (or cannot tell): leave its file alone
    return True


def remove_stale_partials(folder: str | os.PathLike[str], now: float | None = None) -> list[Path]:
    """Remove this tool's partial files in ``folder`` whose process is gone or older than a day.

    Only names of the form ``.<name>.<pid>@<host>-<random>.partial`` are touched (see the module
    docstring); another host's partial files are judged by age only (its pids are not ours to test).
    Returns the paths removed. Errors (a file vanishing meanwhile, no permission) are ignored.
    """
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = _PARTIAL.match(entry.name)
        if match is None:
            continue
        try:
            if not entry.is_file(follow_symlinks=False):
                continue
            old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_AFTER_S
            gone = match.group(2) == _HOST and not _process_alive(int(match.group(1)))
            if old or gone:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


@contextmanager
def atomic_output(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` if the block succeeds."""
    target = Path(target)
    interrupts.check()
    parent = output_folder(target)
    key = os.path.abspath(parent)
    if key not in _CLEANED:
        _CLEANED.add(key)
        remove_stale_partials(parent)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=partial_prefix(target), suffix=".partial", dir=parent)
    except OSError as exc:
        raise RetargetError(f"{target}: cannot write output ({exc.strerror})") from exc
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp creates 0600; give the output the permissions an ordinary open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        interrupts.check()  # a Ctrl-C swallowed while the content was made: not renamed into place
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(target: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``target`` atomically."""
    with atomic_output(target) as tmp:
        tmp.write_bytes(data)


def sha256_of_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes, streamed (for provenance records). A folder (a rosbag2
    recording) hashes its files' relative names and bytes in sorted order."""
    digest = hashlib.sha256()
    root = Path(path)
    files = sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else [root]
    for file in files:
        if file is not root:
            digest.update(file.relative_to(root).as_posix().encode() + b"\0")
        with open(file, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()
