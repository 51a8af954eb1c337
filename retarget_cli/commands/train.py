"""`retarget train SESSION.mcap`: learn the offset o(x) from a session's examples and write a model.

Parses options, reads the session, delegates to ``retargeter.train`` and ``model_io.save_model``,
prints the per-example table and a summary. The config is chosen as everywhere: ``--config``, else
the robot the log names in its metadata, else ``herb``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, List

import numpy as np
import typer

from ..config import OPERATOR_ANGLES
from ..console import config_label, emit_json, print_table
from ..errors import RetargetError
from .paths import bundled_sample_fallback, exists
from .common import BVH_SCALE, JOINT_MAP, USER, examples_option, examples_provenance, no_examples_error, parse_drop, read_options, read_with_config, strict_option
from .common import XACRO_ARG

DEFAULT_MODEL = Path("model.yaml")

_ANGLE_HEADERS = ("yaw", "pitch", "twist", "elbow")


def run(
    session: Path = typer.Argument(..., metavar="SESSION.mcap", callback=bundled_sample_fallback, help="Session log (.mcap) with skeleton frames and examples.", show_default=False),
    config: Optional[str] = typer.Option(
        None, "--config", "-c", show_default=False,
        help="Robot config: a name in configs/ (herb, herb_unnatural, ...) or a YAML path. "
        "Default: the robot the log names, else herb."),
    prior: Optional[str] = typer.Option(
        None, "--prior", show_default=False,
        help="The prior f_prior: a prior of the config (natural, unnatural) or a trained MODEL.yaml to train "
        "on top of. Default: the prior the log was recorded under (metadata operator_prior), else the "
        "config's default_prior."),
    kernel: Optional[str] = typer.Option(
        None, "--kernel", show_default=False,
        help="Kernel width policy: fixed-width (one width w for all examples, the paper's baseline) or "
        "fixed-curvature (w_i = c/|a_i|: larger corrections reach further). Default: the config's."),
    width: Optional[float] = typer.Option(
        None, "--width", show_default=False,
        help="fixed-width: w = 1/sigma^2 in 1/rad^2 (4.0 gives sigma = 0.5 rad). Default: the config's."),
    curvature: Optional[float] = typer.Option(
        None, "--curvature", show_default=False,
        help="fixed-curvature: the bound c in rad/rad^2 (|a_i| * w_i = c). Default: the config's."),
    learning_rate: Optional[float] = typer.Option(
        None, "--learning-rate", show_default=False,
        help="eta in (0, 1]: each example stores a = eta * residual (1 reproduces it exactly). Default: the config's."),
    regularization: Optional[float] = typer.Option(
        None, "--regularization", show_default=False,
        help="lambda >= 0: each online update scales older terms by (1 - eta*lambda); batch: the ridge term. Default: the config's."),
    mode: str = typer.Option(
        "online", "--mode",
        help="online: NORMA in time order, storing the function after each example (replay --stepwise); "
        "batch: the joint (kernel ridge) solution, widths iterated to a fixed point for fixed-curvature."),
    drop: Optional[str] = typer.Option(
        None, "--drop", show_default=False, help="Leave these examples out, by the numbers the table prints, e.g. 3,7."),
    examples_file: Optional[Path] = examples_option(),
    per_joint: Optional[bool] = typer.Option(
        None, "--per-joint/--vector", show_default=False,
        help="fixed-curvature: one width per robot joint (w_id = c/|a_id|) or one per example from ||a_i|| "
        "(--vector). Default: the config's."),
    budget: Optional[int] = typer.Option(
        None, "--budget", show_default=False, help="Keep only the newest N kernel terms. Default: all."),
    out: Path = typer.Option(DEFAULT_MODEL, "--out", "-o", help="Model file to write (YAML)."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON on stdout instead of the tables (notes go to stderr)."),
    timestamp: bool = typer.Option(
        False, "--timestamp", help="Record the creation time in the model (otherwise the file is byte-identical "
        "for the same inputs)."),
    bvh_scale: Optional[str] = BVH_SCALE,
    joint_map: Optional[str] = JOINT_MAP,
    user: Optional[int] = USER,
    strict: bool = strict_option(),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    """Train the offset o(x) on a session's examples and write MODEL.yaml.

    Prints one row per example in time order: time, the operator's arm angles (rad), the residual
    ||q_i - f(x_i)|| over the joints it names before and after it was taken (rad), its kernel width
    w (1/rad^2) and reach sigma (rad), and the achieved maximum curvature of o so far (rad/rad^2);
    then a summary with the error against the session's intended mapping where the log has one.
    """
    from ..logs.reader import read_session
    from ..model_io import make_provenance, save_model
    from ..retargeter import TrainingSettings, session_examples, train
    from ..robot import joint_limits
    from ..skeleton import arm_angles

    from .paths import check_output

    drop_numbers = parse_drop(drop)
    check_output(out, "--out", "model.yaml")
    log, robot = read_with_config(session, config, read_session, examples_file, options=read_options(bvh_scale, user, joint_map), strict=strict)
    the_prior = _prior(prior, robot, log)
    settings = TrainingSettings.from_kernel_defaults(
        robot.kernel, policy=kernel, width=width, curvature=curvature, learning_rate=learning_rate,
        regularization=regularization, per_joint=per_joint, budget=budget, mode=mode,
    )
    angles = arm_angles(log, robot, joint_limits(robot))
    examples = session_examples(log, robot, angles.values, drop_numbers)
    if not len(examples):
        raise no_examples_error(session, log, "to train on")
    if not examples.used.any():
        raise RetargetError(f"--drop leaves no examples: the session has {len(examples)} (numbers 0..{len(examples) - 1})")
    examples, log = _skip_undefined(examples, log, session)
    result = train(examples, the_prior, settings)

    # --- example audit ("mirror", issue 5, engineer "compare"): its report plugs in here. -------
    audit = _example_audit(log, robot, angles, examples, the_prior, settings, json_out, result)

    errors = intended_errors(log, robot, angles.values, result)
    # The preset (config file) name, which `--config` accepts back; robot.name is shared by presets.
    options = {"config": Path(robot.path).stem, "prior": the_prior.name, "drop": list(drop_numbers)}
    if examples_file is not None:
        options["examples"] = examples_provenance(examples_file)
    if user is not None:
        options["user"] = user
    provenance = make_provenance(robot, session, options, timestamp=timestamp)
    save_model(out, result, robot, provenance, {"error_vs_intended": errors})
    _print(result, errors, log, robot, angles, out, json_out)
    from .audit import print_audit

    from .audit import replay_without

    from .audit import _words

    again = _words((("--examples", examples_file), ("--bvh-scale", bvh_scale), ("--joint-map", joint_map),
                    ("--user", user), *(("--xacro-arg", a) for a in xacro_arg or ())))
    print_audit(audit, json_mode=json_out,  # the mirror's report (issue 5), after the training table
                replay=lambda numbers: replay_without(session, numbers, out, replay_options=again))
    if json_out:
        emit_json({**_payload(result, errors, log, robot, angles, out, audit), "provenance": provenance.describe()})


def _skip_undefined(examples: Any, log: Any, session: Path) -> tuple[Any, Any]:
    """Examples whose frame lacks the operator's arm angles (arm joints missing: a tracker dropout)
    are left out like ``--drop`` with a note naming them; an error only when no example is left."""
    from dataclasses import replace

    undefined = examples.used & ~np.isfinite(examples.x).all(axis=1)
    if not undefined.any():
        return examples, log
    numbers = ",".join(str(int(n)) for n in examples.numbers[undefined])
    frames = ", ".join(str(int(f)) for f in examples.frame_index[undefined][:5])
    if not (examples.used & ~undefined).any():
        raise RetargetError(f"{session}: no example to train on: the operator's arm angles are undefined at the frames "
                            f"of every example ({numbers}; frames {frames}): arm joints missing or low confidence")
    note = (f"example(s) {numbers} skipped: the operator's arm angles are undefined at their frames ({frames}; arm joints "
            "missing or low confidence, a tracker dropout); shown as dropped")
    return examples.with_dropped(examples.numbers[undefined]), replace(log, warnings=log.warnings + (note,))


def _prior(option: str | None, robot: Any, log: Any) -> Any:
    """A prior of the config by name, or a trained model file used as the prior.

    Default: the prior the log was recorded under (its ``operator_prior`` metadata), else the
    config's ``default_prior``: the examples are corrections of what the operator saw.
    """
    from ..priors import LinearPrior
    from ..retargeter import default_prior_name

    if option is None:
        return LinearPrior.from_config(robot, default_prior_name(log, robot))
    if option in robot.priors:
        return LinearPrior.from_config(robot, option)
    path = Path(option)
    if path.suffix in (".yaml", ".yml") or exists(path):
        from .paths import check_input

        check_input(path, "model file", "--prior")
        from ..model_io import check_robot, load_model

        model = load_model(path)
        check_robot(model, robot)
        return model.as_prior()
    raise RetargetError(
        f"--prior {option!r}: not a prior of config {robot.name!r} nor a model file; "
        f"valid: {', '.join(robot.priors)}, or a path to MODEL.yaml"
    )


def _example_audit(log: Any, robot: Any, angles: Any, examples: Any, prior: Any, settings: Any,
                   json_mode: bool, trained: Any = None) -> Any:
    """The example audit (issue 5, ``retarget_cli.audit``): each used example checked as it would be taken."""
    from ..audit import audit_training
    from ..retargeter import intended_targets
    from ..robot import joint_limits

    return audit_training(examples, prior, settings, joint_limits(robot), angles.values,
                          intended_targets(log, robot), trained=trained)


# ----------------------------------------------------------------------------- numbers


def intended_errors(log: Any, robot: Any, X: np.ndarray, result: Any) -> dict[str, float] | None:
    """Mean joint-space error (rad) against the session's intended mapping over the visited frames.

    ``prior``: the untrained prior; ``trained``: the final function; ``stepwise``: what the operator
    experienced (online only). None when the session has no intended topic.
    """
    from ..retargeter import intended_targets, pose_error

    intended = intended_targets(log, robot)
    if intended is None:
        return None
    visited = np.isfinite(X).all(axis=1)
    Xv, Iv = X[visited], intended[visited]
    errors = {
        "frames": int(visited.sum()),
        "prior": pose_error(result.prior.predict(Xv), Iv),
        "trained": pose_error(result.function.predict(Xv), Iv),
    }
    if result.snapshots is not None:
        errors["stepwise"] = pose_error(result.stepwise_predict(Xv, log.times_ns[visited]), Iv)
    return errors


def _bound(result: Any) -> float | None:
    return result.settings.curvature if result.settings.policy == "fixed-curvature" else None


# ----------------------------------------------------------------------------- output


def _print(result: Any, errors: dict[str, float] | None, log: Any, robot: Any, angles: Any, out: Path,
           json_mode: bool) -> None:
    s = result.settings
    kernel = (f"fixed-width w={s.width:g}/rad^2" if s.policy == "fixed-width"
              else f"fixed-curvature c={s.curvature:g} rad/rad^2{' per joint' if s.per_joint else ''}")
    title = f"Training {s.mode}, {kernel}, eta={s.learning_rate:g}, lambda={s.regularization:g}, prior {result.prior.name}"
    columns = ("#", "t (s)", *(f"{h} (rad)" for h in _ANGLE_HEADERS), "|r| before (rad)", "|r| after (rad)",
               "width (1/rad^2)", "sigma (rad)", "max curv (rad/rad^2)", "notes")
    rows = [(r.number, r.t_s, *r.x, r.residual_before, r.residual_after, r.width, r.sigma, r.max_curvature,
             r.notes) for r in result.rows]
    print_table(title, columns, rows, json_mode=json_mode)
    used = int(result.examples.used.sum())
    dropped = [int(n) for n in result.examples.numbers[result.examples.dropped]]
    summary: list[tuple[str, str]] = [
        ("config", f"{config_label(robot)} ({robot.path})"),
        ("examples", f"{used} used" + (f", dropped {','.join(map(str, dropped))}" if dropped else ", none dropped")),
        ("kernel terms", str(result.function.learner.n_terms)),
    ]
    bound = _bound(result)
    curvature = f"{result.max_curvature:.4g} rad/rad^2"
    if bound is not None:
        curvature += f" vs c = {bound:g} ({result.max_curvature / bound:.2f} c)"
    summary.append(("max curvature of o", curvature))
    if result.batch_info is not None:
        info = result.batch_info
        summary.append(("batch fit", f"{info.rounds} rounds, converged {info.converged}, width change {info.width_change:.2g}"))
    if errors is not None:
        text = (f"prior {errors['prior']:.4f} rad -> trained {errors['trained']:.4f} rad"
                + (f" (stepwise, as experienced: {errors['stepwise']:.4f})" if "stepwise" in errors else "")
                + f" over {errors['frames']} visited frames")
        summary.append(("error vs intended", text))
    else:
        summary.append(("error vs intended", "the session has no intended mapping (/retarget/intended)"))
    for note in (*angles.notes, *log.warnings):
        summary.append(("note", note))
    summary.append(("model", str(out)))
    print_table("Summary", ("item", "value"), summary, json_mode=json_mode)


def _payload(result: Any, errors: dict[str, float] | None, log: Any, robot: Any, angles: Any, out: Path,
             audit: Any) -> dict[str, Any]:
    payload: dict[str, Any] = {
        "model": str(out),
        "session": log.source,
        "config": robot.name,
        "config_path": str(robot.path),
        "config_label": config_label(robot),
        "prior": result.prior.name,
        "settings": result.settings.describe(),
        "inputs": list(OPERATOR_ANGLES),
        "examples": [row.as_dict() for row in result.rows],
        "summary": {
            "used": int(result.examples.used.sum()),
            "dropped": [int(n) for n in result.examples.numbers[result.examples.dropped]],
            "n_terms": int(result.function.learner.n_terms),
            "max_curvature": result.max_curvature,
            "curvature_bound": _bound(result),
            "error_vs_intended": errors,
            "notes": [*angles.notes, *log.warnings],
        },
    }
    if audit is not None and hasattr(audit, "as_dict"):
        payload["audit"] = audit.as_dict()
    return payload
