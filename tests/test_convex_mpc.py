import numpy as np
import pytest

from quadsbs.constants import GRAVITY
from quadsbs.gait import GaitSchedule
from quadsbs.mpc.convex import ConvexMPC
from quadsbs.mpc.problem import MPCProblem, Reference, RigidBodyState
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
    sequence = gait.contact_sequence(12, 0.02)
    solution = mpc.solve(standing_problem(robot, velocity=(0.0, 0.6, 0.0), schedule=gait.schedule()))
    assert not solution.fallback, solution.status
    plan = solution.force_plan
    mu = cfg.controller.friction_coefficient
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
    cfg = config("controller.force_min=100", "controller.force_max_ratio=0.1")  # f_min > f_max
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
        cfg = config(f"controller.friction_model={model}")
        mpc = ConvexMPC(cfg.controller, robot.mass, robot.lumped_inertia)
        problem = standing_problem(robot, velocity=(0.5, 0.6, 0.0), schedule=gait.schedule())
        problem.external_wrench = np.array([60.0, 60.0, 0.0, 0.0, 0.0, 0.0])  # pushes the forces to the edges
        plan = mpc.solve(problem).force_plan
        stance = plan[np.linalg.norm(plan, axis=-1) > 1e-3]  # [N]: swing legs and solver zeros out
        radius = np.linalg.norm(stance[:, :2], axis=1)
        outside[model] = np.mean(radius > cfg.controller.friction_coefficient * stance[:, 2] * (1 + 1e-3) + 1e-6)
    assert outside["pyramid"] > 0 and outside["inscribed_pyramid"] == 0
