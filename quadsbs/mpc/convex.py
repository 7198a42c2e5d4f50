"""Convex MPC (Di Carlo et al., MIT Cheetah 3): the single-rigid-body model linearised about the current
yaw, a quadratic tracking cost, friction pyramids, solved by OSQP.

State x = (p, v, Theta, omega_world, g) (13): CoM position and velocity (world), roll-pitch-yaw, world
angular velocity, and gravity as a constant state so the dynamics stay linear. With small roll and
pitch, Theta' = R_z(yaw)^T omega and the world inertia is R_z I R_z^T; foot positions are held over
the horizon. The QP is condensed onto the 12 N forces; a swing leg's forces are bounded to zero, so the
QP's sparsity pattern depends on the horizon only and one OSQP workspace is updated and warm-started
tick after tick. ``controller.qp_solver`` other than "osqp" solves the same QP through qpsolvers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import osqp
import qpsolvers
import scipy.sparse as sp

from quadsbs.constants import GRAVITY
from quadsbs.geometry import rotation_from_euler, skew, yaw_matrix
from quadsbs.mpc.config import CostWeights, PredictiveConfig
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.validation import finite, require

NX = 13
PYRAMIDS = {"pyramid": 1.0, "inscribed_pyramid": 1.0 / np.sqrt(2.0)}  # scale of mu


@dataclass
class OSQPConfig:
    """Settings of the persistent OSQP workspace (``controller.osqp``; ``controller.qp_solver=osqp``)."""

    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 400  # a solve that has not converged by then falls back to the safe force
    polishing: bool = False  # an active-set refinement after ADMM: more exact, slower

    def __post_init__(self) -> None:
        for key in ("eps_abs", "eps_rel"):
            value = getattr(self, key)
            require(finite(value) and value >= 0, f"controller.osqp.{key}", "must be non-negative and finite", value)
        require(self.eps_abs > 0 or self.eps_rel > 0, "controller.osqp.eps_abs",
                "and controller.osqp.eps_rel must not both be zero", (self.eps_abs, self.eps_rel))
        require(self.max_iter >= 1, "controller.osqp.max_iter", "must be a positive integer", self.max_iter)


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
    # "osqp": one OSQP workspace kept across ticks (settings in ``osqp``); any other of
    # qpsolvers.available_solvers: a fresh solve through qpsolvers each tick, with that solver's defaults.
    qp_solver: str = "osqp"
    osqp: OSQPConfig = field(default_factory=OSQPConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.friction_model in PYRAMIDS, "controller.friction_model", f"must be one of {tuple(PYRAMIDS)}",
                self.friction_model)
        require(self.qp_solver in qpsolvers.available_solvers, "controller.qp_solver",
                f"must be one of the installed solvers {tuple(qpsolvers.available_solvers)}", self.qp_solver)


def matrix_powers(a: np.ndarray, count: int) -> np.ndarray:
    """(count + 1, n, n) A^0 .. A^count, by doubling: log2(count) batched products."""
    powers = np.eye(a.shape[0])[None]
    while len(powers) <= count:
        powers = np.concatenate([powers, powers @ (powers[-1] @ a)])
    return powers[:count + 1]


def condensed_cost(a: np.ndarray, b: np.ndarray, state_weights: np.ndarray, x0: np.ndarray,
                   x_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H, g) with sum_k (x_k - x_ref_k)^T Q (x_k - x_ref_k) = U^T H U + 2 g^T U + const over k = 1..N,
    for x_{k+1} = A x_k + B u_k, U = (u_0 .. u_{N-1}), Q = diag(``state_weights``), ``x_ref`` (N, nx).

    Condensed, X = Sx x0 + Su U with Sx = (A^1 .. A^N) and Su block (k, j) = G_(k-j), G_i = A^i B for
    j <= k: Su is block Toeplitz, so H block (j, l) = sum_(k >= max(j, l)) G_(k-j)^T Q G_(k-l) is a sum
    along a block diagonal of K[p, r] = G_p^T Q G_r, and g_j = sum_i G_i^T Q e_(i+j), e = Sx x0 - X_ref.
    """
    horizon, (nx, nu) = len(x_ref), b.shape
    powers = matrix_powers(a, horizon)
    g = powers[:-1] @ b  # (N, nx, nu)
    columns = g.transpose(1, 0, 2).reshape(nx, horizon * nu)  # [G_0 .. G_(N-1)]
    gram = (columns.T @ (state_weights[:, None] * columns)).reshape(horizon, nu, horizon, nu).transpose(0, 2, 1, 3)
    for p in range(1, horizon):  # cumulative along block diagonals: D[p, r] = K[p, r] + D[p - 1, r - 1]
        gram[p, 1:] += gram[p - 1, :-1]
    hessian = gram[::-1, ::-1].transpose(0, 2, 1, 3).reshape(horizon * nu, horizon * nu)  # H[j, l] = D[N-1-j, N-1-l]
    weighted_error = np.zeros((2 * horizon - 1, nx))
    weighted_error[:horizon] = state_weights * (powers[1:] @ x0 - x_ref)
    windows = np.lib.stride_tricks.sliding_window_view(weighted_error, horizon, axis=0)  # [j, :, i] = Q e_(i+j)
    gradient = np.einsum("jxi,ixu->ju", windows, g).reshape(-1)
    return hessian, gradient


class ConvexMPC(PredictiveController):
    def __init__(self, cfg: ConvexMPCConfig, mass: float, body_inertia: np.ndarray):
        super().__init__(cfg, mass)
        self.body_inertia = np.asarray(body_inertia, dtype=float)
        w = cfg.weights
        self.state_weights = np.concatenate([w.state(), [0.0]])
        self.force_weights = np.asarray(w.force, dtype=float)
        self._previous_plan: np.ndarray | None = None
        self._workspace: osqp.OSQP | None = None
        self._workspace_key: tuple | None = None  # the horizon and pyramid the workspace was set up for
        self._p_rows = self._p_cols = np.empty(0, dtype=int)  # P's upper triangle, in the workspace's order
        self._pyramid_lower = self._pyramid_upper = np.empty(0)
        self._pyramid_key: tuple | None = None
        self._pyramid = sp.csc_matrix((0, 0))

    def reset(self) -> None:
        self._previous_plan = None
        self._workspace = None  # a fresh setup: no warm start from a failed or earlier episode's solve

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

    def quadratic_program(self, problem: MPCProblem,
                          contact: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(P, q, lb, ub) of min 1/2 U^T P U + q^T U over the 12 N forces U, with lb <= U <= ub (the forces
        of a leg out of ``contact`` (N, 4) bounded to zero) and the rows of :meth:`pyramid_rows` <= 0."""
        cfg, n = self.cfg, self.cfg.horizon
        s = problem.state
        x0 = np.concatenate([s.position, s.velocity, s.euler, rotation_from_euler(s.euler) @ s.angular_velocity,
                             [GRAVITY]])
        x_ref = np.column_stack([reference_states(problem.reference, n, cfg.dt), np.full(n, GRAVITY)])
        state_hessian, state_gradient = condensed_cost(*self.linear_dynamics(problem), self.state_weights, x0, x_ref)
        hessian = 2.0 * state_hessian
        hessian[np.diag_indices_from(hessian)] += 2.0 * np.tile(self.force_weights, n * 4)
        gradient = 2.0 * state_gradient

        mu = cfg.friction_coefficient * PYRAMIDS[cfg.friction_model]
        f_max = cfg.force_max_ratio * self.mass * GRAVITY
        stance = np.repeat(contact.reshape(-1), 3)  # (12 N,)
        ub = np.where(stance, np.tile([mu * f_max, mu * f_max, f_max], 4 * n), 0.0)
        lb = np.where(stance, np.tile([-mu * f_max, -mu * f_max, cfg.force_min], 4 * n), 0.0)
        return hessian, gradient, lb, ub

    def pyramid_rows(self) -> sp.csc_matrix:
        """(16 N, 12 N) the friction pyramid of every force: +-f_x - mu f_z <= 0, +-f_y - mu f_z <= 0."""
        key = self._constraint_key()
        if self._pyramid_key != key:
            mu = key[1]
            pyramid = np.array([[1.0, 0.0, -mu], [-1.0, 0.0, -mu], [0.0, 1.0, -mu], [0.0, -1.0, -mu]])
            self._pyramid = sp.kron(sp.eye(4 * self.cfg.horizon), pyramid, format="csc")
            self._pyramid_key = key
        return self._pyramid

    def _constraint_key(self) -> tuple[int, float]:
        """What the QP's sparsity pattern and constraint matrix depend on: the horizon and the pyramid's mu."""
        return self.cfg.horizon, self.cfg.friction_coefficient * PYRAMIDS[self.cfg.friction_model]

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        n = self.cfg.horizon
        contact = problem.schedule.contact_sequence(n, self.cfg.dt)
        if not contact.any():
            return MPCSolution(forces=np.zeros((4, 3)), solve_time=0.0, status="no stance leg",
                               force_plan=np.zeros((n, 4, 3)))
        hessian, gradient, lb, ub = self.quadratic_program(problem, contact)
        if self.cfg.qp_solver == "osqp":
            forces, status = self._solve_osqp(hessian, gradient, lb, ub)
        else:
            forces, status = self._solve_qpsolvers(hessian, gradient, lb, ub)
        if forces is None:
            return MPCSolution(forces=np.zeros((4, 3)), solve_time=0.0, status=status, fallback=True)
        plan = np.clip(forces, lb, ub).reshape(n, 4, 3)  # ADMM meets bounds to eps only: swing legs exactly zero
        self._previous_plan = plan
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status=status, force_plan=plan)

    def _solve_osqp(self, hessian: np.ndarray, gradient: np.ndarray, lb: np.ndarray,
                    ub: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Update the persistent workspace and solve it, warm-started from the previous solution; set it up
        anew only for a new horizon or pyramid (a new pattern or constraint matrix)."""
        cfg = self.cfg
        key = self._constraint_key()
        if self._workspace is not None and self._workspace_key == key:
            p_values = hessian[self._p_rows, self._p_cols]
            self._workspace.update(q=gradient, l=np.concatenate([self._pyramid_lower, lb]),
                                   u=np.concatenate([self._pyramid_upper, ub]), Px=p_values)
        else:
            size = len(gradient)
            # P's pattern is the whole upper triangle, zeros included, so that no value can change it.
            self._p_cols, self._p_rows = np.tril_indices(size)  # CSC order: column by column, rows 0..column
            indptr = np.concatenate([[0], np.cumsum(np.arange(1, size + 1))])
            p_matrix = sp.csc_matrix((hessian[self._p_rows, self._p_cols], self._p_rows, indptr), shape=(size, size))
            pyramid = self.pyramid_rows()
            self._pyramid_lower, self._pyramid_upper = np.full(pyramid.shape[0], -np.inf), np.zeros(pyramid.shape[0])
            self._workspace = osqp.OSQP()
            self._workspace.setup(p_matrix, gradient, sp.vstack([pyramid, sp.eye(size)], format="csc"),
                                  np.concatenate([self._pyramid_lower, lb]), np.concatenate([self._pyramid_upper, ub]),
                                  verbose=False, eps_abs=cfg.osqp.eps_abs, eps_rel=cfg.osqp.eps_rel,
                                  max_iter=cfg.osqp.max_iter, polishing=cfg.osqp.polishing, warm_starting=True,
                                  # one rho for all rows: with one per row type, each contact change (a swing
                                  # leg's rows turning into equalities) would refactor the KKT matrix again
                                  rho_is_vec=False)
            self._workspace_key = key
        result = self._workspace.solve(raise_error=False)
        status = f"osqp: {result.info.status}"
        if result.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return None, status
        return np.array(result.x, dtype=float), status

    def _solve_qpsolvers(self, hessian: np.ndarray, gradient: np.ndarray, lb: np.ndarray,
                         ub: np.ndarray) -> tuple[np.ndarray | None, str]:
        """A fresh solve of the same QP by ``cfg.qp_solver`` through qpsolvers."""
        pyramid = self.pyramid_rows()
        qp = qpsolvers.Problem(hessian, gradient, pyramid, np.zeros(pyramid.shape[0]), lb=lb, ub=ub)
        initvals = None if self._previous_plan is None else self._previous_plan.reshape(-1)
        result = qpsolvers.solve_problem(qp, solver=self.cfg.qp_solver, initvals=initvals, verbose=False)
        status = f"{self.cfg.qp_solver}: {'solved' if result.found else 'not solved'}"
        if not result.found or result.x is None:
            return None, status
        return np.asarray(result.x, dtype=float), status
