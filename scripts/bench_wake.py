"""What a loop that sleeps between its ticks pays on waking, on this machine: ``python scripts/bench_wake.py
[--repeats 300] [--out bench_wake.json]``.

Times one stage of the torque path (the kinematic-inertial estimator's update on a reading at rest, CPU time
of this process) right after sleeps of 0 to 8 ms, as a 500 Hz loop sleeps between two ticks; then the same
while this process holds ``/dev/cpu_dma_latency`` at 0 (the PM QoS request real-time setups make, as
cyclictest does: no deep idle state; needs write access, else skipped). On a virtual machine whose idle vCPUs
halt, the stage costs several times its hot-loop figure after a long sleep. Prints a table and writes JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import struct
import time
from pathlib import Path

import numpy as np

from quadsbs.bench import machine
from quadsbs.config import load_config
from quadsbs.estimation.kinematic_inertial import KinematicInertialEstimator
from quadsbs.files import write_json
from quadsbs.robots.description import load_robot
from quadsbs.state import SensorReadings

_PAUSES = (0.0, 0.0005, 0.002, 0.008)  # [s]


def stage_after(pause: float, stage, repeats: int) -> float:
    """Median CPU microseconds of ``stage()`` run right after sleeping ``pause`` seconds."""
    spent = []
    for _ in range(repeats):
        time.sleep(pause)
        start = time.process_time()
        stage()
        spent.append(time.process_time() - start)
    return 1e6 * float(np.median(spent))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("bench_wake.json"))
    args = parser.parse_args()
    cfg = load_config([])
    robot = load_robot(cfg.robot)
    estimator = KinematicInertialEstimator(robot, cfg.estimator)
    rest = robot.nominal_state()
    reading = SensorReadings(0.0, rest.base_quaternion, np.zeros(3), np.array([0.0, 0.0, 9.81]),
                             rest.joint_positions, rest.joint_velocities, None)
    estimator.reset(rest.base_position, reading)
    clock = [0.0]
    stance = np.ones(4, dtype=bool)

    def stage() -> None:
        clock[0] += 0.002
        estimator.update(dataclasses.replace(reading, time=clock[0]), stance)

    rows = [{"idle": "default", **{f"after_{1e3 * p:g}_ms_us": stage_after(p, stage, args.repeats) for p in _PAUSES}}]
    try:
        request = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
    except OSError as error:
        print(f"/dev/cpu_dma_latency: {error.strerror}: the PM QoS row is skipped")
    else:
        os.write(request, struct.pack("i", 0))
        rows.append({"idle": "cpu_dma_latency 0",
                     **{f"after_{1e3 * p:g}_ms_us": stage_after(p, stage, args.repeats) for p in _PAUSES}})
        os.close(request)
    print(f"{'idle':<20}" + "".join(f"{f'after {1e3 * p:g} ms':>14}" for p in _PAUSES) + "   (CPU us, median)")
    for row in rows:
        print(f"{row['idle']:<20}" + "".join(f"{value:>14.1f}" for key, value in row.items() if key != "idle"))
    write_json(args.out, {"machine": machine(), "stage": "KinematicInertialEstimator.update", "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
