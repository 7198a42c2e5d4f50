"""Compare controller ticks of several configs in one process, alternating between them, so that a
machine whose speed drifts affects all alike:

    python scripts/compare_ticks.py "controller=naive" "controller=naive controller.num_knots=4" \\
        "controller=convex_mpc"

Each argument is one config's overrides; prints median and p90 of ``rounds`` x ``ticks`` solves each.
"""

import argparse
import time

import numpy as np

from quadsbs.bench import _problem
from quadsbs.config import load_config
from quadsbs.mpc.registry import make_predictive_controller
from quadsbs.robots.description import load_robot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="+", help="space-separated overrides of one config, quoted")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--ticks", type=int, default=20)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    cases = []
    for overrides in args.configs:
        cfg = load_config(overrides.split())
        robot = load_robot(cfg.robot)
        mpc = make_predictive_controller(cfg.controller, robot.mass, robot.inertia(cfg.controller.inertia),
                                         device=cfg.device, dtype=cfg.dtype)
        problems = [_problem(robot, cfg, rng) for _ in range(16)]
        for problem in problems[:3]:  # compiles, when compiled
            mpc.solve(problem)
        cases.append((overrides, mpc, problems, []))
    for _ in range(args.rounds):
        for _, mpc, problems, times in cases:
            for i in range(args.ticks):
                start = time.perf_counter()
                mpc.solve(problems[i % len(problems)])
                times.append(time.perf_counter() - start)
    for overrides, _, _, times in cases:
        ms = 1e3 * np.asarray(times)
        print(f"{overrides:<60} median {np.median(ms):7.2f} ms  p90 {np.percentile(ms, 90):7.2f} ms")


if __name__ == "__main__":
    main()
