import dataclasses

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp

from quadsbs.constants import GRAVITY
from quadsbs.gait import GaitSchedule
from quadsbs.geometry import rotation_from_euler
from quadsbs.mpc.convex import NS, PYRAMIDS, ConvexMPC, SparseQP, condensed_cost
from quadsbs.mpc.problem import MPCProblem, Reference, RigidBodyState, reference_states, safe_forces
from quadsbs.schedule import ContactSchedule

STANDING = ContactSchedule(np.zeros(4), 0.0, 0.65)  # every leg in stance, over any horizon


def standing_problem(robot, velocity=(0.0, 0.0, 0.0), schedule=STANDING):
    feet = robot.nominal_foot_positions.copy()
    feet[:, 2] = 0.0
    com = np.array([0.0, 0.0, robot.nominal_height + robot.com_offset[2]])
    state = RigidBodyState(com, np.asarray(velocity, dtype=float), np.zeros(3), np.zeros(3))
    return MPCProblem(state, feet, schedule, Reference(com[:2].copy(), np.zeros(3), 0.0, 0.0, com[2]))


@pytest.fixture
def mpc_and_robot(config, robot_named):
    cfg = config()
    robot = robot_named("aliengo")
    return ConvexMPC(cfg.controller, robot.mass, robot.lumped_inertia), robot, cfg


def test_standing_robot_gets_its_weight_vertically(mpc_and_robot):
    mpc, robot, _ = mpc_and_robot
    solution = mpc.solve(standing_problem(robot))
    assert not solution.fallback, solution.status
    total = solution.forces.sum(axis=0)
    assert total[2] == pytest.approx(robot.mass * GRAVITY, rel=0.02)
    assert np.abs(total[:2]).max() < 0.02 * robot.mass * GRAVITY
    assert np.all(solution.forces[:, 2] > 0.15 * robot.mass * GRAVITY)  # shared over all four legs


def test_forces_respect_the_friction_pyramid_and_swing_legs_push_nothing(mpc_and_robot):
    mpc, robot, cfg = mpc_and_robot
    gait = GaitSchedule(cfg.gait)
    gait.advance(0.2)  # FL and RR in swing
    sequence = gait.schedule().contact_sequence(12, 0.02)
    solution = mpc.solve(standing_problem(robot, velocity=(0.0, 0.6, 0.0), schedule=gait.schedule()))
    assert not solution.fallback, solution.status
    plan = solution.force_plan
    mu = cfg.controller.model.friction_coefficient
    tol = 1e-3 * robot.mass * GRAVITY
    assert np.all(np.abs(plan[..., 0]) <= mu * plan[..., 2] + tol)
    assert np.all(np.abs(plan[..., 1]) <= mu * plan[..., 2] + tol)
    assert np.all(plan[..., 2] >= -tol)
    np.testing.assert_allclose(plan[~sequence], 0.0, atol=1e-9)
    assert plan[0].sum(axis=0)[1] < 0  # pushes against the lateral velocity


def test_a_moving_robot_is_braked(mpc_and_robot):
    mpc, robot, _ = mpc_and_robot
    solution = mpc.solve(standing_problem(robot, velocity=(0.4, 0.0, 0.0)))
    assert solution.forces.sum(axis=0)[0] < -1.0


def test_non_finite_state_falls_back_to_sharing_the_weight(mpc_and_robot):
    mpc, robot, _ = mpc_and_robot
    problem = standing_problem(robot)
    problem.state.velocity[0] = np.nan
    solution = mpc.solve(problem)
    assert solution.fallback and mpc.fallbacks == 1
    np.testing.assert_allclose(solution.forces[:, 2], robot.mass * GRAVITY / 4)
    np.testing.assert_allclose(solution.forces[:, :2], 0.0)


def test_infeasible_qp_falls_back(config, robot_named):
    robot = robot_named("aliengo")
    cfg = config("controller.model.force_min=100", "controller.model.force_max_ratio=0.1")  # f_min > f_max
    mpc = ConvexMPC(cfg.controller, robot.mass, robot.lumped_inertia)
    solution = mpc.solve(standing_problem(robot))
    assert solution.fallback and np.all(np.isfinite(solution.forces))


def test_the_inscribed_pyramid_keeps_every_force_inside_the_friction_cone(config, robot_named):
    """The pyramid's corners leave the cone |f_xy| <= mu f_z; the inscribed one (mu / sqrt 2) does not."""
    robot = robot_named("aliengo")
    gait = GaitSchedule(config().gait)
    gait.advance(0.2)
    outside = {}
    for model in ("pyramid", "inscribed_pyramid"):
        cfg = config(f"controller.model.friction_model={model}")
        mpc = ConvexMPC(cfg.controller, robot.mass, robot.lumped_inertia)
        problem = standing_problem(robot, velocity=(0.5, 0.6, 0.0), schedule=gait.schedule())
        problem.external_wrench = np.array([60.0, 60.0, 0.0, 0.0, 0.0, 0.0])  # pushes the forces to the edges
        plan = mpc.solve(problem).force_plan
        stance = plan[np.linalg.norm(plan, axis=-1) > 1e-3]  # [N]: swing legs and solver zeros out
        radius = np.linalg.norm(stance[:, :2], axis=1)
        tol = 1e-3 * robot.mass * GRAVITY  # the solver meets the pyramid to its tolerance
        outside[model] = np.mean(radius > cfg.controller.model.friction_coefficient * stance[:, 2] + tol)
    assert outside["pyramid"] > 0 and outside["inscribed_pyramid"] == 0


def loop_prediction(a, b, horizon):
    """Sx, Su of X = Sx x0 + Su U built block by block: the reference for the vectorised construction."""
    nx, nu = b.shape
    powers = [np.eye(nx)]
    for _ in range(horizon):
        powers.append(a @ powers[-1])
    su = np.zeros((horizon * nx, horizon * nu))
    for k in range(horizon):
        for j in range(k + 1):
            su[k * nx:(k + 1) * nx, j * nu:(j + 1) * nu] = powers[k - j] @ b
    return np.vstack(powers[1:]), su


def reference_plan(mpc, problem, **settings):
    """The convex MPC's QP as first written: loop-built prediction, only the stance legs' forces as
    variables, solved from scratch by OSQP through qpsolvers."""
    cfg, n, s = mpc.cfg, mpc.cfg.horizon, problem.state
    x0 = np.concatenate([s.position, s.velocity, s.euler, rotation_from_euler(s.euler) @ s.angular_velocity,
                         [GRAVITY]])
    sx, su = loop_prediction(*mpc.linear_dynamics(problem), n)
    active = np.repeat(problem.schedule.contact_sequence(n, cfg.dt).reshape(-1), 3)
    su = su[:, active]
    q_diag = np.tile(mpc.state_weights, n)
    x_ref = np.column_stack([reference_states(problem.reference, n, cfg.dt), np.full(n, GRAVITY)])
    hessian = 2.0 * (su.T @ (q_diag[:, None] * su) + np.diag(np.tile(mpc.force_weights, n * 4)[active]))
    gradient = 2.0 * su.T @ (q_diag * (sx @ x0 - x_ref.reshape(-1)))
    n_forces = int(active.sum()) // 3
    mu = cfg.model.friction_coefficient * PYRAMIDS[cfg.model.friction_model]
    pyramid = np.array([[1.0, 0.0, -mu], [-1.0, 0.0, -mu], [0.0, 1.0, -mu], [0.0, -1.0, -mu]])
    f_max = cfg.model.force_max_ratio * mpc.mass * GRAVITY
    qp = qpsolvers.Problem(sp.csc_matrix(hessian), gradient, sp.block_diag([pyramid] * n_forces, format="csc"),
                           np.zeros(4 * n_forces),
                           lb=np.tile([-mu * f_max, -mu * f_max, cfg.model.force_min], n_forces),
                           ub=np.tile([mu * f_max, mu * f_max, f_max], n_forces))
    result = qpsolvers.solve_problem(qp, solver="osqp", verbose=False, **settings)
    assert result.found
    plan = np.zeros(12 * n)
    plan[active] = result.x
    return plan.reshape(n, 4, 3)


def random_problem(robot, rng, wrench=True):
    """A trotting-height body with random velocity, attitude and rates, feet near their nominal stance,
    random leg phases (so any pattern of contact changes over the horizon) and a random external wrench."""
    problem = standing_problem(robot, schedule=ContactSchedule(rng.uniform(0, 1, 4), 1.4, 0.65))
    s = problem.state
    s.position = s.position + rng.normal(0, 0.01, 3)
    s.velocity = np.array([0.5, 0.0, 0.0]) + rng.normal(0, 0.1, 3)
    s.euler = rng.normal(0, 0.05, 3) + np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    s.angular_velocity = rng.normal(0, 0.2, 3)
    problem.foot_positions = problem.foot_positions + np.column_stack([rng.normal(0, 0.03, (4, 2)), np.zeros(4)])
    problem.reference = dataclasses.replace(problem.reference, velocity=np.array([0.5, rng.normal(0, 0.1), 0.0]),
                                            yaw=s.euler[2], yaw_rate=rng.normal(0, 0.2))
    if wrench:
        problem.external_wrench = np.concatenate([rng.uniform(-20, 20, 3), rng.uniform(-5, 5, 3)])
    return problem


@pytest.mark.parametrize("horizon", [1, 2, 7, 12, 24])
def test_the_condensed_cost_equals_the_prediction_built_block_by_block(horizon):
    rng = np.random.default_rng(horizon)
    nx, nu = 13, 12
    a = np.eye(nx) + 0.05 * rng.normal(size=(nx, nx))
    b = 0.05 * rng.normal(size=(nx, nu))
    weights, x0, x_ref = rng.uniform(0, 10, nx), rng.normal(size=nx), rng.normal(size=(horizon, nx))
    hessian, gradient = condensed_cost(a, b, weights, x0, x_ref)
    sx, su = loop_prediction(a, b, horizon)
    q = np.tile(weights, horizon)
    error0 = sx @ x0 - x_ref.reshape(-1)
    np.testing.assert_allclose(hessian, su.T @ (q[:, None] * su), rtol=1e-10, atol=1e-12 * np.abs(hessian).max())
    np.testing.assert_allclose(gradient, su.T @ (q * error0), rtol=1e-10, atol=1e-12 * np.abs(gradient).max())
    # and the cost it stands for, stepped through the dynamics one step at a time
    u = rng.normal(size=(horizon, nu))
    x, cost = x0, 0.0
    for k in range(horizon):
        x = a @ x + b @ u[k]
        cost += (x - x_ref[k]) @ (weights * (x - x_ref[k]))
    flat = u.reshape(-1)
    assert flat @ hessian @ flat + 2 * gradient @ flat + error0 @ (q * error0) == pytest.approx(cost, rel=1e-9)


@pytest.mark.parametrize("horizon", [1, 2, 12])
def test_the_sparse_qp_is_the_condensed_qp_with_the_states_as_variables(config, robot_named, horizon):
    """For any forces U the dynamics rows admit exactly the predicted states, the sparse cost is the
    condensed cost plus a constant, and the force rows are the condensed QP's pyramids and bounds."""
    robot = robot_named("aliengo")
    mpc = ConvexMPC(config(f"controller.horizon={horizon}").controller, robot.mass, robot.lumped_inertia)
    rng = np.random.default_rng(horizon)
    problem = random_problem(robot, rng)
    a, b = mpc.linear_dynamics(problem)
    x0, x_ref = mpc.initial_and_reference_states(problem)
    lb, ub = mpc.force_bounds(problem.schedule.contact_sequence(horizon, mpc.cfg.dt))
    qp = SparseQP(horizon, mpc.mu, mpc.state_weights, mpc.force_weights, robot.mass * GRAVITY)
    qp.set_dynamics(a, b)
    q, lower, upper = qp.vectors(a, x0, x_ref, lb, ub)
    hessian, gradient, pyramid = mpc.condensed_program(problem)
    matrix, p = qp.constraints.toarray(), qp.hessian.toarray()
    dynamics = states = slice(0, NS * horizon)  # the dynamics rows, the state columns
    forces = slice(NS * horizon, None)  # the force rows, the force columns
    np.testing.assert_array_equal(lower[dynamics], upper[dynamics])
    np.testing.assert_array_equal(matrix[forces, states], 0.0)
    np.testing.assert_array_equal(matrix[forces, forces], sp.vstack([pyramid, sp.eye(12 * horizon)]).toarray())
    np.testing.assert_allclose(lower[forces] * qp.force_unit, np.concatenate([np.full(16 * horizon, -np.inf), lb]))
    np.testing.assert_allclose(upper[forces] * qp.force_unit, np.concatenate([np.zeros(16 * horizon), ub]))
    offsets = []
    for _ in range(3):
        u = rng.normal(0, 50, 12 * horizon)  # [N]
        x, predicted = x0, []
        for k in range(horizon):
            x = a @ x + b @ u[12 * k:12 * k + 12]
            predicted.append(x[:NS])
        z = np.concatenate([np.ravel(predicted), u / qp.force_unit])
        np.testing.assert_allclose(matrix[dynamics] @ z, lower[dynamics], rtol=1e-12, atol=1e-12)
        condensed = 0.5 * u @ hessian @ u + gradient @ u
        offsets.append(0.5 * z @ p @ z + q @ z - condensed)
    np.testing.assert_allclose(offsets, offsets[0], rtol=0, atol=1e-9 * abs(condensed))


@pytest.mark.parametrize("horizon", [12, 5])
@pytest.mark.parametrize("friction_model", ["pyramid", "inscribed_pyramid"])
def test_the_persistent_osqp_workspace_solves_the_qp_a_fresh_solve_does(config, robot_named, friction_model, horizon):
    """One controller through random states, contact changes and external wrenches (the observer's input):
    one workspace of the sparse QP, updated and warm-started, against a fresh tight solve of the condensed
    QP as first written; a swing leg's forces are exactly zero."""
    robot = robot_named("aliengo")
    settings = [f"controller.model.friction_model={friction_model}", f"controller.horizon={horizon}"]
    tight = config(*settings, "controller.osqp.eps_abs=1e-7", "controller.osqp.eps_rel=1e-7",
                   "controller.osqp.max_iter=20000").controller
    # the default tolerance; independent random problems can take more iterations than consecutive ticks
    default = config(*settings, "controller.osqp.max_iter=4000").controller
    controllers = [ConvexMPC(cfg, robot.mass, robot.lumped_inertia) for cfg in (tight, default)]
    rng = np.random.default_rng(7)
    workspaces, swing = set(), 0
    for i in range(8):
        problem = random_problem(robot, rng, wrench=i % 2 == 0)
        reference = reference_plan(controllers[0], problem, eps_abs=1e-9, eps_rel=1e-9, max_iter=100000,
                                   polishing=True)
        solutions = [mpc.solve(problem) for mpc in controllers]
        assert not any(s.fallback for s in solutions), [s.status for s in solutions]
        np.testing.assert_allclose(solutions[0].force_plan, reference, atol=0.05)  # [N]
        np.testing.assert_allclose(solutions[1].force_plan, reference, atol=1.0)  # the default tolerance too
        contact = problem.schedule.contact_sequence(horizon, default.dt)
        for solution in solutions:
            assert np.all(solution.force_plan[~contact] == 0.0)
        swing += int((~contact).sum())
        workspaces.add(tuple(id(mpc._workspace) for mpc in controllers))
    assert swing > 0 and len(workspaces) == 1  # set up once, then only updated


def test_a_new_horizon_sets_the_workspace_up_again(config, robot_named):
    robot = robot_named("aliengo")
    cfg = config("controller.osqp.eps_abs=1e-7", "controller.osqp.eps_rel=1e-7", "controller.osqp.max_iter=20000")
    mpc = ConvexMPC(cfg.controller, robot.mass, robot.lumped_inertia)
    rng = np.random.default_rng(3)
    mpc.solve(random_problem(robot, rng))
    mpc.cfg = dataclasses.replace(cfg.controller, horizon=8)
    problem = random_problem(robot, rng)
    solution = mpc.solve(problem)
    assert not solution.fallback and solution.force_plan.shape == (8, 4, 3)
    np.testing.assert_allclose(solution.force_plan, reference_plan(mpc, problem, eps_abs=1e-9, eps_rel=1e-9,
                                                                   max_iter=100000, polishing=True), atol=0.05)


def test_a_solve_that_does_not_converge_never_reaches_the_motors(config, robot_named):
    robot = robot_named("aliengo")
    mpc = ConvexMPC(config("controller.osqp.max_iter=1").controller, robot.mass, robot.lumped_inertia)
    problem = random_problem(robot, np.random.default_rng(0))
    solution = mpc.solve(problem)
    assert solution.fallback and mpc.fallbacks == 1 and "maximum iterations" in solution.status
    np.testing.assert_allclose(solution.forces, safe_forces(problem.schedule.contact(), robot.mass * GRAVITY))


def test_another_solver_through_qpsolvers_solves_the_same_qp(config, robot_named):
    robot = robot_named("aliengo")
    mpc = ConvexMPC(config("controller.qp_solver=daqp").controller, robot.mass, robot.lumped_inertia)
    rng = np.random.default_rng(5)
    for _ in range(3):
        problem = random_problem(robot, rng)
        solution = mpc.solve(problem)
        assert not solution.fallback and solution.status == "daqp: solved"
        np.testing.assert_allclose(solution.force_plan, reference_plan(mpc, problem, eps_abs=1e-9, eps_rel=1e-9,
                                                                       max_iter=100000, polishing=True), atol=0.05)


def test_an_unknown_qp_solver_is_refused_with_the_installed_ones_listed(config):
    from quadsbs.validation import ConfigError

    with pytest.raises(ConfigError, match="controller.qp_solver") as error:
        config("controller.qp_solver=nosuchsolver")
    for name in qpsolvers.available_solvers:
        assert name in str(error.value)


@pytest.mark.parametrize("qp_solver", ["osqp", "daqp"])
def test_the_pyramid_about_the_ground_normal_holds_on_a_slope(config, robot_named, qp_solver):
    """On a 20 deg slope, braking a robot that runs up it: every force within the pyramid about the
    slope's normal (tangents t_1, t_2), and not all within world z's (the tilt is used); the persistent
    OSQP workspace takes a new normal."""
    if qp_solver not in qpsolvers.available_solvers:
        pytest.skip(f"{qp_solver} is not installed")
    from quadsbs.mpc.convex import pyramid_block

    robot = robot_named("aliengo")
    cfg = config("controller.model.friction_normal=ground", f"controller.qp_solver={qp_solver}")
    mpc = ConvexMPC(cfg.controller, robot.mass, robot.lumped_inertia)
    tilt = np.deg2rad(20.0)
    normal = np.array([-np.sin(tilt), 0.0, np.cos(tilt)])  # rising towards +x
    problem = dataclasses.replace(standing_problem(robot, velocity=(1.0, 0.0, 0.0)), ground_normal=normal)
    for ground in (np.array([0.0, 0.0, 1.0]), normal):  # the workspace is set up, then updated
        solution = mpc.solve(dataclasses.replace(problem, ground_normal=ground))
        assert not solution.fallback, solution.status
    block = pyramid_block(cfg.controller.model.friction_coefficient, normal)
    tol = 1e-3 * robot.mass * GRAVITY
    assert np.all(solution.force_plan @ block.T <= tol)
    world = pyramid_block(cfg.controller.model.friction_coefficient)
    assert np.any(solution.force_plan @ world.T > tol)
