"""Convex MPC (Di Carlo et al., MIT Cheetah 3): the single-rigid-body model linearised about the current
yaw, a quadratic tracking cost, friction pyramids, solved by OSQP through qpsolvers.

State x = (p, v, Theta, omega_world, g) (13): CoM position and velocity (world), roll-pitch-yaw, world
angular velocity, and gravity as a constant state so the dynamics stay linear. With small roll and
pitch, Theta' = R_z(yaw)^T omega and the world inertia is R_z I R_z^T; foot positions are held over
the horizon. Forces of stance legs are the decision variables (swing legs exert none); the QP is
condensed onto them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from qpsolvers import Problem, solve_problem

from quadsbs.constants import GRAVITY
from quadsbs.geometry import rotation_from_euler, skew, yaw_matrix
from quadsbs.mpc.config import CostWeights, PredictiveConfig
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.validation import require

NX = 13
PYRAMIDS = {"pyramid": 1.0, "inscribed_pyramid": 1.0 / np.sqrt(2.0)}  # scale of mu


@dataclass
class ConvexMPCConfig(PredictiveConfig):
    """The convex MPC (``controller=convex_mpc``). Its defaults depart from the paper's where the closed
    loop needed it (docs/architecture.md): legs lumped at the hips, and x, y position and smaller
    horizontal force weights."""

    name: str = "convex_mpc"
    inertia: str = "lumped"
    weights: CostWeights = field(default_factory=lambda: CostWeights(position=[500.0, 500.0, 1500.0],
                                                                     force=[0.003, 0.003, 0.001]))
    # "pyramid": |f_x|, |f_y| <= mu f_z, whose corners leave the friction cone; "inscribed_pyramid": the
    # same with mu / sqrt(2), inside the cone the sampling MPCs respect.
    friction_model: str = "pyramid"

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.friction_model in PYRAMIDS, "controller.friction_model", f"must be one of {tuple(PYRAMIDS)}",
                self.friction_model)


class ConvexMPC(PredictiveController):
    def __init__(self, cfg: ConvexMPCConfig, mass: float, body_inertia: np.ndarray):
        super().__init__(cfg, mass)
        self.body_inertia = np.asarray(body_inertia, dtype=float)
        w = cfg.weights
        self.state_weights = np.concatenate([w.state(), [0.0]])
        self.force_weights = np.asarray(w.force, dtype=float)
        self._previous_plan: np.ndarray | None = None

    def reset(self) -> None:
        self._previous_plan = None

    def linear_dynamics(self, problem: MPCProblem) -> tuple[np.ndarray, np.ndarray]:
        """Discrete (A, B) with B mapping the 12 leg forces, explicit Euler over ``cfg.dt``."""
        dt, s = self.cfg.dt, problem.state
        rz = yaw_matrix(s.euler[2])
        inertia_world_inv = np.linalg.inv(rz @ self.body_inertia @ rz.T)
        a = np.zeros((NX, NX))
        a[0:3, 3:6] = np.eye(3)
        a[5, 12] = -1.0
        a[6:9, 9:12] = rz.T
        if problem.external_wrench is not None:  # a constant acceleration, carried by the gravity state
            a[3:6, 12] += problem.external_wrench[:3] / (self.mass * GRAVITY)
            a[9:12, 12] += inertia_world_inv @ problem.external_wrench[3:] / GRAVITY
        b = np.zeros((NX, 12))
        for leg in range(4):
            b[3:6, 3 * leg:3 * leg + 3] = np.eye(3) / self.mass
            b[9:12, 3 * leg:3 * leg + 3] = inertia_world_inv @ skew(problem.foot_positions[leg] - s.position)
        return np.eye(NX) + dt * a, dt * b

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        cfg, n = self.cfg, self.cfg.horizon
        s = problem.state
        x0 = np.concatenate([s.position, s.velocity, s.euler, rotation_from_euler(s.euler) @ s.angular_velocity,
                             [GRAVITY]])
        a, b = self.linear_dynamics(problem)
        contact = problem.schedule.contact_sequence(n, cfg.dt)
        # Condensed prediction X = Sx x0 + Su U over all 12 N forces; then keep the stance columns.
        powers = [np.eye(NX)]
        for _ in range(n):
            powers.append(a @ powers[-1])
        sx = np.vstack(powers[1:])
        su = np.zeros((n * NX, n * 12))
        for k in range(n):
            for j in range(k + 1):
                su[k * NX:(k + 1) * NX, j * 12:(j + 1) * 12] = powers[k - j] @ b
        active = np.repeat(contact.reshape(-1), 3)  # (12 N,) force components of stance legs
        if not active.any():
            return MPCSolution(forces=np.zeros((4, 3)), solve_time=0.0, status="no stance leg",
                               force_plan=np.zeros((n, 4, 3)))
        su = su[:, active]
        q_diag = np.tile(self.state_weights, n)
        r_diag = np.tile(self.force_weights, n * 4)[active]
        x_ref = np.column_stack([reference_states(problem.reference, n, cfg.dt), np.full(n, GRAVITY)])
        error0 = sx @ x0 - x_ref.reshape(-1)
        hessian = 2.0 * (su.T @ (q_diag[:, None] * su) + np.diag(r_diag))
        gradient = 2.0 * su.T @ (q_diag * error0)

        n_forces = int(active.sum()) // 3
        mu = cfg.friction_coefficient * PYRAMIDS[cfg.friction_model]
        pyramid = np.array([[1.0, 0.0, -mu], [-1.0, 0.0, -mu], [0.0, 1.0, -mu], [0.0, -1.0, -mu]])
        g = sp.block_diag([pyramid] * n_forces, format="csc")
        f_max = cfg.force_max_ratio * self.mass * GRAVITY
        lb = np.tile([-mu * f_max, -mu * f_max, cfg.force_min], n_forces)
        ub = np.tile([mu * f_max, mu * f_max, f_max], n_forces)
        initvals = None
        if self._previous_plan is not None:
            initvals = self._previous_plan.reshape(-1)[active]
        qp = Problem(sp.csc_matrix(hessian), gradient, g, np.zeros(4 * n_forces), lb=lb, ub=ub)
        result = solve_problem(qp, solver="osqp", initvals=initvals, eps_abs=1e-5, eps_rel=1e-5,
                               max_iter=4000, verbose=False)
        status = str(result.extras.get("info").status) if result.extras.get("info") is not None else "unknown"
        if not result.found or result.x is None:
            return MPCSolution(forces=np.zeros((4, 3)), solve_time=0.0, status=f"osqp: {status}", fallback=True)
        plan = np.zeros(12 * n)
        plan[active] = result.x
        plan = plan.reshape(n, 4, 3)
        self._previous_plan = plan
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status=f"osqp: {status}", force_plan=plan)
