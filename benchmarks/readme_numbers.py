"""The README's measured numbers, regenerated from the code.

Run: python benchmarks/readme_numbers.py            # rewrite every generated block in README.md
     python benchmarks/readme_numbers.py --check    # exit 1 naming the blocks that drifted
     python benchmarks/readme_numbers.py compare    # only the named blocks

A generated block in README.md sits between two HTML comments that the rendered page hides:

    <!-- generated:NAME (python benchmarks/readme_numbers.py NAME) -->
    ...markdown produced by the generator NAME...
    <!-- /generated:NAME -->

Each generator is a function returning that markdown, registered with ``@generator("NAME")``;
it computes its numbers by running the project's own code on the bundled samples (seeded), so
``tests/test_readme_numbers.py`` fails whenever the code's output and the README disagree.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parent.parent / "README.md"

GENERATORS: dict[str, Callable[[], str]] = {}


def generator(name: str) -> Callable[[Callable[[], str]], Callable[[], str]]:
    """Register a function producing the markdown of the README block ``name``."""
    def register(function: Callable[[], str]) -> Callable[[], str]:
        GENERATORS[name] = function
        return function
    return register


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- generated:{re.escape(name)}\b[^>]*-->\n)(.*?)(<!-- /generated:{re.escape(name)} -->)",
                      re.DOTALL)


def block(text: str, name: str) -> str | None:
    """The body of block ``name`` in ``text`` (None when the README has no such block)."""
    match = _pattern(name).search(text)
    return None if match is None else match.group(2)


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with block ``name``'s body replaced by ``body`` (which must end in a newline)."""
    if not body.endswith("\n"):
        body += "\n"
    pattern = _pattern(name)
    if pattern.search(text) is None:
        raise KeyError(f"README.md has no block <!-- generated:{name} -->")
    return pattern.sub(lambda m: m.group(1) + body + m.group(3), text, count=1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"blocks to regenerate (default: all of {sorted(GENERATORS)})")
    parser.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 on drift")
    args = parser.parse_args(argv)
    names = args.names or sorted(GENERATORS)
    text = README.read_text(encoding="utf-8")
    drifted = []
    for name in names:
        body = GENERATORS[name]()
        body = body if body.endswith("\n") else body + "\n"
        if block(text, name) != body:
            drifted.append(name)
            text = replace_block(text, name, body)
    if args.check:
        print("drifted: " + ", ".join(drifted) if drifted else "README numbers are current")
        return 1 if drifted else 0
    README.write_text(text, encoding="utf-8")
    print(f"regenerated {', '.join(drifted) or 'nothing (all current)'}")
    return 0


# Generators: one per README block, each running the project's code on the bundled data.
# (Issue 9 adds the compare-kernels and study blocks; other measured claims go here too.)


@generator("input_limits")
def input_limits_block() -> str:
    """The bounds every file is read within (safe_yaml, mcap_records, decoders), from the code's constants."""
    from retarget_cli.logs.mcap_records import MAX_CHUNK_BYTES
    from retarget_cli.safe_yaml import CONFIG_LIMITS, MODEL_LIMITS, USES_LIBYAML

    def size(n: int) -> str:
        return f"{n / 2**30:g} GiB" if n >= 2**30 else f"{n / 2**20:g} MiB"

    rows = [("file", "document size", "nesting depth", "entries per list or mapping", "characters per value")]
    for label, limits in (("model file", MODEL_LIMITS), ("robot config, examples file, `--grid`, `--params`", CONFIG_LIMITS)):
        rows.append((label, size(limits.max_bytes), str(limits.max_depth), f"{limits.max_items:,}", f"{limits.max_string:,}"))
    table = "\n".join("| " + " | ".join(row) + " |" for row in rows[:1]) + "\n|---|---|---|---|---|\n"
    table += "\n".join("| " + " | ".join(row) + " |" for row in rows[1:])
    parser = "libyaml (`yaml.CSafeLoader`)" if USES_LIBYAML else "PyYAML's pure-Python loader (libyaml missing)"
    return (f"{table}\n\nYAML is parsed by {parser}; anchors and aliases are refused; integers must fit in 64 bits; "
            f"a field's number must be finite and in its range. MCAP: a chunk may state at most "
            f"{size(MAX_CHUNK_BYTES)} uncompressed; a JSON message may nest at most 1024 levels (orjson's limit).")


@generator("damage_example")
def damage_example_block() -> str:
    """What inspect says about the bundled UP sample with its 6th chunk zeroed."""
    import struct
    import tempfile

    from retarget_cli.logs.reader import read_session

    sample = README.parent / "sample_logs" / "herb_unnatural.mcap"
    data = sample.read_bytes()
    position, chunks = 8, []
    while position < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, position)
        if opcode == 0x06:
            chunks.append((position, position + 9 + length))
        if opcode == 0x02:
            break
        position += 9 + length
    start, end = chunks[5]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "zeroed.mcap"
        path.write_bytes(data[:start] + bytes(end - start) + data[end:])
        session = read_session(path)
    full = read_session(sample)
    return (f"`sample_logs/herb_unnatural.mcap` with its 6th chunk zeroed ({end - start:,} bytes): inspect reads "
            f"{session.frame_count:,} of {full.frame_count:,} frames and reports `{session.damage.describe()}`; "
            f"with `--strict` it exits 2.")


@generator("study")
def study_block() -> str:
    """The default single-seed study (6 users, 3 attempts, both kernels, seed 0) next to the paper."""
    from retarget_cli import study as sim
    from retarget_cli.config import load_robot_config
    from retarget_cli.robot import load_robot
    from retarget_cli.study_config import load_study_parameters
    from retarget_cli.study_stats import paper_checks

    config = load_robot_config("herb")
    kin = sim.Kinematics.of_robot(load_robot(config), load_study_parameters())
    data = sim.run_study(config, kin, seed=0, record_paths=False)
    analyses = sim.analyse(data)
    fw, fc = analyses
    paper = sim.PAPER

    def success(a, c):
        s = a.success[c]
        return f"{100 * s.mean:.0f} [{100 * s.low:.0f}, {100 * s.high:.0f}]"

    def by_user(a, c):
        s = a.success_by_user[c]
        return f"{100 * s.mean:.0f} [{100 * s.low:.0f}, {100 * s.high:.0f}]"

    def examples(a, c):
        v = a.examples[c]
        return f"{v.min()}-{v.max()}, mean {v.mean():.1f}"

    def ni(a):
        ex, t = a.exact[0], a.non_inferiority[0]
        t_p = "undefined" if not np.isfinite(t.p_values[-1]) else f"{t.p_values[-1]:.2g}"
        return f"{'yes' if ex.non_inferior(0.10) else 'no'} (exact p = {ex.p_value(0.10):.2g}; t p = {t_p})"

    rows = [
        ("users x attempts", f"{paper['users']} x {paper['attempts']}", *[f"{len(data.operators)} x {data.targets.shape[1]}"] * 2),
        ("UP examples per user", paper["up_examples"], examples(fw, "UP trained"), examples(fc, "UP trained")),
        ("NP examples per user", "-", examples(fw, "NP trained"), examples(fc, "NP trained")),
        *[(f"success {c} (%, Wilson 95%)", "-", success(fw, c), success(fc, c)) for c in sim.CONDITIONS],
        *[(f"success {c} (%, users resampled, 95%)", "-", by_user(fw, c), by_user(fc, c)) for c in sim.CONDITIONS],
        ("training effect (points)", f"about +{paper['training_effect_points']:.0f}",
         f"{100 * fw.training_effect:+.1f}", f"{100 * fc.training_effect:+.1f}"),
        ("prior-quality effect (points)", f"about +{paper['prior_effect_points']:.0f}",
         f"{100 * fw.prior_effect:+.1f}", f"{100 * fc.prior_effect:+.1f}"),
        ("UP trained - NP (points)", f"{paper['up_trained_minus_np_points']:+.1f} (implied)",
         f"{100 * fw.non_inferiority[0].mean_difference:+.1f}", f"{100 * fc.non_inferiority[0].mean_difference:+.1f}"),
        ("UP trained non-inferior to NP at 10%", f"yes (p = {paper['non_inferiority_p']})", ni(fw), ni(fc)),
    ]
    lines = [f"`retarget study` (seed 0; w = {data.width:.3g}, c = {data.curvature:.3g}, {data.kernel_rule}):", "",
             "| | paper | fixed width | fixed curvature |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    failures = ", ".join(f"{name} {100 * fw.outcomes['UP'][name]:.0f}%" for name in sim.OUTCOMES[1:])
    poor = sum(op.poor_proprioception for op in data.operators)
    lines += ["", f"Wilson intervals pool the {data.targets.shape[1]} attempts of each of the {len(data.operators)} users "
              "as if independent; the rows with users resampled treat each user's rate as one value (2,000 "
              "resamples, seed 0), but with this few users a bootstrap is itself too narrow: read neither as "
              "a guarantee.", f"Untrained UP attempts failed by: {failures}. Operators with poor proprioception: {poor} of "
              f"{len(data.operators)}.", "", "The paper's statistics recomputed from its own numbers:", "",
              "| quantity | reported | recomputed | verdict |", "|---|---|---|---|"]
    checks = paper_checks(users=paper["users"], p_reported=paper["non_inferiority_p"],
                          df_reported=paper["non_inferiority_df"], bound_points=paper["non_inferiority_bound_points"],
                          difference_points=paper["up_trained_minus_np_points"], anova_df=paper["anova_df"])
    lines += [f"| {c.quantity} | {c.reported} | {c.recomputed} | {c.verdict} |" for c in checks]
    return "\n".join(lines) + "\n"


def _compare_inputs(name: str, folder: Path):
    """The inputs of one benchmark session: a bundled sample, or one simulated here as
    ``retarget make-sample --prior-error ERROR`` writes it (``herb_unnatural_local`` -> seed 0, local)."""
    from retarget_cli.commands.common import load_inputs

    sample = README.parent / "sample_logs" / f"{name}.mcap"
    if sample.is_file():
        return load_inputs(sample, None, None), f"sample_logs/{name}.mcap"
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.writer import write_session
    from retarget_cli.robot import joint_limits
    from retarget_cli.simulate import SimulationOptions, simulate_session

    error = name.rsplit("_", 1)[1]
    config = load_robot_config("herb")
    session = simulate_session(config, joint_limits(config), "unnatural", 0, SimulationOptions(prior_error=error))
    path = folder / f"{name}.mcap"
    write_session(path, session, encoding="json", metadata=session.metadata)
    return load_inputs(path, None, None), f"`make-sample --prior-error {error}`'s {name}.mcap (seed 0)"


#: The benchmarks the compare block runs: (session, what it asks for).
COMPARE_BENCHMARKS = (("herb_unnatural", "UP repair: a constant prior error, the paper's"),
                      ("herb_natural", "NP task adaptation, far left only"),
                      ("herb_unnatural_local", "a prior wrong only near the middle of the workspace"))


@generator("compare-sensitivity")
def compare_sensitivity_block() -> str:
    """compare-kernels' matched curve on the UP sample at the sensitivity settings, on the default
    (unextended) curvature grid: where the verdict holds and where it flips with eta and lambda."""
    from retarget_cli.commands.common import load_inputs
    from retarget_cli.commands.compare import build_problem
    from retarget_cli.compare import (CURVE_ROLES, ROLE_WORDS, VERDICT_CODES, correction_sizes_of, matched_curve,
                                      sensitivity_curves, sensitivity_settings, sweep_grids)
    from retarget_cli.retargeter import TrainingSettings

    inputs = load_inputs(README.parent / "sample_logs" / "herb_unnatural.mcap", None, None)
    base = TrainingSettings.from_kernel_defaults(inputs.config.kernel)
    problem, _ = build_problem(inputs, base)
    grid = sweep_grids(correction_sizes_of(problem), base.width, base.curvature, problem.settings.max_width)
    curvatures = grid.curvatures
    others = tuple(pair for pair in sensitivity_settings() if pair != (base.learning_rate, base.regularization))
    curves = (matched_curve(problem, curvatures), *sensitivity_curves(problem, curvatures, others))
    names = [f"eta={c.learning_rate:g} lambda={c.regularization:g}" for c in curves]
    lines = [f"`sample_logs/herb_unnatural.mcap`, the matched curve at the default grid's curvatures c = "
             f"{curvatures[0]:g}-{curvatures[-1]:g} under each setting (FC lower / FW lower: the interval excludes "
             "zero; -: no difference shown):", ""]
    for role in CURVE_ROLES:
        lines += [f"| matched on {ROLE_WORDS[role]}: c | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for c in curvatures:
            lines.append(f"| {c:g} | " + " | ".join(VERDICT_CODES[curve.verdict_at(role, c)] for curve in curves) + " |")
        lines.append("")
    held = []
    for role in CURVE_ROLES:
        same = [(c, curves[0].verdict_at(role, c)) for c in curvatures
                if len({curve.verdict_at(role, c) for curve in curves}) == 1]
        said = ", ".join(f"c = {c:g} ({verdict})" for c, verdict in same) or "no curvature"
        held.append(f"matched on {ROLE_WORDS[role]}: {said}")
    lines.append(f"The same verdict under all {len(curves)} settings: " + "; ".join(held) + ". At every other "
                 "curvature the verdict depends on the learning rate and regularisation (the summary of "
                 "`--sensitivity` names those bands).")
    return "\n".join(lines)


@generator("compare")
def compare_block() -> str:
    """compare-kernels on the benchmarks (defaults as the command's): headline rows, the matched
    curve's bands with their intervals, the grids' plateaus and the summary's last clauses."""
    import tempfile

    from retarget_cli.commands.compare import build_problem
    from retarget_cli.compare import (CURVE_ROLES, ROLE_WORDS, _best_words, _grid_words, compare_session,
                                      headline_labels)
    from retarget_cli.retargeter import TrainingSettings

    def num(value):
        return "-" if value is None else f"{value:.3g}"

    lines: list[str] = []
    at_reference: dict[str, list[str]] = {role: [] for role in CURVE_ROLES}
    with tempfile.TemporaryDirectory() as folder:
        for name, what in COMPARE_BENCHMARKS:
            inputs, where = _compare_inputs(name, Path(folder))
            base = TrainingSettings.from_kernel_defaults(inputs.config.kernel)
            problem, used = build_problem(inputs, base)
            result = compare_session(problem, base.width, base.curvature)
            by_label = {m.label: m for m in result.metrics}
            curve = result.curve
            lines += [f"**{where}** ({what}; prior {inputs.prior.name}, {used.size} examples, corrections "
                      f"{min(result.grid.correction_sizes):.2f}-{max(result.grid.correction_sizes):.2f} rad):", "",
                      "| method | visited error (rad) | far change (rad) | achieved curvature | filtered peak / p99 "
                      "offset accel. (rad/s^2) | raw peak (rad/s^2) | examples needed |", "|---|---|---|---|---|---|---|"]
            for label in headline_labels(result):
                m = by_label[label]
                lines.append(f"| {label.replace('|', chr(92) + '|')} | {num(m.visited_error)} | {num(m.far_change)} | "
                             f"{num(m.max_curvature)} | {num(m.peak_offset_acceleration_filtered)} / "
                             f"{num(m.p99_offset_acceleration_filtered)} | {num(m.peak_offset_acceleration)} | "
                             f"{'-' if m.examples_needed is None else m.examples_needed} |")
            lines += ["", f"Fixed curvature c minus the width matched to it, visited error, {curve.confidence:.0%} BCa "
                      f"bootstrap interval over the {used.size} examples ({curve.resamples} resamples), per band of c:", "",
                      "| matched on | c | verdict | difference (rad) | intervals within (rad) |", "|---|---|---|---|---|"]
            for role in CURVE_ROLES:
                for band in curve.bands(role):
                    span = f"{band.low:.3g}" if band.low == band.high else f"{band.low:.3g}-{band.high:.3g}"
                    diff = "-" if band.difference is None else (
                        num(band.difference[0]) if band.difference[0] == band.difference[1]
                        else f"{num(band.difference[0])} to {num(band.difference[1])}")
                    interval = "-" if band.interval is None else f"[{num(band.interval[0])}, {num(band.interval[1])}]"
                    lines.append(f"| {ROLE_WORDS[role]} | {span} | {band.verdict} | {diff} | {interval} |")
                point = next(p for p in curve.of(role) if p.curvature == result.grid.reference_curvature)
                at_reference[role].append(point.verdict)
            grid_words, best_words = _grid_words(result), _best_words(result)
            lines += ["", grid_words[:1].upper() + grid_words[1:] + "; " + best_words + ".", ""]
    n = len(COMPARE_BENCHMARKS)
    said = "; ".join(f"matched on {ROLE_WORDS[role]}: " + ", ".join(
        f"{sum(v == verdict for v in at_reference[role])} {verdict}" for verdict in dict.fromkeys(at_reference[role]))
        for role in CURVE_ROLES)
    lines += [f"At the reference c = 2 across the {n} benchmarks ({said}). One session each: the intervals are over "
              "its examples, not over operators or sessions."]
    return "\n".join(lines)


@generator("sweep-cache")
def sweep_cache_block() -> str:
    """The sweep cache's size per hour of recording, from extracting the bundled UP sample (no Dask).

    Only the entry's arrays are counted per hour: its metadata (a few kB per session) holds the config's
    absolute path, so its size depends on where the checkout lives, and it does not grow with the recording.
    """
    import tempfile
    import zipfile

    from retarget_cli import sweep

    sample = README.parent / "sample_logs" / "herb_unnatural.mcap"
    with tempfile.TemporaryDirectory() as cache:
        out = sweep.extract_task(str(sample), None, cache, defaults=False)
        with zipfile.ZipFile(out["cache"]) as entry_zip:
            arrays = sum(m.file_size for m in entry_zip.infolist() if m.filename != "meta.npy")
    frames, log = out["frames"], sample.stat().st_size
    hour = 30.0 * 3600.0 / frames  # the sample is recorded at 30 Hz
    return (f"Measured on `sample_logs/herb_unnatural.mcap` ({frames} frames at 30 Hz, {log / 1e6:.2f} MB of JSON "
            f"MCAP): its cache entry holds {arrays / 1e3:.0f} kB of arrays (plus a few kB of metadata per session), "
            f"i.e. {arrays * hour / 1e6:.1f} MB per hour of recording against {log * hour / 1e6:.0f} MB of MCAP "
            f"({100 * arrays / log:.0f} %).")


@generator("bugs")
def bugs_block() -> str:
    """The planted-bug report's headline (benchmarks/bug_report.md, written by bug_catalogue.py): each
    half's kill rate as the report holds it, so the README cannot quote a rate the report does not."""
    report = (README.parent / "benchmarks" / "bug_report.md").read_text(encoding="utf-8")
    written = re.search(r"on (\d{4}-\d{2}-\d{2} \d{2}:\d{2}) UTC at commit `(\w+)`", report)
    if written is None:
        raise ValueError("benchmarks/bug_report.md lacks its 'Generated by ... on DATE at commit' line")
    rows = dict(re.findall(r"^\| (held_back|trained) \| \d+ \| \d+ \| \d+ \| \d+ \| \d+ \| (.+?) \|$", report, re.MULTILINE))
    if set(rows) != {"held_back", "trained"}:
        raise ValueError("benchmarks/bug_report.md lacks a row per half")
    when, commit = written.groups()
    return (f"Last planted-bug report: {when} UTC, commit `{commit}`: held-back half (the measurement) killed "
            f"{rows['held_back']}; trained half (tests written against it) {rows['trained']}. "
            "Killed of run, with the 95 % Wilson interval.")


@generator("mutation")
def mutation_block() -> str:
    """The committed mutation report's headline (benchmarks/mutation_report.md), so the README cannot
    quote rates the report does not hold; the report itself is regenerated by mutation_sample.py."""
    report = (README.parent / "benchmarks" / "mutation_report.md").read_text(encoding="utf-8")
    written = re.search(r"on (\d{4}-\d{2}-\d{2} \d{2}:\d{2} UTC) at commit `(\w+)`, .*? of (\d+) mutants per module "
                        r"\(seed (\d+)[,)]", report)
    if written is None:
        raise ValueError("benchmarks/mutation_report.md lacks its 'Written by ... on DATE at commit' line")
    # module | mutants | sampled | checked | killed | ... | killed of checked (CI) | killed of non-equivalent
    rows = re.findall(r"^\| `retarget_cli\.([\w.]+)` \| \d+ \| \d+ \| (\d+) \| (\d+) \|.*\| (\d+)% \(.*?\) \| (\d+)% \|$",
                      report, re.MULTILINE)
    if not rows:
        raise ValueError("benchmarks/mutation_report.md has no per-module rows")
    when, commit, per_module, seed = written.groups()
    checked = sum(int(row[1]) for row in rows)
    killed = sum(int(row[2]) for row in rows)
    weakest = min(int(row[4]) for row in rows)
    cells = "; ".join(f"{module} {of_checked} % / {non_equivalent} %" for module, _, _, of_checked, non_equivalent in rows)
    # seed 14's survivors had tests written against them (issue 21): such a report is a fit, not a measurement
    tuned = " - a seed that tests were written against, so this measures their fit to the sample, not a fresh draw" if seed == "14" else ""
    return (f"Last report: {when}, commit `{commit}`, {per_module} mutants per module (seed {seed}{tuned}): {killed} of "
            f"{checked} checked mutants killed, and at least {weakest} % of the non-equivalent ones in every one of "
            f"the {len(rows)} modules (goal 90 %). Killed of checked / of non-equivalent, per module: {cells}.")


if __name__ == "__main__":
    sys.exit(main())
