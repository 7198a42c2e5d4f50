"""``quadsbs-unitree-sim``: a simulated Unitree robot that speaks the robot's own low-level messages, as
Unitree's unitree_mujoco does, so that a controller is tested against it and then pointed at the robot.

``python -m quadsbs.unitree.sim [--domain 1] [--interface lo] [--duration S] [--summary FILE] [--lockstep]
[OVERRIDES]``: our MuJoCo world (``robot=go2`` unless the overrides name another), in real time, publishes
``rt/lowstate`` (unitree_go LowState_: motors in Unitree's order, IMU, foot forces) every physics step and
closes the PD of the latest ``rt/lowcmd`` (its CRC checked) at every step, as the motor drivers do. Until
the first command it holds the joints at its start pose (a robot on its own firmware's stand); the
termination rules count from then. ``--summary`` writes a JSON of the run (fell, where, commands taken).

``--lockstep`` (for tests, with ``quadsbs-unitree --lockstep``): sim time waits for the bridge. Each state
is published once the command answering the last one has come (its ``reserve`` the state's ``tick``), a host
period (``motors.host_rate``, the bridge's 250 Hz by default) of physics steps later; a state left
unanswered for ``--resend-s`` is sent again. A controller of any speed then sees the robot as it would at
full speed.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading
import time

import numpy as np
from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowState_
from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_, LowState_

from quadsbs.experiments.episode import make_plant
from quadsbs.motors import JointCommand
from quadsbs.sim.plant import Plant
from quadsbs.unitree.crc import checksum
from quadsbs.unitree.messages import MotorOrder, add_connection_arguments, joint_command, parse_command_line

log = logging.getLogger("quadsbs")

FOOT_FORCE = 100.0  # what a touching foot's sensor reads here (Unitree's raw counts, not newtons)
_HOLD_KP, _HOLD_KD = 80.0, 2.0  # the stand before the first command


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_connection_arguments(parser, domain=1)
    parser.add_argument("--duration", type=float, default=0.0, help="simulated seconds after the first command "
                        "(0: until stopped)")
    parser.add_argument("--summary", default="", help="a JSON file written at the end")
    parser.add_argument("--lockstep", action="store_true", help="sim time waits for each command (tests)")
    parser.add_argument("--resend-s", type=float, default=1.0, help="lock-step: an unanswered state is sent again "
                        "after this many wall seconds")
    # motors.host_rate: the bridge's; in lock-step the physics steps between two states.
    args, cfg, robot = parse_command_line(parser, argv, ["robot=go2", "motors.host_rate=250"])
    plant = make_plant(cfg, robot, args.duration or 3600.0)
    world = plant.world
    order = MotorOrder(list(cfg.robot.joints))
    crc = checksum()
    ChannelFactoryInitialize(args.domain, args.interface)
    latest: dict[str, object] = {}
    arrived = threading.Condition()
    counts = {"commands": 0, "bad_crc": 0}

    def on_command(msg) -> None:  # a DDS thread: each command read once, as the drivers will track it
        if msg.crc != crc.Crc(msg):
            counts["bad_crc"] += 1
            return
        command = joint_command(msg, order)
        with arrived:
            latest["command"], latest["answers"] = command, msg.reserve  # lock-step: the tick it answers
            counts["commands"] += 1
            arrived.notify()

    subscriber = ChannelSubscriber("rt/lowcmd", LowCmd_)
    subscriber.Init(on_command, 10)
    publisher = ChannelPublisher("rt/lowstate", LowState_)
    publisher.Init()
    message = unitree_go_msg_dds__LowState_()
    start_pose = world.state().joint_positions.copy()
    hold = JointCommand(start_pose, np.zeros(12), np.full(12, _HOLD_KP), np.full(12, _HOLD_KD), np.zeros(12))
    log.info("%s on %s: rt/lowstate out, rt/lowcmd in (domain %d, %s)", robot.name, cfg.terrain.name,
             args.domain, args.interface)
    start, began, fall_reason = world.state().base_position.copy(), None, None
    behind, started = 0, time.monotonic()
    per_command = cfg.motors.steps_per_tick(cfg.sim_dt)
    stop = threading.Event()  # Ctrl-C or SIGTERM: no state after it, the summary written
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    while not stop.is_set() and fall_reason is None and (began is None or not args.duration
                                                         or world.time - began < args.duration - 1e-9):
        _publish(message, publisher, plant, order, crc)
        with arrived:
            while args.lockstep and latest.get("answers") != message.tick and not stop.is_set():
                if not arrived.wait(args.resend_s):
                    publisher.Write(message)  # the same state again: the plant has not stepped
            command = latest.get("command")
        if stop.is_set():
            break
        if command is not None and began is None:
            began = world.time
            log.info("first command at %.3f s: the drivers follow rt/lowcmd", world.time)
        driven = hold if command is None else command
        if args.lockstep:
            due = plant.steps + per_command
        else:  # sim time follows wall time: steps that came due while this one ran are run at once
            due = max(int((time.monotonic() - started) / cfg.sim_dt), plant.steps + 1)
            behind += due - plant.steps - 1
        while plant.steps < due and fall_reason is None:
            fell = plant.step(driven)
            if began is not None:
                fall_reason = fell
        if not args.lockstep:
            time.sleep(max(started + plant.steps * cfg.sim_dt - time.monotonic(), 0.0))
    end = world.state().base_position
    outcome = {"fell": fall_reason is not None, "fall_reason": fall_reason, "sim_time": world.time,
               "controlled_s": None if began is None else world.time - began, "start": start.tolist(),
               "end": end.tolist(), "commands": counts["commands"], "bad_crc": counts["bad_crc"], "steps": plant.steps,
               "steps_behind": behind}
    log.info("summary: %s", outcome)
    if args.summary:
        with open(args.summary, "w") as f:
            json.dump(outcome, f, indent=2)


def _publish(message, publisher, plant: Plant, order: MotorOrder, crc) -> None:
    reading = plant.read()
    for ours, slot in enumerate(order.motors):
        motor = message.motor_state[slot]
        motor.q, motor.dq = float(reading.joint_positions[ours]), float(reading.joint_velocities[ours])
    imu = message.imu_state
    imu.quaternion = [float(v) for v in reading.orientation]
    imu.gyroscope = [float(v) for v in reading.angular_velocity]
    imu.accelerometer = [float(v) for v in reading.specific_force]
    force = [0] * 4
    for ours, theirs in enumerate(order.feet):
        force[theirs] = int(FOOT_FORCE * bool(reading.foot_contact[ours]))
    message.foot_force = force
    message.tick = int(round(plant.world.time * 1000)) & 0xFFFFFFFF
    message.crc = crc.Crc(message)
    publisher.Write(message)


if __name__ == "__main__":
    main()
