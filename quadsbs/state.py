"""What the controller is given each call: the measured robot state and a velocity command."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from quadsbs.validation import require

# The shape of each RobotState field.
STATE_SHAPES = {"base_position": (3,), "base_quaternion": (4,), "base_linear_velocity": (3,),
                "base_angular_velocity": (3,), "joint_positions": (12,), "joint_velocities": (12,)}


def usable_quaternion_norm(norm: float) -> bool:
    """Whether a quaternion of this norm is a reading to act on (normalised): within 10 % of 1 (a zero one,
    or a garbled one, is not)."""
    return 0.9 <= norm <= 1.1


@dataclass
class RobotState:
    """Measured robot state, as a state estimator (or the simulator) provides it. Leg order FL, FR, RL, RR.

    ``base_position`` is the origin of the trunk frame (not the CoM); the joints of a leg are ordered
    hip, thigh, knee. ``foot_contact``, where the plant measures it (foot switches, a contact estimator),
    tells a perceptive controller when a late foot has landed.
    """

    base_position: np.ndarray  # (3,) world [m]
    base_quaternion: np.ndarray  # (4,) w, x, y, z: body to world
    base_linear_velocity: np.ndarray  # (3,) world [m/s]
    base_angular_velocity: np.ndarray  # (3,) body [rad/s]
    joint_positions: np.ndarray  # (12,) [rad]
    joint_velocities: np.ndarray  # (12,) [rad/s]
    foot_contact: np.ndarray | None = None  # (4,) bool, measured: whether each foot touches the ground

    def checked(self) -> RobotState | None:
        """This state as the controller uses it, or None for a bad sample: a non-finite value, or a quaternion
        whose norm is not within 10 % of 1 (a zero one, say); one off unit norm by more than 1e-9 is
        normalised. A field of the wrong shape raises ValueError naming it (it would broadcast silently)."""
        values = [getattr(self, name) for name in STATE_SHAPES]
        for (name, shape), value in zip(STATE_SHAPES.items(), values, strict=True):
            if np.shape(value) != shape:
                raise ValueError(f"RobotState.{name} must have shape {shape}, got {np.shape(value)}")
        if self.foot_contact is not None and np.shape(self.foot_contact) != (4,):
            raise ValueError(f"RobotState.foot_contact must have shape (4,), got {np.shape(self.foot_contact)}")
        if not np.isfinite(np.concatenate(values)).all():
            return None
        norm = math.sqrt(sum(float(c) * float(c) for c in self.base_quaternion))  # math on floats: NumPy is slow
        if not usable_quaternion_norm(norm):
            return None
        if abs(norm - 1.0) > 1e-9:
            return dataclasses.replace(self, base_quaternion=np.asarray(self.base_quaternion, dtype=float) / norm)
        return self


@dataclass
class VelocityCommand:
    """Desired base velocity in the yaw-aligned base frame (also the ``command`` config group)."""

    vx: float = 0.0  # [m/s]
    vy: float = 0.0  # [m/s]
    yaw_rate: float = 0.0  # [rad/s]

    def __post_init__(self) -> None:
        for key in ("vx", "vy", "yaw_rate"):
            require(math.isfinite(getattr(self, key)), f"command.{key}", "must be finite", getattr(self, key))


@dataclass
class SensorReadings:
    """One read of a robot's own sensors, what a state estimator starts from (quadsbs.estimation). Leg
    order FL, FR, RL, RR; joints hip, thigh, knee."""

    time: float  # [s] when the reading was taken
    orientation: np.ndarray  # (4,) w, x, y, z: body to world, from the IMU's attitude filter
    angular_velocity: np.ndarray  # (3,) body [rad/s], the gyroscope
    specific_force: np.ndarray  # (3,) body [m/s^2], the accelerometer: R^T (a - g)
    joint_positions: np.ndarray  # (12,) [rad]
    joint_velocities: np.ndarray  # (12,) [rad/s]
    foot_contact: np.ndarray | None = None  # (4,) bool, where the plant has contact sensing
