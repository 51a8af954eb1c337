"""Speed of the robot module's batched forward kinematics against yourdfpy, timed in the same run.

Run: /work/venv/bin/python benchmarks/bench_fk.py [--robot herb|iiwa14] [--frames 108000] [--quick]

Prints medians of: ``Robot.forward_kinematics`` (poses (F, L, 4, 4)) and
``Robot.link_translations_quaternions`` (what replay logs) over 108,000 random configurations (a
one-hour session at 30 Hz), and the baseline: yourdfpy's per-frame loop (``update_cfg`` then
``get_transform`` for every link) on a 1,000-frame slice. Ratios are per frame. Goal (issue 4):
forward kinematics at or below 2 us per frame. Also checks that both give the same poses.
"""

from __future__ import annotations

import argparse

import numpy as np
import yourdfpy
from timing import median_seconds  # benchmarks/timing.py, beside this script

from retarget_cli.config import load_robot_config
from retarget_cli.robot import load_robot

GOAL_US = 2.0



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="herb")
    parser.add_argument("--frames", type=int, default=108_000)
    parser.add_argument("--slice", type=int, default=1_000, help="frames for the yourdfpy loop")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7

    config = load_robot_config(args.robot)
    robot = load_robot(config)
    model = yourdfpy.URDF.load(str(config.urdf), load_meshes=False)
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (args.frames, len(robot.joint_names)))
    part = Q[: args.slice]

    def yourdfpy_loop() -> np.ndarray:
        out = np.empty((len(part), len(robot.link_names), 4, 4))
        for f, q in enumerate(part):
            model.update_cfg(q)
            for k, link in enumerate(robot.link_names):
                out[f, k] = model.get_transform(link, config.base_link)
        return out

    error = float(np.abs(robot.forward_kinematics(part) - yourdfpy_loop()).max())
    fk = median_seconds(lambda: robot.forward_kinematics(Q), repeats) / args.frames * 1e6
    tq = median_seconds(lambda: robot.link_translations_quaternions(Q), repeats) / args.frames * 1e6
    naive = median_seconds(yourdfpy_loop, max(1, repeats // 2)) / args.slice * 1e6

    print(f"robot {config.name}: {len(robot.link_names)} links, {len(robot.joint_names)} joints; "
          f"{args.frames} frames (baseline slice {args.slice}), median of {repeats}")
    print(f"{'method':<46} {'us/frame':>10} {'vs yourdfpy':>12}")
    print(f"{'yourdfpy update_cfg + get_transform (loop)':<46} {naive:>10.2f} {1.0:>11.1f}x")
    print(f"{'forward_kinematics (F, L, 4, 4)':<46} {fk:>10.3f} {naive / fk:>11.1f}x")
    print(f"{'link_translations_quaternions (F, L, 3 + 4)':<46} {tq:>10.3f} {naive / tq:>11.1f}x")
    print(f"goal <= {GOAL_US} us/frame: {'met' if fk <= GOAL_US else 'NOT met'} ({fk:.3f}); "
          f"max |difference| vs yourdfpy on the slice: {error:.1e}")


if __name__ == "__main__":
    main()
