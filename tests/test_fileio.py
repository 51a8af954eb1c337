"""Outputs are atomic: complete or absent, never half-written."""

from __future__ import annotations

from pathlib import Path

import pytest

from retarget_cli.errors import RetargetError
from retarget_cli.fileio import atomic_output, write_bytes_atomic


def test_failed_write_leaves_previous_content_and_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "model.yaml"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash mid-write")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.yaml"]


def test_successful_write_replaces(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new"


def test_missing_folder_is_a_user_error(tmp_path: Path) -> None:
    with pytest.raises(RetargetError, match="does not exist"):
        write_bytes_atomic(tmp_path / "nope" / "out.bin", b"x")


def test_output_gets_ordinary_file_permissions(tmp_path: Path) -> None:
    import os

    umask = os.umask(0o022)
    try:
        write_bytes_atomic(tmp_path / "out.bin", b"x")
    finally:
        os.umask(umask)
    assert (tmp_path / "out.bin").stat().st_mode & 0o777 == 0o644


def test_a_folder_as_target_is_refused_and_left_alone(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    with pytest.raises(RetargetError, match="is a folder"):
        write_bytes_atomic(tmp_path / "out", b"x")
    assert (tmp_path / "out").is_dir() and not any((tmp_path / "out").iterdir())


# ----------------------------------------------------------------------------- killed mid-write (issue 11)

import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from retarget_cli import fileio  # noqa: E402

_WRITER = """
import sys, time
from retarget_cli import fileio, interrupts
interrupts.install()
try:
    with fileio.atomic_output(sys.argv[1]) as tmp:
        tmp.write_bytes(b"half")
        print(tmp.name, flush=True)
        time.sleep(60)
except KeyboardInterrupt:
    sys.exit(128 + interrupts.received())
"""


def _start_writer(target: Path) -> tuple[subprocess.Popen, str]:
    child = subprocess.Popen([sys.executable, "-c", _WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    name = child.stdout.readline().strip()
    return child, name


def test_partial_name_carries_the_pid_and_host(tmp_path: Path) -> None:
    child, name = _start_writer(tmp_path / "run.rrd")
    try:
        assert name.startswith(f".run.rrd.{child.pid}@") and name.endswith(".partial")
        assert (tmp_path / name).read_bytes() == b"half"
    finally:
        child.kill()
        child.wait()


def test_sigterm_mid_write_leaves_nothing(tmp_path: Path) -> None:
    child, name = _start_writer(tmp_path / "run.rrd")
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=30) == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


def test_a_later_run_removes_the_partial_of_a_killed_one(tmp_path: Path) -> None:
    child, name = _start_writer(tmp_path / "run.rrd")
    child.kill()  # SIGKILL: no cleanup possible
    child.wait()
    assert (tmp_path / name).exists()
    fileio._CLEANED.discard(os.path.abspath(tmp_path))
    write_bytes_atomic(tmp_path / "other.yaml", b"x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.yaml"]


def test_stale_rules_old_or_gone_only_ours(tmp_path: Path) -> None:
    host = fileio._HOST
    live = tmp_path / f".a.rrd.{os.getpid()}@{host}-abc123.partial"  # this process: alive
    old = tmp_path / f".b.rrd.{os.getpid()}@{host}-abc124.partial"  # alive but two days old
    elsewhere = tmp_path / f".c.rrd.999999999@otherhost-abc125.partial"  # another host: only age counts
    foreign = tmp_path / ".d.rrd.partial"  # not our naming: never touched
    for path in (live, old, elsewhere, foreign):
        path.write_bytes(b"x")
    two_days = time.time() - 2 * 24 * 3600
    os.utime(old, (two_days, two_days))
    removed = fileio.remove_stale_partials(tmp_path)
    assert removed == [old]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (live, elsewhere, foreign))
