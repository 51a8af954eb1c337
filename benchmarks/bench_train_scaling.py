"""Benchmark how `retarget train` scales with the number of examples (issue 20: "costs that scale").

The bundled two-minute HERB session (unnatural prior, 11 examples of its own) gets an examples file
of N - 11 corrections (``--examples``), so the session trains on N, each at a random frame, naming /j1../j4 with the session's intended pose there plus
0.02 rad of noise (a consistent operator: the residuals shrink as the function learns). For
N = 50, 500 and 10,000 (the cap per session, ``retarget_cli.retargeter.MAX_EXAMPLES``, the examples
file's documented limit), the whole
command (read, train, example audit, final curvature search, model file) runs in a fresh child
process; wall time and peak resident memory are printed, with ratios against the 50-example run
measured in the same run.

Goals (issue 20): 500 examples under 5 s, 10,000 under 60 s and 2 GB. Before the change, 500
examples took 54 s (the curvature report after every example was cubic in the examples) and
10,000 ran for minutes.

    /work/venv/bin/python benchmarks/bench_train_scaling.py [--counts 50,500,10000]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SESSION = ROOT / "sample_logs" / "herb_unnatural.mcap"
GOALS = {500: (5.0, None), 10_000: (60.0, 2048.0)}  # examples: (seconds, MB)


def write_examples(path: Path, count: int, seed: int = 0) -> None:
    """``count`` corrections at random frames of the sample: intended /j1../j4 plus 0.02 rad noise."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.retargeter import intended_targets

    config = load_robot_config("herb_unnatural")
    session = read_session(SESSION, config)
    intended = intended_targets(session, config)
    count -= len(session.examples)  # the session's own examples count towards N (MAX_EXAMPLES per session)
    rng = np.random.default_rng(seed)
    t_s = (session.times_ns - session.times_ns[0]) * 1e-9
    frames = np.sort(rng.choice(np.flatnonzero(np.isfinite(intended[:, :4]).all(axis=1)), count))
    noisy = intended[frames, :4] + rng.normal(0.0, 0.02, (count, 4))
    lines = ["examples:"]
    for frame, q in zip(frames, noisy):
        joints = ", ".join(f"/j{j + 1}: {v:.5f}" for j, v in enumerate(q))
        lines.append(f"  - {{t: {t_s[frame]:.4f}, joints: {{{joints}}}}}")
    path.write_text("\n".join(lines) + "\n")


def run_train(examples: Path, out: Path) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (user + sys) and peak RSS (MB) of one `retarget train` in a child process."""
    code = ("import resource, sys; from retarget_cli.cli import main; sys.argv = ['retarget'] + sys.argv[1:];\n"
            "try:\n    main()\nexcept SystemExit as e:\n    code = e.code\nelse:\n    code = 0\n"
            "print('PEAK', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(code)")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "200"}
    t0, cpu0 = time.perf_counter(), _children_cpu()
    proc = subprocess.run([sys.executable, "-c", code, "train", str(SESSION), "--examples", str(examples),
                           "--out", str(out), "--json"], capture_output=True, text=True, env=env)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    if proc.returncode != 0:
        raise SystemExit(f"train failed ({proc.returncode}): {proc.stderr[-2000:]}")
    peak_kb = next(int(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("PEAK"))
    return wall, cpu, peak_kb / 1024.0


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--counts", default="50,500,10000", help="example counts; the first is the baseline")
    args = parser.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in counts:
            examples = Path(tmp) / f"examples_{n}.yaml"
            write_examples(examples, n)
            results[n] = run_train(examples, Path(tmp) / f"model_{n}.yaml")
    base_t, base_c, base_m = results[counts[0]]
    print("wall and CPU (user + sys) seconds of the whole command; on a shared machine wall time mostly")
    print("measures the neighbours' load, CPU time the work (the goals are judged on both, CPU first)")
    print(f"{'examples':>9} {'wall (s)':>9} {'x base':>7} {'cpu (s)':>8} {'x base':>7} {'peak (MB)':>10} {'x base':>7}  goal")
    for n in counts:
        t, c, m = results[n]
        goal = GOALS.get(n)
        verdict = ""
        if goal:
            memory_ok = goal[1] is None or m < goal[1]
            verdict = (f"< {goal[0]:g} s" + (f", < {goal[1]:g} MB" if goal[1] else "")
                       + f": cpu {'met' if c < goal[0] and memory_ok else 'MISSED'}, wall {'met' if t < goal[0] and memory_ok else 'MISSED'}")
        print(f"{n:>9} {t:>9.2f} {t / base_t:>7.2f} {c:>8.2f} {c / base_c:>7.2f} {m:>10.0f} {m / base_m:>7.2f}  {verdict}")
    print(f"load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")

if __name__ == "__main__":
    main()
