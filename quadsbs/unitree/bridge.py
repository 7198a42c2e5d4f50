"""``quadsbs-unitree``: quadsbs's controller on a Unitree robot, through Unitree's SDK 2 (docs/unitree.md).

``python -m quadsbs.unitree.bridge [--domain 0] [--interface eth0] [--duration S] [--stats FILE] [OVERRIDES]``
(``robot=go2 controller=convex_mpc command.vx=0.3 ...``, Hydra overrides as ``quadsbs.run`` takes them):
subscribes ``rt/lowstate``, maps Unitree's motor order to ours by name, estimates the base from the IMU,
leg kinematics and the foot force sensors (``estimator.contact=measured``), and publishes ``rt/lowcmd`` at
the torque rate with the SDK's CRC: stance legs feed-forward torque, swing legs position and velocity
targets with gains (``LocomotionController.compute_joint_command``), the MPC in its helper process.

Sequence: wait for the first state; stand up (``--stand-s``: the joints move from where they are to the
nominal stance under a PD); walk; on Ctrl-C, SIGTERM or ``--duration``, lie down again (back to the pose the
robot started in) and hold damping mode (zero stiffness, ``--damping``) for a second before exiting. Position
targets are clipped to the model's joint limits and feed-forward torques to its motor limits. A state with a
bad CRC or bad values is refused and counted; watchdog: no valid state for ``--stale-ms`` -> damping mode at
once, counted; once states come again the robot stands up anew before it walks.

On a Go2 the firmware's sport mode must be released first (Unitree's app, or the SDK's MotionSwitcherClient);
test against ``quadsbs-unitree-sim`` (domain 1, loopback) before pointing it at the robot's interface.

``--lockstep`` (tests, against ``quadsbs-unitree-sim --lockstep`` only: a robot does not wait): each state is
answered as it comes (nothing before the first), with the MPC solved inline at its ticks, and each command
carries the tick of the state it answers in LowCmd's ``reserve``; so the run does not depend on this
machine's speed (an eager sampler, say, with no compiled kernels at hand).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import logging
import math
import signal
import threading
import time

import numpy as np
from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowCmd_
from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_, LowState_

from quadsbs.control.locomotion import LocomotionController
from quadsbs.estimation.kinematic_inertial import KinematicInertialEstimator
from quadsbs.estimation.source import StateSource
from quadsbs.motors import JointCommand
from quadsbs.robots.description import RobotModel
from quadsbs.state import SensorReadings
from quadsbs.unitree.crc import checksum
from quadsbs.unitree.messages import (
    MotorOrder,
    add_connection_arguments,
    parse_command_line,
    readings,
    valid_readings,
    write_command,
)

log = logging.getLogger("quadsbs")

_STAND_KP, _STAND_KD = 60.0, 3.0  # [N m/rad], [N m s/rad]: the stand-up and lie-down PD


class RobotClock:
    """The robot's time [s] from LowState's ``tick`` (a millisecond counter, 32 bits), unwrapped."""

    def __init__(self):
        self._last, self._wraps = None, 0

    def seconds(self, msg) -> float:
        if self._last is not None and msg.tick < self._last:
            self._wraps += 1
        self._last = msg.tick
        return (msg.tick + self._wraps * 2**32) / 1000.0


class StateGate:
    """A LowState_ as readings at the robot's clock, or None, counted in :attr:`refused`, when its CRC is wrong
    (``bad_crc``) or its values are not ones to act on (``invalid_states``: ``messages.valid_readings``)."""

    def __init__(self, order: MotorOrder, contact_threshold: float):
        self.order, self.contact_threshold = order, contact_threshold
        self.crc, self.clock = checksum(), RobotClock()
        self.refused = {"bad_crc": 0, "invalid_states": 0}
        self.tick = 0  # LowState's tick of the last state let through

    def readings(self, msg) -> SensorReadings | None:
        if msg.crc != self.crc.Crc(msg):
            self.refused["bad_crc"] += 1
            return None
        sensed = readings(msg, self.order, self.clock.seconds(msg), self.contact_threshold)
        if not valid_readings(sensed):
            self.refused["invalid_states"] += 1
            return None
        self.tick = msg.tick
        return sensed


class Bridge:
    """The controller between a Unitree robot's state and its command, one tick at a time (:meth:`tick`)."""

    def __init__(self, robot: RobotModel, controller: LocomotionController, state_source: StateSource,
                 order: MotorOrder, stand_s: float, damping: float):
        self.robot, self.controller, self.state_source, self.order = robot, controller, state_source, order
        self.stand_s, self.damping = stand_s, damping
        model = robot.pin_model
        joints = [model.joints[model.getJointId(n)] for n in robot.config.joints]
        self.lower = np.array([model.lowerPositionLimit[j.idx_q] for j in joints])
        self.upper = np.array([model.upperPositionLimit[j.idx_q] for j in joints])
        self.phase, self.phase_start, self.from_pose = "waiting", 0.0, None
        self.start_pose: np.ndarray | None = None
        self.counts = {"ticks": 0, "stand_downs": 0, "controlled_ticks": 0}

    def damped(self) -> JointCommand:
        return JointCommand.damping(self.damping)

    def _towards(self, target: np.ndarray, now: float) -> JointCommand:
        """The stand-up or lie-down PD: from ``from_pose`` to ``target``, a smooth ramp over ``stand_s``."""
        s = min((now - self.phase_start) / self.stand_s, 1.0)
        blend = 0.5 - 0.5 * math.cos(math.pi * s)
        q = self.from_pose + blend * (target - self.from_pose)
        return JointCommand(q, np.zeros(12), np.full(12, _STAND_KP), np.full(12, _STAND_KD), np.zeros(12))

    def _enter(self, phase: str, now: float, q: np.ndarray) -> None:
        log.info("unitree bridge: %s -> %s at %.2f s", self.phase, phase, now)
        self.phase, self.phase_start, self.from_pose = phase, now, q.copy()

    def tick(self, sensed: SensorReadings | None, fresh: bool, command, stopping: bool) -> JointCommand | None:
        """The command for the latest valid readings (None before any; their time the robot's); ``fresh``:
        they came within the watchdog's limit; ``stopping``: lie down. None once lying down is done (or there
        is nothing to lie down with): the bridge may exit."""
        self.counts["ticks"] += 1
        if sensed is None:
            return None if stopping else self.damped()
        now = sensed.time
        if not fresh:
            if stopping:
                return None  # nothing to lie down with: damping mode, then exit
            if self.phase not in ("waiting", "damped"):
                self.counts["stand_downs"] += 1
                log.error("unitree bridge: no valid state for the stale limit: damping mode")
                self._enter("damped", now, np.zeros(12))
            return self.damped()
        q = sensed.joint_positions
        if self.start_pose is None:
            self.start_pose = q.copy()
        if stopping and self.phase != "lie_down":
            self._enter("lie_down", now, q)
        if self.phase in ("waiting", "damped"):
            self._enter("stand_up", now, q)
        if self.phase == "lie_down":
            if now - self.phase_start >= self.stand_s:
                return None
            return self._towards(self.start_pose, now)
        if self.phase == "stand_up":
            if now - self.phase_start < self.stand_s:
                return self._towards(self.robot.stance_joint_positions, now)
            self._enter("walk", now, q)
            self.state_source.restart()
            self.controller.reset()
        state = self.state_source.state(sensed, self.controller.last.contact)
        joint = self.controller.compute_joint_command(state, command, now)
        self.counts["controlled_ticks"] += 1
        return JointCommand(np.clip(joint.position, self.lower, self.upper), joint.velocity, joint.kp, joint.kd,
                            np.clip(joint.torque, -self.robot.torque_limits, self.robot.torque_limits))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_connection_arguments(parser, domain=0)
    parser.add_argument("--duration", type=float, default=0.0, help="seconds of walking, then lie down (0: until "
                        "stopped)")
    parser.add_argument("--stand-s", type=float, default=1.5, help="seconds to stand up and to lie down")
    parser.add_argument("--stale-ms", type=float, default=50.0, help="a state older than this: damping mode")
    parser.add_argument("--damping", type=float, default=2.0, help="damping mode's joint damping [N m s/rad]")
    parser.add_argument("--contact-threshold", type=float, default=20.0, help="foot force above which a foot "
                        "touches (the sensor's counts)")
    parser.add_argument("--stats", default="", help="a JSON file written at exit")
    parser.add_argument("--lockstep", action="store_true", help="answer each state, the MPC inline (tests, against "
                        "quadsbs-unitree-sim --lockstep)")
    # 250 Hz: the drivers close the swing PD between commands, and each tick's messages (a LowState read, a
    # LowCmd written, each with its CRC: about 1 ms of CPU in the SDK's Python, docs/unitree.md) come half as
    # often as at the physics rate.
    args, cfg, robot = parse_command_line(parser, argv, ["robot=go2", "motors.command=joint_targets",
                                                          "motors.host_rate=250", "estimator.contact=measured"])
    controller = LocomotionController.from_config(cfg, robot)
    log.info("%s, %s: warming up (a first compile of a sampling controller takes minutes)", robot.name,
             cfg.controller.name)
    controller.warm_up()
    if not args.lockstep:
        controller.solve_in_background(process=True)
    order = MotorOrder(list(cfg.robot.joints))
    # A robot knows no true state: its own estimate always (its start from the legs, a foot on z = 0).
    source = StateSource(KinematicInertialEstimator(robot, cfg.estimator), robot.foot_radius)
    bridge = Bridge(robot, controller, source, order, args.stand_s, args.damping)
    ChannelFactoryInitialize(args.domain, args.interface)
    gate = StateGate(order, args.contact_threshold)
    message, crc = unitree_go_msg_dds__LowCmd_(), checksum()
    # Read at the host rate, not in a callback per state: a reader keeps the latest state (history 1), so
    # only the states the loop uses are deserialised (the robot sends 500 a second).
    subscriber = ChannelSubscriber("rt/lowstate", LowState_)
    subscriber.Init()
    quiet = io.StringIO()  # the SDK prints a line at every read that times out

    def take_state(wait: float) -> SensorReadings | None:
        """The latest state, waiting up to ``wait`` seconds for one; None for none or a refused one."""
        with contextlib.redirect_stdout(quiet):
            msg = subscriber.Read(wait)
        quiet.seek(0)
        quiet.truncate()
        return None if msg is None else gate.readings(msg)

    publisher = ChannelPublisher("rt/lowcmd", LowCmd_)
    publisher.Init()
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    period = cfg.sim_dt * cfg.motors.steps_per_tick(cfg.sim_dt)
    log.info("unitree bridge: rt/lowstate in, rt/lowcmd out every %g ms (domain %d, %s)", period * 1e3,
             args.domain, args.interface)
    clock, stopping, stale = time.monotonic(), False, args.stale_ms / 1e3
    sensed, at = None, -math.inf  # the latest valid state and when it was read
    # Of the walk's ticks: wall time between two commands, and from reading the state to its command.
    periods, ages, last_sent = [], [], None
    try:
        while True:
            # Waits at most to the next tick; in lock-step for the next state, up to the stale limit.
            taken = take_state(stale if args.lockstep else max(clock - time.monotonic(), 0.0) + period)
            if taken is not None:
                sensed, at = taken, time.monotonic()
            elif args.lockstep and not stop.is_set() and (sensed is None or time.monotonic() - at <= stale):
                continue  # in lock-step only a state is answered
            stopping = stopping or stop.is_set() or (args.duration > 0 and bridge.phase == "walk"
                                                     and sensed.time - bridge.phase_start >= args.duration)
            command = bridge.tick(sensed, time.monotonic() - at <= stale, cfg.command, stopping)
            if command is None:
                break
            message.reserve = gate.tick if args.lockstep else 0  # lock-step: which state this answers
            write_command(message, command, bridge.order, crc)
            publisher.Write(message)
            sent = time.monotonic()
            if bridge.phase == "walk":
                if last_sent is not None:
                    periods.append(sent - last_sent)
                ages.append(sent - at)
            last_sent = sent
            clock += period
            if not args.lockstep:
                time.sleep(max(clock - time.monotonic(), 0.0))
        hold = time.monotonic() + 1.0
        while time.monotonic() < hold:  # damping mode, then let the drivers be
            write_command(message, bridge.damped(), bridge.order, crc)
            publisher.Write(message)
            time.sleep(period)
    finally:
        controller.close()
        if args.stats:
            with open(args.stats, "w") as f:
                json.dump({**bridge.counts, **gate.refused, "robot": robot.name, "controller": cfg.controller.name,
                           "counts": dataclasses.asdict(controller.counts), "period_ms": _percentiles(periods),
                           "state_age_ms": _percentiles(ages)}, f, indent=2)


def _percentiles(seconds: list[float]) -> dict[str, float | None]:
    """p50 and p99 [ms] of the walk's values (None without any)."""
    if not seconds:
        return {"p50": None, "p99": None}
    p50, p99 = np.percentile(np.asarray(seconds) * 1e3, [50, 99])
    return {"p50": float(p50), "p99": float(p99)}


if __name__ == "__main__":
    main()
