"""Convex MPC (Di Carlo et al., MIT Cheetah 3): the single-rigid-body model linearised about the current
yaw, a quadratic tracking cost, friction pyramids, solved by OSQP.

State x = (p, v, Theta, omega_world, g) (13): CoM position and velocity (world), roll-pitch-yaw, world
angular velocity, and gravity as a constant state so the dynamics stay linear. With small roll and
pitch, Theta' = R_z(yaw)^T omega and the world inertia is R_z I R_z^T; foot positions are held over
the horizon. OSQP solves the sparse QP over states and forces (:class:`SparseQP`): its Hessian is
constant and only the dynamics' values, q, l and u change, so one workspace is updated and warm-started
tick after tick. ``controller.qp_solver`` other than "osqp" solves the same QP condensed onto the
12 N forces through qpsolvers. A swing leg's forces are bounded to zero in both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import osqp
import qpsolvers
import scipy.sparse as sp

from quadsbs.constants import GRAVITY
from quadsbs.geometry import rotation_from_euler, skew, yaw_matrix
from quadsbs.mpc.config import CostWeights, FrictionNormal, Inertia, ModelConfig, PredictiveConfig
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.validation import non_negative, require

NX = 13
NS = NX - 1  # the sparse QP's state variables: the constant gravity state enters as a constant term


@dataclass
class OSQPConfig:
    """Settings of the persistent OSQP workspace (``controller.osqp``; ``controller.qp_solver=osqp``)."""

    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 400  # a solve that has not converged by then falls back to the safe force
    polishing: bool = False  # an active-set refinement after ADMM: more exact, slower
    # ADMM iterations between termination checks: each check costs a few iterations' time, and with OSQP's
    # 25 a solve that just misses at 25 runs on to 50 (docs/architecture.md)
    check_termination: int = 10
    # Ruiz equilibration passes, redone at every update of the constraint matrix (every tick); the sparse
    # QP's force unit already equilibrates it, so a few suffice (docs/architecture.md)
    scaling: int = 2

    def __post_init__(self) -> None:
        non_negative(self, "controller.osqp", "eps_abs", "eps_rel")
        require(self.eps_abs > 0 or self.eps_rel > 0, "controller.osqp.eps_abs",
                "and controller.osqp.eps_rel must not both be zero", (self.eps_abs, self.eps_rel))
        require(self.max_iter >= 1, "controller.osqp.max_iter", "must be a positive integer", self.max_iter)
        require(self.check_termination >= 1, "controller.osqp.check_termination", "must be a positive integer",
                self.check_termination)
        require(self.scaling >= 0, "controller.osqp.scaling", "must be a non-negative integer", self.scaling)


class Pyramid(StrEnum):
    pyramid = "pyramid"  # |f_x|, |f_y| <= mu f_z, whose corners leave the friction cone
    inscribed_pyramid = "inscribed_pyramid"  # the same with mu / sqrt(2), inside the cone the sampling MPCs respect


PYRAMIDS = {Pyramid.pyramid: 1.0, Pyramid.inscribed_pyramid: 1.0 / np.sqrt(2.0)}  # scale of mu
_UP = np.array([0.0, 0.0, 1.0])


@dataclass
class ConvexModelConfig(ModelConfig):
    inertia: Inertia = Inertia.lumped
    friction_model: Pyramid = Pyramid.pyramid


@dataclass
class ConvexMPCConfig(PredictiveConfig):
    """The convex MPC (``controller=convex_mpc``). Its defaults depart from the paper's where the closed
    loop needed it (docs/architecture.md): legs lumped at the hips, and x, y position and smaller
    horizontal force weights."""

    name: str = "convex_mpc"
    model: ConvexModelConfig = field(default_factory=ConvexModelConfig)
    weights: CostWeights = field(default_factory=lambda: CostWeights(position=[500.0, 500.0, 1500.0],
                                                                     force=[0.003, 0.003, 0.001]))
    # "osqp": the sparse QP in one OSQP workspace kept across ticks (settings in ``osqp``); any other of
    # qpsolvers.available_solvers: a fresh solve of the condensed QP through qpsolvers each tick, with that
    # solver's defaults.
    qp_solver: str = "osqp"
    osqp: OSQPConfig = field(default_factory=OSQPConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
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


def pyramid_block(mu: float, normal: np.ndarray | None = None) -> np.ndarray:
    """(4, 3) one force's friction pyramid, rows . f <= 0: +-t_1 . f - mu n . f and +-t_2 . f - mu n . f with
    n world z, or the ground's unit ``normal`` and t_1, t_2 its tangents (t_1 along world x's projection)."""
    if normal is None:
        return np.array([[1.0, 0.0, -mu], [-1.0, 0.0, -mu], [0.0, 1.0, -mu], [0.0, -1.0, -mu]])
    n = np.asarray(normal, dtype=float)
    t1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    return np.stack([t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n])


def pyramid_matrix(horizon: int, mu: float, normal: np.ndarray | None = None) -> sp.csc_matrix:
    """(16 N, 12 N) the friction pyramid of every force (:func:`pyramid_block`). About a ``normal`` every
    block's 12 entries are kept, zeros too, so that the pattern stays when the normal changes."""
    block = pyramid_block(mu, normal)
    if normal is None:
        return sp.kron(sp.eye(4 * horizon), block, format="csc")
    return _dense_blocks(horizon, np.tile(block.ravel(), 4 * horizon))


def _dense_blocks(horizon: int, values: np.ndarray) -> sp.csc_matrix:
    """(16 N, 12 N) block diagonal of 4 x 3 blocks, ``values`` block by block, row-major, zeros kept."""
    count = 4 * horizon
    force, row, component = np.meshgrid(np.arange(count), np.arange(4), np.arange(3), indexing="ij")
    return sp.csc_matrix((values, ((4 * force + row).ravel(), (3 * force + component).ravel())),
                         shape=(4 * count, 3 * count))


def dynamics_masks() -> tuple[np.ndarray, np.ndarray]:
    """Where :meth:`ConvexMPC.linear_dynamics`' A (NS, NS) and B (NS, 12) can be non-zero, whatever the
    yaw, inertia and foot positions: the sparse QP's constraint pattern."""
    a = np.eye(NS, dtype=bool)
    a[0:3, 3:6] = np.eye(3, dtype=bool)
    a[6:9, 9:12] = True  # R_z^T
    b = np.zeros((NS, 12), dtype=bool)
    for leg in range(4):
        b[3:6, 3 * leg:3 * leg + 3] = np.eye(3, dtype=bool)
        b[9:12, 3 * leg:3 * leg + 3] = True  # I_world^-1 [r]_x
    return a, b


class SparseQP:
    """The QP with the states as variables, z = (x_1 .. x_N, u_0 .. u_(N-1) / force_unit), x without
    the gravity state: min 1/2 z^T P z + q^T z over l <= C z <= u, where C stacks

    - the dynamics x_(k+1) - A x_k - B u_k = A[:, g] g (x_1 - B u_0 = A x_0 for k = 0), NS N equalities,
    - the friction pyramids (:func:`pyramid_matrix`) <= 0, and
    - the forces between their bounds (a swing leg's bounded to zero).

    P = 2 diag(Q, .., Q, R, .., R) is constant; C's pattern depends on the horizon and mu only and its
    values on A and B, which are the same for every step (the yaw and the feet are held over the horizon).
    The forces are variables in units of ``force_unit`` (the body's weight), of the size of the states:
    OSQP's tolerances are relative to the largest term of a residual, and with forces in newtons they
    would let through dynamics residuals worth newtons. Its optimum is the condensed QP's
    (:meth:`ConvexMPC.condensed_program`)."""

    def __init__(self, horizon: int, mu: float, state_weights: np.ndarray, force_weights: np.ndarray,
                 force_unit: float, tilted: bool = False):
        self.horizon, self.mu, self.force_unit, self.tilted = horizon, mu, force_unit, tilted
        self.num_states, num_forces = NS * horizon, 12 * horizon
        self.state_weights = state_weights[:NS]
        self.hessian = sp.diags(2.0 * np.concatenate([np.tile(self.state_weights, horizon),
                                                      force_unit**2 * np.tile(force_weights, 4 * horizon)]),
                                format="csc")
        a_mask, b_mask = dynamics_masks()
        self._a_mask, self._b_mask = a_mask, b_mask
        (a_rows, a_cols), (b_rows, b_cols) = np.nonzero(a_mask), np.nonzero(b_mask)
        step = np.arange(horizon)[:, None]
        # About the ground's normal the pyramid's values change with it: number its entries by their place
        # in a block, to write a new normal's block into them.
        pyramid = pyramid_matrix(horizon, mu, _UP if tilted else None).tocoo()
        if tilted:
            numbered = _dense_blocks(horizon, np.tile(np.arange(1.0, 13.0), 4 * horizon)).tocoo()
            self._block_entry = (numbered.data - 1).astype(int)
        state_rows, force_rows = np.arange(self.num_states), np.arange(num_forces)
        # (rows, columns, values) of C's blocks; A and B's values are filled in by set_dynamics
        blocks = [(state_rows, state_rows, np.ones(self.num_states)),
                  ((step[1:] * NS + a_rows).ravel(), ((step[1:] - 1) * NS + a_cols).ravel(), None),
                  ((step * NS + b_rows).ravel(), (self.num_states + 12 * step + b_cols).ravel(), None),
                  (self.num_states + pyramid.row, self.num_states + pyramid.col, pyramid.data),
                  (self.num_states + 16 * horizon + force_rows, self.num_states + force_rows, np.ones(num_forces))]
        rows, cols = np.concatenate([b[0] for b in blocks]), np.concatenate([b[1] for b in blocks])
        shape = (self.num_states + 28 * horizon, self.num_states + num_forces)
        # Each entry's place in C's CSC data: build C from the entries' numbers and read where each went.
        numbered = sp.csc_matrix((np.arange(1.0, len(rows) + 1), (rows, cols)), shape=shape)
        place = np.empty(len(rows), dtype=int)
        place[numbered.data.astype(int) - 1] = np.arange(len(rows))
        ends = np.cumsum([len(b[0]) for b in blocks])
        places = np.split(place, ends[:-1])
        self.constraints = sp.csc_matrix((np.zeros(len(rows)), numbered.indices, numbered.indptr), shape=shape)
        for where, (_, _, values) in zip(places, blocks, strict=True):
            if values is not None:
                self.constraints.data[where] = values
        self._a_places = places[1].reshape(horizon - 1, len(a_rows))
        self._b_places = places[2].reshape(horizon, len(b_rows))
        self._pyramid_places = places[3]
        changing = [places[1], places[2], places[3]] if tilted else [places[1], places[2]]
        self.dynamics_places = np.sort(np.concatenate(changing))  # what set_dynamics changes
        self._pyramid_lower, self._pyramid_upper = np.full(pyramid.shape[0], -np.inf), np.zeros(pyramid.shape[0])

    def set_dynamics(self, a: np.ndarray, b: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
        """Write A (NX, NX) and B (NX, 12) into C, and the pyramids about the ground's ``normal`` (3,) if it is
        tilted; returns the values at :attr:`dynamics_places`."""
        data = self.constraints.data
        data[self._a_places] = -a[:NS, :NS][self._a_mask]
        data[self._b_places] = -self.force_unit * b[:NS][self._b_mask]
        if self.tilted:
            data[self._pyramid_places] = pyramid_block(self.mu, _UP if normal is None else normal).ravel()[
                self._block_entry]
        return data[self.dynamics_places]

    def vectors(self, a: np.ndarray, x0: np.ndarray, x_ref: np.ndarray, lb: np.ndarray,
                ub: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, l, u) for the initial state ``x0`` (NX,), the reference ``x_ref`` (N, NX) and the force
        bounds ``lb``, ``ub`` (12 N,) [N]."""
        q = np.concatenate([(-2.0 * self.state_weights * x_ref[:, :NS]).ravel(), np.zeros(12 * self.horizon)])
        dynamics = np.tile(a[:NS, NS] * x0[NS], self.horizon)  # the gravity state's constant term
        dynamics[:NS] = a[:NS] @ x0
        lower = np.concatenate([dynamics, self._pyramid_lower, lb / self.force_unit])
        upper = np.concatenate([dynamics, self._pyramid_upper, ub / self.force_unit])
        return q, lower, upper

    def forces(self, z: np.ndarray) -> np.ndarray:
        """(12 N,) the forces [N] of a solution ``z``."""
        return self.force_unit * z[self.num_states:]


class ConvexMPC(PredictiveController):
    def __init__(self, cfg: ConvexMPCConfig, mass: float, body_inertia: np.ndarray):
        super().__init__(cfg, mass)
        self.body_inertia = np.asarray(body_inertia, dtype=float)
        w = cfg.weights
        self.state_weights = np.concatenate([w.state(), [0.0]])
        self.force_weights = np.asarray(w.force, dtype=float)
        self._previous_plan: np.ndarray | None = None
        self._workspace: osqp.OSQP | None = None
        self._sparse_qp: SparseQP | None = None  # the QP the workspace was set up for

    def reset(self) -> None:
        self._previous_plan = None
        self._workspace = None  # a fresh setup: no warm start from a failed or earlier episode's solve

    @property
    def mu(self) -> float:
        """The friction pyramid's coefficient."""
        return self.cfg.model.friction_coefficient * PYRAMIDS[self.cfg.model.friction_model]

    def _normal(self, problem: MPCProblem) -> np.ndarray | None:
        """The pyramids' axis: None for world z, else the ground's normal (world z until there is one)."""
        if self.cfg.model.friction_normal != FrictionNormal.ground:
            return None
        return _UP if problem.ground_normal is None else problem.ground_normal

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

    def initial_and_reference_states(self, problem: MPCProblem) -> tuple[np.ndarray, np.ndarray]:
        """x0 (NX,) and the reference x_ref (N, NX) after steps 1..N."""
        s, n = problem.state, self.cfg.horizon
        x0 = np.concatenate([s.position, s.velocity, s.euler, rotation_from_euler(s.euler) @ s.angular_velocity,
                             [GRAVITY]])
        return x0, np.column_stack([reference_states(problem.reference, n, self.cfg.dt), np.full(n, GRAVITY)])

    def force_bounds(self, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) (12 N,) [N] of the forces, those of a leg out of ``contact`` (N, 4) zero."""
        cfg, n, mu = self.cfg, self.cfg.horizon, self.mu
        f_max = cfg.model.force_max_ratio * self.mass * GRAVITY
        stance = np.repeat(contact.reshape(-1), 3)
        ub = np.where(stance, np.tile([mu * f_max, mu * f_max, f_max], 4 * n), 0.0)
        lb = np.where(stance, np.tile([-mu * f_max, -mu * f_max, cfg.model.force_min], 4 * n), 0.0)
        return lb, ub

    def condensed_program(self, problem: MPCProblem) -> tuple[np.ndarray, np.ndarray, sp.csc_matrix]:
        """(P, q, G) of the QP condensed onto the 12 N forces U: min 1/2 U^T P U + q^T U over G U <= 0
        (the friction pyramids) and :meth:`force_bounds`."""
        x0, x_ref = self.initial_and_reference_states(problem)
        state_hessian, state_gradient = condensed_cost(*self.linear_dynamics(problem), self.state_weights, x0, x_ref)
        hessian = 2.0 * state_hessian
        hessian[np.diag_indices_from(hessian)] += 2.0 * np.tile(self.force_weights, 4 * self.cfg.horizon)
        return hessian, 2.0 * state_gradient, pyramid_matrix(self.cfg.horizon, self.mu, self._normal(problem))

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        n = self.cfg.horizon
        contact = problem.schedule.contact_sequence(n, self.cfg.dt)
        if not contact.any():
            return MPCSolution(forces=np.zeros((4, 3)), solve_time=0.0, status="no stance leg",
                               force_plan=np.zeros((n, 4, 3)))
        lb, ub = self.force_bounds(contact)
        solve = self._solve_osqp if self.cfg.qp_solver == "osqp" else self._solve_qpsolvers
        forces, status = solve(problem, lb, ub)
        if forces is None:
            return MPCSolution(forces=np.zeros((4, 3)), solve_time=0.0, status=status, fallback=True)
        plan = np.clip(forces, lb, ub).reshape(n, 4, 3)  # ADMM meets bounds to eps only: swing legs exactly zero
        self._previous_plan = plan
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status=status, force_plan=plan)

    def _solve_osqp(self, problem: MPCProblem, lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray | None, str]:
        """Write this tick's dynamics, q, l and u into the persistent workspace of the sparse QP and solve
        it, warm-started from the previous solution; set it up anew only for a new horizon or pyramid."""
        cfg = self.cfg
        a, b = self.linear_dynamics(problem)
        x0, x_ref = self.initial_and_reference_states(problem)
        qp = self._sparse_qp
        if qp is None or (qp.horizon, qp.mu) != (cfg.horizon, self.mu):
            qp = self._sparse_qp = SparseQP(cfg.horizon, self.mu, self.state_weights, self.force_weights,
                                            self.mass * GRAVITY, tilted=self._normal(problem) is not None)
            self._workspace = None
        dynamics = qp.set_dynamics(a, b, self._normal(problem))
        q, lower, upper = qp.vectors(a, x0, x_ref, lb, ub)
        if self._workspace is None:
            self._workspace = osqp.OSQP()
            settings = cfg.osqp
            self._workspace.setup(qp.hessian, q, qp.constraints, lower, upper, verbose=False,
                                  eps_abs=settings.eps_abs, eps_rel=settings.eps_rel, max_iter=settings.max_iter,
                                  polishing=settings.polishing, check_termination=settings.check_termination,
                                  scaling=settings.scaling, warm_starting=True)
        else:
            self._workspace.update(q=q, l=lower, u=upper, Ax=dynamics, Ax_idx=qp.dynamics_places)
        result = self._workspace.solve(raise_error=False)
        status = f"osqp: {result.info.status}"
        if result.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return None, status
        return qp.forces(np.asarray(result.x, dtype=float)), status

    def _solve_qpsolvers(self, problem: MPCProblem, lb: np.ndarray,
                         ub: np.ndarray) -> tuple[np.ndarray | None, str]:
        """A fresh solve of the condensed QP by ``cfg.qp_solver`` through qpsolvers."""
        hessian, gradient, pyramid = self.condensed_program(problem)
        qp = qpsolvers.Problem(hessian, gradient, pyramid, np.zeros(pyramid.shape[0]), lb=lb, ub=ub)
        initvals = None if self._previous_plan is None else self._previous_plan.reshape(-1)
        result = qpsolvers.solve_problem(qp, solver=self.cfg.qp_solver, initvals=initvals, verbose=False)
        status = f"{self.cfg.qp_solver}: {'solved' if result.found else 'not solved'}"
        if not result.found or result.x is None:
            return None, status
        return np.asarray(result.x, dtype=float), status
