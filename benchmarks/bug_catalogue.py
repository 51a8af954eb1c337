"""Plant the bugs of ``benchmarks/bugs/catalogue.yaml`` one at a time and run the whole suite (issue 21).

Each bug is one exact text replacement in one file (``find`` must occur exactly once, else the bug is
reported as ``stale``: the code moved and the bug must be rewritten, never silently skipped). For each
bug the tracked tree is copied into a scratch folder beside the checkout (so ``../shared`` is found
through a link, as the suite expects), the replacement applied, and ``python -m pytest -x`` run there
(without ``tests/test_readme_numbers.py``, which checks the README's numbers for drift, not correctness);
the bug is ``killed`` when the suite fails, ``survived`` when it passes. The report
(``benchmarks/bug_report.md``) gives the kill rate of each half of ``benchmarks/bugs/split.yaml``: the
``trained`` half (tests were written against it) and the ``held_back`` half (the measurement).

    python benchmarks/bug_catalogue.py check                    # every bug applies exactly once
    python benchmarks/bug_catalogue.py run [--half held_back] [--workers 2]
    python benchmarks/bug_catalogue.py report

Run from the project root; a survivor costs a whole suite run (about a minute on two idle cores).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml

ROOT = Path.cwd()
CATALOGUE = ROOT / "benchmarks" / "bugs" / "catalogue.yaml"
SPLIT = ROOT / "benchmarks" / "bugs" / "split.yaml"
RESULTS = ROOT / "benchmarks" / "bugs" / "results.json"
REPORT = ROOT / "benchmarks" / "bug_report.md"


def load_bugs() -> list[dict]:
    return yaml.safe_load(CATALOGUE.read_text())["bugs"]


def load_split() -> dict[str, list[str]]:
    raw = yaml.safe_load(SPLIT.read_text())
    return {"trained": raw["trained"], "held_back": raw["held_back"], "seed": raw["seed"]}


def applies(bug: dict, root: Path = ROOT) -> int:
    """How many times the bug's ``find`` text occurs in its file (1 = applies)."""
    path = root / bug["file"]
    return path.read_text().count(bug["find"]) if path.exists() else 0


def tracked_copy(destination: Path, commit: str) -> None:
    """The tree of ``commit`` under ``destination`` (``git archive``): every bug of a run is planted in
    the same code, whatever happens to the work tree meanwhile."""
    destination.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", "--format=tar", commit], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(destination)], input=archive, check=True)


def run_one(bug: dict, timeout_s: float, workers: str, commit: str) -> dict:
    """Plant ``bug`` in a scratch copy and run the suite there: ``{"id", "verdict", "seconds", "first_failure"}``."""
    scratch = Path(tempfile.mkdtemp(prefix=".bugs-", dir=ROOT.parent))
    try:
        shared = ROOT.parent / "shared"
        if shared.exists():
            (scratch / "shared").symlink_to(shared)
        tree = scratch / "repo"
        tracked_copy(tree, commit)
        path = tree / bug["file"]
        text = path.read_text() if path.exists() else ""
        if not path.exists() or text.count(bug["find"]) != 1:
            return {"id": bug["id"], "verdict": "stale", "seconds": 0.0, "first_failure": "", "commit": commit}
        path.write_text(text.replace(bug["find"], bug["replace"]))
        env = {**os.environ, "PYTHONPATH": str(tree), "CI": "true"}
        start = time.monotonic()
        try:
            # test_readme_numbers checks that the README's generated numbers match the code: drift, not
            # correctness, so a bug it alone catches is not counted as killed
            done = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-n", workers,
                                   "--ignore", "tests/test_readme_numbers.py"],
                                  cwd=tree, env=env, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return {"id": bug["id"], "verdict": "killed (timeout)", "seconds": timeout_s, "first_failure": "timeout",
                    "commit": commit}
        seconds = time.monotonic() - start
        failed = [line for line in done.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
        verdict = "survived" if done.returncode == 0 else "killed"
        return {"id": bug["id"], "verdict": verdict, "seconds": round(seconds, 1), "commit": commit,
                "first_failure": failed[0][:200] if failed else ("" if done.returncode == 0 else done.stdout[-200:])}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def write_report(results: dict[str, dict]) -> str:
    bugs = {b["id"]: b for b in load_bugs()}
    split = load_split()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    lines = ["# Planted-bug report (issue 21)", "",
             f"Generated by `python benchmarks/bug_catalogue.py report` on {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC "
             f"at commit `{commit}` from `benchmarks/bugs/results.json`. Halves from `benchmarks/bugs/split.yaml` "
             f"(seed {split['seed']}, drawn after the catalogue was written); tests were written only against the "
             "trained half.", "",
             "| half | bugs | run | killed | survived | stale | killed of run (95 % Wilson) |", "|---|---|---|---|---|---|---|"]
    for half in ("held_back", "trained"):
        ids = split[half]
        got = [results[i] for i in ids if i in results]
        killed = sum(r["verdict"].startswith("killed") for r in got)
        survived = sum(r["verdict"] == "survived" for r in got)
        stale = sum(r["verdict"] == "stale" for r in got)
        run = killed + survived
        lo, hi = wilson(killed, run)
        rate = f"{killed}/{run} = {100 * killed / run:.0f} % ({100 * lo:.0f}-{100 * hi:.0f} %)" if run else "-"
        lines.append(f"| {half} | {len(ids)} | {len(got)} | {killed} | {survived} | {stale} | {rate} |")
    commits = sorted({r.get("commit", "?") for r in results.values()})
    lines += ["", f"Verdicts found at commit(s) {', '.join(f'`{c}`' for c in commits)} (each bug planted in `git archive` "
              "of the commit the run started at; `?`: before runs recorded it).", ""]
    lines += ["| bug | half | kind | file | verdict | first failing test |", "|---|---|---|---|---|---|"]
    half_of = {i: h for h in ("trained", "held_back") for i in split[h]}
    for bug_id in sorted(results, key=lambda i: (half_of.get(i, ""), i)):
        r, b = results[bug_id], bugs.get(bug_id, {})
        failure = r["first_failure"].replace("|", "\\|").split(" - ")[0]
        lines.append(f"| `{bug_id}` | {half_of.get(bug_id, '?')} | {b.get('kind', '')} | `{b.get('file', '')}` | "
                     f"{r['verdict']} | {failure} |")
    text = "\n".join(lines) + "\n"
    REPORT.write_text(text)
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=["check", "run", "report"])
    parser.add_argument("--half", choices=["trained", "held_back", "all"], default="all")
    parser.add_argument("--workers", default="2", help="pytest-xdist workers per suite run")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per suite run")
    parser.add_argument("--only", default="", help="comma-separated bug ids")
    args = parser.parse_args()
    bugs = load_bugs()
    if args.action == "check":
        bad = [(b["id"], applies(b)) for b in bugs if applies(b) != 1]
        for bug_id, count in bad:
            print(f"{bug_id}: find text occurs {count} times (must be 1)")
        print(f"{len(bugs) - len(bad)} of {len(bugs)} bugs apply")
        sys.exit(1 if bad else 0)
    if args.action == "report":
        print(write_report(json.loads(RESULTS.read_text())))
        return
    split = load_split()
    wanted = set(split["trained"] + split["held_back"]) if args.half == "all" else set(split[args.half])
    if args.only:
        wanted &= set(args.only.split(","))
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, check=True, capture_output=True,
                            text=True).stdout.strip()
    for bug in bugs:
        if bug["id"] not in wanted:
            continue
        outcome = run_one(bug, args.timeout, args.workers, commit)
        results[bug["id"]] = outcome
        RESULTS.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
        print(f"{outcome['id']}: {outcome['verdict']} ({outcome['seconds']} s) {outcome['first_failure'][:120]}", flush=True)
    write_report(results)


if __name__ == "__main__":
    main()
