"""Low-level leg control: ground reaction forces to joint torques for stance legs, swing tracking for the rest."""

from __future__ import annotations

import numpy as np

from quadsbs.robots.kinematics import LegDynamics


def stance_torques(jacobian: np.ndarray, force: np.ndarray) -> np.ndarray:
    """tau = -J^T f: the joint torques that make the ground push on the foot with ``force`` (world)."""
    return -jacobian.T @ force


def swing_torques(dynamics: LegDynamics, leg: int, position: np.ndarray, velocity: np.ndarray,
                  acceleration: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """Cartesian PD through J^T plus the inertial feed-forward M J^-1 (a_des - Jdot qdot) + h."""
    jacobian = dynamics.jacobians[leg]
    error = kp * (position - dynamics.foot_positions[leg]) + kd * (velocity - dynamics.foot_velocities[leg])
    joint_acceleration = np.linalg.lstsq(jacobian, acceleration - dynamics.foot_bias_accelerations[leg],
                                         rcond=1e-6)[0]
    feed_forward = dynamics.mass_matrices[leg] @ joint_acceleration + dynamics.nonlinear_torques[leg]
    return jacobian.T @ error + feed_forward
