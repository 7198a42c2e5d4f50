"""The locomotion controller as one object: measured state and a velocity command in, 12 torques out.

Per call: advance the gait schedule, evaluate the legs with Pinocchio, solve the predictive controller
when its period has elapsed (holding its forces in between), plan footholds and swing references, and
turn forces and swing references into joint torques. It knows nothing about the simulator, so the same
object drives MuJoCo here, another simulator or a robot.

Example::

    robot = load_robot(cfg.robot)
    controller = LocomotionController(robot, cfg.gait, make_predictive_controller(cfg, robot))
    torques = controller.compute_torques(state, VelocityCommand(vx=0.5), time=t)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from time import perf_counter

import numpy as np

from quadsbs.config import (
    CONTROLLER_NAMES,
    SAMPLING_CONTROLLERS,
    Config,
    ControllerConfig,
    GaitConfig,
    latency_seconds,
)
from quadsbs.gait import GaitSchedule
from quadsbs.geometry import euler_zyx, rotation_from_quaternion, skew
from quadsbs.legs.foothold import foothold_reference
from quadsbs.legs.swing import swing_reference
from quadsbs.legs.torques import stance_torques, swing_torques
from quadsbs.mpc.base import MPCProblem, MPCSolution, PredictiveController, Reference, RigidBodyState, safe_forces
from quadsbs.robots.description import RobotModel
from quadsbs.robots.kinematics import LegDynamics, LegKinematics
from quadsbs.sim.world import RobotState


@dataclass
class VelocityCommand:
    """Desired base velocity in the yaw-aligned frame."""

    vx: float = 0.0  # [m/s]
    vy: float = 0.0  # [m/s]
    yaw_rate: float = 0.0  # [rad/s]


@dataclass
class TickInfo:
    """What the controller decided at its last call (for logging and plots)."""

    contact: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    forces: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))
    mpc: MPCSolution | None = None  # set on the calls where the MPC was solved
    torque_fallback: bool = False


def make_predictive_controller(cfg: ControllerConfig, robot: RobotModel, device: str = "cpu",
                               dtype: str = "float32", seed: int = 0) -> PredictiveController:
    """The predictive controller named by ``cfg.name``."""
    if cfg.name == "convex_mpc":
        from quadsbs.mpc.convex import ConvexMPC

        return ConvexMPC(cfg, robot.mass, robot.inertia(cfg.inertia))
    if cfg.name in SAMPLING_CONTROLLERS:
        from quadsbs.mpc.sampling import SamplingMPC

        return SamplingMPC(cfg, robot.mass, robot.inertia(cfg.inertia), device=device, dtype=dtype, seed=seed)
    raise ValueError(f"unknown controller {cfg.name!r}; choose one of {CONTROLLER_NAMES}")


class LocomotionController:
    def __init__(self, robot: RobotModel, gait: GaitConfig, mpc: PredictiveController, horizon: int = 12,
                 dt: float = 0.02, mpc_frequency: float = 100.0, velocity_filter_time: float = 0.25,
                 max_pose_lag: float = 0.1, latency: float | None = 0.0, torque_period: float = 0.002):
        """``latency``: seconds from a solve until its forces act (None: the solve's measured wall time),
        rounded up to whole ``torque_period`` steps; the previous forces hold meanwhile, as on a robot.
        """
        self.robot = robot
        self.gait_config = gait
        self.mpc = mpc
        self.horizon, self.dt = horizon, dt
        self.mpc_period = 1.0 / mpc_frequency
        self.kinematics = LegKinematics(robot)
        self._velocity_filter_time = velocity_filter_time
        self.max_pose_lag = max_pose_lag  # [m] and [rad]
        self._limits = robot.torque_limits * robot.config.torque_limit_scale
        self.latency, self.torque_period = latency, torque_period
        self.reset()

    @classmethod
    def from_config(cls, cfg: Config, robot: RobotModel) -> LocomotionController:
        c = cfg.controller
        mpc = make_predictive_controller(c, robot, device=cfg.device, dtype=cfg.dtype, seed=cfg.seed)
        gait = cfg.gait
        if c.gait_adaptation:  # start at the nominal rate the sampler regularises towards
            gait = dataclasses.replace(gait, step_frequency=c.nominal_step_frequency)
        return cls(robot, gait, mpc, horizon=c.horizon, dt=c.dt, mpc_frequency=c.frequency,
                   latency=latency_seconds(c.latency), torque_period=cfg.sim_dt)

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: gait, filters, warm starts and counters; ``seed`` reseeds a sampling MPC."""
        self.torque_fallbacks = 0
        self.overruns = 0  # solves whose latency exceeded the MPC period
        self.gait = GaitSchedule(self.gait_config)
        self._last_time: float | None = None
        self._next_mpc_time = -np.inf
        # Until the first solve lands (with a latency model), stand on the weight shared over four legs.
        self._forces = safe_forces(np.ones(4, dtype=bool), self.robot.weight)
        self._incoming: tuple[float, np.ndarray] | None = None  # (time they act, forces) of a solve in flight
        self._lift_off = np.zeros((4, 3))
        self._previous_contact = np.ones(4, dtype=bool)
        self._average_velocity: np.ndarray | None = None
        self._desired_position: np.ndarray | None = None
        self._desired_yaw = 0.0
        self._pending_frequency: float | None = None
        self.last = TickInfo()
        if seed is not None:
            self.mpc.reseed(seed)
        self.mpc.reset()
        self.mpc.fallbacks = 0

    def warm_up(self, state: RobotState, command: VelocityCommand) -> float:
        """Run one tick and forget it; returns its wall time [s].

        With ``controller.compile=true`` the first solve compiles (seconds); a robot does that before
        it is switched on, so an episode calls this before its clock and its latency model start.
        """
        start = perf_counter()
        self.compute_torques(state, command, 0.0)
        self.reset()
        return perf_counter() - start

    def compute_torques(self, state: RobotState, command: VelocityCommand, time: float) -> np.ndarray:
        """Joint torques (12, leg order FL, FR, RL, RR) for the measured ``state`` at ``time`` [s]."""
        elapsed = 0.0 if self._last_time is None else max(time - self._last_time, 0.0)
        self._last_time = time
        self.gait.advance(elapsed)
        contact = self.gait.contact()

        q, v = self.kinematics.configuration(state.base_position, state.base_quaternion,
                                             state.base_linear_velocity, state.base_angular_velocity,
                                             state.joint_positions, state.joint_velocities)
        legs = self.kinematics.evaluate(q, v)
        lifted = self._previous_contact & ~contact
        self._lift_off[lifted] = legs.foot_positions[lifted]
        self._previous_contact = contact
        euler = euler_zyx(state.base_quaternion)
        body = self._rigid_body_state(state, euler)
        reference = self._reference(command, body, elapsed)
        self._filter_velocity(state.base_linear_velocity, elapsed)

        # Touch-down targets of every leg (used for the legs in swing); z: where the leg lifted off.
        targets = np.column_stack([foothold_reference(
            state.base_position, euler[2], self.robot.nominal_foot_positions[:, :2], self.gait.stance_duration,
            reference.velocity[:2], self._average_velocity[:2], state.base_position[2]), self._lift_off[:, 2]])
        self._land_forces(time)
        solution = None
        if time >= self._next_mpc_time - 1e-9:
            self._next_mpc_time = time + self.mpc_period
            # A swing leg next pushes where it lands, so the MPC sees its foothold, not the foot in the air.
            feet = np.where(contact[:, None], legs.foot_positions, targets)
            solution = self.mpc.solve(MPCProblem(
                state=body,
                foot_positions=feet,
                contact_sequence=self.gait.contact_sequence(self.horizon, self.dt),
                reference=reference,
                gait_phases=self.gait.phases.copy(),
                duty_factor=self.gait.duty_factor,
            ))
            delay = solution.solve_time if self.latency is None else self.latency
            steps = int(np.ceil(delay / self.torque_period - 1e-9))
            self._incoming = (time + steps * self.torque_period, solution.forces)
            if delay > self.mpc_period:
                self.overruns += 1
                self._next_mpc_time = self._incoming[0]  # the controller is busy until then
            if solution.step_frequency is not None:
                self._pending_frequency = solution.step_frequency
            self._land_forces(time)  # with no latency they act at once
        self._apply_pending_frequency(contact)
        torques = self._leg_torques(legs, contact, targets, state.joint_velocities)
        torque_fallback = not np.all(np.isfinite(torques))
        if torque_fallback:
            # Leg control produced NaN (a singular leg, a bad estimate): hold the weight with J^T f alone.
            self.torque_fallbacks += 1
            forces = safe_forces(contact, self.robot.weight)
            torques = stance_torques(legs.jacobians, forces).reshape(-1)
            torques = np.nan_to_num(torques, nan=0.0, posinf=0.0, neginf=0.0)
        self.last = TickInfo(contact=contact, forces=np.where(contact[:, None], self._forces, 0.0), mpc=solution,
                             torque_fallback=torque_fallback)
        return np.minimum(np.maximum(torques, -self._limits), self._limits)  # np.clip costs 2x more at 500 Hz

    def _land_forces(self, time: float) -> None:
        if self._incoming is not None and time >= self._incoming[0] - 1e-9:
            self._forces, self._incoming = self._incoming[1], None

    def _apply_pending_frequency(self, contact: np.ndarray) -> None:
        """Switch to the MPC's step frequency only while all four feet are in stance.

        Phases never jump (only their rate changes), and no swing is in progress whose duration the
        new rate would cut short; swing trajectories and footholds read the new T_sw, T_st from then on.
        """
        if self._pending_frequency is not None and contact.all():
            self.gait.set_step_frequency(self._pending_frequency)
            self._pending_frequency = None

    def _rigid_body_state(self, state: RobotState, euler: np.ndarray) -> RigidBodyState:
        """The trunk as the single rigid body: its CoM is the nominal-stance CoM, fixed in the base frame.

        The whole-body CoM would move with the swing legs, which the rigid-body model cannot explain.
        """
        rotation = rotation_from_quaternion(state.base_quaternion)
        offset = rotation @ self.robot.com_offset
        omega_world = rotation @ state.base_angular_velocity
        return RigidBodyState(position=state.base_position + offset,
                              velocity=state.base_linear_velocity + skew(omega_world) @ offset,
                              euler=euler, angular_velocity=state.base_angular_velocity)

    def _reference(self, command: VelocityCommand, body: RigidBodyState, elapsed: float) -> Reference:
        """Integrate the command into a desired pose that never lags the body by more than ``max_pose_lag``.

        The bound keeps a push from turning into a position error the robot would chase back.
        """
        yaw = float(body.euler[2])
        c, s = math.cos(yaw), math.sin(yaw)
        velocity = np.array([c * command.vx - s * command.vy, s * command.vx + c * command.vy, 0.0])
        if self._desired_position is None:
            self._desired_position, self._desired_yaw = body.position[:2].copy(), yaw
        lag = self.max_pose_lag
        self._desired_position = body.position[:2] + np.minimum(np.maximum(
            self._desired_position + elapsed * velocity[:2] - body.position[:2], -lag), lag)
        yaw_error = math.remainder(self._desired_yaw + elapsed * command.yaw_rate - yaw, 2 * math.pi)  # in [-pi, pi]
        self._desired_yaw = yaw + min(max(yaw_error, -lag), lag)
        return Reference(position=self._desired_position.copy(), velocity=velocity, yaw=self._desired_yaw,
                         yaw_rate=command.yaw_rate, height=self.robot.nominal_height + self.robot.com_offset[2])

    def _filter_velocity(self, velocity: np.ndarray, elapsed: float) -> None:
        if self._average_velocity is None:
            self._average_velocity = velocity.copy()
            return
        alpha = min(elapsed / self._velocity_filter_time, 1.0)
        self._average_velocity += alpha * (velocity - self._average_velocity)

    def _leg_torques(self, legs: LegDynamics, contact: np.ndarray, targets: np.ndarray,
                     joint_velocities: np.ndarray) -> np.ndarray:
        robot, cfg = self.robot, self.robot.config
        torques = stance_torques(legs.jacobians, self._forces)  # (4, 3); swing legs replaced below
        swing = ~contact
        if swing.any():
            position, velocity, acceleration = swing_reference(
                self._lift_off[swing], targets[swing], robot.step_height, self.gait.swing_progress()[swing],
                self.gait.swing_duration)
            torques[swing] = swing_torques(
                legs.jacobians[swing], legs.mass_matrices[swing], legs.nonlinear_torques[swing],
                legs.foot_positions[swing], legs.foot_velocities[swing], legs.foot_bias_accelerations[swing],
                position, velocity, acceleration, cfg.swing_kp, cfg.swing_kd)
        # Compensate the model's passive joint damping and dry friction (smoothed near zero velocity).
        qd = joint_velocities
        return torques.reshape(-1) + robot.joint_damping * qd + robot.joint_friction * np.tanh(qd / 0.05)
