"""From the measured state and the velocity command to what the MPC tracks.

The rigid body is the trunk with its nominal-stance CoM, and the reference a desired pose integrated
from the command that never lags the body by more than ``max_pose_lag``.
"""

from __future__ import annotations

import math

import numpy as np

from quadsbs.geometry import rotation_from_quaternion, skew
from quadsbs.mpc.problem import Reference, RigidBodyState
from quadsbs.plane import FLAT, GroundPlane
from quadsbs.state import RobotState, VelocityCommand


def rigid_body_state(state: RobotState, euler: np.ndarray, com_offset: np.ndarray) -> RigidBodyState:
    """The trunk as the single rigid body: its CoM is the nominal-stance CoM, ``com_offset`` in the base frame.

    The whole-body CoM would move with the swing legs, which the rigid-body model cannot explain.
    """
    rotation = rotation_from_quaternion(state.base_quaternion)
    offset = rotation @ com_offset
    omega_world = rotation @ state.base_angular_velocity
    return RigidBodyState(position=state.base_position + offset,
                          velocity=state.base_linear_velocity + skew(omega_world) @ offset,
                          euler=euler, angular_velocity=state.base_angular_velocity)


class VelocityReference:
    """The desired pose integrated from the command, and a moving average of the measured base velocity
    (the foothold's capture term reacts to pushes through it, not to the oscillation within a step)."""

    def __init__(self, height: float, velocity_filter_time: float = 0.25, max_pose_lag: float = 0.1,
                 follow_roll: bool = False, pitch_ratio: float = 1.0, descent_raise: float = 0.0):
        self.height = height  # desired CoM height above the ground plane [m]
        self.descent_raise = descent_raise  # [m] of height added per unit of downward slope (to a slope of 1/2)
        self.follow_roll = follow_roll  # the trunk's reference roll follows the ground's (pitch always does)
        self.pitch_ratio = pitch_ratio  # of the ground's pitch the trunk's reference takes
        self.velocity_filter_time = velocity_filter_time  # [s]
        self.max_pose_lag = max_pose_lag  # [m] and [rad]
        self.reset()

    def reset(self) -> None:
        self._desired_position: np.ndarray | None = None
        self._desired_yaw = 0.0
        self.average_velocity: np.ndarray | None = None  # (3,) world

    def update(self, command: VelocityCommand, body: RigidBodyState, velocity: np.ndarray, elapsed: float,
               ground: GroundPlane = FLAT) -> Reference:
        """Advance by ``elapsed`` seconds; ``velocity`` is the measured base velocity (world); ``ground`` the
        plane the height is measured from, whose slope the reference climbs along and tilts with.

        The pose-lag bound keeps a push from turning into a position error the robot would chase back.
        """
        yaw = float(body.euler[2])
        c, s = math.cos(yaw), math.sin(yaw)
        reference_velocity = np.array([c * command.vx - s * command.vy, s * command.vx + c * command.vy, 0.0])
        reference_velocity[2] = reference_velocity[:2] @ ground.slope  # along the ground
        if self._desired_position is None:
            self._desired_position, self._desired_yaw = body.position[:2].copy(), yaw
        lag = self.max_pose_lag
        self._desired_position = body.position[:2] + np.minimum(np.maximum(
            self._desired_position + elapsed * reference_velocity[:2] - body.position[:2], -lag), lag)
        yaw_error = math.remainder(self._desired_yaw + elapsed * command.yaw_rate - yaw, 2 * math.pi)  # in [-pi, pi]
        self._desired_yaw = yaw + min(max(yaw_error, -lag), lag)
        if self.average_velocity is None:
            self.average_velocity = velocity.copy()
        else:
            self.average_velocity += min(elapsed / self.velocity_filter_time, 1.0) * (velocity - self.average_velocity)
        roll, pitch = ground.tilt(yaw)
        raised = self.descent_raise * min(max(-ground.slope_along(yaw), 0.0), 0.5)
        return Reference(position=self._desired_position.copy(), velocity=reference_velocity, yaw=self._desired_yaw,
                         yaw_rate=command.yaw_rate, height=float(ground.at(body.position[:2])) + self.height + raised,
                         roll=roll if self.follow_roll else 0.0, pitch=self.pitch_ratio * pitch)
