"""Mutation testing of the modules that produce reported numbers (issue 14), by a seeded sample.

mutmut 3 (configured in ``[tool.mutmut]`` of pyproject.toml) generates thousands of mutants for
the modules; each surviving mutant costs the run of every test that covers its function, so the
full set takes days on two cores. This script runs a seeded random sample of each module's mutants
through mutmut and writes ``benchmarks/mutation_report.md`` from mutmut's own verdicts, joined with
``benchmarks/mutation_survivors.yaml`` (why each surviving mutant is equivalent, or what is open).

    python benchmarks/mutation_sample.py run [--per-module 40] [--seed N] [--max-children 2]
    python benchmarks/mutation_sample.py report

A score that tests were written against is no longer a measurement (issue 21): ``run`` without
``--seed`` draws a fresh seed (``secrets``) and records it, with the sample size, in
``benchmarks/mutation_run.yaml``; ``report`` reads that record, so the report is always of the last
run's own draw. Seeds that tests were written against (``TUNED_SEEDS``) are refused, and fewer than
``MIN_PER_MODULE`` per module too. The report's headline is killed of checked, with its interval;
killed of non-equivalent stands beside it.

Both are run from the project root. ``run`` calls ``mutmut run`` (which generates the mutants in
``mutants/`` first) with the sampled names; it can be stopped and started again: mutmut keeps its
verdicts. ``report`` only reads them. The sample is a function of the seed and of the mutants'
names, so it changes when the code does.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path.cwd()
MUTANTS = ROOT / "mutants"
SURVIVORS = ROOT / "benchmarks" / "mutation_survivors.yaml"
REPORT = ROOT / "benchmarks" / "mutation_report.md"
RUN_RECORD = ROOT / "benchmarks" / "mutation_run.yaml"

#: seeds whose survivors tests were written against (seed 14: about fifteen commits of 2026-12-19..23)
TUNED_SEEDS = frozenset({14})
MIN_PER_MODULE = 40

# mutmut's exit codes (mutmut/stats.py): 1 and 3 kill; a timeout is an infinite loop caught, a kill too
KILLED = {1, 3, 36, -24, 24, 152, 255}
SURVIVED = {0}
NO_TESTS = {5, 33}


def module_meta() -> dict[str, dict]:
    """mutmut's per-file verdicts, keyed by module (``retarget_cli.logs.reader``)."""
    metas = {}
    for path in sorted((MUTANTS / "retarget_cli").rglob("*.py.meta")):
        module = ".".join(path.relative_to(MUTANTS).with_suffix("").with_suffix("").parts)
        metas[module] = json.loads(path.read_text())
    return metas


DRAW = 40  # names drawn per module; a smaller sample is a prefix of the draw (so it grows in place)


# The nine modules of the first report share one generator in name order, as they did then; every
# module added later draws from its own generator, so adding one never changes another's sample. (A
# change in one of the nine's mutant count moves the shared generator, so it redraws the ones after it.)
FIRST_SAMPLED = ("retarget_cli.audit", "retarget_cli.compare", "retarget_cli.learner", "retarget_cli.logs.reader",
                 "retarget_cli.model_io", "retarget_cli.replay", "retarget_cli.robot", "retarget_cli.skeleton",
                 "retarget_cli.study_stats")


def sample(metas: dict[str, dict], per_module: int, seed: int) -> dict[str, list[str]]:
    """``per_module`` (at most ``DRAW``) names from each module: the first of ``DRAW`` drawn without
    replacement by a seeded generator, so the first k of them are a uniform sample of size k and a
    run at 20 is extended to 30 by running only the 10 new ones."""
    shared = random.Random(seed)
    chosen = {}
    for module in [m for m in FIRST_SAMPLED if m in metas] + sorted(set(metas) - set(FIRST_SAMPLED)):
        rng = shared if module in FIRST_SAMPLED else random.Random(f"{seed}/{module}")
        names = sorted(metas[module]["exit_code_by_key"])
        drawn = rng.sample(names, min(DRAW, len(names)))
        chosen[module] = sorted(drawn[:per_module])
    return chosen


def generate(max_children: int) -> None:
    """Let mutmut write ``mutants/`` (it generates before it looks for the names it is given)."""
    if not any((MUTANTS / "retarget_cli").rglob("*.py.meta")):
        subprocess.run(["mutmut", "run", "--max-children", str(max_children), "retarget_cli.no_such_module*"],
                       env=mutmut_env(), check=False)


def mutmut_env() -> dict[str, str]:
    # tests that start `python -m retarget_cli` in a subprocess must import the mutated copy too
    return {**os.environ, "PYTHONPATH": str(MUTANTS)}


def installed_copy() -> str | None:
    """Where an installed ``retarget_cli`` lives, if one is importable outside ``mutants/``.

    An editable install maps ``retarget_cli.configs`` to the checkout's ``configs/``, so tests under
    mutmut would read the checkout's data beside the mutated code, and one of them fails before any
    mutant runs; mutmut must run where the package is not installed (only its dependencies).
    """
    found = subprocess.run([sys.executable, "-c", "import retarget_cli; print(retarget_cli.__file__)"],
                           capture_output=True, text=True, cwd="/")
    return found.stdout.strip() if found.returncode == 0 else None


def run(per_module: int, seed: int, max_children: int, all_survivors: bool = False) -> None:
    installed = installed_copy()
    if installed:
        sys.exit(f"retarget_cli is installed ({installed}); run in a virtual environment with only its "
                 "dependencies: pip install -e '.[test,mutation]' && pip uninstall -y retarget_cli")
    generate(max_children)
    # mutmut re-runs every mutant it is named, so name only the unchecked and the open survivors
    # (which tests added since may kill now): a kill stands (tests are only added), and a survivor
    # read as equivalent survives any test by definition (pass --all-survivors to re-judge those too)
    equivalent = {name for name, note in load_survivors().items() if note.get("kind") == "equivalent"}
    def settled(code: int | None, name: str) -> bool:
        return code in KILLED or (code in SURVIVED | NO_TESTS and name in equivalent and not all_survivors)

    done: set[str] = set()
    while True:
        # mutmut regenerates the files changed since ``mutants/`` was written (keeping the verdicts of
        # unchanged functions) only when it runs, and a module's new mutant names redraw its sample: so
        # draw again after each run until the draw names nothing new
        metas = module_meta()
        chosen = sample(metas, per_module, seed)
        names = [name for module, names in chosen.items() for name in names
                 if not settled(metas[module]["exit_code_by_key"].get(name), name)]
        total = sum(map(len, chosen.values()))
        if not set(names) - done:
            print(f"{len(names)} of {total} sampled mutants unsettled (survivors); nothing new to run", flush=True)
            return
        print(f"running {len(names)} of {total} sampled mutants ({per_module} per module, seed {seed}); "
              f"the others are killed already{'' if all_survivors else ' or read as equivalent'}", flush=True)
        subprocess.run(["mutmut", "run", "--max-children", str(max_children), *names], env=mutmut_env(), check=False)
        done |= set(names)


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def diff_of(name: str) -> str:
    """The mutant's changed lines (mutmut show), '-' and '+' lines only, joined by ' / '."""
    shown = subprocess.run(["mutmut", "show", name], capture_output=True, text=True, env=mutmut_env()).stdout
    lines = [line for line in shown.splitlines()
             if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    return " / ".join(" ".join(line.split()) for line in lines)


def load_survivors() -> dict[str, dict]:
    import yaml

    if not SURVIVORS.exists():
        return {}
    return yaml.safe_load(SURVIVORS.read_text()) or {}


def report(per_module: int, seed: int) -> None:
    metas = module_meta()
    chosen = sample(metas, per_module, seed)
    notes = load_survivors()
    rows, listed = [], []
    for module, names in chosen.items():
        codes = metas[module]["exit_code_by_key"]
        counts = Counter()
        for name in names:
            code = codes.get(name)
            kind = ("killed" if code in KILLED else "survived" if code in SURVIVED
                    else "no tests" if code in NO_TESTS else "not checked" if code is None else "other")
            if kind in ("survived", "no tests"):
                note = notes.get(name, {})
                verdict = note.get("kind", "open")
                counts[verdict] += 1
                listed.append((name, kind, verdict, note.get("why", "not yet read"), diff_of(name)))
            else:
                counts[kind] += 1
        rows.append((module, len(codes), len(names), counts))
    write_report(rows, listed, per_module, seed)


def write_report(rows: list, listed: list, per_module: int, seed: int) -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    lines = [
        "# Mutation testing report (issues 14, 21)",
        "",
        f"Written by `python benchmarks/mutation_sample.py report` on {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC "
        f"at commit `{commit}`, from mutmut's verdicts for a seeded sample of {per_module} mutants per module "
        f"(seed {seed}, drawn fresh for this run and recorded in `benchmarks/mutation_run.yaml`).",
        "",
        "How it was run, on the idle 2-core machine, in a venv with the dependencies only",
        "(`pip install -e '.[test,mutation]' && pip uninstall -y retarget_cli`), then",
        "`python benchmarks/mutation_sample.py run` (mutmut 3 with the `[tool.mutmut]` settings of",
        "pyproject.toml over the whole `tests/` folder; `PYTHONPATH=mutants` so that tests which start",
        "`python -m retarget_cli` in a subprocess run the mutant too), then `... report`. A timeout counts",
        "as killed (the mutant looped); *equivalent* survivors are mutants no test can tell from the",
        "original, *acceptable* ones differ only where either behaviour is right (a boundary of measure",
        "zero), each with the reason in `benchmarks/mutation_survivors.yaml`; *open* ones are real gaps.",
        "",
        "| module | mutants | sampled | checked | killed | survived: equivalent | survived: acceptable | survived: open | killed of checked (95 % CI) | killed of non-equivalent |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for module, total, sampled, c in rows:
        checked = c["killed"] + c["equivalent"] + c["acceptable"] + c["open"]
        low, high = wilson(c["killed"], checked)
        rate = f"{c['killed'] / checked:.0%} ({low:.0%}-{high:.0%})" if checked else "-"
        useful = checked - c["equivalent"]
        rate_useful = f"{c['killed'] / useful:.0%}" if useful else "-"
        lines.append(f"| `{module}` | {total} | {sampled} | {checked} | {c['killed']} | {c['equivalent']} | "
                     f"{c['acceptable']} | {c['open']} | {rate} | {rate_useful} |")
    lines += ["", "## Surviving mutants", ""]
    for name, kind, verdict, why, diff in listed:
        lines.append(f"- `{name}` ({kind}; **{verdict}**): `{diff}` - {why}")
    REPORT.write_text("\n".join(lines) + "\n")
    print(f"wrote {REPORT}")


def record_run(per_module: int, seed: int | None) -> tuple[int, int]:
    """The run's seed (drawn fresh unless given) and sample size, written to ``RUN_RECORD``."""
    import secrets

    import yaml

    if per_module < MIN_PER_MODULE:
        sys.exit(f"--per-module must be at least {MIN_PER_MODULE} (issue 21), got {per_module}")
    if seed is None:
        seed = secrets.randbits(32)
    if seed in TUNED_SEEDS:
        sys.exit(f"seed {seed} is one that tests were written against; leave --seed out to draw a fresh one")
    RUN_RECORD.write_text(yaml.safe_dump({"seed": seed, "per_module": per_module,
                                          "drawn": f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC"}, sort_keys=False))
    return per_module, seed


def recorded_run() -> tuple[int, int]:
    import yaml

    if not RUN_RECORD.exists():
        sys.exit(f"no {RUN_RECORD.name}: run `mutation_sample.py run` first (it draws and records the seed)")
    raw = yaml.safe_load(RUN_RECORD.read_text())
    return int(raw["per_module"]), int(raw["seed"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["run", "report"])
    parser.add_argument("--per-module", type=int, default=MIN_PER_MODULE, help=f"mutants per module (at most {DRAW})")
    parser.add_argument("--seed", type=int, default=None, help="run: the sample's seed (default: a fresh one, recorded)")
    parser.add_argument("--resume", action="store_true", help="run: continue the recorded run (same seed and size)")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--all-survivors", action="store_true",
                        help="run: re-judge the survivors read as equivalent too")
    args = parser.parse_args()
    if not (ROOT / "pyproject.toml").exists():
        sys.exit("run from the project root")
    if args.action == "run":
        per_module, seed = recorded_run() if args.resume else record_run(args.per_module, args.seed)
        run(per_module, seed, args.max_children, args.all_survivors)
    else:
        report(*recorded_run())


if __name__ == "__main__":
    main()
