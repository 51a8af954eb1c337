"""`retarget compare-kernels [SESSION.mcap] --out COMPARE.rrd [--json] [--package-path DIR]`.

Trains, on the same examples (``compare.compare_session``): the prior, a sweep of fixed widths and of
fixed curvatures spanning the session's correction sizes, the fixed widths matched to the reference
curvature, a global constant offset and the batch kernel ridge solution; prints the headline rows,
the sweep with its Pareto fronts and the summary (or, with ``--json``, one JSON document on stdout
instead, provenance included) and writes the recording (``viz_compare.py``; the robot's
``package://`` meshes found in ``--package-path`` folders first, as replay finds them). With no session it runs
on the bundled ``sample_logs/herb_unnatural.mcap``. Heavy imports stay inside ``run``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, List, Optional

import numpy as np
import typer

from .. import __version__
from ..compare import (BOOTSTRAP_RESAMPLES, METHOD_DEFINITIONS, METRIC_DEFINITIONS, SENSITIVITY_LEARNING_RATES,
                       SENSITIVITY_REGULARIZATIONS)
from ..config import bundled_data_dir
from ..errors import RetargetError
from .paths import bundled_sample_fallback, is_file
from .common import (BVH_SCALE, JOINT_MAP, USER, examples_option, examples_provenance, package_path_option,
                     print_session_warnings, read_options, strict_option)
from .paths import figures_option, make_folder
from .common import XACRO_ARG

# Installed, sample_logs/ ships inside the package (config.bundled_data_dir); in a checkout it is the repository's.
BUNDLED_SAMPLE = bundled_data_dir("sample_logs") / "herb_unnatural.mcap"
DEFAULT_MODEL = Path("model.yaml")


#: Shown after the options by ``retarget compare-kernels --help`` (numpy-only import, stays fast).
EPILOG = "\n\n".join(
    ["Methods (trained on the same examples, in session order):"]
    + [f"{name}: {text}." for name, text in METHOD_DEFINITIONS.items()]
    + ["Metrics (one row per method; the JSON has the same numbers):"]
    + [f"{name}: {text}." for name, text in METRIC_DEFINITIONS.items()]
)


def run(
    session: Optional[Path] = typer.Argument(
        None, metavar="SESSION.mcap", callback=bundled_sample_fallback, help="Session log (.mcap). Default: the bundled sample_logs/herb_unnatural.mcap.",
        show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="Recording to write (.rrd); written atomically."),
    json_out: bool = typer.Option(
        False, "--json", help="Print one JSON document (every method's metrics, the sweeps, the matched rivals, the "
        "fronts, the summary, definitions and provenance) on stdout instead of the tables; notes, the summary and "
        "progress go to stderr."),
    widths: Optional[str] = typer.Option(
        None, "--widths", help="The fixed-width sweep w = 1/sigma^2 (1/rad^2): values separated by commas (1,4,16) "
        "or a log grid LOW:HIGH:COUNT (0.25:64:9). Default: the reference width times powers of 2, from 8x wider "
        "than it and than the widest width fixed curvature gives this session's corrections (c/max|a|) to 8x "
        "narrower than the narrowest (c/min|a|).",
        show_default=False),
    curvature: Optional[str] = typer.Option(
        None, "--curvatures", help="The fixed-curvature sweep c (rad/rad^2): values (1,2) or LOW:HIGH:COUNT. Default: "
        "the reference curvature times powers of 2 covering the per-term curvatures w|a| the width sweep gives this "
        "session's corrections. (--curvature, the old spelling, is accepted.)", show_default=False),
    old_curvature: Optional[str] = typer.Option(None, "--curvature", hidden=True, show_default=False),
    batch_width: Optional[float] = typer.Option(
        None, "--batch-width",
        help="Width of the batch kernel ridge baseline (1/rad^2). Default: the model's, else the config's width.",
        show_default=False),
    model: Optional[Path] = typer.Option(
        None, "--model", "-m", help="A model from `retarget train`: its session, config, prior, width and curvature "
        "are the defaults. Default: ./model.yaml when no SESSION is given and it exists.", show_default=False),
    config: Optional[str] = typer.Option(
        None, "--config", "-c", help="Robot config name (configs/NAME.yaml) or path. Default: the model's, else the "
        "robot the log names, else herb.", show_default=False),
    prior: Optional[str] = typer.Option(
        None, "--prior", help="Prior of the config (natural, unnatural, ...). Default: the model's, else the prior "
        "the log's metadata names (operator_prior), else the config's default prior.", show_default=False),
    learning_rate: Optional[float] = typer.Option(
        None, "--learning-rate", help="eta in (0, 1] for every online method. Default: the model's, else the config's.",
        show_default=False),
    regularization: Optional[float] = typer.Option(
        None, "--regularization",
        help="lambda >= 0 (online decay and batch ridge). Default: the model's, else the config's.",
        show_default=False),
    drop: Optional[str] = typer.Option(None, "--drop", help="Leave these example numbers out, e.g. 3,7."),
    examples_file: Optional[Path] = examples_option(),
    far_distance: Optional[float] = typer.Option(
        None, "--far-distance", help="rad: far-grid points lie farther than this from every example. Default: the "
        "75th percentile of the visited frames' distances to their nearest example.", show_default=False),
    resamples: int = typer.Option(
        BOOTSTRAP_RESAMPLES, "--resamples", help="Bootstrap resamples of the examples behind each interval of the "
        "matched curve (10 or more)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap resamples (the same for every curvature)."),
    sensitivity: bool = typer.Option(
        False, "--sensitivity", help="Draw the matched curve again at learning rates "
        f"{'/'.join(f'{v:g}' for v in SENSITIVITY_LEARNING_RATES)} x regularisations "
        f"{'/'.join(f'{v:g}' for v in SENSITIVITY_REGULARIZATIONS)} and name the curvature bands where the verdict "
        "flips (about 4x the time)."),
    package_path: Optional[List[Path]] = package_path_option(),
    figures: Optional[Path] = figures_option("slices through examples (figs 3/10), width vs correction (fig 4), the Pareto fronts"),
    bvh_scale: Optional[str] = BVH_SCALE,
    joint_map: Optional[str] = JOINT_MAP,
    user: Optional[int] = USER,
    strict: bool = strict_option(),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    """Compare kernel families on one session as a fair fight: sweeps of fixed widths and of fixed
    curvatures extended until both plateau, and for every curvature the fixed widths matched to it
    (same achieved curvature, same filtered peak offset acceleration): the visited-error difference
    with bootstrap intervals over the examples and a verdict per curvature band; a global offset and
    batch ridge; the Pareto fronts."""
    from ..compare import (CURVE_COLUMNS, SWEEP_COLUMNS, TABLE_COLUMNS, compare_session, curve_rows, headline_labels,
                           metrics_json, sensitivity_columns, sensitivity_rows, sensitivity_settings, sweep_rows,
                           table_rows)
    from ..console import config_label, console, emit_json, print_table, progress
    from .common import load_inputs
    from .paths import check_output

    check_output(out, "--out", "compare.rrd")
    if figures is not None:
        make_folder(figures, "--figures")
    if resamples < 10:
        raise RetargetError(f"--resamples must be 10 or more, got {resamples}")
    if seed < 0:
        raise RetargetError(f"--seed must be >= 0, got {seed}")
    say = console(json_out)
    config_option = config
    path, config, prior, trained_with = _defaults_from_model(model, session, config, prior)
    if trained_with is not None:  # the model's --examples file and --user are the defaults too
        examples_file, user = _trained_examples_and_user(model, path, examples_file, user, say)
    if old_curvature is not None and curvature is not None:
        raise RetargetError("--curvature and --curvatures: give the sweep once, as --curvatures")
    width_list = _numbers(widths, "--widths")
    curvature_list = _numbers(curvature if old_curvature is None else old_curvature, "--curvatures")
    if old_curvature is not None:  # lists are plural in every command (--widths, --curvatures, --seeds)
        say.print("note: --curvature is now --curvatures (the old spelling still works)", markup=False)
    try:
        inputs = load_inputs(path, config, prior, drop, examples_file, options=read_options(bvh_scale, user, joint_map), strict=strict)
    except RetargetError as exc:
        if config_option is None and trained_with is not None and _names_config_joints(str(exc), config):
            # The config came from the model: say so, or a joint-name mismatch reads as a mystery.
            raise RetargetError(f"{exc} (config {Path(str(config)).stem} is the model's; pass --config, "
                                "or a model trained for this log's robot)") from None
        raise
    print_session_warnings(inputs.session)
    base = _base_settings(inputs.config.kernel, trained_with, learning_rate, regularization)
    if far_distance is not None and not (np.isfinite(far_distance) and far_distance > 0):
        raise RetargetError(f"--far-distance must be a finite number > 0, got {far_distance!r}")
    ex = inputs.examples
    if not len(ex):
        from .common import no_examples_error

        raise no_examples_error(path, inputs.session, "to compare kernels on")
    problem, used = build_problem(inputs, base, far_distance)
    others = tuple(pair for pair in sensitivity_settings()
                   if pair != (base.learning_rate, base.regularization)) if sensitivity else ()
    result = compare_session(problem, base.width, base.curvature, width_list or None, curvature_list or None,
                             batch_width or base.width,
                             lambda items: progress(items, len(items), "training and measuring", json_out),
                             resamples=resamples, seed=seed, sensitivity=others)
    for note in inputs.angle_notes:
        say.print(f"note: {note}")
    left_out = ex.numbers[ex.used & ~np.isfinite(ex.x).all(axis=1)]
    if left_out.size:  # the title's example count would otherwise drop them without a word
        say.print(f"note: example(s) {','.join(map(str, left_out.tolist()))} left out: the operator's arm angles "
                  "are undefined at their frames", markup=False)
    # trained_with is set exactly when a model supplied the defaults (--model, else ./model.yaml).
    from_model = f"model {model or DEFAULT_MODEL}, " if trained_with is not None else ""
    title = (f"compare-kernels: {path.name}, config {config_label(inputs.config)}, {from_model}{used.size} examples, "
             f"prior {inputs.prior.name}; far grid "
             f"{result.far_frames.size} points beyond {result.far_distance:.2f} rad of every example")
    provenance = _provenance(inputs, path)
    report = _audit(inputs, base)
    # With --json no table is printed (console.print_table): stdout carries the JSON alone.
    print_table(title + "; headline rows", TABLE_COLUMNS, table_rows(result, headline_labels(result)),
                json_mode=json_out)
    print_table(f"sweeps: {len(result.grid.widths)} widths, {len(result.grid.curvatures)} curvatures, "
                "matched rivals; fronts: err = visited_error, far = far_change against curv = max_curvature, "
                "acc = peak_offset_acceleration_filtered", SWEEP_COLUMNS, sweep_rows(result), json_mode=json_out)
    if result.curve is not None:
        print_table(f"matched curve: visited error of fixed curvature c minus the fixed width matched to it, "
                    f"{result.curve.confidence:.0%} bootstrap interval over the {len(result.problem.example_x)} "
                    f"examples ({result.curve.resamples} resamples, seed {result.curve.seed})", CURVE_COLUMNS,
                    curve_rows(result.curve), json_mode=json_out)
    if result.sensitivity:
        curves = (result.curve, *result.sensitivity)
        for role in ("matched-curvature", "matched-acceleration"):
            print_table(f"sensitivity: verdict against the width matched on {role.split('-')[1]} per setting",
                        sensitivity_columns(curves), sensitivity_rows(curves, role), json_mode=json_out)
    say.print(result.summary, markup=False)
    _write_recording(out, result, inputs, np.isin(ex.numbers[used], report.flagged), provenance,
                     tuple(package_path or ()))
    if figures is not None:  # matplotlib is imported only when figures are asked for
        from .. import viz_figures

        viz_figures.write_compare_figures(figures, result)
    if json_out:
        emit_json({**provenance, "title": title, **metrics_json(result), "audit": report.as_dict(),
                   "recording": str(out)})
    say.print(f"wrote {out}")


def build_problem(inputs: Any, base: Any, far_distance: float | None = None) -> tuple[Any, np.ndarray]:
    """The ``compare.ComparisonInput`` of a loaded session (``common.load_inputs``) under training
    settings ``base`` (``retargeter.TrainingSettings``), and the indices of the examples it uses (the
    used ones with defined arm angles, in time order). The README's numbers are made the same way."""
    from ..compare import ComparisonInput, LearnerSettings

    settings = LearnerSettings(learning_rate=base.learning_rate, regularization=base.regularization,
                               max_width=base.max_width, min_width=base.min_width, per_joint=base.per_joint)
    ex = inputs.examples
    used = np.flatnonzero(ex.used & np.isfinite(ex.x).all(axis=1))
    used = used[np.argsort(ex.times_ns[used], kind="stable")]
    if used.size == 0:
        raise RetargetError(f"{inputs.path}: the session has no usable examples to compare kernels on")
    problem = ComparisonInput(
        joint_names=tuple(inputs.config.arm_joints), prior=inputs.prior, example_x=ex.x[used],
        example_targets=ex.targets[used], example_indices=ex.numbers[used], frames_x=inputs.angles,
        times_ns=inputs.session.times_ns, limits=inputs.limits, intended=inputs.intended,
        settings=settings, far_distance=far_distance,
    )
    return problem, used


def _trained_examples_and_user(model: Path | None, session: Path, examples_file: Path | None, user: int | None,
                               say: Any) -> tuple[Path | None, int | None]:
    """``--examples`` and ``--user``, else those the model was trained with (train's provenance
    options) when it was trained on this session and the file is unchanged (same SHA-256)."""
    from ..fileio import sha256_of_file
    from ..model_io import load_model

    loaded = load_model(model or DEFAULT_MODEL)
    options = loaded.provenance.get("options") or {}
    source = (loaded.provenance.get("source_log") or {}).get("sha256")
    if source not in (None, sha256_of_file(session)):
        return examples_file, user
    recorded = options.get("examples")
    if examples_file is None and isinstance(recorded, dict) and recorded.get("path"):
        candidate = Path(recorded["path"])
        if is_file(candidate) and sha256_of_file(candidate) == recorded.get("sha256"):
            examples_file = candidate
            say.print(f"note: examples of {candidate} as the model was trained with them (pass --examples to change)",
                      markup=False, highlight=False)
        else:
            say.print(f"note: the model was trained with examples file {candidate}, which is missing or changed: "
                      "not used (pass --examples)", markup=False, highlight=False)
    if user is None and isinstance(options.get("user"), int) and not isinstance(options.get("user"), bool):
        user = int(options["user"])
    return examples_file, user


def _names_config_joints(message: str, config: str | None) -> bool:
    """Whether an error lists the config's joints as the valid ones (a log of another robot)."""
    from ..config import load_robot_config

    try:
        joints = load_robot_config(config or "herb").arm_joints
    except RetargetError:
        return False
    return f"valid: {', '.join(joints)}" in message


def _defaults_from_model(model: Path | None, session: Path | None, config: str | None,
                         prior: str | None) -> tuple[Path, str | None, str | None, Any]:
    """Session, config, prior and training settings: the options, else the model's (``--model`` or
    ./model.yaml when no SESSION is given), else the bundled unnatural-prior sample with the log's
    robot and prior and the config's kernel defaults (settings None)."""
    if model is None and session is None and DEFAULT_MODEL.is_file():
        model = DEFAULT_MODEL
    if model is None:
        return session or BUNDLED_SAMPLE, config, prior, None
    from ..model_io import load_model

    from .paths import check_input

    check_input(model, "model file", "--model")
    loaded = load_model(model)
    if session is None:
        source = loaded.provenance.get("source_log") or {}
        found = [Path(p) for p in (source.get("path"), source.get("absolute")) if p and is_file(p)]
        if not found:
            raise RetargetError(f"{model}: the session it was trained on ({source.get('path')}) is not here; "
                                "pass SESSION.mcap")
        session = found[0]
    if config is None:
        config = loaded.robot.config_path if is_file(loaded.robot.config_path) else loaded.robot.name
    if prior is None and getattr(loaded.prior, "name", None):
        from ..priors import LinearPrior

        if not isinstance(loaded.prior, LinearPrior):  # a model used as prior (train --prior MODEL.yaml)
            raise RetargetError(
                f"{model}: its prior is another model ({loaded.prior.name}); compare-kernels trains on a "
                "config prior: pass --prior with one of the config's priors (e.g. --prior unnatural)")
        prior = loaded.prior.name  # a config prior by name
    return session, config, prior, loaded.settings


def _numbers(text: str | None, option: str) -> tuple[float, ...]:
    """``"1,4,16"`` -> values; ``"0.25:64:9"`` -> 9 log-spaced values from 0.25 to 64 (4 significant digits)."""
    if not text:
        return ()
    if ":" in text:
        parts = text.split(":")
        try:
            low, high, count = float(parts[0]), float(parts[1]), int(parts[2])
            if len(parts) != 3:
                raise ValueError
        except (ValueError, IndexError):
            raise RetargetError(f"{option} {text!r}: a log grid is LOW:HIGH:COUNT, e.g. 0.25:64:9") from None
        if not (np.isfinite(low) and np.isfinite(high) and 0 < low <= high and count >= 1):
            raise RetargetError(f"{option} {text!r}: a log grid needs 0 < LOW <= HIGH and COUNT >= 1")
        return tuple(float(f"{v:.4g}") for v in np.geomspace(low, high, count))
    try:
        values = tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise RetargetError(f"{option} {text!r}: give numbers separated by commas, e.g. 1,4,16") from None
    bad = [v for v in values if not (np.isfinite(v) and v > 0)]
    if bad:
        raise RetargetError(f"{option}: every value must be a finite number > 0, got {bad[0]!r}")
    return values


def _base_settings(kernel: Any, trained_with: Any, learning_rate: float | None, regularization: float | None) -> Any:
    """The model's training settings (else the config's kernel defaults) with the options applied, validated."""
    from dataclasses import replace

    from ..retargeter import TrainingSettings

    if trained_with is None:
        return TrainingSettings.from_kernel_defaults(kernel, learning_rate=learning_rate, regularization=regularization)
    options = (("learning_rate", learning_rate), ("regularization", regularization))
    overrides = {k: v for k, v in options if v is not None}
    return replace(trained_with, **overrides)


def _provenance(inputs: Any, path: Path) -> dict[str, Any]:
    from ..console import config_label

    return {
        "tool": f"retarget {__version__}",
        "config": {"name": inputs.config.name, "path": str(inputs.config.path), "sha256": inputs.config.sha256,
                   "label": config_label(inputs.config)},
        "session": {"path": str(path), "sha256": inputs.sha256},
        "examples_file": examples_provenance(inputs.examples_file),
        "prior": inputs.prior.name,
        "arm_angle_notes": list(inputs.angle_notes),
    }


def _audit(inputs: Any, settings: Any) -> Any:
    """The example audit under the base settings (its flagged examples get their own colour)."""
    from ..audit import audit_training

    return audit_training(inputs.examples, inputs.prior, settings, inputs.limits, inputs.angles, inputs.intended)


def _write_recording(out: Path, result: Any, inputs: Any, flagged: np.ndarray, provenance: dict[str, Any],
                     package_paths: tuple[Path, ...] = ()) -> None:
    from .. import viz, viz_compare
    from ..compare import correction_sizes, example_slices, kernel_reach, stepwise_slices
    from ..config import OPERATOR_ANGLES
    from ..console import stderr
    from ..robot import load_robot, load_visuals

    from ..compare import headline_labels

    robot = load_robot(inputs.config)
    loaded = load_visuals(robot, package_paths)  # package://: --package-path, ROS_PACKAGE_PATH, the URDF's package
    for warning in loaded.warnings:
        stderr.print(f"warning: {warning}", markup=False, highlight=False, soft_wrap=True)
    geometry, _ = viz.geometry_from_visuals(loaded.visuals)
    # The per-function views show the headline methods; every sweep point is on the fronts' scatter.
    shown = set(headline_labels(result))
    drawn = [m for m in result.methods if m.spec.label in shown]
    methods = tuple((m.spec.label, m.spec.slug) for m in drawn if m.spec.kind != "prior")
    corrections = {}
    for m in drawn:
        if m.learner is not None:
            size = correction_sizes(m.learner)
            corrections[m.spec.slug] = (size, kernel_reach(m.learner, m.spec.kind, size.size), m.spec.curvature)
    index = {int(n): i for i, n in enumerate(inputs.examples.numbers)}
    example_times = np.array([inputs.examples.times_ns[index[int(n)]] for n in result.problem.example_indices],
                             dtype=np.int64)
    ghosts, series = [], {}
    for m in drawn:
        Q = result.trajectories[m.spec.label]
        series[m.spec.slug] = Q
        frames = np.flatnonzero(np.isfinite(Q).all(axis=1))
        translations, quaternions = robot.link_translations_quaternions(Q[frames])
        ghosts.append(viz_compare.GhostTrack(m.spec.slug, frames, translations, quaternions))
    scene = viz_compare.CompareScene(
        times_ns=inputs.session.times_ns, joint_names=tuple(inputs.config.arm_joints), angle_names=OPERATOR_ANGLES,
        methods=methods, example_numbers=result.problem.example_indices, example_x=result.problem.example_x,
        example_targets=result.problem.example_targets, flagged=flagged,
        slices=example_slices(result, labels=shown), arriving=stepwise_slices(result, labels=shown), corrections=corrections, series=series, intended=inputs.intended,
        link_names=robot.link_names, geometry=geometry, ghosts=tuple(ghosts),
        robot_pose=(robot.body_from_base[:3, :3], robot.body_from_base[:3, 3]),
        markdown=_markdown(result, methods, provenance), example_times_ns=example_times,
        fronts=_front_plots(result), summary=result.summary, limits=inputs.limits,
    )
    viz_compare.write_compare(out, scene, viz.recording_id("compare", provenance["session"]["sha256"],
                                                          repr([m[0] for m in methods])))


def _front_plots(result: Any) -> tuple[Any, ...]:
    """The recording's front scatter plots, one per ``compare.FRONT_PLANES`` plane."""
    from ..compare import METRIC_UNITS, METRIC_WORDS, front_points
    from ..viz_compare import FrontPlot

    by_label = {m.label: m for m in result.metrics}
    marked = [by_label[result.headline[role]] for role in ("fixed-curvature", "matched-curvature",
                                                           "matched-acceleration", "first-kernel")
              if result.headline.get(role) in by_label]
    plots = []
    from ..compare import FRONT_PLANES

    for y, x in FRONT_PLANES:
        marks = tuple((m.label, float(getattr(m, x)), float(getattr(m, y))) for m in marked
                      if getattr(m, x) is not None and getattr(m, y) is not None)
        plots.append(FrontPlot(f"{y}_vs_{x}", f"{METRIC_WORDS[x]} ({METRIC_UNITS[x]})",
                               f"{METRIC_WORDS[y]} ({METRIC_UNITS[y]})", front_points(result.metrics, y, x), marks))
    return tuple(plots)


def _markdown(result: Any, methods: tuple[tuple[str, str], ...], provenance: dict[str, Any]) -> str:
    """The metrics tab: summary, headline rows and sweep as narrow tables (a wide one is cut off)."""
    from ..compare import METRIC_DEFINITIONS, SWEEP_COLUMNS, TABLE_COLUMNS, headline_labels, sweep_rows, table_rows
    from ..console import format_value
    from ..viz_compare import legend_markdown

    def table(columns: tuple[str, ...], rows: list[list[Any]]) -> list[str]:
        return (["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
                + ["| " + " | ".join(format_value(v).replace("|", "\\|") for v in row) + " |" for row in rows])

    rows = table_rows(result, headline_labels(result))
    first, second = TABLE_COLUMNS[:6], (TABLE_COLUMNS[0],) + TABLE_COLUMNS[6:]
    lines = [f"# compare-kernels: {Path(provenance['session']['path']).name}", "", result.summary, "",
             "## Headline rows", ""]
    lines += table(first, [row[:6] for row in rows]) + [""]
    lines += table(second, [row[:1] + row[6:] for row in rows])
    lines += ["", "## Sweeps and fronts", ""] + table(SWEEP_COLUMNS, sweep_rows(result))
    if result.curve is not None:
        from ..compare import CURVE_COLUMNS, curve_rows

        lines += ["", "## Matched curve", "", "Visited error of fixed curvature c minus the fixed width matched to it, "
                  f"{result.curve.confidence:.0%} BCa bootstrap interval over the examples "
                  f"({result.curve.resamples} resamples):", ""] + table(CURVE_COLUMNS, curve_rows(result.curve))
    lines += ["", "## Definitions", ""] + [f"- **{k}**: {v}" for k, v in METRIC_DEFINITIONS.items()]
    lines += ["", "## Colours", "", legend_markdown(methods), "",
              f"{provenance['tool']}, config {provenance['config']['label']} ({provenance['config']['sha256'][:12]}), "
              f"session sha256 {provenance['session']['sha256'][:12]}"]
    return "\n".join(lines)
