"""`retarget audit SESSION.mcap`: the example audit ("mirror") alone; `retarget train` prints it too.

Its inputs come from ``commands.common.load_inputs``, which ``compare-kernels`` shares.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, List, Optional

import numpy as np
import typer

from .. import __version__
from ..audit import AuditReport, AuditThresholds, audit_training, report_rows
from ..console import console, emit_json, print_table
from ..errors import RetargetError
from .paths import bundled_sample_fallback
from .common import (BVH_SCALE, JOINT_MAP, USER, examples_option, examples_provenance, load_inputs, print_session_warnings,
                     read_options, strict_option)
from .common import XACRO_ARG

_T = AuditThresholds()
#: Shown after the options by ``retarget audit --help`` (defaults from ``AuditThresholds``).
EPILOG = "\n\n".join((
    "Checks (each example as it would be taken, with the function trained on the examples before it):",
    f"side-effect: with the session's intended mapping, some joint's error against the intended pose at the "
    f"example grows by more than --side-effect ({_T.side_effect:g} rad); without it, a correction concentrated "
    f"in some joints ({100 * _T.focus_share:.0f}% of its square norm) that also moves another by more than that.",
    f"conflict: an earlier example within --conflict-distance ({_T.conflict_distance:g} rad) asks for an offset "
    f"differing by at least {_T.conflict_offset:g} rad in a joint; the implied curvature 2*delta/d^2 is shown "
    "beside the bound c.",
    "limits: a target outside the robot's joint limits.",
    f"bound: after the example the achieved curvature near it exceeds {_T.bound_factor:g} c (more than any pair "
    "of terms reaches): the target cannot be reached within the curvature bound.",
    f"unreachable: after the update the function still misses the target by more than {_T.reach_tolerance:g} rad.",
    f"wide: the example changes f by more than {100 * _T.wide_share:.0f}% of its own correction (and "
    f"{_T.wide_change:g} rad) at more than {100 * _T.wide_fraction:.0f}% of the visited frames.",
    f"worse: at its own pose the example moves f away from the intended pose by more than {_T.worse_min:g} rad, "
    f"or where it changes f the mean error against the intended mapping grows by more than "
    f"{100 * _T.worse_margin:.0f}% and {_T.worse_region_min:g} rad.",
))


def replay_without(session: Path, numbers: str, model: Path | None = None,
                   train_options: tuple[str, ...] = (), replay_options: tuple[str, ...] = ()) -> str:
    """The command that shows ``session`` replayed without examples ``numbers``, runnable as printed:
    ``retarget replay SESSION --model MODEL --drop N --out run.rrd``; with no model file (``audit``
    trains in memory) a ``retarget train`` with the audit's options writes one first."""
    import shlex

    def words(*parts: object) -> str:
        return " ".join(shlex.quote(str(p)) for p in parts)

    replay = words("retarget", "replay", session, "--model", model or AUDITED_MODEL, *replay_options,
                   "--drop", numbers, "--out", "run.rrd")
    if model is not None:
        return replay
    return words("retarget", "train", session, *train_options, "--out", AUDITED_MODEL) + " && " + replay


#: The model file `audit`'s suggested command trains (not ./model.yaml: it would replace the user's).
AUDITED_MODEL = "audited.yaml"


def print_audit(report: AuditReport, json_mode: bool = False, unchecked: tuple[int, ...] = (),
                replay: Any = None) -> None:
    """The audit table (one row per flag) and a one-line verdict; to stderr when stdout has JSON.

    ``unchecked``: numbers of examples the audit could not check (no arm angles at their frame),
    named in the verdict so that "all 0 examples pass" never stands for "none was checked".
    ``replay``: ``numbers -> command`` (``replay_without``) suggested for flagged examples.
    """
    print_table(f"Example audit ({report.policy}): each example checked as it would be taken",
                ("example", "check", "reason"), report_rows(report), json_mode=json_mode)
    out = console(json_mode)
    if report.flagged:
        numbers = ",".join(str(n) for n in report.flagged)
        out.print(f"{len(report.flagged)} of {len(report.numbers)} examples flagged; "
                  f"see the session without them: {replay(numbers) if replay else 'retarget replay SESSION --drop ' + numbers}",
                  markup=False, highlight=False, soft_wrap=True)
    elif len(report.numbers):
        out.print(f"all {len(report.numbers)} examples pass the audit")
    else:
        out.print("no example to check" + (": none has arm angles at its frame" if unchecked else ""))
    if unchecked:
        out.print(f"not checked: example(s) {','.join(map(str, unchecked))}: the operator's arm angles are "
                  "undefined at their frames (joints missing or low confidence)", markup=False)


def run(
    session: Path = typer.Argument(..., metavar="SESSION.mcap", callback=bundled_sample_fallback, help="Session log (.mcap) whose examples to audit."),
    config: Optional[str] = typer.Option(
        None, "--config", "-c", help="Robot config name (configs/NAME.yaml) or path. Default: the robot the log "
        "names, else herb.", show_default=False),
    prior: Optional[str] = typer.Option(
        None, "--prior", help="Prior of the config (natural, unnatural, ...). Default: the prior the log's metadata "
        "names (operator_prior), else the config's default prior.", show_default=False),
    kernel: Optional[str] = typer.Option(
        None, "--kernel", help="Kernel policy the examples are checked under: fixed-width | fixed-curvature. "
        "Default: the config's.", show_default=False),
    width: Optional[float] = typer.Option(
        None, "--width", help="Fixed width w = 1/sigma^2 (1/rad^2). Default: the config's.", show_default=False),
    curvature: Optional[float] = typer.Option(
        None, "--curvature", help="Fixed-curvature bound c (rad/rad^2). Default: the config's.", show_default=False),
    learning_rate: Optional[float] = typer.Option(None, "--learning-rate", help="eta in (0, 1]. Default: the config's.", show_default=False),
    drop: Optional[str] = typer.Option(None, "--drop", help="Leave these example numbers out, e.g. 3,7."),
    examples_file: Optional[Path] = examples_option(),
    side_effect: float = typer.Option(
        AuditThresholds.side_effect, "--side-effect", help="rad: a joint outside the correction's focus moved more "
        "than this is a side-effect."),
    conflict_distance: float = typer.Option(
        AuditThresholds.conflict_distance, "--conflict-distance", help="rad in operator space: examples this close "
        "are checked for conflicting targets."),
    json_out: bool = typer.Option(
        False, "--json", help="Print the report as JSON on stdout instead of the table (notes go to stderr)."),
    bvh_scale: Optional[str] = BVH_SCALE,
    joint_map: Optional[str] = JOINT_MAP,
    user: Optional[int] = USER,
    strict: bool = strict_option(),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    """Check each example as it would be taken and print the flags with reasons and numbers."""
    from ..retargeter import TrainingSettings

    inputs = load_inputs(session, config, prior, drop, examples_file, options=read_options(bvh_scale, user, joint_map), strict=strict)
    print_session_warnings(inputs.session)
    if not len(inputs.examples) and inputs.session.examples.skipped:  # every example skipped: say why
        from .common import no_examples_error

        raise no_examples_error(session, inputs.session, "to audit")
    settings = TrainingSettings.from_kernel_defaults(
        inputs.config.kernel, policy=kernel, width=width, curvature=curvature, learning_rate=learning_rate)
    thresholds = _thresholds(side_effect, conflict_distance)
    report = audit_training(inputs.examples, inputs.prior, settings, inputs.limits, inputs.angles,
                            inputs.intended, thresholds)
    for note in inputs.angle_notes:
        console(json_out).print(f"note: {note}")
    ex = inputs.examples
    unchecked = tuple(int(n) for n in ex.numbers[ex.used & ~np.isfinite(ex.x).all(axis=1)])
    reading = (("--examples", examples_file), ("--bvh-scale", bvh_scale), ("--joint-map", joint_map),
               ("--user", user), *(("--xacro-arg", a) for a in xacro_arg or ()))
    training = (("--config", config), ("--prior", prior), ("--kernel", kernel), ("--width", width),
                ("--curvature", curvature), ("--learning-rate", learning_rate), ("--drop", drop))
    print_audit(report, json_mode=json_out, unchecked=unchecked,
                replay=lambda numbers: replay_without(session, numbers, train_options=_words(training + reading),
                                                      replay_options=_words(reading)))
    if json_out:
        emit_json({"tool": f"retarget {__version__}", "session": str(session), "session_sha256": inputs.sha256,
                   "config": str(inputs.config.path), "config_sha256": inputs.config.sha256,
                   "examples_file": examples_provenance(examples_file),
                   "prior": inputs.prior.name, "settings": settings.describe(), **report.as_dict(),
                   "unchecked": list(unchecked)})


def _words(options: tuple[tuple[str, Any], ...]) -> tuple[str, ...]:
    """The options given (value not None) as command-line words, in order."""
    return tuple(str(part) for option, value in options if value is not None for part in (option, value))


def _thresholds(side_effect: float, conflict_distance: float) -> AuditThresholds:
    for option, value in (("--side-effect", side_effect), ("--conflict-distance", conflict_distance)):
        if not (np.isfinite(value) and value > 0):
            raise RetargetError(f"{option} must be a finite number > 0, got {value!r}")
    return AuditThresholds(side_effect=side_effect, conflict_distance=conflict_distance)

