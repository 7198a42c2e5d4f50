"""What the controller is given each call: the measured robot state and a velocity command."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RobotState:
    """Measured robot state, as a state estimator (or the simulator) provides it. Leg order FL, FR, RL, RR.

    ``base_position`` is the origin of the trunk frame (not the CoM); the joints of a leg are ordered
    hip, thigh, knee.
    """

    base_position: np.ndarray  # (3,) world [m]
    base_quaternion: np.ndarray  # (4,) w, x, y, z: body to world
    base_linear_velocity: np.ndarray  # (3,) world [m/s]
    base_angular_velocity: np.ndarray  # (3,) body [rad/s]
    joint_positions: np.ndarray  # (12,) [rad]
    joint_velocities: np.ndarray  # (12,) [rad/s]


@dataclass
class VelocityCommand:
    """Desired base velocity in the yaw-aligned base frame (also the ``command`` config group)."""

    vx: float = 0.0  # [m/s]
    vy: float = 0.0  # [m/s]
    yaw_rate: float = 0.0  # [rad/s]
