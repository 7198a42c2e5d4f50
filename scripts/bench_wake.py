"""What a loop that sleeps between its ticks pays on waking, on this machine: ``python scripts/bench_wake.py
[--repeats 300] [--work-us 50 200] [--out bench_wake.json]``.

Times one stage of the torque path (the kinematic-inertial estimator's update on a reading at rest, CPU time
of this process) right after sleeps of 0 to 8 ms, as a 500 Hz loop sleeps between two ticks; then the same
while this process holds ``/dev/cpu_dma_latency`` at 0 (the PM QoS request real-time setups make, as
cyclictest does: no deep idle state; needs write access, else skipped). On a virtual machine whose idle vCPUs
halt, the stage costs several times its hot-loop figure after a long sleep. ``--work-us``: also, for each
figure, two synthetic stages that take about that many microseconds in a hot loop, one interpreted (a
CPython loop over 64 small dicts) and one compiled (a numba loop over one array): whether code that
touches less memory pays less on waking. Prints a table and writes JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import struct
import time
from pathlib import Path

import numpy as np
from numba import njit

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


@njit(cache=True)
def _compiled_work(values: np.ndarray, rounds: int) -> float:
    total = 0.0
    for k in range(rounds):
        for i in range(values.shape[0]):
            total += values[i] * 1.0000001 + k
    return total


def _interpreted_work(objects: list, rounds: int) -> float:
    total = 0.0
    for _ in range(rounds):
        for item in objects:
            total += item["value"] * 1.0000001
    return total


def synthetic_stages(work_us: float) -> dict:
    """An interpreted and a compiled stage, each with its rounds set so that it takes ``work_us`` CPU
    microseconds in a hot loop here."""
    values, objects = np.random.default_rng(0).random(64), [{"value": float(i)} for i in range(64)]
    stages = {}
    for kind, work, data in (("interpreted", _interpreted_work, objects), ("compiled", _compiled_work, values)):
        work(data, 1)  # compiled (or loaded from numba's cache) before it is timed
        per_round = stage_after(0.0, lambda work=work, data=data: work(data, 200), 50) / 200
        rounds = max(1, round(work_us / per_round))
        stages[f"{kind} {work_us:g} us"] = lambda work=work, data=data, rounds=rounds: work(data, rounds)
    return stages


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--work-us", type=float, nargs="*", default=[],
                        help="hot-loop cost of the synthetic stages (none by default)")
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

    stages = {"estimator update": stage}
    for work_us in args.work_us:
        stages.update(synthetic_stages(work_us))

    def row(idle: str, name: str) -> dict:
        return {"idle": idle, "stage": name,
                **{f"after_{1e3 * p:g}_ms_us": stage_after(p, stages[name], args.repeats) for p in _PAUSES}}

    rows = [row("default", name) for name in stages]
    try:
        request = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
    except OSError as error:
        print(f"/dev/cpu_dma_latency: {error.strerror}: the PM QoS rows are skipped")
    else:
        os.write(request, struct.pack("i", 0))
        rows += [row("cpu_dma_latency 0", name) for name in stages]
        os.close(request)
    print(f"{'idle':<20}{'stage':<24}" + "".join(f"{f'after {1e3 * p:g} ms':>14}" for p in _PAUSES)
          + "   (CPU us, median)")
    for r in rows:
        print(f"{r['idle']:<20}{r['stage']:<24}" + "".join(f"{r[f'after_{1e3 * p:g}_ms_us']:>14.1f}" for p in _PAUSES))
    write_json(args.out, {"machine": machine(), "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
