"""Ctrl-C, SIGTERM and closed pipes, as Unix tools behave (``retarget_cli/interrupts.py``).

Real processes, real signals: ``tests/signal_child.py`` runs ``retarget`` and sends the signal at a
named moment (a module's first import, a file opened, a rename, a function called), so every run
stops at the same point. What each test checks is what a user sees: the exit code 128 + signal, the
one line ``error: interrupted`` and nothing else on stderr, and no file left in the output folder.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from cli_run import run_cli

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_logs" / "herb_unnatural.mcap"
CHILD = Path(__file__).with_name("signal_child.py")


def _default_signals() -> None:
    """In the child, before it starts: SIGINT and SIGTERM as a terminal gives them. A shell without job
    control starts background commands with SIGINT ignored (``cmd &`` in a script, nohup'd runners), and
    the command rightly keeps an inherited SIG_IGN (test_a_signal_ignored_at_start_stays_ignored), so without this
    the tests would measure how the suite was started rather than the command."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run(when: str, sig: str, *args: str, cwd: Path, new_group: bool = False, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, str(CHILD), when, sig, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, start_new_session=new_group, preexec_fn=_default_signals)


def _expect_stopped(result: subprocess.CompletedProcess, sig: str, folder: Path) -> None:
    number = getattr(signal, sig)
    line = "error: interrupted" if sig == "SIGINT" else f"error: interrupted ({sig})"
    assert result.returncode == 128 + number, result.stderr
    assert result.stderr.splitlines() == [line], result.stderr  # no traceback, no other line
    assert sorted(p.name for p in folder.iterdir()) == []  # nothing written, no partial file


@pytest.mark.parametrize("when, sig", [
    ("import:typer", "SIGINT"),  # start-up: the command line itself is being imported
    ("import:typer", "SIGTERM"),
    ("open:.mcap", "SIGTERM"),  # reading the session log
    ("call:retarget_cli.retargeter.train", "SIGINT"),  # training
    ("open:.partial", "SIGINT"),  # the model's temporary file is being written
    ("rename:model.yaml", "SIGTERM"),  # the finished model is about to be renamed into place
])
def test_train_stopped_at_any_moment_writes_nothing(tmp_path, when, sig) -> None:
    out = tmp_path / "out"
    out.mkdir()
    result = _run(when, sig, "train", str(SAMPLE), "--out", str(out / "model.yaml"), cwd=tmp_path)
    _expect_stopped(result, sig, out)


def test_a_ctrl_c_a_library_swallows_still_stops_the_command(tmp_path) -> None:
    # trimesh imports scipy.spatial inside `except BaseException` (trimesh/grouping.py): a Ctrl-C
    # there is kept in trimesh's ExceptionWrapper and the study went on to write study.rrd, exit 0.
    out = tmp_path / "out"
    out.mkdir()
    result = _run("import:scipy.spatial", "SIGINT", "study", "--users", "2", "--attempts", "1",
                  "--out", str(out / "study.rrd"), cwd=tmp_path)
    _expect_stopped(result, "SIGINT", out)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def test_ctrl_c_on_sweep_stops_driver_and_workers_quietly(tmp_path) -> None:
    # As a terminal does: SIGINT to the whole process group (driver and Dask workers) while the
    # workers are up. Before, each worker printed a 33-line KeyboardInterrupt traceback.
    out = tmp_path / "out"
    out.mkdir()
    child = subprocess.Popen(
        [sys.executable, str(CHILD), "group:call:retarget_cli.sweep.run_sweep", "SIGINT", "sweep", str(SAMPLE),
         "--out", str(out / "results.parquet"), "--cache", str(tmp_path / "cache"), "--workers", "1"],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=_default_signals)
    stdout, stderr = child.communicate(timeout=180)
    assert child.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert stderr.splitlines()[-1] == "error: interrupted"
    assert list(out.iterdir()) == []
    deadline = time.monotonic() + 20
    while _group_alive(child.pid) and time.monotonic() < deadline:  # the workers' processes end too
        time.sleep(0.2)
    assert not _group_alive(child.pid)


def test_a_closed_stdout_stops_the_printing_not_the_work(tmp_path) -> None:
    # `retarget train S | head -1`: the reader goes away before the first table; the model is still
    # written and the command exits 0 (before: exit 1, no message).
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    child = subprocess.Popen([sys.executable, "-m", "retarget_cli", "train", str(SAMPLE), "--out", "model.yaml"],
                             cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child.stdout.close()  # before the child prints anything: it takes seconds to start
    stderr = child.stderr.read()
    assert child.wait(timeout=120) == 0, stderr
    assert "Traceback" not in stderr and "Error" not in stderr, stderr
    model = yaml.safe_load((tmp_path / "model.yaml").read_text())
    assert len(model["examples"]) == 11  # the sample's 11 examples, all trained (inspect lists them)


def test_bare_retarget_prints_the_help(monkeypatch, capsys) -> None:
    code, out, err = run_cli(monkeypatch, capsys)
    assert code == 2
    assert "Usage:" in err and "COMMAND [ARGS]" in err and "compare-kernels" in err and "Commands" in err


def test_a_signal_ignored_at_start_stays_ignored() -> None:
    # `retarget ... &` in a non-interactive shell starts with SIGINT ignored: Unix tools keep it so.
    from retarget_cli import interrupts

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    term = signal.getsignal(signal.SIGTERM)
    try:
        restore = interrupts.install()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is not term  # handled
        restore()
        assert signal.getsignal(signal.SIGTERM) is term
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_deferred_step_finishes_then_stops() -> None:
    from retarget_cli import interrupts

    restore = interrupts.install()
    try:
        finished = False
        with pytest.raises(interrupts.Interrupted):
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler has run by now: recorded, not raised
                finished = True
        assert finished and interrupts.received() == signal.SIGTERM
    finally:
        restore()
    assert interrupts.received() is None
