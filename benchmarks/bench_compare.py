"""compare-kernels' sweep time against baselines timed in the same run, on a bundled sample.

Run: python benchmarks/bench_compare.py [--session sample_logs/herb_unnatural.mcap] [--repeats 3]

Prints medians (over ``--repeats`` runs, after one warm-up) of:

- the sweep: ``compare.compare_session`` with the defaults (every sweep point trained and measured,
  the matched rivals solved, the fronts and the summary), as ``retarget compare-kernels`` runs it;
- baseline "old 5-method run": ``compare_methods`` on what compare-kernels trained before issue 9
  (prior, w/4, w, 4w, c, global offset, batch ridge);
- baseline "one method": ``compare_methods`` on fixed curvature c alone (training plus every metric);
- the matched rivals alone (``matched_rivals``: the bisections);
- reading the session (``commands.common.load_inputs``), which every run pays once.

and the ratios sweep / old run and sweep / one method. Reading, the recording and the audit are not in the
sweep figure (the command adds them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from timing import median_seconds  # benchmarks/timing.py, beside this script

from retarget_cli.commands.common import load_inputs
from retarget_cli.commands.compare import build_problem
from retarget_cli.compare import MethodSpec, compare_methods, compare_session, default_methods, matched_rivals
from retarget_cli.retargeter import TrainingSettings

REPO = Path(__file__).resolve().parent.parent



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--session", type=Path, default=REPO / "sample_logs" / "herb_unnatural.mcap")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    read = median_seconds(lambda: load_inputs(args.session, None, None), args.repeats, warm_up=True)
    inputs = load_inputs(args.session, None, None)
    base = TrainingSettings.from_kernel_defaults(inputs.config.kernel)
    problem, used = build_problem(inputs, base)
    w, c = base.width, base.curvature
    result = compare_session(problem, w, c)
    methods = len(result.metrics)

    sweep = median_seconds(lambda: compare_session(problem, w, c), args.repeats, warm_up=True)
    old = median_seconds(lambda: compare_methods(problem, default_methods((w / 4, w, 4 * w), (c,), w)), args.repeats, warm_up=True)
    one = median_seconds(lambda: compare_methods(problem, [MethodSpec("fixed-curvature", curvature=c)]), args.repeats, warm_up=True)
    rivals = median_seconds(lambda: matched_rivals(problem, c), args.repeats, warm_up=True)

    print(f"session {args.session.name}: {problem.frames_x.shape[0]} frames, {used.size} examples; "
          f"sweep of {methods} methods ({len(result.grid.widths)} widths, {len(result.grid.curvatures)} curvatures, "
          f"{len(result.rivals.specs())} rivals); medians of {args.repeats} runs")
    print(f"  read the session (load_inputs)        {read:7.3f} s")
    print(f"  compare-kernels sweep (compare_session) {sweep:7.3f} s")
    print(f"    of which matched rivals (bisection) {rivals:7.3f} s")
    print(f"  baseline: old 5-method run (7 rows)   {old:7.3f} s   sweep / old = {sweep / old:5.2f}x")
    print(f"  baseline: one method (fixed curvature) {one:7.3f} s   sweep / one = {sweep / one:5.2f}x "
          f"({sweep / one / methods:.2f}x per method)")


if __name__ == "__main__":
    main()
