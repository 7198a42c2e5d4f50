"""Where the 500 Hz path's CPU time goes, without ROS: ``python scripts/profile_torque_path.py [--controller
convex_mpc] [--ticks 2000] [--period 0.002]``.

Runs the simulator node's per-step work (state, sensors, wrench, the low_state message packed, the joint
command read back and driven, termination) and the controller node's per-tick work (the message read,
the estimator, the controller's joint command, the command packed) in one loop on the same plant, the MPC
in its helper process as the real-time pair runs it; times each stage with ``time.process_time`` (this
process's CPU, all threads) per tick. Prints a table of the median and mean microseconds per stage and
writes JSON. ``--period``: each tick's simulator stages start a period of wall time after the last's, and
its controller stages half a period after them (the loop sleeps in between, as each node waits for the other's
message), instead of at once (a hot loop); with ``--one-wake`` the controller stages follow the simulator's
at once, so that only the simulator's stages run right after the sleep. What the nodes measure beyond these
sums is their messaging: rclpy and DDS.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quadsbs.bench import machine
from quadsbs.config import load_config
from quadsbs.control.locomotion import LocomotionController
from quadsbs.control.reference import VelocityCommand
from quadsbs.estimation.kinematic_inertial import KinematicInertialEstimator
from quadsbs.estimation.source import StateSource
from quadsbs.experiments.episode import make_plant
from quadsbs.files import write_json
from quadsbs.motors import JointCommand
from quadsbs.robots.description import load_robot
from quadsbs.ros.messages import LOW_STATE_SIZE, pack_low_state, read_low_state


class _Message:
    """What rclpy hands a callback: an object with ``data``, here a NumPy array written in place."""

    def __init__(self, size: int):
        self.data = self.values = np.zeros(size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="convex_mpc")
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--period", type=float, default=0.0,
                        help="[s] between the ticks' starts, sleeping in between (0: a hot loop)")
    parser.add_argument("--one-wake", action="store_true",
                        help="with --period: no sleep between the simulator's stages and the controller's")
    parser.add_argument("--wall", action="store_true", help="wall time per stage instead of this process's CPU")
    parser.add_argument("--out", type=Path, default=Path("torque_path.json"))
    args = parser.parse_args()
    cfg = load_config([f"controller={args.controller}", "motors.command=joint_targets"])
    robot = load_robot(cfg.robot)
    plant = make_plant(cfg, robot, 3600.0)
    world = plant.world
    controller = LocomotionController.from_config(cfg, robot)
    source = StateSource(KinematicInertialEstimator(robot, cfg.estimator), robot.foot_radius)
    command = VelocityCommand(vx=0.5)
    controller.warm_up(world.state(), command)
    controller.solve_in_background(process=True)
    state_msg, command_msg = _Message(LOW_STATE_SIZE), _Message(60)
    stages = ("sim: state + sensors", "sim: pack low_state", "sim: read command + step (wrench, drive, termination)",
              "ctrl: read low_state", "ctrl: estimator", "ctrl: joint command", "ctrl: pack command")
    spent = np.zeros((args.ticks, len(stages)))
    clock = time.perf_counter if args.wall else time.process_time
    motors: JointCommand | None = None
    start = time.perf_counter()
    for tick in range(args.ticks):
        time.sleep(max(start + tick * args.period - time.perf_counter(), 0.0))
        t = world.time
        sim = [clock()]
        state = world.state()
        reading = plant.read(state)
        sim.append(clock())
        pack_low_state(reading, state_msg.values)
        sim.append(clock())
        fell = None if motors is None else plant.step(JointCommand.unpacked(command_msg.values))
        sim.append(clock())
        if not args.one_wake:
            time.sleep(max(start + (tick + 0.5) * args.period - time.perf_counter(), 0.0))
        ctrl = [clock()]
        readings = read_low_state(state_msg, 0.5)
        ctrl.append(clock())
        seen = source.state(readings, controller.last.contact, start=state.base_position)
        ctrl.append(clock())
        motors = controller.compute_joint_command(seen, command, t)
        ctrl.append(clock())
        command_msg.values[:] = motors.packed()
        ctrl.append(clock())
        spent[tick] = np.concatenate([np.diff(sim), np.diff(ctrl)])  # each side's stages, not the sleep between
        if fell is not None:
            raise SystemExit(f"the robot fell at {t:.2f} s: {fell}")
    controller.close()
    spent = spent[args.ticks // 10:] * 1e6  # the first tenth warms caches
    rows = [{"stage": s, "median_us": float(np.median(spent[:, i])), "mean_us": float(spent[:, i].mean())}
            for i, s in enumerate(stages)]
    print(f"{'stage':<28}{'median us':>10}{'mean us':>9}")
    for row in rows:
        print(f"{row['stage']:<28}{row['median_us']:>10.1f}{row['mean_us']:>9.1f}")
    for side in ("sim", "ctrl"):
        total = sum(r["mean_us"] for r in rows if r["stage"].startswith(side))
        print(f"{side + ' total (mean)':<28}{'':>10}{total:>9.1f}")
    write_json(args.out, {"machine": machine(), "controller": args.controller, "ticks": args.ticks,
                          "period_s": args.period, "one_wake": args.one_wake,
                          "clock": "wall" if args.wall else "process CPU", "rows": rows})


if __name__ == "__main__":
    main()
