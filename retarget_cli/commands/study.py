"""`retarget study`: the paper's user study with simulated operators (tables, JSON, recording).

Parses options and delegates: the simulation is ``retarget_cli.study``, the statistics
``retarget_cli.study_stats``, the recording ``retarget_cli.viz_study``. Heavy imports (yourdfpy via
``robot.load_robot``, rerun via ``viz_study``, scipy via the statistics) happen inside ``run``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Optional, List

import typer

from .. import __version__
from ..errors import RetargetError
from .paths import figures_option
from .common import XACRO_ARG

KERNEL_CHOICES = ("fixed-width", "fixed-curvature", "both")
TABLE_MARGINS = (0.0, 0.05, 0.10)  # printed; the JSON has every margin 0..10%
MAX_SEEDS = 1000


def run(
    config: str = typer.Option("herb", "--config", "-c", help="Robot config name (configs/NAME.yaml) or path; it must define priors 'natural' (NP) and 'unnatural' (UP)."),
    users: int = typer.Option(6, "--users", help="Number of simulated operators (>= 2; the paper had 6)."),
    attempts: int = typer.Option(3, "--attempts", help="Grasping attempts per operator and condition (>= 1)."),
    seed_text: str = typer.Option("0", "--seed", metavar="N", help="Seed of the whole study: the same seed gives the same study (one whole number; many: --seeds)."),
    seeds: Optional[str] = typer.Option(None, "--seeds", help="Run many studies, e.g. 0-19 or 0,3,7-9, and report distributions over them (the recording shows the first).", show_default=False),
    kernel: str = typer.Option("both", "--kernel", help="Kernel policy of the training: fixed-width, fixed-curvature or both (side by side, the same operators)."),
    width: Optional[float] = typer.Option(None, "--width", help="Fixed-width w (1/rad^2). Default: matched to the curvature, w = c / ||UP - NP offset|| (the first UP correction's fixed-curvature width).", show_default=False),
    curvature: Optional[float] = typer.Option(None, "--curvature", help="Fixed-curvature c (rad/rad^2). Default: the robot config's kernel.curvature.", show_default=False),
    params: Optional[Path] = typer.Option(None, "--params", help="YAML of operator and task assumptions over configs/study/default.yaml (same sections; keys left out keep the defaults).", show_default=False),
    out: Path = typer.Option(Path("study.rrd"), "--out", "-o", help="Recording to write (.rrd): every user's training paths and examples, reaches, condition results."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON document on stdout instead of the tables (progress and notes go to stderr)."),
    figures: Optional[Path] = figures_option("success and time per condition with intervals (fig 6), of the first seed"),
    xacro_arg: Optional[List[str]] = XACRO_ARG,
) -> None:
    """Simulate operators training NP and UP, then grasping a bottle on a table in four conditions.

    Every kernel policy meets the same operators, noise and trials (common random numbers). Success
    rates carry Wilson intervals; UP trained against NP is tested for non-inferiority by an exact
    paired sign-flip test (and the paper's paired t-test beside it).
    """
    import numpy as np

    from .. import study as sim
    from ..config import load_robot_config
    from ..console import config_label, console, emit_json
    from ..robot import load_robot
    from ..study_config import load_study_parameters
    from .paths import check_input, check_output, make_folder

    kernels = _kernels(kernel)
    if users < 2:
        raise RetargetError(f"--users must be at least 2 for the statistics (got {users})")
    if attempts < 1:
        raise RetargetError(f"--attempts must be at least 1 (got {attempts})")
    seed = _one_seed(seed_text)
    seed_list = parse_seeds(seeds) if seeds is not None else (seed,)
    for option, value in (("--width", width), ("--curvature", curvature)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise RetargetError(f"{option} must be a number > 0 (got {value})")
    if params is not None:
        check_input(params, "study parameter file", "--params")
    check_output(out, "--out", "study.rrd")  # checked before minutes of simulation, not after
    if figures is not None:
        make_folder(figures, "--figures")
    study_params = load_study_parameters(params)
    if width is not None or curvature is not None:
        from dataclasses import replace

        study_params = replace(study_params, width=width if width is not None else study_params.width,
                               curvature=curvature if curvature is not None else study_params.curvature)
    robot_config = load_robot_config(config)
    missing = [p for p in sim.PRIORS if p not in robot_config.priors]
    if missing:
        raise RetargetError(f"{robot_config.path}: the study needs prior {missing[0]!r}; valid: {', '.join(robot_config.priors)}")
    notes = console(json_out)
    started = time.perf_counter()
    kin = sim.Kinematics.of_robot(load_robot(robot_config), study_params)
    studies = sim.run_studies(robot_config, kin, users=users, attempts=attempts, seeds=seed_list, kernels=kernels,
                              on_stage=lambda stage: notes.print(f"[dim]{stage}...[/dim]"),
                              record_paths=True)
    analyses = [sim.analyse(d) for d in studies]
    elapsed = time.perf_counter() - started
    data, first = studies[0], analyses[0]
    tables = _tables(data, first)
    summaries = None
    if len(studies) > 1:
        summaries = sim.summarise_seeds(studies, analyses)
        tables = _seed_tables(summaries, _kernel_difference(summaries)) + tables
    if not json_out:
        for title, columns, rows in tables:
            _print(title, columns, rows, False)
    provenance = {
        "tool": f"retarget {__version__}", "command": "study", "config": robot_config.name,
        "config_path": str(robot_config.path), "config_label": config_label(robot_config),
        "config_sha256": robot_config.sha256,
        "options": {"users": users, "attempts": attempts,
                    **({"seeds": _seed_text(seed_list)} if len(seed_list) > 1 else {"seed": seed_list[0]}),
                    "kernel": kernel, "width": data.width, "curvature": data.curvature},
        "kernel_rule": data.kernel_rule,
        "params_file": str(params) if params is not None else "configs/study/default.yaml",
        "source_log": None,
    }
    _write_recording(out, data, first, kin, robot_config, tables, sim, provenance)
    if figures is not None:  # matplotlib is imported only when figures are asked for
        from .. import viz_figures

        viz_figures.write_study_figures(figures, sim.to_json(data, first))
    if json_out:
        payload = sim.to_json(data, first)
        if summaries is not None:
            payload = {"seeds": sim.seeds_to_json(summaries, _kernel_difference(summaries)), "first_seed": payload}
        payload["provenance"] = provenance
        emit_json(payload)
    notes.print(f"study: config {config_label(robot_config)}, "
                f"{users} operators x {attempts} attempts x {len(sim.CONDITIONS)} conditions, "
                f"kernels {', '.join(kernels)} (w = {data.width:.3g}, c = {data.curvature:.3g}; {data.kernel_rule}), "
                + (f"seeds {_seed_text(seed_list)}" if len(seed_list) > 1 else f"seed {seed_list[0]}")
                + f": {elapsed:.1f} s; recording {out}")


def _one_seed(text: str) -> int:
    """``--seed``: one whole number >= 0 (numpy's SeedSequence takes no negative seeds); a range or a
    list is what ``--seeds`` takes, and the error says so."""
    try:
        value = int(text.strip())
    except ValueError:
        value = None
    if value is None or value < 0:
        many = "-" in text.strip()[1:] or "," in text
        hint = f"; to run many studies use --seeds {text.strip()}" if many else ""
        raise RetargetError(f"--seed must be a whole number >= 0, got {text!r}{hint}")
    return value


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-19"``, ``"0,3,7-9"`` -> seeds in the order given, without repeats (one-line errors)."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                low, high = (int(v) for v in part.split("-", 1))
                values = list(range(low, high + 1))
                if low > high:
                    raise ValueError
            else:
                values = [int(part)]
        except ValueError:
            raise RetargetError(f"--seeds {text!r}: {part!r} is not a seed or a range low-high of whole numbers >= 0") from None
        if any(v < 0 for v in values):
            raise RetargetError(f"--seeds {text!r}: seeds must be >= 0")
        out += [v for v in values if v not in out]
    if not out:
        raise RetargetError(f"--seeds {text!r}: no seeds")
    if len(out) > MAX_SEEDS:
        raise RetargetError(f"--seeds {text!r}: {len(out)} seeds; at most {MAX_SEEDS}")
    return tuple(out)


def _seed_text(seeds: tuple[int, ...]) -> str:
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(str(s) for s in seeds)


def _kernel_difference(summaries) -> dict[str, Any] | None:
    """UP-trained success of fixed curvature minus fixed width, paired by seed (common random numbers)."""
    from ..study_stats import paired_comparison

    by = {s.kernel: s for s in summaries}
    if set(by) != {"fixed-width", "fixed-curvature"}:
        return None
    a, b = by["fixed-curvature"].success["UP trained"], by["fixed-width"].success["UP trained"]
    pc = paired_comparison(a, b, "fixed-curvature", "fixed-width", lower_is_better=False)
    return {"metric": "UP trained success, fixed-curvature minus fixed-width (points), paired by seed",
            "median_difference_points": 100 * pc.median_difference,
            "ci_points": [100 * pc.ci[0], 100 * pc.ci[1]], "ci_level": pc.ci_level,
            "mean_difference_points": float(100 * (a - b).mean()),
            "fixed_curvature_better": pc.a_better, "fixed_width_better": pc.b_better, "ties": pc.n - pc.n_nonzero,
            "sign_test_p": pc.sign_test_p, "wilcoxon_p": pc.wilcoxon_p}


def _seed_tables(summaries, difference) -> list[tuple[str, list[str], list[list[Any]]]]:
    import numpy as np

    from .. import study as sim

    def rng(values, scale=100.0, sign=False):
        d = sim.SeedSummary.describe(values)
        f = "+.1f" if sign else ".1f"
        return f"{scale * d['median']:{f}} [{scale * d['min']:{f}}, {scale * d['max']:{f}}]"

    n = len(summaries[0].seeds)
    rows = []
    for s in summaries:
        rows.append([s.kernel] + [rng(s.success[c]) for c in sim.CONDITIONS]
                    + [rng(s.training_effect, sign=True), rng(s.prior_effect, sign=True),
                       rng(s.up_trained_minus_np, sign=True), rng(s.up_examples_mean, 1.0),
                       f"{100 * s.non_inferior_exact.mean():.0f}%", f"{100 * s.non_inferior_t.mean():.0f}%"])
    tables = [(f"Over {n} seeds: median [min, max] per seed (success %, effects in points)",
               ["kernel"] + [f"{c} %" for c in sim.CONDITIONS]
               + ["training effect", "prior effect", "UP trained - NP", "UP examples (mean/user)",
                  "NI at 10% (exact)", "NI at 10% (t)"], rows)]
    if difference is not None:
        tables.append(("Fixed curvature minus fixed width, UP trained success, paired by seed (same operators)",
                       ["median diff (points)", f"{100 * difference['ci_level']:.0f}% interval", "mean diff",
                        "curvature better / width better / ties", "sign test p", "Wilcoxon p"],
                       [[f"{difference['median_difference_points']:+.1f}",
                         f"[{difference['ci_points'][0]:+.1f}, {difference['ci_points'][1]:+.1f}]",
                         f"{difference['mean_difference_points']:+.1f}",
                         f"{difference['fixed_curvature_better']} / {difference['fixed_width_better']} / {difference['ties']}",
                         f"{difference['sign_test_p']:.3g}",
                         "-" if not np.isfinite(difference['wilcoxon_p']) else f"{difference['wilcoxon_p']:.3g}"]]))
    return tables


def _kernels(kernel: str) -> tuple[str, ...]:
    if kernel not in KERNEL_CHOICES:
        raise RetargetError(f"--kernel {kernel!r} is not a policy; valid: {', '.join(KERNEL_CHOICES)}")
    return ("fixed-width", "fixed-curvature") if kernel == "both" else (kernel,)


def _print(title: str, columns: list[str], rows: list[list[Any]], json_mode: bool) -> None:
    from rich.markup import escape

    from ..console import print_table

    # Titles hold "[min, max]" and "[Wilson 95%]": escaped, or rich reads them as markup and drops them.
    # A row is named by its kernel and its condition (effect, reference): both repeat in every piece.
    keys = 2 if len(columns) > 2 and columns[0] == "kernel" and columns[1] in ("condition", "effect", "vs") else 1
    print_table(escape(title), [escape(c) for c in columns], [[escape(v) if isinstance(v, str) else v for v in row]
                                                              for row in rows], json_mode=json_mode, keys=keys)


def _pct(value: float) -> str:
    import numpy as np

    return "-" if not np.isfinite(value) else f"{100 * value:.1f}"


def _interval(mi, scale: float = 1.0, digits: int = 1) -> str:
    import numpy as np

    if not np.isfinite(mi.mean):
        return "-"
    ci = "" if not np.isfinite(mi.low) else f" [{scale * mi.low:.{digits}f}, {scale * mi.high:.{digits}f}]"
    return f"{scale * mi.mean:.{digits}f}{ci}"


def _tables(data, analyses) -> list[tuple[str, list[str], list[list[Any]]]]:
    """Every printed table as (title, columns, rows); also embedded in the recording's summary."""
    import numpy as np

    from .. import study as sim
    from ..study_stats import paper_checks

    tables = []
    ops = data.operators
    cols = ["user", "proprioception", "leniency (rad)", "unfocus sd (rad)", "patience (s)"]
    for a in analyses:
        cols += [f"NP ex. {a.kernel}", f"UP ex. {a.kernel}"]
    rows = []
    for op in ops:
        row: list[Any] = [op.index + 1, "poor" if op.poor_proprioception else "normal", f"{op.leniency:.2f}",
                          f"{op.unfocus_sd:.2f}", f"{op.patience_s:.0f}"]
        for a in analyses:
            np_run = data.training[(a.kernel, sim.PRIORS[0])][op.index]
            up_run = data.training[(a.kernel, sim.PRIORS[1])][op.index]
            row += [f"{np_run.n_examples} ({np_run.stop_reason})", f"{up_run.n_examples} ({up_run.stop_reason})"]
        rows.append(row)
    tables.append(("Training: examples per simulated operator (why it stopped)", cols, rows))

    rows = []
    for a in analyses:
        for c in sim.CONDITIONS:
            o = a.outcomes[c] if a.outcomes else {}
            rows.append([a.kernel, c, _interval(a.success[c], 100.0), _interval(a.time_s[c])]
                        + [_pct(o.get(name, float("nan"))) for name in sim.OUTCOMES[1:]])
    tables.append(("Conditions: success % of attempts [Wilson 95%], time of successful grasps (s) [t 95%], failures % of attempts",
                   ["kernel", "condition", "success %", "time (s)"] + [f"{name} %" for name in sim.OUTCOMES[1:]], rows))

    rows = []
    for a in analyses:
        for e in a.anova.effects:
            f = "undefined" if not np.isfinite(e.f) else f"F({e.df:.0f},{e.df_error:.0f}) = {e.f:.2f}"
            p = "-" if not np.isfinite(e.p) else f"{e.p:.3g}"
            rows.append([a.kernel, e.name, f, p, f"{e.partial_eta_sq:.2f}" if np.isfinite(e.partial_eta_sq) else "-", e.note])
    tables.append(("Repeated-measures ANOVA on per-user success (prior quality x training)",
                   ["kernel", "effect", "F", "p", "partial eta^2", "note"], rows))

    rows = []
    for a in analyses:
        for ni, ex in zip(a.non_inferiority, a.exact or (None, None)):
            ps = dict(zip(ni.margins, ni.p_values))
            rows.append([a.kernel, ni.reference, f"{100 * ni.mean_difference:+.1f}"]
                        + ([f"{ex.p_value(m):.3g}" for m in TABLE_MARGINS] + ["yes" if ex.non_inferior(0.10) else "no"]
                           if ex is not None else ["-"] * 4)
                        + [_p(ps[0.10]), _signed(100 * ni.lower_bound_95), "yes" if ni.non_inferior(0.10) else "no"])
    n = len(ops)
    tables.append((f"Non-inferiority of UP trained (paired per user; H0: worse by the margin m). Exact sign-flip test over "
                   f"2^{n} = {2 ** n} arrangements (smallest possible p {1 / 2 ** n:.3g}), then the paper's one-tailed t",
                   ["kernel", "vs", "diff (points)"] + [f"exact p m={100 * m:.0f}%" for m in TABLE_MARGINS]
                   + ["NI at 10% (exact)", "t p m=10%", "t lower 95% (one-sided)", "NI at 10% (t)"], rows))

    rows = []
    for a in analyses:
        up, npx = a.examples["UP trained"], a.examples["NP trained"]
        rows.append([a.kernel, f"{up.mean():.1f} ({up.min()}-{up.max()})", f"{npx.mean():.1f} ({npx.min()}-{npx.max()})",
                     ", ".join(f"{k} {v}" for k, v in a.stop_reasons["UP trained"].items() if v),
                     f"{a.unfocused_correction['UP trained']:.2f}",
                     _interval(a.success["UP trained"], 100.0), _interval(a.success["NP trained"], 100.0)])
    tables.append((f"Kernel policies side by side (w = {data.width:.3g} 1/rad^2, c = {data.curvature:.3g} rad/rad^2: "
                   f"{data.kernel_rule})",
                   ["kernel", "UP examples mean (range)", "NP examples mean (range)", "UP stop reasons",
                    "UP unfocused corr. (rad)", "UP trained success %", "NP trained success %"], rows))

    paper = sim.PAPER
    rows = [["users x attempts", f"{paper['users']} x {paper['attempts']}",
             *[f"{len(ops)} x {data.targets.shape[1]}" for _ in analyses]],
            ["UP examples per user", paper["up_examples"],
             *[f"{a.examples['UP trained'].min()} to {a.examples['UP trained'].max()}, mean {a.examples['UP trained'].mean():.1f}" for a in analyses]],
            ["success NP / NP trained / UP / UP trained (%)", "not reported per condition",
             *[" / ".join(f"{100 * a.success[c].mean:.0f}" for c in sim.CONDITIONS) for a in analyses]],
            ["training effect (points)", f"about +{paper['training_effect_points']:.0f}", *[f"{100 * a.training_effect:+.1f}" for a in analyses]],
            ["prior quality effect (points)", f"about +{paper['prior_effect_points']:.0f}", *[f"{100 * a.prior_effect:+.1f}" for a in analyses]],
            ["UP trained - NP (points)", f"{paper['up_trained_minus_np_points']:+.1f} (implied)",
             *[f"{100 * a.non_inferiority[0].mean_difference:+.1f}" for a in analyses]],
            ["UP trained non-inferior to NP at 10%", f"yes (p = {paper['non_inferiority_p']})",
             *[f"{'yes' if a.headline.non_inferior(0.10) else 'no'} (exact p = {a.headline.p_value(0.10):.3g})"
               for a in analyses]]]
    tables.append(("Simulation next to the paper (the simulation is a model, not the paper's data)",
                   ["quantity", "paper"] + [f"simulation, {a.kernel}" for a in analyses], rows))
    checks = paper_checks(users=paper["users"], p_reported=paper["non_inferiority_p"],
                          df_reported=paper["non_inferiority_df"], bound_points=paper["non_inferiority_bound_points"],
                          difference_points=paper["up_trained_minus_np_points"], anova_df=paper["anova_df"])
    tables.append(("The paper's statistics recomputed from its own numbers",
                   ["quantity", "reported", "recomputed", "verdict"],
                   [[c.quantity, c.reported, c.recomputed, c.verdict] for c in checks]))
    return tables


def _p(value: float) -> str:
    import numpy as np

    return "undefined" if not np.isfinite(value) else f"{value:.3g}"


def _signed(value: float) -> str:
    import numpy as np

    return "-" if not np.isfinite(value) else f"{value:+.1f}"


def _markdown(tables, provenance: dict[str, Any] | None = None) -> str:
    lines = ["# retarget study (simulated operators: a model, not the paper's data)", ""]
    if provenance:  # where the recording came from, as replay and compare-kernels record it
        options = ", ".join(f"{k} {v}" for k, v in provenance["options"].items())
        lines += [f"{provenance['tool']}, config {provenance['config_label']} "
                  f"(sha256 {provenance['config_sha256'][:12]}), {options}", ""]
    for title, columns, rows in tables:
        lines += [f"## {title}", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
        lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in rows]
        lines.append("")
    return "\n".join(lines)


def _write_recording(out: Path, data, analyses, kin, robot_config, tables, sim, provenance=None) -> None:
    import numpy as np

    from .. import viz_study

    natural = sim.Mapping.of_prior(robot_config.prior(sim.PRIORS[0]))
    names = ("yaw", "pitch", "twist", "elbow")
    training = []
    for (kernel, prior), runs in data.training.items():
        for run in runs:
            hands, ex_hands = sim.training_hands(kin, natural, run)
            training.append(viz_study.TrainingTrace(
                kernel, prior, run.operator, hands, np.degrees(run.held[::3, :2]), ex_hands,
                np.degrees(run.example_inputs[:, :2]).reshape(-1, 2),
                tuple(f"op{run.operator + 1} #{i + 1} ({names[f]})" for i, f in enumerate(run.focus))))
    reaches = []
    for (kernel, condition, u, a), path in data.hand_paths.items():
        k = data.kernels.index(kernel)
        c = sim.CONDITIONS.index(condition)
        outcome = sim.OUTCOMES[int(data.outcome[k, u, c, a])]
        reaches.append(viz_study.ReachTrace(kernel, condition, u, a, path, outcome))
    means = []
    for an in analyses:
        for c in sim.CONDITIONS:
            s, t = an.success[c], an.time_s[c]
            means.append(viz_study.ConditionMean(an.kernel, c, (100 * s.mean, 100 * s.low, 100 * s.high), (t.mean, t.low, t.high)))
    p = data.params
    depth = p.table_depth
    centre = np.array([p.table_front + depth / 2, 0.0, p.table_height - 0.02])
    half = np.array([depth / 2, p.table_half_width, 0.02])
    figure = viz_study.StudyFigure((centre, half), data.targets, tuple(training), tuple(reaches),
                                   tuple(means), sim.CONDITIONS, data.kernels, _markdown(tables, provenance), data.seed,
                                   (p.bottle_radius, p.bottle_height, p.table_height))
    viz_study.write_study_recording(out, figure)
