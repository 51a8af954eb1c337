"""``python -m retarget_cli``: the ``retarget`` command line, with Ctrl-C handled from the first
moment (``interrupts.install`` runs before typer and the commands are imported)."""

from __future__ import annotations

import sys

from . import interrupts


def main() -> None:
    """Install the stop-signal handlers, then run ``cli.main``."""
    interrupts.install()
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        signum = interrupts.received() or 2
        interrupts.ignore_further()
        print(interrupts.message(signum), file=sys.stderr)
        sys.exit(128 + signum)
    try:
        cli_main()
    finally:  # the command is over: a signal during the interpreter's teardown changes nothing
        interrupts.ignore_further()


if __name__ == "__main__":
    main()
