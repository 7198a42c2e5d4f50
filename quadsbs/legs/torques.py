"""Low-level leg control: ground reaction forces to joint torques for stance legs, swing tracking for the rest.

Leading axes are legs: each function takes stacked (..., 3, 3) Jacobians and (..., 3) vectors, so the
500 Hz loop handles all four legs in one call.
"""

from __future__ import annotations

import numpy as np


def stance_torques(jacobians: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """tau = -J^T f: the joint torques that make the ground push on each foot with ``forces`` (world)."""
    return -np.einsum("...ji,...j->...i", jacobians, forces)


def swing_torques(jacobians: np.ndarray, mass_matrices: np.ndarray, nonlinear_torques: np.ndarray,
                  position_error: np.ndarray, velocity_error: np.ndarray, bias_accelerations: np.ndarray,
                  acceleration: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """Cartesian PD on the foot's errors (reference less measured) through J^T plus the inertial
    feed-forward M J^-1 (a_des - Jdot qdot) + h."""
    error = kp * position_error + kd * velocity_error
    target = acceleration - bias_accelerations
    try:
        joint_acceleration = np.linalg.solve(jacobians, target[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a leg at a singularity: least squares, leg by leg
        joint_acceleration = np.array([np.linalg.lstsq(j, a, rcond=1e-6)[0]
                                       for j, a in zip(jacobians.reshape(-1, 3, 3), target.reshape(-1, 3),
                                                       strict=True)]).reshape(target.shape)
    feed_forward = np.einsum("...ij,...j->...i", mass_matrices, joint_acceleration) + nonlinear_torques
    return np.einsum("...ji,...j->...i", jacobians, error) + feed_forward
