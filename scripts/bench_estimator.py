"""One update of the kinematic-inertial estimator, timed: ``python scripts/bench_estimator.py [--updates 5000]``.

Aliengo at its nominal stance with moving joints, two legs in stance switching every 0.3 s (the filter's
per-read cost at the torque rate); prints median and p90 and writes JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from quadsbs.bench import machine
from quadsbs.config import load_config
from quadsbs.estimation.kinematic_inertial import EstimatorConfig, KinematicInertialEstimator
from quadsbs.files import write_json
from quadsbs.robots.description import load_robot
from quadsbs.state import SensorReadings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=5000)
    parser.add_argument("--out", type=Path, default=Path("bench_estimator.json"))
    args = parser.parse_args()
    robot = load_robot(load_config([]).robot)
    estimator = KinematicInertialEstimator(robot, EstimatorConfig())
    start = robot.nominal_state()
    reading = SensorReadings(0.0, start.base_quaternion, np.array([0.1, 0.0, 0.05]), np.array([0.2, 0.0, 9.81]),
                             start.joint_positions, np.full(12, 0.3))
    estimator.reset(start.base_position, reading)
    diagonal = np.array([True, False, False, True])
    times = []
    for i in range(1, args.updates + 1):
        reading = dataclasses.replace(reading, time=0.002 * i)
        contact = diagonal if (i // 150) % 2 else ~diagonal
        begin = time.perf_counter()
        estimator.update(reading, contact)
        times.append(time.perf_counter() - begin)
    us = 1e6 * np.array(times)
    print(f"estimator update: median {np.median(us):.1f} us, p90 {np.percentile(us, 90):.1f} us "
          f"({args.updates} updates)")
    write_json(args.out, {"machine": machine(), "updates": args.updates, "median_us": float(np.median(us)),
                          "p90_us": float(np.percentile(us, 90))})


if __name__ == "__main__":
    main()
