"""What several commands share: reading a session with its robot config, and the analyses' inputs.

``read_with_config`` chooses the robot config the way every command does (``--config``, else the
robot the log names, else ``herb``) and reads the log with that config's session settings;
``load_inputs`` goes on to the arrays that ``audit`` and ``compare-kernels`` analyse (limits, arm
angles, examples, prior, intended poses); ``parse_drop`` is the one parser of ``--drop``;
``examples_option`` the one declaration of ``--examples FILE.yaml`` (``logs.examples_file``),
``package_path_option`` of ``--package-path DIR``, ``XACRO_ARG`` of ``--xacro-arg NAME:=VALUE`` and
``strict_option`` of ``--strict``.
Heavy modules are imported inside the functions so that ``retarget --help`` stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import typer

from ..config import DEFAULT_CONFIG, RobotConfig, SessionDefaults, load_robot_config, logged_config
from ..errors import RetargetError
from ..fileio import sha256_of_file


#: ``--bvh-scale``, declared once for every command that takes SESSION (a typer default object;
#: commands take ``bvh_scale: Optional[str] = BVH_SCALE`` and pass ``read_options(bvh_scale)``).
BVH_SCALE = typer.Option(
    None, "--bvh-scale", metavar="M|UNIT",
    help="BVH sessions: metres per BVH unit (e.g. 0.01) or a unit: m, dm, cm, mm, in, ft, cmu (the CMU database's "
    "1/0.45 inch). Default: among the units making the actor a person of 1.0-2.4 m (height from the feet to the head), "
    "the one nearest 1.7 m (said in a note).",
    show_default=False)


#: ``--user N``, declared once for every command that reads a session (commands take
#: ``user: Optional[int] = USER`` and pass ``read_options(bvh_scale, user)``).
USER = typer.Option(
    None, "--user", metavar="N", show_default=False,
    help="The tracked user who is the operator (openni_tracker's <joint>_N suffix; 0 for unsuffixed names). "
    "Default: the user present at the examples, facing the sensor and nearest the centre, else tracked longest.")


#: ``--joint-map FILE.yaml``, declared once for every command that takes SESSION (commands take
#: ``joint_map: Optional[str] = JOINT_MAP`` and pass ``read_options(bvh_scale, user, joint_map)``).
JOINT_MAP = typer.Option(
    None, "--joint-map", metavar="FILE.yaml", show_default=False,
    help="BVH sessions: which clip joint plays each tracker joint ('joints: {neck: Neck1, left_shoulder: LeftArm, ...}'), "
    "overriding the structural finder joint by joint; replaces the config's session.joint_map. "
    "`retarget inspect CLIP --joint-map -` prints one to edit.")


def read_options(bvh_scale: str | None = None, user: int | None = None, joint_map: str | None = None) -> Any:
    """The reader options of the shared SESSION options (``logs.formats.ReadOptions``); ``joint_map``
    is read here (``logs.joint_map``), so a bad map is refused before the session is read."""
    from ..logs.formats import ReadOptions

    mapping = None
    if joint_map is not None:
        from ..logs.joint_map import PRINT, read_joint_map

        if joint_map == PRINT:
            raise RetargetError("--joint-map -: only `retarget inspect CLIP --joint-map -` prints a map; "
                                "give the other commands a file")
        mapping = tuple(read_joint_map(joint_map).items())
    return ReadOptions(bvh_scale=bvh_scale, user=user, joint_map=mapping)


def parse_drop(text: str | None) -> tuple[int, ...]:
    """``"3,7"`` -> ``(3, 7)``; anything but whole numbers >= 0 is a one-line error."""
    if not text:
        return ()
    try:
        numbers = tuple(sorted({int(part) for part in text.split(",") if part.strip()}))
    except ValueError:
        raise RetargetError(f"--drop {text!r}: give example numbers separated by commas, e.g. --drop 3,7") from None
    if any(n < 0 for n in numbers):
        raise RetargetError(f"--drop {text!r}: example numbers start at 0")
    return numbers


EXAMPLES_HELP = ("Examples given after the fact: a YAML file 'examples: [{t: <seconds from the first frame>, "
                 "joints: {<joint>: <rad>}}]', merged after the log's own (numbered after them). "
                 "`retarget replay --suggest-example T` prints entries for it.")


def examples_option() -> Any:
    """The ``--examples FILE.yaml`` option, declared once for train, replay, audit, compare-kernels and inspect."""
    import typer

    return typer.Option(None, "--examples", "-e", help=EXAMPLES_HELP, show_default=False, metavar="FILE.yaml")


def add_examples(log: Any, robot: RobotConfig, examples: Path | None) -> Any:
    """``log`` with the examples of file ``examples`` merged after its own (None: ``log`` as it is)."""
    if examples is None:
        return log
    from ..logs.examples_file import merge_examples, read_examples_file

    return merge_examples(log, read_examples_file(examples, robot.arm_joints), robot.session.example_tolerance_ms)


def examples_provenance(examples: Path | None) -> dict[str, Any] | None:
    """``{"path", "sha256"}`` of an examples file, for the outputs' provenance (None without one)."""
    if examples is None:
        return None
    return {"path": str(examples), "sha256": sha256_of_file(examples)}


def no_examples_error(session: Path, log: Any, purpose: str) -> RetargetError:
    """"The session has no examples": where the reader looked, or which examples it skipped."""
    skipped = log.examples.skipped
    if skipped:
        where = f"all {len(skipped)} were skipped: " + "; ".join(skipped[:3]) + ("; ..." if len(skipped) > 3 else "")
    elif log.example_stream is not None:
        where = f"topic {log.example_stream.topic} holds none"
    else:
        where = ("no example topic: /retarget/examples, a joint-state topic named '*example*' or session.example_topic; "
                 "or give examples after the fact with --examples FILE.yaml")
    return RetargetError(f"{session}: the session has no examples {purpose} ({where})")


def _use_xacro_args(values: list[str] | None) -> list[str] | None:
    from ..config import use_command_xacro_args

    use_command_xacro_args(values)
    return values


#: ``--xacro-arg NAME:=VALUE`` (repeatable), declared once for every command that takes ``--config``
#: (commands take ``xacro_arg: Optional[List[str]] = XACRO_ARG``). Its callback hands the values to
#: ``config.use_command_xacro_args`` as the command line is parsed (and resets them when the option
#: is not given), so every robot config the command loads expands its xacro ``urdf`` with them.
XACRO_ARG = typer.Option(
    None, "--xacro-arg", metavar="NAME:=VALUE", callback=_use_xacro_args, show_default=False,
    help="An argument of the robot's xacro file (a config whose 'urdf' is a .xacro), as `xacro` takes it, e.g. "
    "hand:=false; repeatable; over the config's own 'xacro_args'.")


PACKAGE_PATH_HELP = ("Folder in which to find package://NAME/... meshes of the URDF (NAME/ inside it, or the package "
                     "folder itself); repeatable; searched before ROS_PACKAGE_PATH.")


def package_path_option() -> Any:
    """The ``--package-path DIR`` option (repeatable), declared once for the commands that draw the
    robot (replay, compare-kernels); they pass ``tuple(value or ())`` to ``robot.load_visuals``."""
    import typer

    return typer.Option(None, "--package-path", help=PACKAGE_PATH_HELP, show_default=False)


STRICT_HELP = ("Refuse (exit 2) a log with any damage: chunks failing their CRC, chunks that cannot be "
               "decompressed or parsed, missing chunks, lost messages. Without it they are read past and warned about.")


SWEEP_STRICT_HELP = ("A damaged log (chunks failing their CRC, chunks that cannot be decompressed or parsed, missing "
                     "chunks, lost messages) is an error row holding that damage, not evaluated; without it, it is "
                     "evaluated and warned about. The corpus goes on either way.")


def strict_option(help: str = STRICT_HELP) -> Any:
    """The shared ``--strict`` option (every command that reads a session log declares it with this;
    ``sweep`` with ``SWEEP_STRICT_HELP``: there a damaged log is an error row, not an exit)."""
    import typer

    return typer.Option(False, "--strict", help=help)


def check_damage(session: Any, strict: bool, path: Path | str | None = None) -> None:
    """Warn (stderr, one line) about damage the reader read past; with ``strict`` refuse it (exit 2).

    Every command that reads a log calls this once per log, so damage is never silent: the line is
    ``warning: LOG: damaged: N chunks, M frames lost (first fault)``.
    """
    text = damage_text(session)
    if text is None:
        return
    where = path if path is not None else session.source
    if strict:
        raise strict_refusal(where, text)
    from rich.markup import escape

    from ..console import stderr

    stderr.print(f"[yellow]warning:[/yellow] {escape(f'{where}: {text}')}", highlight=False, soft_wrap=True)


def print_session_warnings(session: Any) -> None:
    """The reader's warnings about ``session`` (examples skipped, a truncated file, an uneven rate) as
    ``warning:`` lines on stderr, for the commands whose report has no place for them (audit,
    compare-kernels): an example left out must never be left out in silence."""
    from rich.markup import escape

    from ..console import stderr

    for warning in getattr(session, "warnings", ()):
        stderr.print(f"[yellow]warning:[/yellow] {escape(str(warning))}", highlight=False, soft_wrap=True)


def damage_text(session: Any) -> str | None:
    """``damaged: N chunks, M frames lost (first fault)`` for a damaged log, None for an intact one
    (``sweep`` keeps it in its cache entry, so a ``--strict`` re-run refuses a cached session too)."""
    damage = getattr(session, "damage", None)
    if damage is None:
        return None
    first = f" ({damage.details[0]})" if damage.details else ""
    return f"{damage.describe()}{first}"


def strict_refusal(where: Path | str, text: str) -> RetargetError:
    """The one-line error of ``--strict`` for log ``where`` with damage ``text`` (``damage_text``)."""
    return RetargetError(f"{where}: {text}; refused by --strict")


def read_with_config(session: Path, config: str | None, read_session: Any,
                     examples: Path | None = None, options: Any = None, strict: bool = False) -> tuple[Any, Any]:
    """The session and its robot config (``--config``, else the config the log names, else herb), the
    log read with that config's session settings, with the examples of file ``examples`` (if given)
    merged after the log's; ``train``, ``replay``, ``audit`` and ``compare-kernels`` share it. The
    log's config is its recorded path (``make-sample --config PATH``), else its robot's name on the
    search path (``config.logged_config``); a log naming a robot whose config is found nowhere is an
    error (running it as HERB would be wrong in silence).
    ``options``: ``logs.formats.ReadOptions`` (``read_options``) for BVH and other kinds.
    Damage in the log is warned about, or refused with ``strict`` (``check_damage``)."""
    from .paths import check_input

    check_input(session, "session log")
    if config is not None:
        robot = load_robot_config(config)
        log = read_session(session, robot, options)
        check_damage(log, strict, session)
        return add_examples(log, robot, examples), robot
    log = read_session(session, None, options)
    robot, notes = logged_config(log.robot, log.metadata)
    if robot is None and notes:  # the log names a robot whose config is nowhere: never guess another robot
        raise RetargetError(f"{session}: {notes[0]}; pass --config NAME or --config PATH")
    if robot is None:
        robot = load_robot_config(DEFAULT_CONFIG)
    if robot.session != SessionDefaults():  # the config reads its sessions differently: read again
        log = read_session(session, robot, options)
    if notes:
        from dataclasses import replace

        log = replace(log, warnings=(*log.warnings, *notes))
    check_damage(log, strict, session)
    return add_examples(log, robot, examples), robot


@dataclass(frozen=True)
class Inputs:
    """A session decoded and aligned to a robot config, ready for the analyses."""

    path: Path
    sha256: str
    session: Any  # session.Session
    config: RobotConfig
    limits: np.ndarray  # (n, 2)
    angles: np.ndarray  # (F, 4)
    angle_notes: tuple[str, ...]  # the arm-angle notes and how the prior was chosen
    examples: Any  # retargeter.ExampleSet
    prior: Any  # priors.LinearPrior
    intended: np.ndarray | None  # (F, n)
    examples_file: Path | None = None  # --examples, merged into session.examples


def load_inputs(session_path: Path, config_name: str | None, prior_name: str | None,
                drop: str | None = None, examples_file: Path | None = None,
                options: Any = None, strict: bool = False) -> Inputs:
    """Read the session and everything the analyses need; user errors are RetargetErrors."""
    from ..logs.reader import read_session
    from ..priors import LinearPrior
    from ..retargeter import intended_targets, session_examples
    from ..robot import joint_limits
    from ..skeleton import arm_angles

    # As train reads it: a config from the log's metadata with its own read settings
    # (min_confidence, topics, tolerances) reads the log again with them.
    session, config = read_with_config(session_path, config_name, read_session, examples_file, options, strict)
    limits = joint_limits(config)
    angles = arm_angles(session, config, limits)
    examples = session_examples(session, config, angles.values, parse_drop(drop))
    notes = list(angles.notes)
    logged = session.metadata.get("operator_prior")
    if prior_name is None and logged in config.priors and logged != config.default_prior:
        # The log records the prior the operator drove (simulated sessions do): its examples
        # correct that prior, so it is the one to compare and audit under unless --prior says otherwise.
        prior_name = logged
        notes.append(f"prior {logged!r} as recorded in the log's metadata (operator_prior); override with --prior")
    prior = LinearPrior.from_config(config, prior_name)
    return Inputs(session_path, sha256_of_file(session_path), session, config, limits, angles.values,
                  tuple(notes), examples, prior, intended_targets(session, config), examples_file)
