"""The ``retarget`` command line: parse, delegate, print. No numerics live here.

Each command is defined in ``retarget_cli/commands/<name>.py`` and listed in ``COMMANDS``; a
command's module is imported only when that command is used (and those modules import heavy
libraries, rerun, yourdfpy, trimesh, scipy, only inside the command body), so ``retarget --help``
stays fast. A ``RetargetError`` becomes one line on stderr and exit code 2; SIGINT and SIGTERM
stop with ``error: interrupted`` (``interrupts``).
"""

from __future__ import annotations

import signal
import sys

import typer

from . import __version__, interrupts
from .errors import RetargetError

#: name -> (module in retarget_cli.commands, one-line help, name of the module's epilog or None).
#: A command module is imported only when its command runs or prints its own help, so that
#: ``retarget --help`` imports neither numpy nor any command (tests/test_cli_startup.py).
COMMANDS: dict[str, tuple[str, str, str | None]] = {
    "inspect": ("inspect", "Summarise a session log: topics, formats, frames, examples, arm-angle ranges.", None),
    "make-sample": ("make_sample", "Write deterministic simulated sample sessions (same seed, same bytes).", None),
    "train": ("train", "Train the offset o(x) on a session's examples (online or batch) and write a model.", None),
    "replay": ("replay", "Replay the retargeted robot trajectory of a session into a Rerun recording.", None),
    "compare-kernels": ("compare", "Compare fixed-width and fixed-curvature kernels (and baselines) on a session.",
                        "EPILOG"),
    "audit": ("audit", "Check each example as it would be taken: side-effects, conflicts, limits, reach.", "EPILOG"),
    "study": ("study", "Reproduce the paper's user study with simulated operators.", None),
    "sweep": ("sweep", "Run compare-kernels over a corpus of sessions on Dask (local or a cluster); write Parquet.",
              "EPILOG"),
    "convert": ("convert", "Write any readable session (.mcap, .bag, .db3, .bvh) as this project's native MCAP.", None),
    "export": ("export", "Export the robot's joint trajectory within its limits: ROS bags/MCAP, CSV, Parquet, LeRobot.",
               "EPILOG"),
}


class _FlagsWithoutPlaceholders:
    """Typer 0.29's rich help prints ``<bool>`` beside on/off flags (``--stepwise <bool>``), as if
    they took a value: an empty metavar shows nothing there (the one place this is worked around)."""

    def get_params(self, ctx: typer.Context) -> list:
        params = super().get_params(ctx)  # type: ignore[misc]
        for param in params:
            if getattr(param, "is_flag", False):
                param.metavar = ""
        return params


class _Command(_FlagsWithoutPlaceholders, typer.core.TyperCommand):
    """A command whose help shows no value placeholder on flags."""


class _LazyGroup(_FlagsWithoutPlaceholders, typer.core.TyperGroup):
    """The root command group: lists ``COMMANDS`` from the table above and builds a command from
    its module only when asked for it; while the root help is printed, each command is a stub
    carrying its one-line help."""

    _listing = False

    def list_commands(self, ctx: typer.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: typer.Context, cmd_name: str) -> typer.core.TyperCommand | None:
        if cmd_name not in COMMANDS:
            return None
        module_name, help_text, epilog_name = COMMANDS[cmd_name]
        if self._listing:
            return typer.core.TyperCommand(cmd_name, help=help_text, short_help=help_text)
        return _build_command(cmd_name, module_name, help_text, epilog_name)

    def format_help(self, ctx: typer.Context, formatter: object) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


def _build_command(name: str, module_name: str, help_text: str, epilog_name: str | None) -> typer.core.TyperCommand:
    """The typer command of ``retarget_cli.commands.<module_name>.run``."""
    import importlib

    module = importlib.import_module(f".commands.{module_name}", __package__)
    single = typer.Typer(add_completion=False, pretty_exceptions_enable=False,
                         context_settings={"help_option_names": ["-h", "--help"]})
    single.command(name, cls=_Command, help=help_text,
                   epilog=getattr(module, epilog_name) if epilog_name else None)(module.run)
    return typer.main.get_command(single)


app = typer.Typer(
    name="retarget",
    cls=_LazyGroup,
    rich_markup_mode=None,  # the root help in plain click: typer.rich_utils alone costs ~80 ms of start-up
    help="Customise the retargetting function that maps an operator's arm pose onto a robot arm, "
    "from recorded sessions (Dragan & Srinivasa, RO-MAN 2012).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"retarget {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Customise teleoperation retargetting functions from recorded sessions."""


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the app, turning user errors into one line and exit code 2.

    Both kinds of user error print one line, ``error: ...``, and exit with code 2: our own
    ``RetargetError`` and typer's usage errors (bad option value, unknown option or command,
    missing argument), which typer's standalone mode would print as a multi-line box. Typer runs
    non-standalone, so ``--help`` and ``typer.Exit`` come back as an exit code; success returns
    normally, so ``main()`` can be called in-process.

    SIGINT and SIGTERM stop the command with ``error: interrupted`` and exit code 130 or 143,
    whatever the command did with the exception (``interrupts``); a closed stdout stops the
    printing, not the work.
    """
    restore_signals = interrupts.install()
    restore_streams = interrupts.tolerate_closed_pipes()
    try:
        try:
            code = _run(argv)
        except BaseException:
            if interrupts.received() is None:
                raise
        signum = interrupts.received()
        if signum is not None:
            interrupts.ignore_further()  # stopping now: a second Ctrl-C must not cut the message short
            print(interrupts.message(signum), file=sys.stderr)
            code = 128 + signum
    finally:
        restore_streams()
        restore_signals()
        _forget_command_xacro_args()
    if code != 0:
        sys.exit(code)


def _forget_command_xacro_args() -> None:
    """``--xacro-arg`` values live in ``config`` for the command that gave them (its option callback sets
    them); an in-process caller (tests, a notebook) must not see them in the next command or config."""
    config = sys.modules.get(f"{__package__}.config")  # not loaded (--help): nothing to forget, and no numpy import
    if config is not None:
        config.use_command_xacro_args(None)


def _run(argv: list[str] | None) -> int:
    """The app's exit code; user errors printed as one line (none while an interrupt is pending:
    a swallowed Ctrl-C can surface as any error)."""
    try:
        code = app(args=argv, standalone_mode=False)
        interrupts.check()
    except KeyboardInterrupt:  # Ctrl-C: outputs being written are removed on the way out (fileio)
        if interrupts.received() is not None:
            raise  # main says so, with the signal's exit code
        print("error: interrupted", file=sys.stderr)  # no handler (not the main thread): Python's own
        return 128 + signal.SIGINT
    except RetargetError as exc:
        interrupts.check()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except typer.TyperException as exc:  # click's ClickException/UsageError (vendored in typer)
        interrupts.check()
        return _usage_error(exc)
    except typer.Abort:
        interrupts.check()
        print("error: aborted", file=sys.stderr)
        return 1
    return code if isinstance(code, int) else 0


def _usage_error(exc: typer.TyperException) -> int:
    """Print a usage error as one line naming the command and where to look; return its exit code."""
    ctx = getattr(exc, "ctx", None)
    if type(exc).__name__ == "NoArgsIsHelpError":  # bare `retarget`: the help, as click shows it (stderr, 2)
        exc.show()
        return 2
    where = f"{ctx.command_path}: " if ctx is not None else ""
    hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
    message = " ".join(exc.format_message().split())
    print(f"error: {where}{message}{hint}", file=sys.stderr)
    return int(getattr(exc, "exit_code", 2))


if __name__ == "__main__":
    main()
