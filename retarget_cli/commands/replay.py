"""`retarget replay`: the retargeted robot beside the operator's skeleton, into a Rerun recording.

Inputs are resolved the way ``train`` leaves them: no SESSION means the session named in the
model's provenance; no ``--model`` means ``./model.yaml`` when it exists; no model at all (or
``--prior-only``) replays the config's default prior (HERB: the natural prior); ``--prior-only``
with ``--model`` replays that model's own (untrained) prior. The config is
``--config``, else the model's robot, else the robot the log names, else ``herb``. Heavy imports
(rerun via viz, yourdfpy via robot.load_robot) happen inside ``run``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence
from typing import Any, List, Optional

import numpy as np
import typer

from .. import __version__
from ..errors import RetargetError
from .paths import bundled_sample_fallback, is_file
from .common import BVH_SCALE, JOINT_MAP, USER, examples_option, package_path_option, read_options, strict_option
from .common import XACRO_ARG

DEFAULT_MODEL = Path("model.yaml")
MAX_JSON_EVENTS = 200  # the recording has them all; JSON lists the first ones and the total


def run(
    session: Optional[Path] = typer.Argument(
        None, metavar="SESSION.mcap", callback=bundled_sample_fallback, help="Session log (.mcap). Default: the session the model was trained on.",
        show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="Recording to write (.rrd); written atomically."),
    model: Optional[Path] = typer.Option(
        None, "--model", "-m", help="Trained model (model.yaml from `retarget train`). Default: ./model.yaml if it exists.",
        show_default=False),
    config: Optional[str] = typer.Option(
        None, "--config", "-c", help="Robot config name (configs/NAME.yaml) or path. Default: the model's robot, "
        "else the robot the log names, else herb.", show_default=False),
    stepwise: bool = typer.Option(
        False, "--stepwise", help="Also replay what the operator experienced: each frame uses the function "
        "trained on the examples before it (online snapshots), drawn as the ghost robot instead of the prior."),
    prior_only: bool = typer.Option(
        False, "--prior-only", help="Replay the untrained prior only (the model's prior, or the config's default prior)."),
    drop: Optional[str] = typer.Option(
        None, "--drop", help="Retrain without these example numbers (comma separated, as `train` prints them), e.g. 4 or 3,7.",
        show_default=False),
    examples_file: Optional[Path] = examples_option(),
    suggest: Optional[List[float]] = typer.Option(
        None, "--suggest-example", metavar="T", show_default=False,
        help="Print an example entry for --examples FILE.yaml at T seconds from the first frame (repeatable): "
        "the replayed function's joint values at the nearest frame with arm angles, to edit into the pose you "
        "want, and the `retarget train` command that retrains with it."),
    package_path: Optional[List[Path]] = package_path_option(),
    export: Optional[Path] = typer.Option(
        None, "--export", metavar="OUT", show_default=False,
        help="Also write the solid robot's trajectory as `retarget export` does (format told by the extension: .mcap "
        ".db3 .bag .csv .parquet), within the robot's limits; see `retarget export --help` for the other options."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout instead of the tables (notes go to stderr)."),
    bvh_scale: Optional[str] = BVH_SCALE,
    joint_map: Optional[str] = JOINT_MAP,
    user: Optional[int] = USER,
    strict: bool = strict_option(),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    """Replay a session: robot trajectories, skeleton, joint plots, examples and clamp events in one .rrd.

    With --examples FILE.yaml and a model trained on this session, the model is retrained (its
    settings and prior) on the log's examples plus the file's, as `retarget train --examples` would.
    """
    from ..console import console, emit_json, print_table

    if prior_only and (stepwise or drop):
        raise RetargetError("--prior-only replays the untrained prior: it cannot be combined with --stepwise or --drop")
    from .paths import check_output
    from .common import parse_drop

    check_output(out, "--out", "run.rrd")
    if export is not None:
        from .export import check_export_target

        check_export_target(export)
    inputs = _resolve(session, model, config, prior_only, stepwise, parse_drop(drop), examples_file, read_options(bvh_scale, user, joint_map), strict)
    result, robot = _replay(inputs, prior_only, stepwise)
    suggestions = _suggestions(inputs, result, suggest or (), prior_only)
    provenance = _provenance(inputs, stepwise, prior_only)
    size = _write(out, inputs, result, robot, provenance, json_out, tuple(package_path or ()))
    # The notes (swapped labels, gaps, examples not shown, ...) are in the recording's event log;
    # print them too, as train and compare-kernels do, so a terminal user sees them.
    for frame, level, text in result.events:
        if frame == 0 and level == "INFO":
            console(json_out).print(f"note: {text}", markup=False, highlight=False)
    # Name the config and the model: ./model.yaml is picked up implicitly and may be another robot's.
    used = f"config {provenance['config']['label']}, " + (
        f"model {provenance['model']['path']}" if provenance["model"] else "no model (prior only)")
    _print_summary(result, out, size, print_table, json_out, used)
    if suggestions is not None:
        console(json_out).print(suggestions.text(), markup=False, highlight=False, soft_wrap=True)
    if export is not None:
        from .export import export_replay

        export_replay(export, inputs, result.plan, robot, json_out)
    if json_out:
        payload = _payload(result, out, size, provenance)
        if suggestions is not None:
            payload["suggested_examples"] = suggestions.as_dict()
        emit_json(payload)
    else:
        console(json_out).print(f"wrote {out} ({size / 1e6:.1f} MB)")


@dataclass(frozen=True)
class _Inputs:
    """What a replay reads: the model (or None), the session log and its hash, the robot config."""

    model: Any
    session_path: Path
    session_sha256: str
    config: Any
    log: Any
    drop: tuple[int, ...]
    notes: tuple[str, ...] = ()  # how the inputs were chosen, for the terminal and the recording
    examples_file: Path | None = None  # --examples: merged into log.examples

    @property
    def same_session(self) -> bool:
        """Whether the log is the one the model was trained on (then its examples are the log's)."""
        source = (self.model.provenance.get("source_log") or {}) if self.model is not None else {}
        return self.model is not None and source.get("sha256") in (None, self.session_sha256)


def _resolve(session: Path | None, model: Path | None, config: str | None, prior_only: bool, stepwise: bool,
             drop: tuple[int, ...], examples_file: Path | None = None,
             options: Any = None, strict: bool = False) -> _Inputs:
    from ..fileio import sha256_of_file

    # --prior-only with a SESSION and no --model: the config's prior; ./model.yaml is not consulted.
    skip_default = prior_only and model is None and session is not None
    loaded = None if skip_default else _load_model(model, required=bool(stepwise or drop))
    session_path = _session_path(session, loaded)
    if loaded is not None and getattr(options, "user", None) is None:  # the operator the model was trained on
        from dataclasses import replace

        recorded = (loaded.provenance.get("options") or {}).get("user")
        if isinstance(recorded, int) and not isinstance(recorded, bool) and options is not None:
            options = replace(options, user=recorded)
    robot_config, log = _config_and_session(config, loaded, session_path, options, strict)
    notes: tuple[str, ...] = ()
    if loaded is not None and model is None and not _made_for(loaded, robot_config):
        # ./model.yaml was picked up implicitly (say, HERB's from the quick start) and --config names
        # another robot: replay that robot's prior rather than refuse.
        advice = _train_advice(robot_config, config)
        if stepwise or drop:
            raise RetargetError(f"{loaded.path}: a model for robot {loaded.robot.name!r}, not {robot_config.name!r}: "
                                f"--stepwise and --drop replay a trained model; {advice}")
        notes = (f"{loaded.path} is a model for robot {loaded.robot.name!r}, not {robot_config.name!r}: replaying "
                 f"{robot_config.name}'s {robot_config.default_prior} prior; to replay a trained function, {advice}",)
        loaded = None
    if loaded is not None and model is None and session is not None:
        _refuse_implicit_model_of_another_log(loaded, session_path)
    if loaded is not None:
        from ..model_io import check_robot

        check_robot(loaded, robot_config)
    from .common import add_examples

    log = add_examples(log, robot_config, examples_file)
    return _Inputs(loaded, session_path, sha256_of_file(session_path), robot_config, log, drop, notes,
                   examples_file=examples_file)


def _refuse_implicit_model_of_another_log(loaded: Any, session: Path) -> None:
    """./model.yaml, picked up without --model, trained on another log than SESSION: refused (as
    compare-kernels does) rather than replayed with a note, unless --model names it."""
    from ..fileio import sha256_of_file

    source = loaded.provenance.get("source_log") or {}
    if source.get("sha256") not in (None, sha256_of_file(session)):
        raise RetargetError(f"{DEFAULT_MODEL}: trained on another log ({source.get('path')}), not {session}; "
                            f"pass --model {DEFAULT_MODEL} to replay it on this log anyway, or --prior-only")


def _train_advice(config: Any, option: str) -> str:
    """How to get a model for ``config``'s robot: train on a session whose examples name its joints."""
    from ..config import bundled_data_dir

    samples = sorted(bundled_data_dir("sample_logs").glob(f"{config.name}_*.mcap"))
    session = f"sample_logs/{samples[0].name}" if samples else "SESSION"
    where = (f" (the bundled {session} is one)" if samples else
             f" (`retarget make-sample DIR --config {option}` writes such sessions)")
    return (f"train on a session whose examples name {config.name}'s joints{where}: `retarget train {session} "
            f"--config {option} --out {config.name}.yaml`, then --model {config.name}.yaml")


def _made_for(model: Any, config: Any) -> bool:
    """Whether ``model`` retargets onto ``config``'s robot (model_io.check_robot's test)."""
    return model.robot.name == config.name or tuple(model.robot.joint_names) == tuple(config.arm_joints)


def _prepare(inputs: _Inputs, prior_only: bool, stepwise: bool) -> tuple[Any, Any, dict[str, Any], str, Any, list[str]]:
    """The robot (loaded here), arm angles, predictors, primary name, examples and notes of a replay."""
    from ..robot import load_robot
    from ..skeleton import arm_angles

    robot = load_robot(inputs.config)
    angles = arm_angles(inputs.log, inputs.config, robot.limits)
    if not np.asarray(angles.valid).any():
        raise RetargetError(f"{inputs.session_path}: no frame has the operator's {inputs.config.operator_arm} arm "
                            "angles defined (shoulders, elbow, hand, neck and torso tracked); nothing to replay")
    notes = [*inputs.notes, *inputs.log.warnings, *angles.notes, *robot.notes]
    if inputs.model is not None and not inputs.same_session:
        notes.append(f"the model was trained on another log than {inputs.session_path}: "
                     "the examples shown are this log's")
    predictors, primary, examples, note = _functions(inputs, angles.values, prior_only, stepwise)
    notes += [note] if note else []
    return robot, angles, predictors, primary, examples, notes


def commanded_plan(inputs: _Inputs, prior_only: bool, stepwise: bool) -> tuple[Any, Any, Any, list[str]]:
    """``(plan, angles, robot, notes)``: replay's plan (``replay.plan_replay``: gaps held, clamped) of
    the one trajectory a replay with these options shows solid (``--stepwise``: the stepwise one),
    without the link poses. ``retarget export`` writes ``plan.main.commanded``."""
    from .. import replay as plan_mod

    robot, angles, predictors, primary, examples, notes = _prepare(inputs, prior_only, stepwise)
    primary = "stepwise" if stepwise and "stepwise" in predictors else primary
    times = inputs.log.times_ns
    count = 0 if examples is None else int(np.count_nonzero(~np.asarray(examples[3], dtype=bool)))
    plan = plan_mod.plan_replay(times, {primary: predictors[primary](angles.values, times)}, inputs.config.arm_joints,
                                robot.limits, inputs.config.max_joint_speed, primary, examples=count)
    return plan, angles, robot, notes


def _replay(inputs: _Inputs, prior_only: bool, stepwise: bool) -> tuple[Any, Any]:
    """Arm angles, predictions, plan and link poses (numpy; the robot is loaded here)."""
    from .. import replay as plan_mod

    robot, angles, predictors, primary, examples, notes = _prepare(inputs, prior_only, stepwise)
    result = plan_mod.build_replay(
        inputs.log.times_ns, angles.values, predictors, primary, inputs.config.arm_joints, robot.limits,
        inputs.config.max_joint_speed, robot.link_translations_quaternions, examples,
        flagged=_flagged(inputs.model, inputs.drop, robot.limits) if inputs.same_session else (), notes=notes,
        draw=_drawn(primary, stepwise),
    )
    return result, robot


def _write(out: Path, inputs: _Inputs, result: Any, robot: Any, provenance: dict[str, Any], json_out: bool,
           package_paths: tuple[Path, ...] = ()) -> int:
    """Lay the replay out as a Scene and write the recording atomically; returns its size in bytes.

    Mesh visuals are read here (``robot.load_visuals``); a missing or unreadable mesh is one warning
    on the terminal (stderr) and a WARN row in the recording, and its link is drawn as a stand-in.
    """
    from .. import replay as plan_mod
    from .. import viz
    from ..console import progress, stderr
    from ..robot import load_visuals

    log = inputs.log
    loaded = load_visuals(robot, package_paths)
    for warning in loaded.warnings:
        stderr.print(f"warning: {warning}", markup=False, highlight=False, soft_wrap=True)
        result = _with_note(result, warning)
    geometry, geometry_notes = viz.geometry_from_visuals(loaded.visuals)
    if geometry_notes:
        result = _with_note(result, geometry_notes[0])
    skeleton_pose = plan_mod.skeleton_placement(log.positions, log.joint_names, inputs.config.operator_arm)
    scene = viz.replay_scene(
        result, robot.link_names, robot.end_effector_index,
        (robot.body_from_base[:3, :3], robot.body_from_base[:3, 3]), geometry,
        skeleton_joints=log.joint_names, skeleton_positions=log.positions, skeleton_pose=skeleton_pose,
        summary_markdown=_markdown(result, provenance),
        floor_z=plan_mod.floor_height(log.positions, log.joint_names, skeleton_pose),
        operator_arm=inputs.config.operator_arm,
    )
    model_sha = provenance["model"]["sha256"] if provenance["model"] else ""
    recording = viz.recording_id(inputs.session_sha256, model_sha, repr(provenance["options"]))
    viz.write_replay(out, scene, recording, progress=lambda steps, total: progress(steps, total, "writing recording", json_out))
    return out.stat().st_size


def _provenance(inputs: _Inputs, stepwise: bool, prior_only: bool) -> dict[str, Any]:
    from ..console import config_label
    from .common import examples_provenance

    config, model = inputs.config, inputs.model
    return {
        "tool": f"retarget {__version__}",
        "config": {"name": config.name, "path": str(config.path), "sha256": config.sha256,
                   "label": config_label(config)},
        "session": {"path": str(inputs.session_path), "sha256": inputs.session_sha256},
        "model": None if model is None else {"path": str(model.path), "sha256": model.sha256},
        "options": {"stepwise": stepwise, "prior_only": prior_only, "drop": list(inputs.drop)},
        "examples_file": examples_provenance(inputs.examples_file),
    }


# ----------------------------------------------------------------------------- inputs


def _load_model(path: Path | None, required: bool) -> Any:
    from ..model_io import load_model

    if path is not None:
        from .paths import check_input

        check_input(path, "model file", "--model")
        return load_model(path)
    if DEFAULT_MODEL.is_file():
        return load_model(DEFAULT_MODEL)
    if required:
        raise RetargetError("--stepwise and --drop need a trained model: pass --model MODEL.yaml or run `retarget train` first")
    return None


def _session_path(session: Path | None, model: Any) -> Path:
    if session is not None:
        from .paths import check_input

        check_input(session, "session log")
        return session
    if model is None:
        raise RetargetError("no SESSION given and no model.yaml here to name one; pass SESSION.mcap or --model MODEL.yaml")
    source = (model.provenance.get("source_log") or {})
    for candidate in (source.get("path"), source.get("absolute")):
        if candidate and is_file(candidate):
            return Path(candidate)
    raise RetargetError(f"{model.path}: its session log {source.get('path')!r} is not found; pass SESSION.mcap")


def _config_and_session(option: str | None, model: Any, session_path: Path, options: Any = None,
                        strict: bool = False) -> tuple[Any, Any]:
    """The robot config (see the module docstring for the order) and the session read with it."""
    from ..config import load_robot_config as load_config
    from ..logs.reader import read_session as read
    from .common import check_damage, read_with_config

    if option is None and model is None:
        log, config = read_with_config(session_path, None, read, options=options, strict=strict)  # the robot the log names, as train does
        return config, log
    if option is not None:
        config = load_config(option)
    else:
        path = Path(model.robot.config_path)
        config = load_config(path if is_file(path) else model.robot.name)
    log = read(session_path, config, options)
    recorded = getattr(model, "robot", None) and model.robot.config_sha256
    if option is None and recorded and recorded != config.sha256:
        from dataclasses import replace

        log = replace(log, warnings=(*log.warnings, f"config {config.path} changed since the model was trained "
                                     f"(SHA-256 {config.sha256[:12]}, the model recorded {recorded[:12]})"))
    check_damage(log, strict, session_path)
    return config, log


def _functions(inputs: _Inputs, X: np.ndarray, prior_only: bool, stepwise: bool) -> tuple[dict[str, Any], str, Any, str]:
    """Predictors by trajectory name, the primary one, the examples ``(numbers, times, targets,
    dropped)`` to draw (or None) and a note (empty if none)."""
    from ..priors import LinearPrior
    from ..retargeter import stepwise_predict, train

    model, config = inputs.model, inputs.config
    shown, note = _log_examples(inputs, X)
    if model is None or prior_only:
        prior = model.prior if model is not None else LinearPrior.from_config(config)
        if inputs.examples_file is not None:
            note = (f"{note}; " if note else "") + (f"{inputs.examples_file}'s examples are drawn, not trained "
                                                    "(no model): `retarget train` with --examples trains them")
        return {"prior": lambda x, t: prior.predict(x)}, "prior", shown, note
    function, snapshots, trained = model.function, model.snapshots, model.examples
    extra = inputs.same_session and inputs.examples_file is not None and not _model_has_file(inputs)
    if extra:
        from ..retargeter import session_examples

        # The model's own choice of examples (its --drop) stays; the file's examples join them.
        kept = tuple(int(n) for n in model.examples.numbers[model.examples.dropped])
        trained = session_examples(inputs.log, config, X, kept).with_dropped(inputs.drop)
        note = (f"retrained on the log's examples and {inputs.examples_file}'s with the model's prior and settings "
                f"(as `retarget train --examples {inputs.examples_file}` would)")
    elif inputs.drop:
        trained = trained.with_dropped(inputs.drop)
    if extra or inputs.drop:
        retrained = train(trained, model.prior, model.settings)
        function, snapshots = retrained.function, retrained.snapshots
    predictors: dict[str, Any] = {"final": lambda x, t: function.predict(x), "prior": lambda x, t: model.prior.predict(x)}
    if stepwise:
        if snapshots is None:
            raise RetargetError(f"{model.path}: trained in batch mode, it has no snapshots for --stepwise")
        predictors["stepwise"] = lambda x, t: stepwise_predict(model.prior, snapshots, x, t)
    if inputs.same_session:
        return predictors, "final", _example_arrays(trained), note if extra else ""
    if inputs.examples_file is not None:
        note = (f"{note}; " if note else "") + (f"the model was trained on another log: {inputs.examples_file}'s "
                                                "examples are drawn, not trained")
    return predictors, "final", shown, note


def _model_has_file(inputs: _Inputs) -> bool:
    """Whether the model was trained with this very examples file (same bytes): then it has them."""
    from ..fileio import sha256_of_file

    recorded = (inputs.model.provenance.get("options") or {}).get("examples") or {}
    return isinstance(recorded, dict) and recorded.get("sha256") == sha256_of_file(inputs.examples_file)


def _log_examples(inputs: _Inputs, X: np.ndarray) -> tuple[Any, str]:
    """The log's own examples as arrays; a log made for another robot replays without them."""
    from ..retargeter import session_examples

    try:
        return _example_arrays(session_examples(inputs.log, inputs.config, X)), ""
    except RetargetError as exc:
        return None, f"examples not shown: {exc}"


def _example_arrays(examples: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return examples.numbers, examples.times_ns, examples.targets, examples.dropped


def _drawn(primary: str, stepwise: bool) -> tuple[str, ...]:
    """Robots drawn in 3D: the primary solid, one ghost (stepwise with --stepwise, else the prior)."""
    if primary == "prior":
        return ("prior",)
    return (primary, "stepwise" if stepwise else "prior")


def _flagged(model: Any, drop: tuple[int, ...], limits: np.ndarray) -> tuple[int, ...]:
    """Example numbers the audit ("mirror", issue 5) flags among the examples trained on."""
    if model is None or not len(model.examples):
        return ()
    from ..audit import AuditInput, audit_examples, flagged_example_indices

    ex, settings = model.examples.with_dropped(drop), model.settings
    used = np.flatnonzero(ex.used & np.isfinite(ex.x).all(axis=1))
    used = used[np.argsort(ex.times_ns[used], kind="stable")]
    flags = audit_examples(AuditInput(
        joint_names=tuple(ex.joint_names), numbers=ex.numbers[used], x=ex.x[used], targets=ex.targets[used],
        prior_x=model.prior.predict(ex.x[used]), limits=limits, policy=settings.policy_object(),
        learning_rate=settings.learning_rate, regularization=settings.regularization, budget=settings.budget,
    ))
    return flagged_example_indices(flags)


@dataclass(frozen=True)
class _Suggestions:
    """Example entries at the requested times (the replayed function's values) and the retrain command.

    ``entries``: per requested time, ``(t_requested, t_frame (s), frame, {joint: rad})``; ``file`` the
    examples file to add them to; ``command`` the ``retarget train`` line that retrains with it.
    """

    function: str
    entries: tuple[tuple[float, float, int, dict[str, float]], ...]
    file: Path
    exists: bool
    command: str

    def text(self) -> str:
        action = (f"append these entries to the examples list in {self.file}" if self.exists
                  else f"save as {self.file}")
        lines = [f"# Suggested examples: the {self.function} function's joint values (rad) at the nearest frames "
                 "with arm angles.", f"# Edit the joints into the pose you want (delete the ones that are right), "
                 f"{action}, then retrain:", f"#   {self.command}"]
        lines += [] if self.exists else ["examples:"]
        for requested, t, frame, joints in self.entries:
            moved = "" if abs(t - requested) < 0.0005 else f"; asked for t={requested:g} s"
            lines.append(f"  - t: {t:.6f}  # frame {frame}{moved}")
            lines.append("    joints: {" + ", ".join(f"{name}: {value:.6f}" for name, value in joints.items()) + "}")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {
            "function": self.function, "file": str(self.file), "command": self.command,
            "examples": [{"t": round(t, 6), "requested_t": requested, "frame": frame, "joints": joints}
                         for requested, t, frame, joints in self.entries],
        }


def _suggestions(inputs: _Inputs, result: Any, times: Sequence[float], prior_only: bool) -> _Suggestions | None:
    """``--suggest-example``: the primary trajectory's raw values (as the function gives them, before
    clamping) at the frame nearest each time among the frames with arm angles."""
    if not times:
        return None
    plan = result.plan
    main = plan.main
    valid = np.flatnonzero(main.valid)
    t0 = int(plan.times_ns[0])
    frame_s = (plan.times_ns[valid] - t0) * 1e-9
    entries = []
    for requested in times:
        if not np.isfinite(requested):
            raise RetargetError(f"--suggest-example {requested}: give a time in seconds from the first frame")
        frame = int(valid[np.argmin(np.abs(frame_s - requested))])
        values = {name: float(v) for name, v in zip(plan.joint_names, main.raw[frame])}
        entries.append((float(requested), (int(plan.times_ns[frame]) - t0) * 1e-9, frame, values))
    target = inputs.examples_file or _model_examples_file(inputs.model) or Path("corrections.yaml")
    return _Suggestions(plan.primary, tuple(entries), target, is_file(target),
                        _retrain_command(inputs, target, prior_only))


def _model_examples_file(model: Any) -> Path | None:
    recorded = ((model.provenance.get("options") or {}).get("examples") or {}) if model is not None else {}
    path = recorded.get("path") if isinstance(recorded, dict) else None
    return Path(path) if path else None


def _retrain_command(inputs: _Inputs, examples_file: Path, prior_only: bool) -> str:
    """``retarget train SESSION --examples FILE`` with the model's options (config, prior, settings
    that differ from the config's defaults, its --drop, its output path)."""
    import shlex

    from ..retargeter import TrainingSettings

    parts = ["retarget", "train", str(inputs.session_path), "--examples", str(examples_file)]
    model = inputs.model
    if model is None or prior_only:
        return shlex.join(parts)
    options = model.provenance.get("options") or {}
    if options.get("config"):
        parts += ["--config", str(options["config"])]
    prior = options.get("prior")
    if isinstance(prior, str) and prior in inputs.config.priors:
        parts += ["--prior", prior]
    s, base = model.settings, TrainingSettings.from_kernel_defaults(inputs.config.kernel)
    if s.mode != base.mode:
        parts += ["--mode", s.mode]
    if s.policy != base.policy:
        parts += ["--kernel", s.policy]
    flags = (("--width", s.width, base.width), ("--curvature", s.curvature, base.curvature),
             ("--learning-rate", s.learning_rate, base.learning_rate),
             ("--regularization", s.regularization, base.regularization), ("--budget", s.budget, base.budget))
    parts += [item for flag, value, default in flags if value != default for item in (flag, f"{value:g}")]
    if s.per_joint != base.per_joint:
        parts.append("--per-joint" if s.per_joint else "--vector")
    if isinstance(options.get("user"), int):
        parts += ["--user", str(options["user"])]
    drop = sorted(set(options.get("drop") or ()) | set(inputs.drop))
    if drop:
        parts += ["--drop", ",".join(map(str, drop))]
    if Path(model.path) != DEFAULT_MODEL:
        parts += ["--out", str(model.path)]
    return shlex.join(parts)


def _with_note(result: Any, note: str) -> Any:
    from dataclasses import replace

    return replace(result, events=((0, "WARN", note),) + tuple(result.events))


# ----------------------------------------------------------------------------- output


def _payload(result: Any, out: Path, size: int, provenance: dict[str, Any]) -> dict[str, Any]:
    plan = result.plan
    return {
        "output": {"path": str(out), "size_bytes": size},
        "primary": plan.primary,
        "summary": plan.summary.as_dict(),
        "trajectories": {name: s.as_dict() for name, s in plan.summaries.items()},
        "examples": [
            {"number": int(n), "frame": int(f), "dropped": bool(d), "flagged": bool(g)}
            for n, f, d, g in zip(result.examples.numbers, result.examples.frames, result.examples.dropped,
                                  result.examples.flagged)
        ],
        "events_total": len(result.events),
        "events": [{"frame": f, "level": level, "text": text} for f, level, text in result.events[:MAX_JSON_EVENTS]],
        "provenance": provenance,
    }


def _print_summary(result: Any, out: Path, size: int, print_table: Any, json_mode: bool, inputs: str = "") -> None:
    plan = result.plan
    names = list(plan.summaries)
    s = plan.summaries

    def clamped(k: str) -> str:
        joints = s[k].clamped_joints
        return ", ".join(f"{j} ({c})" for j, c in joints.items()) or "none"

    rows = [
        ("frames (valid)", *[f"{s[k].frames} ({s[k].valid_frames})" for k in names]),
        ("duration (s)", *[f"{s[k].duration_s:.1f}" for k in names]),
        ("examples", *[str(s[k].examples) for k in names]),
        ("clamped frames", *[str(s[k].clamped_frames) for k in names]),
        ("clamped joints (frames)", *[clamped(k) for k in names]),
        ("peak joint speed (rad/s)", *[s[k].peak_speed.describe() for k in names]),
        ("  over tracked motion", *[s[k].peak_speed_tracked.describe() for k in names]),
        ("peak joint accel (rad/s^2)", *[s[k].peak_accel.describe() for k in names]),
        ("  over tracked motion", *[s[k].peak_accel_tracked.describe() for k in names]),
        (f"frames faster than {plan.summary.max_joint_speed:g} rad/s", *[_fast(s[k]) for k in names]),
    ]
    def role(k: str) -> str:
        return "solid" if k == plan.primary else "ghost" if k in result.poses else "plotted"

    title = f"replay -> {out} ({size / 1e6:.1f} MB)" + (f"; {inputs}" if inputs else "")
    print_table(title, ["", *[f"{k} ({role(k)})" for k in names]],
                rows, json_mode=json_mode)


def _fast(summary: Any) -> str:
    """``"6 (1 after a tracking gap)"``: jumps after gaps are real but not the function's doing."""
    jumps = summary.fast_frames_after_gap
    return f"{summary.fast_frames}" + (f" ({jumps} after a tracking gap)" if jumps else "")


def _markdown(result: Any, provenance: dict[str, Any]) -> str:
    s = result.plan.summary
    model = provenance["model"]
    lines = [
        f"# replay of `{provenance['session']['path']}`",
        f"- robot config: `{provenance['config']['label']}` (sha256 {provenance['config']['sha256'][:12]})",
        f"- session sha256: {provenance['session']['sha256'][:12]}",
        f"- model: `{model['path']}` (sha256 {model['sha256'][:12]})" if model else "- model: none (prior only)",
        f"- solid robot: **{result.plan.primary}**; ghosts: {', '.join(k for k in result.plan.trajectories if k != result.plan.primary) or 'none'}",
        f"- frames {s.frames} ({s.valid_frames} with arm angles), {s.duration_s:.1f} s, {s.examples} examples",
        f"- clamped frames {s.clamped_frames}; peak speed {s.peak_speed.describe()} (rad/s); "
        f"over tracked motion {s.peak_speed_tracked.describe()}; "
        f"{_fast(s)} frames faster than {s.max_joint_speed:g} rad/s",
        f"- {provenance['tool']}",
    ]
    return "\n".join(lines) + "\n"
