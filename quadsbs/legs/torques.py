"""Low-level leg control: ground reaction forces to joint torques for stance legs, swing tracking for the rest,
and a swing leg's Cartesian PD as a motor driver's joint targets.

Compiled (``quadsbs.jit``): one call per tick for all four legs. Legs are the leading axis: (4, 3, 3) Jacobians
and (4, 3) vectors, the swing legs' own arrays (n, 3) in the order of ``swing_legs`` (their indices). The
products J^T v and M a sum their three terms, (t0 + t2) + t1, in the order NumPy's einsum took on LegDynamics'
arrays (each summed axis contiguous in memory) on the AVX-512 machines the tables were made on, so that
those tables' floats stay; ``tests/test_legs.py`` checks it.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _transposed_times(jacobian: np.ndarray, vector: np.ndarray, out: np.ndarray, sign: float) -> None:
    """out = sign J^T v for one leg."""
    for i in range(3):
        out[i] = sign * ((jacobian[0, i] * vector[0] + jacobian[2, i] * vector[2]) + jacobian[1, i] * vector[1])


@njit(cache=True)
def leg_torques(jacobians: np.ndarray, forces: np.ndarray, swing_legs: np.ndarray, mass_matrices: np.ndarray,
                nonlinear_torques: np.ndarray, position_error: np.ndarray, velocity_error: np.ndarray,
                bias_accelerations: np.ndarray, acceleration: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """(4, 3) joint torques: tau = -J^T f, the torques that make the ground push on each foot with ``forces``
    (world); on each swing leg instead the Cartesian PD on its errors (reference less measured) through J^T
    plus the inertial feed-forward M J^-1 (a_des - Jdot qdot) + h (least squares at a singular Jacobian)."""
    torques = np.empty((4, 3))
    for leg in range(4):
        _transposed_times(jacobians[leg], forces[leg], torques[leg], -1.0)
    error, pd = np.empty(3), np.empty(3)
    for row in range(swing_legs.size):
        leg = swing_legs[row]
        jacobian = jacobians[leg]
        for i in range(3):
            error[i] = kp * position_error[row, i] + kd * velocity_error[row, i]
        target = acceleration[row] - bias_accelerations[leg]
        try:
            joint_acceleration = np.linalg.solve(jacobian, target)
        except Exception:  # a leg at a singularity
            joint_acceleration = np.linalg.lstsq(np.ascontiguousarray(jacobian), target, rcond=1e-6)[0]
        _transposed_times(jacobian, error, pd, 1.0)
        mass = mass_matrices[leg]
        for i in range(3):
            feed_forward = ((mass[i, 0] * joint_acceleration[0] + mass[i, 2] * joint_acceleration[2])
                            + mass[i, 1] * joint_acceleration[1]) + nonlinear_torques[leg, i]
            torques[leg, i] = pd[i] + feed_forward
    return torques


@njit(cache=True)
def swing_joint_targets(jacobians: np.ndarray, swing_legs: np.ndarray, position_error: np.ndarray,
                        velocity_error: np.ndarray, joint_positions: np.ndarray, joint_velocities: np.ndarray,
                        torques: np.ndarray, kp: float, kd: float) -> tuple[np.ndarray, ...]:
    """A swing leg's Cartesian PD as joint targets: one Newton step of inverse kinematics (q + J^-1 e_p,
    qd + J^-1 e_v), the diagonal of J^T K J as per-joint gains, and ``torques`` (12,) less the PD as
    feed-forward; other legs keep their measured joints, no gains and their torque. Returns position, velocity,
    kp, kd and torque (12,) each, and False when a swing leg's Jacobian is singular. ``joint_positions`` and
    ``joint_velocities`` become the targets, in place: pass copies."""
    position, velocity, torque = joint_positions, joint_velocities, torques.copy()
    gains_p, gains_d = np.zeros(12), np.zeros(12)
    errors, error, pd = np.empty((3, 2)), np.empty(3), np.empty(3)
    for row in range(swing_legs.size):
        leg = swing_legs[row]
        jacobian = jacobians[leg]
        for i in range(3):
            errors[i, 0], errors[i, 1] = position_error[row, i], velocity_error[row, i]
            error[i] = kp * position_error[row, i] + kd * velocity_error[row, i]
        try:
            step = np.linalg.solve(jacobian, errors)
        except Exception:
            return joint_positions, joint_velocities, np.zeros(12), np.zeros(12), torques, False
        _transposed_times(jacobian, error, pd, 1.0)
        for i in range(3):
            k = 3 * leg + i
            column = (jacobian[0, i] ** 2 + jacobian[1, i] ** 2) + jacobian[2, i] ** 2  # diag(J^T J)
            position[k] += step[i, 0]
            velocity[k] += step[i, 1]
            gains_p[k], gains_d[k] = kp * column, kd * column
            torque[k] -= pd[i]
    return position, velocity, gains_p, gains_d, torque, True
