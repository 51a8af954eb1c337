"""Speed of the offset learner against the issue-3 goals and a naive baseline timed in the same run.

Run: /work/venv/bin/python benchmarks/bench_learner.py [--quick]

Prints medians of: update time and single-frame predict time against the number of terms
(10, 100, 1000, 10000), batch predict throughput for 108,000 frames at 100 terms, and the achieved
maximum curvature (curvature_report: screening plus pattern search) at 11 terms (the sample
sessions' size; `retarget train` runs it without the search after every example and with it on
the final offset and once per example in its audit) and 50 terms. Baselines
(same run, same data): a plain Python loop over terms for single-frame predict, and a broadcast
(n, m, d) difference for batch predict. Goals: update < 100 us at 1000 terms; single predict < 30 us
at 100 terms; 108k frames x 100 terms < 0.5 s.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from timing import median_seconds  # benchmarks/timing.py, beside this script

from retarget_cli.learner import FixedCurvature, OffsetLearner, curvature_report

D_IN, D_OUT = 4, 7



def learner_with(m: int, rng: np.random.Generator, per_joint: bool = False) -> OffsetLearner:
    """A learner holding ``m`` terms spread over HERB-like arm angles (J1 around pi)."""
    centres = rng.uniform([2.0, -1.5, -1.5, 0.0], [4.5, 1.5, 1.5, 2.5], (m, D_IN))
    coefs = rng.normal(size=(m, D_OUT)) * 0.2
    policy = FixedCurvature(2.0, per_joint=per_joint)
    if per_joint:
        widths = np.minimum(2.0 / np.abs(coefs), 1e4)
    else:
        widths = np.minimum(2.0 / np.linalg.norm(coefs, axis=1), 1e4)
    return OffsetLearner.from_terms(centres, coefs, widths, policy, regularization=1e-3)


def naive_predict_one(learner: OffsetLearner, x: np.ndarray) -> np.ndarray:
    """Baseline: a Python loop over terms (what a direct transcription of the sum does)."""
    out = np.zeros(D_OUT)
    for c, a, w in zip(learner.centres, learner.coefficients, learner.widths):
        d = x - c
        out += a * math.exp(-0.5 * w * float(d @ d))
    return out


def naive_predict_batch(learner: OffsetLearner, X: np.ndarray) -> np.ndarray:
    """Baseline: one broadcast (n, m, d) difference, no chunking, no GEMM."""
    diff = X[:, None, :] - learner.centres[None]
    return np.exp(-0.5 * learner.widths * (diff**2).sum(axis=2)) @ learner.coefficients


def bench_updates(sizes: list[int], repeats: int, rng: np.random.Generator) -> None:
    print("update and single-frame predict against the number of terms (medians, microseconds)")
    print(f"{'terms':>7} {'update':>9} {'predict_one':>12} {'predict(1,4)':>13} {'naive loop':>11} {'ratio':>7}")
    for m in sizes:
        base = learner_with(m, rng)
        xs, ys = rng.uniform(2.0, 4.5, (repeats, D_IN)), rng.normal(size=(repeats, D_OUT)) * 0.2

        # each timed update starts from an m-term learner with spare capacity (steady state: the
        # copy and the amortised doubling of the arrays are outside the timing)
        def one_update(i: int = 0) -> float:
            learner = base.copy()
            learner.update(xs[i - 1], ys[i - 1])  # grows the trimmed copy's arrays
            t0 = time.perf_counter()
            learner.update(xs[i], ys[i])
            return time.perf_counter() - t0

        t_update = float(np.median([one_update(i) for i in range(repeats)]))
        x = xs[0]
        t_one = median_seconds(lambda: base.predict_one(x), repeats, inner=20)
        t_batch1 = median_seconds(lambda: base.predict(x[None]), repeats, inner=20)
        naive_reps = max(5, repeats // max(1, m // 100))
        t_naive = median_seconds(lambda: naive_predict_one(base, x), naive_reps)
        print(
            f"{m:>7} {t_update * 1e6:>9.1f} {t_one * 1e6:>12.1f} {t_batch1 * 1e6:>13.1f} "
            f"{t_naive * 1e6:>11.1f} {t_naive / t_one:>6.0f}x"
        )
        if m == 1000:
            goal("update at 1000 terms", t_update * 1e6, 100.0, "us")
        if m == 100:
            goal("single-frame predict at 100 terms", t_one * 1e6, 30.0, "us")


def bench_batch(frames: int, terms: int, repeats: int, rng: np.random.Generator) -> None:
    print(f"\nbatch predict: {frames} frames x {terms} terms (medians, seconds)")
    X = rng.uniform(1.8, 4.7, (frames, D_IN))
    vector, per_joint = learner_with(terms, rng), learner_with(terms, rng, per_joint=True)
    t_vec = median_seconds(lambda: vector.predict(X), repeats)
    t_pj = median_seconds(lambda: per_joint.predict(X), repeats)
    t_naive = median_seconds(lambda: naive_predict_batch(vector, X), max(1, repeats // 2))
    err = float(np.max(np.abs(vector.predict(X[:5000]) - naive_predict_batch(vector, X[:5000]))))
    print(f"  vector widths     {t_vec:8.3f} s  ({frames / t_vec / 1e6:.2f} M frames/s)")
    print(f"  per-joint widths  {t_pj:8.3f} s  ({frames / t_pj / 1e6:.2f} M frames/s)")
    print(f"  naive broadcast   {t_naive:8.3f} s  (ratio {t_naive / t_vec:.1f}x; max |difference| {err:.1e})")
    goal(f"{frames} frames x {terms} terms", t_vec, 0.5, "s")


def bench_curvature(sizes: list[int], repeats: int, rng: np.random.Generator) -> None:
    print("\nachieved maximum curvature, curvature_report (medians, milliseconds)")
    print(f"{'terms':>7} {'starts':>7} {'search':>9} {'no search':>10}")
    for m in sizes:
        # centres closer than learner_with's spread, so pairs overlap and the search has peaks to climb
        learner = learner_with(m, rng)
        learner = OffsetLearner.from_terms(
            3.2 + 0.5 * (learner.centres - 3.2), learner.coefficients, learner.widths, learner.policy
        )
        t_search = median_seconds(lambda: curvature_report(learner), repeats)
        t_screen = median_seconds(lambda: curvature_report(learner, search=False), repeats)
        starts = curvature_report(learner, search=False).n_starts
        print(f"{m:>7} {starts:>7} {t_search * 1e3:>9.2f} {t_screen * 1e3:>10.2f}")


def goal(what: str, value: float, limit: float, unit: str) -> None:
    verdict = "MET" if value < limit else "MISSED"
    print(f"  goal {what}: {value:.3g} {unit} < {limit:g} {unit}: {verdict} ({limit / value:.1f}x margin)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    repeats = 20 if args.quick else 200
    bench_updates([10, 100, 1000, 10000], repeats, rng)
    bench_batch(108_000, 100, 3 if args.quick else 7, rng)
    bench_curvature([11, 50], 5 if args.quick else 31, rng)


if __name__ == "__main__":
    main()
