"""Interruptions of a ``retarget`` command: Ctrl-C, SIGTERM, and a reader that closes the pipe.

Guarantees, once ``install()`` ran (``cli.main`` and ``python -m retarget_cli`` call it first):

- **SIGINT / SIGTERM at any moment stop the command**: exit code ``128 + signal`` (130 for Ctrl-C,
  143 for SIGTERM), one line ``error: interrupted`` on stderr, no traceback, and no output renamed
  into place. The handler records the signal before it raises (``Interrupted``, a
  ``KeyboardInterrupt``), so an interrupt that a library swallows (trimesh imports scipy inside
  ``except BaseException``; an extension module's init turns it into ``ImportError``; typer turns it
  into exit code 130) still stops the command at the next check (``check()``): before an output is
  opened or renamed into place (``fileio.atomic_output``) and when the command returns, whatever it
  returned or raised. Signals ignored when the process started (a background job of a
  non-interactive shell ignores SIGINT) stay ignored, as Unix tools do.
- **A closed stdout or stderr stops the printing, not the work** (``retarget compare-kernels S
  --out c.rrd | head -1``): the first write that meets a closed pipe points that stream at
  ``/dev/null``; the command goes on, writes its outputs and exits as it would have (0 on success).
- **Dask workers stay quiet**: ``signals_blocked()`` blocks SIGINT in the threads and processes
  started inside it (the sweep's LocalCluster): a terminal's Ctrl-C, sent to the whole process
  group, reaches only the driver, which shuts the workers down.

Only the standard library is imported here (``retarget --help`` stays fast).
"""

from __future__ import annotations

import errno
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TextIO

#: The signals that stop a command.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_received: int | None = None
_deferring = 0


class Interrupted(KeyboardInterrupt):
    """Raised by the handler of a stop signal (``signum``: which one)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _handle(signum: int, frame: object) -> None:
    global _received
    if _received is None:
        _received = signum
    if _deferring:
        return  # raised when the deferred block ends (``deferred``)
    raise Interrupted(signum)


def install() -> Callable[[], None]:
    """Handle SIGINT and SIGTERM as described above; returns the function that puts the previous
    handlers back and forgets the interruption (``cli.main`` calls it on the way out, for in-process
    callers). Forgets any earlier interruption, unless the handlers were installed already (then a
    no-op). Outside the main thread (where handlers cannot be set) nothing changes."""
    global _received
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    if signal.getsignal(signal.SIGINT) is _handle or signal.getsignal(signal.SIGTERM) is _handle:
        return lambda: None  # installed already (``python -m retarget_cli`` before importing the CLI)
    _received = None
    previous: dict[int, Any] = {}
    for signum in STOP_SIGNALS:
        current = signal.getsignal(signum)
        if current is signal.SIG_IGN or current is _handle:
            continue
        try:
            previous[signum] = signal.signal(signum, _handle)
        except (ValueError, OSError):
            continue

    def restore() -> None:
        global _received
        _received = None  # the command is over: library use in this process starts afresh
        for signum, handler in previous.items():
            try:
                signal.signal(signum, handler)
            except (ValueError, OSError, TypeError):
                pass

    return restore


def message(signum: int) -> str:
    """The line a stopped command prints: ``error: interrupted`` (``(SIGTERM)`` added for SIGTERM)."""
    return "error: interrupted" + ("" if signum == signal.SIGINT else f" ({signal.Signals(signum).name})")


def ignore_further() -> None:
    """Ignore the stop signals from now on (the command is already stopping); ``install``'s
    restore function puts the previous handlers back."""
    if threading.current_thread() is threading.main_thread():
        for signum in STOP_SIGNALS:
            if signal.getsignal(signum) is _handle:
                signal.signal(signum, signal.SIG_IGN)


def received() -> int | None:
    """The first stop signal received since ``install()`` (None: none)."""
    return _received


def check() -> None:
    """Raise ``Interrupted`` if a stop signal came, even one whose exception was swallowed."""
    if _received is not None:
        raise Interrupted(_received)


@contextmanager
def deferred() -> Iterator[None]:
    """Inside the block a stop signal is recorded but not raised; it is raised when the block ends.
    For steps that must not be cut in the middle (starting or closing a Dask cluster: cut there,
    it leaves worker processes behind and prints their tracebacks)."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    if not _deferring:
        check()


@contextmanager
def signals_blocked() -> Iterator[None]:
    """Block SIGINT in this thread while the block runs, so threads and processes started inside it
    inherit the block (a signal mask survives ``fork`` and ``exec``); on leaving, a SIGINT that came
    meanwhile is delivered here. Used around starting Dask's LocalCluster: its workers never see a
    terminal's Ctrl-C (their tracebacks were 33 lines), the driver shuts them down. No-op where
    ``pthread_sigmask`` does not exist."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None:
        yield
        return
    # multiprocessing's resource tracker, started on first need, unblocks SIGINT in the thread that
    # starts it (``resource_tracker.ensure_running``): started here first, it cannot undo the block.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    before = mask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        mask(signal.SIG_SETMASK, before)


# ----------------------------------------------------------------------------- closed pipes


class _PipeTolerant:
    """A text stream whose writes to a closed pipe stop silently: the first ``BrokenPipeError``
    (or ``EPIPE``) points the file descriptor at ``/dev/null``, so this and every later write (and
    the interpreter's final flush) succeed without output."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self.pipe_closed = False

    def _closed(self) -> None:
        self.pipe_closed = True
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass
        try:  # what was buffered for the closed pipe now goes to /dev/null
            self._stream.flush()
        except (OSError, ValueError):
            pass

    def write(self, text: str) -> int:
        if self.pipe_closed:
            return len(text)
        try:
            return self._stream.write(text)
        except OSError as exc:
            if not _is_closed_pipe(exc):
                raise
            self._closed()
            return len(text)

    def flush(self) -> None:
        if self.pipe_closed:
            return
        try:
            self._stream.flush()
        except OSError as exc:
            if not _is_closed_pipe(exc):
                raise
            self._closed()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _is_closed_pipe(exc: OSError) -> bool:
    return isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE


def tolerate_closed_pipes() -> Callable[[], None]:
    """Wrap ``sys.stdout`` and ``sys.stderr`` so a closed pipe stops the printing, not the work;
    returns the function that flushes and puts the original streams back."""
    originals = sys.stdout, sys.stderr
    sys.stdout = _PipeTolerant(sys.stdout)  # type: ignore[assignment]
    sys.stderr = _PipeTolerant(sys.stderr)  # type: ignore[assignment]

    def restore() -> None:
        for wrapper in (sys.stdout, sys.stderr):
            if isinstance(wrapper, _PipeTolerant):
                wrapper.flush()
        sys.stdout, sys.stderr = originals

    return restore

