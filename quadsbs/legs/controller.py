"""Leg control at the torque rate: lift-off points, footholds, swing tracking and stance forces -> torques.

Stance legs turn the MPC's forces into ``tau = -J^T f``; swing legs track a cubic swing trajectory
to their foothold with a Cartesian PD and an inertial feed-forward from Pinocchio. If that produces
anything non-finite (a singular leg, a bad estimate), every leg holds the weight with J^T f alone.
:meth:`LegController.joint_command` gives the same tick as a motor driver's joint command (targets, gains
and feed-forward, ``quadsbs.motors``), for a driver that closes the swing PD at its own rate.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadsbs.jit import prepare
from quadsbs.legs.foothold import foothold_reference
from quadsbs.legs.swing import swing_reference
from quadsbs.legs.torques import leg_torques, swing_joint_targets
from quadsbs.motors import JointCommand
from quadsbs.mpc.problem import safe_forces
from quadsbs.plane import GroundPlane
from quadsbs.robots.description import RobotModel
from quadsbs.robots.kinematics import LegDynamics, LegKinematics
from quadsbs.state import RobotState

_NO_SWING = np.zeros((0, 3))  # the swing errors of a tick without a swing leg
_NO_LEGS = np.zeros(0, dtype=np.intp)  # the swing legs (indices) of a tick without one


class LegCommand(NamedTuple):
    """One tick's joint torques and how they were made."""

    torques: np.ndarray  # (12,) clipped to the limits
    fell_back: bool  # whether non-finite torques were replaced by stance torques of the safe force
    compensation: np.ndarray  # (12,) the passive damping and friction compensation inside ``torques``
    swing: np.ndarray  # (4,) bool: the legs tracking a swing reference (none after a fallback)
    # (n, 3) the swing legs' (in leg order) reference less the measured foot position and velocity (world)
    position_error: np.ndarray
    velocity_error: np.ndarray


class LegController:
    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.kinematics = LegKinematics(robot)
        self.limits = robot.torque_limits * robot.config.torques.limit_scale
        compensate = robot.config.torques.passive_compensation
        self.joint_damping = robot.joint_damping if compensate else np.zeros(12)
        self.joint_friction = robot.joint_friction if compensate else np.zeros(12)
        self._kp, self._kd = float(robot.swing_kp), float(robot.swing_kd)
        self.reset()
        # Compiled here, for the argument types a tick passes: LegDynamics' Jacobians are a transposed view.
        jacobians = np.tile(np.eye(3), (4, 1, 1)).transpose(0, 2, 1)
        legs, rows, blocks = np.arange(2), np.zeros((2, 3)), np.zeros((4, 3))
        prepare("leg control", leg_torques,
                lambda: (jacobians, blocks, legs, jacobians.copy(), blocks, rows, rows, blocks, rows, 1.0, 1.0))
        prepare("leg control's joint targets", swing_joint_targets,
                lambda: (jacobians, legs, rows, rows, np.zeros(12), np.zeros(12), np.zeros(12), 1.0, 1.0))

    def reset(self) -> None:
        self.fallbacks = 0  # calls whose torques were non-finite and replaced
        self.lift_off = np.zeros((4, 3))  # where each leg last left the ground (world)
        self._previous_contact = np.ones(4, dtype=bool)

    def observe(self, state: RobotState, contact: np.ndarray) -> LegDynamics:
        """Evaluate the legs with Pinocchio and record the lift-off point of each leg that starts a swing."""
        q, v = self.kinematics.configuration(state.base_position, state.base_quaternion, state.base_linear_velocity,
                                             state.base_angular_velocity, state.joint_positions,
                                             state.joint_velocities)
        legs = self.kinematics.dynamics(q, v)
        lifted = self._previous_contact & ~contact
        np.copyto(self.lift_off, legs.foot_positions, where=lifted[:, None])
        self._previous_contact = contact
        return legs

    def footholds(self, base_position: np.ndarray, yaw: float, stance_duration: float,
                  velocity_reference: np.ndarray, average_velocity: np.ndarray,
                  ground: GroundPlane | None = None) -> np.ndarray:
        """(4, 3) touch-down targets (the paper's eq. 4); z: on the estimated ``ground`` plane (of the feet's
        centres), or without one where the leg lifted off. The capture term's height is the base's above
        the ground."""
        height = base_position[2] if ground is None else (
            base_position[2] - float(ground.at(base_position)) + self.robot.foot_radius)
        xy = foothold_reference(base_position, yaw, self.robot.nominal_foot_positions[:, :2], stance_duration,
                                velocity_reference[:2], average_velocity[:2], height,
                                self.robot.capture_offset_max)
        z = self.lift_off[:, 2:] if ground is None else ground.at(xy)[:, None]
        return np.concatenate([xy, z], axis=1)

    def torques(self, legs: LegDynamics, contact: np.ndarray, forces: np.ndarray, targets: np.ndarray,
                swing_progress: np.ndarray, swing_duration: float,
                joint_velocities: np.ndarray, apex: np.ndarray | None = None) -> LegCommand:
        """Joint torques (12,), clipped to the limits, whether the fallback replaced them, and the
        compensation in them. ``apex`` (4,): each swing's apex height (default: ``robot.step_height`` above
        the higher of lift-off and touch-down)."""
        robot = self.robot
        swing = ~contact
        position_error = velocity_error = acceleration = _NO_SWING
        if swing.any():
            position, velocity, acceleration = swing_reference(
                self.lift_off[swing], targets[swing], robot.step_height, swing_progress[swing], swing_duration,
                None if apex is None else apex[swing])
            position_error = position - legs.foot_positions[swing]
            velocity_error = velocity - legs.foot_velocities[swing]
        torques = leg_torques(legs.jacobians, np.ascontiguousarray(forces, dtype=float), np.flatnonzero(swing),
                              legs.mass_matrices, legs.nonlinear_torques, position_error, velocity_error,
                              legs.foot_bias_accelerations, acceleration, self._kp, self._kd)
        # Compensate the model's passive joint damping and dry friction (smoothed near zero velocity), unless
        # robot.torques.passive_compensation is off.
        qd = joint_velocities
        compensation = self.joint_damping * qd + self.joint_friction * np.tanh(qd / 0.05)
        torques = torques.reshape(-1) + compensation
        fell_back = not np.isfinite(torques).all()
        if fell_back:
            self.fallbacks += 1
            torques = leg_torques(legs.jacobians, safe_forces(contact, robot.weight), _NO_LEGS, legs.mass_matrices,
                                  legs.nonlinear_torques, _NO_SWING, _NO_SWING, legs.foot_bias_accelerations,
                                  _NO_SWING, self._kp, self._kd).reshape(-1)
            torques = np.nan_to_num(torques, nan=0.0, posinf=0.0, neginf=0.0)
            compensation = np.zeros(12)
            swing, position_error, velocity_error = np.zeros(4, dtype=bool), _NO_SWING, _NO_SWING
        return LegCommand(self._clip(torques), fell_back, compensation, swing, position_error, velocity_error)

    def joint_command(self, legs: LegDynamics, command: LegCommand, joint_positions: np.ndarray,
                      joint_velocities: np.ndarray) -> JointCommand:
        """``command`` (of :meth:`torques` on ``legs``) as a driver's joint command: a swing leg's Cartesian
        PD becomes joint targets, one Newton step of inverse kinematics (q + J^-1 e_p, qd + J^-1 e_v), with
        the diagonal of J^T K J as its gains (a driver's gains are per joint), and the rest of its torque
        feed-forward; a stance leg's torque is all feed-forward. At the state it was computed for, the
        driver's torque differs from ``command.torques`` only by the PD's coupling between joints."""
        swing = command.swing
        if not swing.any():
            return JointCommand.effort(command.torques)
        *targets, solved = swing_joint_targets(
            legs.jacobians, np.flatnonzero(swing), command.position_error, command.velocity_error,
            np.array(joint_positions, dtype=float), np.array(joint_velocities, dtype=float), command.torques,
            self._kp, self._kd)
        return JointCommand(*targets) if solved else JointCommand.effort(command.torques)  # singular: as it is

    def _clip(self, torques: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(torques, -self.limits), self.limits)  # np.clip: slower at 500 Hz

    @staticmethod
    def applied_forces(legs: LegDynamics, contact: np.ndarray, command: LegCommand) -> np.ndarray:
        """(4, 3) the foot forces the stance legs' final (clipped) torques of ``command`` make,
        f = -J^-T (tau - tau_comp); zero on swing legs and on a singular leg."""
        stance = (command.torques - command.compensation).reshape(4, 3)
        jt = legs.jacobians.transpose(0, 2, 1)
        ok = contact & (np.abs(np.linalg.det(jt)) > 1e-9)
        forces = np.zeros((4, 3))
        if ok.any():
            forces[ok] = -np.linalg.solve(jt[ok], stance[ok][..., None])[..., 0]
        return forces
