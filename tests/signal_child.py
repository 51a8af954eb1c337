"""Run ``retarget ARGS`` (``python -m retarget_cli``) and send this process a real signal at a chosen moment.

``python tests/signal_child.py WHEN SIGNAL ARGS...``; WHEN is one of

- ``import:MODULE``: when MODULE is first imported;
- ``open:END``: when a file whose path ends with END is opened (the session log, ``.partial``: an
  output's temporary file), through Python's audit events;
- ``rename:END``: when a file is about to be renamed onto a path ending with END (an output put
  into place: audit event ``os.rename``);
- ``call:MODULE.FUNCTION``: when that Python function is first called (a profile hook: slower);

with ``group:`` in front to signal the whole process group (as a terminal's Ctrl-C does) instead of
this process only. The signal goes through the kernel and the command's real handlers; only its
moment is chosen, so a test stops a command at the same point every time instead of after a delay
that a loaded machine stretches.
"""

from __future__ import annotations

import os
import signal
import sys


def _send(sig: int, group: bool) -> None:
    if group:
        os.killpg(os.getpgrp(), sig)
    else:
        os.kill(os.getpid(), sig)


def _arm(when: str, sig: int) -> None:
    group = when.startswith("group:")
    kind, _, name = when.removeprefix("group:").partition(":")
    fired = False

    def fire() -> None:
        nonlocal fired
        if not fired:
            fired = True
            _send(sig, group)

    if kind == "import":
        class Trip:
            def find_spec(self, fullname, path=None, target=None):
                if fullname == name:
                    sys.meta_path.remove(self)
                    fire()
                return None

        sys.meta_path.insert(0, Trip())
    elif kind in ("open", "rename"):
        event = "open" if kind == "open" else "os.rename"

        def audit(what, args):
            if what == event and not fired and str(args[1 if kind == "rename" else 0]).endswith(name):
                fire()

        sys.addaudithook(audit)
    elif kind == "call":
        module, _, function = name.rpartition(".")

        def profile(frame, event, arg):
            if event == "call" and frame.f_code.co_name == function and frame.f_globals.get("__name__") == module:
                sys.setprofile(None)
                fire()

        sys.setprofile(profile)
    else:
        raise SystemExit(f"signal_child: unknown moment {when!r}")


if __name__ == "__main__":
    _arm(sys.argv[1], getattr(signal, sys.argv[2]))
    sys.argv = ["retarget", *sys.argv[3:]]
    try:
        from retarget_cli.__main__ import main
    except ImportError:  # a checkout from before retarget_cli/__main__.py (to see these tests fail there)
        from retarget_cli.cli import main

    main()
