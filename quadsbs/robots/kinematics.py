"""Per-leg kinematics and dynamics from Pinocchio, in leg order FL, FR, RL, RR.

Frames: positions, velocities and Jacobians are in the ``world`` frame (Pinocchio's
LOCAL_WORLD_ALIGNED for the feet); base angular velocity comes in the ``body`` frame, as an IMU gives it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from quadsbs.robots.description import RobotModel

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class LegDynamics:
    """What the leg controller needs at one instant. Leg-indexed arrays have a leading axis of 4."""

    foot_positions: np.ndarray  # (4, 3) world
    foot_velocities: np.ndarray  # (4, 3) world
    jacobians: np.ndarray  # (4, 3, 3) d foot position (world) / d leg joint positions
    mass_matrices: np.ndarray  # (4, 3, 3) joint-space inertia block of each leg
    nonlinear_torques: np.ndarray  # (4, 3) Coriolis, centrifugal and gravity torques h of each leg
    foot_bias_accelerations: np.ndarray  # (4, 3) Jdot qdot: foot acceleration at zero joint acceleration


class LegKinematics:
    """Evaluates :class:`LegDynamics` for a robot state; joints are mapped by name."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        joints = [self.model.joints[self.model.getJointId(n)] for n in robot.config.joints]
        self._v_index = np.array([j.idx_v for j in joints]).reshape(4, 3)
        self._v_flat = self._v_index.ravel()
        self._q_index = np.array([j.idx_q for j in joints])
        self._neutral = pin.neutral(self.model)
        self._legs = np.arange(4)[:, None]
        # Each leg's 3 x 3 block of M, read from the upper triangle Pinocchio fills: row <= column.
        rows, cols = self._v_index[:, :, None], self._v_index[:, None, :]
        self._mass_rows, self._mass_cols = np.minimum(rows, cols), np.maximum(rows, cols)
        self._foot_frames = [self.model.getFrameId(n) for n in robot.config.feet]

    def configuration(self, base_position: np.ndarray, base_quaternion_wxyz: np.ndarray,
                      base_linear_velocity: np.ndarray, base_angular_velocity: np.ndarray,
                      joint_positions: np.ndarray, joint_velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v). The base linear velocity is given in the world frame, angular in the body frame."""
        q = self._neutral.copy()  # what pinocchio_configuration builds, with the joint indices looked up once
        q[:3] = base_position
        q[3:7] = base_quaternion_wxyz[[1, 2, 3, 0]]
        q[self._q_index] = joint_positions
        v = np.zeros(self.model.nv)
        rotation = pin.Quaternion(q[3:7]).toRotationMatrix()  # from its x, y, z, w coefficients
        v[:3] = rotation.T @ base_linear_velocity  # Pinocchio's free-flyer velocity is in the body frame
        v[3:6] = base_angular_velocity
        v[self._v_flat] = joint_velocities
        return q, v

    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([self.data.oMf[f].translation for f in self._foot_frames])

    def dynamics(self, q: np.ndarray, v: np.ndarray) -> LegDynamics:
        model, data = self.model, self.data
        # M, h (nle), the joint Jacobians and, since nle runs RNEA at zero joint acceleration, the bias
        # accelerations Jdot v: one pass. Called at 500 Hz, so the per-leg reads below stay minimal.
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        frames, placements = self._foot_frames, data.oMf
        full = np.array([pin.getFrameJacobian(model, data, f, _WORLD_ALIGNED)[:3] for f in frames])  # (4, 3, nv)
        idx = self._v_index
        return LegDynamics(
            foot_positions=np.array([placements[f].translation for f in frames]),
            foot_velocities=full @ v,  # the world-aligned linear Jacobian times v
            jacobians=full[self._legs, :, idx].transpose(0, 2, 1),  # each leg's own 3 joint columns
            mass_matrices=data.M[self._mass_rows, self._mass_cols],
            nonlinear_torques=data.nle[idx],
            foot_bias_accelerations=np.array([
                pin.getFrameClassicalAcceleration(model, data, f, _WORLD_ALIGNED).linear for f in frames]),
        )
