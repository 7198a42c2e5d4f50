"""What the controller sends the joints: bare efforts, or per joint targets that a motor driver tracks.

A robot's low-level command (Unitree's LowCmd, ros2_control's position, velocity and effort interfaces
with gains) carries, per joint, a position and a velocity target, PD gains and a feed-forward torque;
the driver closes ``tau = torque + kp (position - q) + kd (velocity - qd)`` at its own rate, every physics
step in simulation. A host loop that runs late or below the physics rate then leaves the swing legs
tracking their targets instead of holding a stale torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadsbs.validation import finite, one_of, require

MOTOR_COMMANDS = ("effort", "joint_targets")
# The rows of a packed command (JointCommand.packed): each 12 values in the robot config's joint order.
COMMAND_ROWS = ("position", "velocity", "kp", "kd", "torque")


@dataclass
class MotorConfig:
    """``motors``: what the controller commands and how often its loop runs (the host loop; the physics
    runs at ``1 / sim_dt`` whatever this says)."""

    command: str = "effort"  # "effort": torques held between host ticks; "joint_targets": the driver's PD
    host_rate: float = 0.0  # [Hz] the controller's loop; 0: every physics step

    def __post_init__(self) -> None:
        one_of(self.command, "motors.command", MOTOR_COMMANDS)
        require(finite(self.host_rate) and self.host_rate >= 0, "motors.host_rate",
                "must be finite and >= 0 (0: every physics step)", self.host_rate)

    def steps_per_tick(self, sim_dt: float) -> int:
        """Physics steps per host tick; ``motors.host_rate`` must divide the physics rate."""
        if self.host_rate == 0:
            return 1
        ratio = 1.0 / (self.host_rate * sim_dt)
        require(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, "motors.host_rate",
                f"must divide the physics rate 1/sim_dt = {1 / sim_dt:g} Hz", self.host_rate)
        return round(ratio)


@dataclass
class JointCommand:
    """Per joint (12, leg order FL, FR, RL, RR; hip, thigh, knee) targets and gains, and a feed-forward
    torque [N m]; zero gains make it a bare effort."""

    position: np.ndarray  # [rad]
    velocity: np.ndarray  # [rad/s]
    kp: np.ndarray  # [N m/rad]
    kd: np.ndarray  # [N m s/rad]
    torque: np.ndarray  # [N m]

    @classmethod
    def effort(cls, torques: np.ndarray) -> JointCommand:
        zeros = np.zeros(12)
        return cls(zeros, zeros, zeros, zeros, np.asarray(torques, dtype=float))

    @classmethod
    def damping(cls, kd: float) -> JointCommand:
        """A motor driver's damping mode: no stiffness, no torque, ``kd`` [N m s/rad] on its own velocities."""
        zeros = np.zeros(12)
        return cls(zeros, zeros, zeros, np.full(12, kd), zeros)

    def torques(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The driver's torque (12,) at joint positions ``q`` and velocities ``qd`` (not clipped)."""
        return self.torque + self.kp * (self.position - q) + self.kd * (self.velocity - qd)

    def packed(self) -> np.ndarray:
        """(60,) the rows of ``COMMAND_ROWS`` one after the other: one message's payload."""
        return np.concatenate([self.position, self.velocity, self.kp, self.kd, self.torque])

    @classmethod
    def unpacked(cls, values: np.ndarray) -> JointCommand:
        """The inverse of :meth:`packed`; ``values`` must be (60,) and finite, with gains >= 0."""
        values = np.asarray(values, dtype=float)
        if values.shape != (60,) or not np.isfinite(values).all():
            raise ValueError(f"a joint command is 60 finite values, got shape {values.shape}")
        rows = values.reshape(5, 12)
        if (rows[2:4] < 0).any():
            raise ValueError("a joint command's gains must be >= 0")
        return cls(*rows.copy())
