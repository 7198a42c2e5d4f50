"""Unitree's low-level messages (``unitree_go`` LowState_ / LowCmd_) in quadsbs's terms: the motor and foot
order mapped by name, readings in, joint commands out with the SDK's CRC; and the command line the bridge
and the simulated robot share.

Unitree orders legs FR, FL, RR, RL (motors 0-11: each leg's hip, thigh, calf; 20 slots, the rest unused);
quadsbs FL, FR, RL, RR. The IMU gives a w, x, y, z quaternion (body to world), the gyroscope (body) and the
accelerometer (body, specific force), as ``SensorReadings`` takes them.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

from quadsbs.motors import JointCommand
from quadsbs.state import SensorReadings, usable_quaternion_norm
from quadsbs.validation import ConfigError

UNITREE_LEGS = ("FR", "FL", "RR", "RL")
PARTS = ("hip", "thigh", "calf")
HEAD = (0xFE, 0xEF)  # a low-level command's header and level flag, as Unitree's examples set them
LOW_LEVEL = 0xFF
SERVO_MODE = 0x01  # a motor under the command's PD and torque
_MAX_JOINT_SPEED = 100.0  # [rad/s]


class MotorOrder:
    """Where each of our joints (``joints``: the robot config's names, leg order FL, FR, RL, RR) sits in
    Unitree's 20 motor slots, matched by leg and part in its name, and each of our feet in Unitree's four."""

    def __init__(self, joints: list[str]):
        slots = {(leg, part): 3 * i + j for i, leg in enumerate(UNITREE_LEGS) for j, part in enumerate(PARTS)}
        index = []
        for name in joints:
            found = [slot for (leg, part), slot in slots.items()
                     if name.upper().startswith(leg) and part in name.lower()]
            if len(found) != 1:
                raise ConfigError(f"joint {name!r} matches no single Unitree motor (legs {UNITREE_LEGS}, "
                                  f"parts {PARTS})")
            index.append(found[0])
        if len(set(index)) != len(index):
            raise ConfigError(f"joints {joints} map two of them to one Unitree motor")
        self.motors = np.array(index)  # ours -> Unitree's slot
        self.feet = np.array([UNITREE_LEGS.index(leg) for leg in ("FL", "FR", "RL", "RR")])


def readings(msg, order: MotorOrder, time: float, contact_threshold: float) -> SensorReadings:
    """A LowState_ as our readings at ``time`` [s]; a foot touches where its force exceeds the threshold."""
    motors = [msg.motor_state[i] for i in order.motors]
    imu = msg.imu_state
    force = np.array(msg.foot_force, dtype=float)[order.feet]
    return SensorReadings(time, np.array(imu.quaternion, dtype=float), np.array(imu.gyroscope, dtype=float),
                          np.array(imu.accelerometer, dtype=float), np.array([m.q for m in motors]),
                          np.array([m.dq for m in motors]), force > contact_threshold)


def valid_readings(sensed: SensorReadings) -> bool:
    """Whether readings are ones to act on: finite, a usable quaternion (``usable_quaternion_norm``), joint speeds under
    100 rad/s (no motor of a quadruped turns faster: a larger value is a bad reading)."""
    values = np.concatenate([sensed.orientation, sensed.angular_velocity, sensed.specific_force,
                             sensed.joint_positions, sensed.joint_velocities])
    if not np.isfinite(values).all():
        return False
    norm = float(np.linalg.norm(sensed.orientation))
    return usable_quaternion_norm(norm) and bool(np.abs(sensed.joint_velocities).max() < _MAX_JOINT_SPEED)


def write_command(msg, command: JointCommand, order: MotorOrder, crc) -> None:
    """Fill a LowCmd_ with ``command`` (our joint order) and its CRC (``crc``: ``quadsbs.unitree.crc.checksum()``
    or the SDK's ``CRC``)."""
    msg.head[0], msg.head[1] = HEAD
    msg.level_flag = LOW_LEVEL
    for ours, slot in enumerate(order.motors):
        motor = msg.motor_cmd[slot]
        motor.mode = SERVO_MODE
        motor.q, motor.dq = float(command.position[ours]), float(command.velocity[ours])
        motor.kp, motor.kd, motor.tau = float(command.kp[ours]), float(command.kd[ours]), float(command.torque[ours])
    msg.crc = crc.Crc(msg)


def joint_command(msg, order: MotorOrder) -> JointCommand:
    """A LowCmd_ as our joint command (what a simulated robot's drivers track)."""
    motors = [msg.motor_cmd[i] for i in order.motors]
    return JointCommand(*(np.array([getattr(m, key) for m in motors], dtype=float)
                          for key in ("q", "dq", "kp", "kd", "tau")))


def add_connection_arguments(parser: argparse.ArgumentParser, domain: int) -> None:
    """``--domain`` and ``--interface``: where the SDK's DDS meets the other side (a robot: domain 0 on the
    interface wired to it; the simulated robot: domain 1 on loopback, nothing leaving the machine)."""
    parser.add_argument("--domain", type=int, default=domain, help="DDS domain (0: a robot; 1: the simulated one)")
    parser.add_argument("--interface", default="lo", help="the network interface (lo; eth0 or the like for a robot)")


def parse_command_line(parser: argparse.ArgumentParser, argv: list[str] | None, defaults: list[str]):
    """The arguments, the config (``defaults`` then the command line's Hydra overrides) and its robot, with
    logging set up: what both sides start from."""
    from quadsbs.config import load_config
    from quadsbs.robots.description import load_robot

    parser.add_argument("overrides", nargs="*", help="Hydra overrides (robot=go2 controller=... command.vx=...)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    cfg = load_config([*defaults, *args.overrides])
    return args, cfg, load_robot(cfg.robot)
