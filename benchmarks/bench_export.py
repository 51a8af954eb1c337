"""Benchmark `retarget export` against `retarget replay` on the generated one-hour session (108,000 frames at 30 Hz).

The session and model are ``bench_replay.generate``'s (a simulated HERB session, 11 examples, one
tracking gap). Measured in the same run, each in a fresh child process, interleaved:

- replay: ``retarget replay SESSION --model`` (read, arm angles, predictions, FK, Rerun recording);
- export: ``retarget export SESSION --model --out hour.mcap`` (read, arm angles, the final function's
  prediction, replay's plan, limits: Ruckig follows wherever HERB's URDF speed limits of 0.75-2.5 rad/s
  are exceeded, which on this noisy session is most samples of /j1-/j4, then 108,000 JointState messages);
- export to a LeRobot dataset (``--format lerobot``: resampled to 30 Hz, data and meta Parquet files).

Prints medians over ``--repeats`` runs, wall and CPU (user + sys) seconds, and the ratio export / replay
against the goal of issue 24 (within 1.5x). On a shared machine wall time mostly measures the
neighbours' load, CPU time the work.

    /work/venv/bin/python benchmarks/bench_export.py [--frames 108000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def child(kind: str, log: Path, model: Path, out: Path) -> dict[str, float]:
    import rerun  # noqa: F401  imports are not what is measured
    import ruckig  # noqa: F401
    import yourdfpy  # noqa: F401

    from retarget_cli.cli import main

    command = ["replay"] if kind == "replay" else ["export"]
    command += [str(log), "--model", str(model), "--out", str(out), "--json"]
    command += ["--format", "lerobot"] if kind == "lerobot" else []
    start, cpu = time.perf_counter(), _cpu()
    try:
        main(command)  # the command line, parsed and run in this process
    except SystemExit as exc:
        if exc.code:
            raise
    return {"seconds": time.perf_counter() - start, "cpu": _cpu() - cpu}


def measure(*args: str) -> dict[str, float]:
    proc = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"child {args[0]} failed:\n{proc.stderr[-2000:]}")
    line = next(line for line in proc.stdout.splitlines() if line.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=108_000)
    parser.add_argument("--repeats", type=int, default=3)
    options = parser.parse_args()
    from bench_replay import generate

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        start = time.perf_counter()
        log, model = generate(folder, options.frames)
        print(f"generated {options.frames} frames in {time.perf_counter() - start:.1f} s")
        runs: dict[str, list[dict[str, float]]] = {"replay": [], "export": [], "lerobot": []}
        outs = {"replay": folder / "run.rrd", "export": folder / "trajectory.mcap", "lerobot": folder / "dataset"}
        for _ in range(options.repeats):  # interleaved, so a burst of load on the machine hits all
            for kind in runs:
                runs[kind].append(measure(kind, str(log), str(model), str(outs[kind])))
        sizes = {k: sum(p.stat().st_size for p in ([v] if v.is_file() else v.rglob("*")) if p.is_file())
                 for k, v in outs.items()}
    print(f"medians of {options.repeats} runs; wall and CPU (user+sys) seconds of the command, in process")
    for key, label in (("seconds", "wall"), ("cpu", "cpu")):
        median = {k: statistics.median(r[key] for r in v) for k, v in runs.items()}
        print(f"[{label}] replay (.rrd)            {median['replay']:7.2f} s")
        print(f"[{label}] export (.mcap JointState) {median['export']:7.2f} s")
        print(f"[{label}] export (LeRobot dataset)  {median['lerobot']:7.2f} s")
        print(f"[{label}] export mcap / replay = {median['export'] / median['replay']:5.2f}x (goal <= 1.5); "
              f"lerobot / replay = {median['lerobot'] / median['replay']:5.2f}x")
    print("outputs: " + ", ".join(f"{k} {v / 1e6:.0f} MB" for k, v in sizes.items()))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        result = child(*sys.argv[2:3], *map(Path, sys.argv[3:6]))
        result["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        print("RESULT " + json.dumps(result))
    else:
        main()
