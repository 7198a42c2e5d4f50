"""The interface every predictive controller implements (the convex MPC and the sampling MPCs).

Inputs are the single-rigid-body state, the foot positions, the contact schedule and a velocity
reference; the output is one ground reaction force per leg for the current step. ``solve`` wraps the
implementation's ``_solve``: it times it and replaces a failed or non-finite answer by a safe force,
so nothing non-finite ever leaves a controller.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from quadsbs.constants import GRAVITY
from quadsbs.mpc.config import PredictiveConfig
from quadsbs.schedule import ContactSchedule


@dataclass
class RigidBodyState:
    """Single-rigid-body state. The 12-vector order is the one of :meth:`as_vector`."""

    position: np.ndarray  # (3,) CoM, world [m]
    velocity: np.ndarray  # (3,) CoM, world [m/s]
    euler: np.ndarray  # (3,) roll, pitch, yaw (ZYX) [rad]
    angular_velocity: np.ndarray  # (3,) body frame [rad/s]

    def as_vector(self) -> np.ndarray:
        return np.concatenate([self.position, self.velocity, self.euler, self.angular_velocity])


@dataclass
class Reference:
    """Constant-velocity reference over the horizon, starting from the desired pose now."""

    position: np.ndarray  # (2,) desired CoM x, y now, world [m]
    velocity: np.ndarray  # (3,) desired CoM velocity, world [m/s]
    yaw: float  # desired yaw now [rad]
    yaw_rate: float  # [rad/s]
    height: float  # desired CoM height now [m] (it changes at ``velocity[2]``)
    roll: float = 0.0  # desired roll and pitch [rad]: the ground's, on a slope
    pitch: float = 0.0


def reference_states(reference: Reference, horizon: int, dt: float) -> np.ndarray:
    """(N, 12) desired rigid-body states after steps 1..N, in :meth:`RigidBodyState.as_vector` order.

    Constant velocity from the desired pose; the desired angular rate is the yaw rate about the vertical
    (the same in the world and the level body frame).
    """
    t = dt * np.arange(1, horizon + 1)
    states = np.zeros((horizon, 12))
    states[:, 0:2] = reference.position + t[:, None] * reference.velocity[:2]
    states[:, 2] = reference.height + t * reference.velocity[2]
    states[:, 3:6] = reference.velocity
    states[:, 6:8] = reference.roll, reference.pitch
    states[:, 8] = reference.yaw + t * reference.yaw_rate
    states[:, 11] = reference.yaw_rate
    return states


@dataclass
class MPCProblem:
    state: RigidBodyState
    foot_positions: np.ndarray  # (4, 3) world, held constant over the horizon
    schedule: ContactSchedule  # which legs push when; controllers with gait adaptation vary its frequency
    reference: Reference
    external_wrench: np.ndarray | None = None  # (6,) world force at the CoM and torque about it, held over the horizon
    ground_normal: np.ndarray | None = None  # (3,) unit normal of the estimated ground (world), when there is one


@dataclass
class MPCSolution:
    forces: np.ndarray  # (4, 3) world-frame ground reaction force per leg for the current step
    solve_time: float  # wall time of the solve [s]
    status: str  # solver status; "fallback: ..." when the safe force was used
    fallback: bool = False
    force_plan: np.ndarray | None = None  # (N, 4, 3) the forces over the horizon, when the controller has them
    step_frequency: float | None = None  # [Hz] the step frequency the controller chose (gait adaptation)
    iterations: int = 1  # optimizer iterations the solve ran (sampling controllers)


def safe_forces(contact: np.ndarray, weight: float) -> np.ndarray:
    """The body's weight shared over the stance legs, vertical: the command used when a solve fails."""
    forces = np.zeros((4, 3))
    stance = np.asarray(contact, dtype=bool)
    if stance.any():
        forces[stance, 2] = weight / stance.sum()
    return forces


class CompileProgress(NamedTuple):
    compiled_after: float | None = None  # [s] from the first solve until compiled code served
    eager_ticks: int = 0  # solves run eagerly while compiled code was being built


class PredictiveController(ABC):
    """A receding-horizon controller configured by ``cfg``; subclasses implement ``_solve`` and ``reset``."""

    def __init__(self, cfg: PredictiveConfig, mass: float):
        self.cfg = cfg
        self.mass = mass
        self.fallbacks = 0

    @abstractmethod
    def _solve(self, problem: MPCProblem) -> MPCSolution:
        """Return forces (may raise or return non-finite values: ``solve`` guards against both)."""

    @abstractmethod
    def reset(self) -> None:
        """Forget warm-start information (after a failed solve, and at the start of an episode)."""

    def reseed(self, seed: int) -> None:  # noqa: B027 - deterministic controllers have no seed
        """Seed the controller's random numbers (sampling controllers)."""

    def wait_until_compiled(self) -> None:  # noqa: B027 - only sampling controllers compile
        """Return once compiled code serves the solves (after a first solve has started its compile)."""

    def compile_progress(self) -> CompileProgress:
        """How far compiled code has come (a controller that compiles nothing: never, no eager solve)."""
        return CompileProgress()

    def start_episode(self, seed: int | None = None) -> None:
        """Forget warm starts, zero the fallback count and, given a ``seed``, reseed."""
        if seed is not None:
            self.reseed(seed)
        self.reset()
        self.fallbacks = 0

    def solve(self, problem: MPCProblem) -> MPCSolution:
        start = time.perf_counter()
        failure = None
        if not np.all(np.isfinite(problem.state.as_vector())) or not np.all(np.isfinite(problem.foot_positions)):
            failure = "non-finite state"
        else:
            try:
                solution = self._solve(problem)
                if not np.all(np.isfinite(solution.forces)):
                    failure = "non-finite forces"
                elif solution.fallback:
                    failure = solution.status
            except Exception as error:  # a solver crash must not reach the motors either
                failure = f"{type(error).__name__}: {error}"
        elapsed = time.perf_counter() - start
        if failure is None:
            solution.solve_time = elapsed
            return solution
        self.fallbacks += 1
        self.reset()
        return MPCSolution(forces=safe_forces(problem.schedule.contact(), self.mass * GRAVITY),
                           solve_time=elapsed, status=f"fallback: {failure}", fallback=True)
