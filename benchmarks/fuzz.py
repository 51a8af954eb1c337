"""The long fuzz run (issue 11): the seeded mutation corpus through the real ``retarget`` executable.

Each mutant (``tests/fuzz_corpus.py``: MCAP logs, ROS bags, BVH clips, model files, robot configs,
URDFs, examples files) is run as its own process under an address-space limit
(``resource.setrlimit(RLIMIT_AS)``, default 4 GB) and a timeout (default 60 s), in a folder of its
own. Outcomes are counted per class:

- ``exit 0``; ``exit 2 one line`` (the one-line ``error:`` of a user error): the two clean outcomes;
- failures: ``traceback`` (any other exception), ``timeout``, ``memory`` (MemoryError, or killed by
  a signal such as SIGABRT/SIGSEGV/SIGKILL after running out of address space), ``other exit``
  (any other code, or exit 2 without exactly one error line), ``long line`` (a stderr line of
  ``fuzz_corpus.LINE_BOUND`` characters or more: a name quoted whole), ``raw warning`` (a Python
  warning on stderr), ``silent loss`` (damage that must be noticed, a key given twice, an example
  out of range, a log time past int64, run to exit 0 without a word: ``fuzz_corpus.failure_of``),
  and ``partial files left`` (counted on top of the outcome: an output ``*.partial`` still in the
  folder afterwards).

The goal is zero in every failure class. Prints the counts and the first failures with the
mutant's name, so a failure can be reproduced (``--only INDEX`` reruns one, keeping its folder).

    python benchmarks/fuzz.py [--count 1200] [--seed 0] [--jobs 2] [--timeout 60] [--memory-gb 4]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fuzz_corpus import RAW_WARNING, build_base, failure_of, mutants, partial_files  # noqa: E402

CLASSES = ("exit 0", "exit 2 one line", "traceback", "timeout", "memory", "other exit", "long line", "raw warning",
           "silent loss", "partial files left")
FAILURES = CLASSES[2:]


def executable() -> str:
    beside = Path(sys.executable).parent / "retarget"
    found = shutil.which("retarget")
    return str(beside) if beside.exists() else (found or "retarget")


def classify(mutant, code: int | None, err: str, timed_out: bool, out: str = "") -> str:
    if timed_out:
        return "timeout"
    if "MemoryError" in err or (code is not None and code < 0):
        return "memory"
    failure = failure_of(mutant, code, err, out=out)
    if failure is not None:
        return failure
    return "exit 0" if code == 0 else "exit 2 one line"


def run_one(mutant, base, root: Path, timeout: float, memory: int, keep: bool) -> dict:
    folder = root / f"m{mutant.index:05d}"
    folder.mkdir()
    args = mutant.command(folder, base)

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    env = {**os.environ, "COLUMNS": "200", "CI": "1", "PYTHONFAULTHANDLER": "0"}
    start = time.perf_counter()
    child = subprocess.Popen([executable(), *args], cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             preexec_fn=limit, env=env, start_new_session=True)
    timed_out = False
    try:
        out_bytes, err_bytes = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        os.killpg(child.pid, signal.SIGKILL)
        out_bytes, err_bytes = child.communicate()
    err = err_bytes.decode("utf-8", "replace")
    outcome = classify(mutant, child.returncode, err, timed_out, out_bytes.decode("utf-8", "replace"))
    left = [str(p.relative_to(folder)) for p in partial_files(folder)]
    record = {"index": mutant.index, "kind": mutant.kind, "mutant": mutant.name, "command": args[0],
              "outcome": outcome, "code": child.returncode, "seconds": round(time.perf_counter() - start, 2),
              "partial": left, "last_line": _telling_line(err, outcome)}
    if not keep:
        shutil.rmtree(folder, ignore_errors=True)
    return record


def _telling_line(err: str, outcome: str) -> str:
    """The stderr line that shows the outcome: the warning for a raw warning, else the last line."""
    lines = err.strip().splitlines() or [""]
    if outcome == "raw warning":
        lines = [line for line in lines if RAW_WARNING.search(line)] or lines
    return lines[-1 if outcome != "raw warning" else 0][:300]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1200, help="mutants to run (seeded order)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2, help="mutants run at once")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per run")
    parser.add_argument("--memory-gb", type=float, default=4.0, help="address-space limit per run (RLIMIT_AS)")
    parser.add_argument("--only", type=int, default=None, help="run only this mutant index and keep its folder")
    parser.add_argument("--json", dest="json_out", action="store_true", help="print one JSON document on stdout")
    options = parser.parse_args()

    root = Path(tempfile.mkdtemp(prefix="retarget-fuzz-"))
    base = build_base(root / "base")
    corpus = list(mutants(base, options.count if options.only is None else options.only + 1, options.seed))
    if options.only is not None:
        corpus = corpus[options.only:options.only + 1]
    memory = int(options.memory_gb * 2**30)
    start = time.perf_counter()
    counts = {name: 0 for name in CLASSES}
    per_kind: dict[str, dict[str, int]] = {}
    failures = []
    done = 0
    with ThreadPoolExecutor(max_workers=max(1, options.jobs)) as pool:
        futures = [pool.submit(run_one, m, base, root, options.timeout, memory, options.only is not None) for m in corpus]
        for future in futures:
            record = future.result()
            done += 1
            counts[record["outcome"]] += 1
            kind = per_kind.setdefault(record["kind"], {name: 0 for name in CLASSES})
            kind[record["outcome"]] += 1
            if record["partial"]:
                counts["partial files left"] += 1
                kind["partial files left"] += 1
            if record["outcome"] in FAILURES or record["partial"]:
                failures.append(record)
            if done % 50 == 0:
                print(f"{done}/{len(corpus)} run, {len(failures)} failures, {time.perf_counter() - start:.0f} s",
                      file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - start
    summary = {"mutants": len(corpus), "seed": options.seed, "timeout_s": options.timeout,
               "memory_limit_gb": options.memory_gb, "seconds": round(elapsed, 1), "counts": counts,
               "per_kind": per_kind, "failures": failures[:50], "failure_total": sum(counts[c] for c in FAILURES)}
    if options.only is None:
        shutil.rmtree(root, ignore_errors=True)
    else:
        summary["folder"] = str(root)
    if options.json_out:
        print(json.dumps(summary, indent=2))
        return
    print(f"{len(corpus)} mutants (seed {options.seed}), {options.jobs} at a time, {options.timeout:g} s timeout, "
          f"{options.memory_gb:g} GB address space, {elapsed:.0f} s")
    width = max(map(len, CLASSES))
    print(f"{'outcome':<{width}}  {'all':>5}  " + "  ".join(f"{k:>6}" for k in sorted(per_kind)))
    for name in CLASSES:
        print(f"{name:<{width}}  {counts[name]:>5}  " + "  ".join(f"{per_kind[k][name]:>6}" for k in sorted(per_kind)))
    print(f"failures (goal 0): {summary['failure_total']}" + (f", partial files left: {counts['partial files left']}"))
    for record in failures[:20]:
        print(f"  #{record['index']} {record['kind']} {record['mutant']}: {record['command']} -> {record['outcome']} "
              f"(code {record['code']}): {record['last_line']}")


if __name__ == "__main__":
    main()
