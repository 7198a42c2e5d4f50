"""The disturbance observer: exact on the rigid-body model, converging and bounded in closed loop, and
its estimate enters both predictive controllers' predictions."""

import numpy as np
import pytest
import torch

from quadsbs.dynamics.srbd import RigidBody, step
from quadsbs.experiments.episode import run_episode
from quadsbs.mpc.config import ObserverConfig
from quadsbs.mpc.observer import WrenchObserver
from quadsbs.mpc.problem import RigidBodyState
from quadsbs.robots.description import load_robot
from quadsbs.state import VelocityCommand
from quadsbs.validation import ConfigError
from tests.test_convex_mpc import mpc_and_robot, standing_problem  # noqa: F401 - the fixture

INERTIA = np.array([[0.23, -0.001, -0.016], [-0.001, 0.9, 0.0], [-0.016, 0.0, 0.92]])


def test_on_the_rigid_body_model_the_estimate_converges_to_the_applied_wrench():
    """Simulate eq. (1) with known foot forces and a constant external wrench; 0.3 s = 3 time constants."""
    mass, dt = 24.6, 0.002
    body = RigidBody.create(mass, INERTIA)
    feet = torch.tensor([[0.24, 0.13, 0.0], [0.24, -0.13, 0.0], [-0.24, 0.13, 0.0], [-0.24, -0.13, 0.0]],
                        dtype=torch.float64)
    forces = torch.tensor([[1.0, 2.0, 60.0], [0.5, -1.0, 62.0], [-1.0, 0.0, 58.0], [0.0, 1.0, 61.0]],
                          dtype=torch.float64)
    wrench = np.array([5.0, 40.0, -8.0, 6.0, -3.0, 2.0])
    observer = WrenchObserver(ObserverConfig(time_constant=0.1), mass, INERTIA)
    state = torch.zeros(12, dtype=torch.float64)
    state[2] = 0.4
    for _ in range(int(0.3 / dt)):
        x = state.numpy()
        observer.update(RigidBodyState(x[0:3], x[3:6], x[6:9], x[9:12]), dt)
        observer.apply(forces.numpy(), feet.numpy(), x[0:3])
        state = step(body, state, forces, torch.ones(4, dtype=torch.float64), feet, dt,
                     torch.as_tensor(wrench, dtype=torch.float64))
    x = state.numpy()
    estimate = observer.update(RigidBodyState(x[0:3], x[3:6], x[6:9], x[9:12]), dt)
    assert np.all(np.abs(estimate - wrench) <= 0.1 * np.abs(wrench))


def test_in_closed_loop_a_push_is_estimated_within_10_percent_in_0_3_s_and_flat_ground_stays_bounded(config):
    # The observer alone: the ground estimate's own ripple (its plane follows the stance feet) adds about
    # 1.7 N to the estimate's here (docs/results.md, terrain).
    cfg = config("controller=convex_mpc", "controller.observer.enabled=true", "scenario=lateral_push",
                 "scenario.push.start=0.5", "scenario.push.duration=2.0", "duration=1.2",
                 "terrain_estimate.enabled=false")
    result = run_episode(cfg)
    assert result.fall_reason is None
    a = result.log.arrays()
    t, estimate = a["time"], a["wrench_estimate"]
    before, after = (t > 0.1) & (t < 0.5), (t >= 0.8)
    assert np.abs(estimate[before, :3]).max() < 20.0 and np.abs(estimate[before, 3:]).max() < 5.0
    # The push is 40 N along y: within 10 % 0.3 s after it starts, on average over the gait after that;
    # the swing legs' motion, which the rigid-body model does not have, ripples it by a few newtons.
    lateral = estimate[:, 1]
    assert t[np.argmax((t >= 0.5) & (np.abs(lateral - 40.0) < 4.0))] <= 0.8
    assert abs(lateral[after].mean() - 40.0) < 4.0 and np.abs(lateral[after] - 40.0).max() < 6.0


def test_the_estimate_is_logged_only_with_the_observer_on(config):
    a = run_episode(config("duration=0.1")).log.arrays()
    assert np.isnan(a["wrench_estimate"]).all()


def test_the_convex_mpc_pushes_back_against_the_estimated_wrench(mpc_and_robot):  # noqa: F811
    mpc, robot, _ = mpc_and_robot
    problem = standing_problem(robot)
    problem.external_wrench = np.array([0.0, 40.0, 0.0, 0.0, 0.0, 0.0])
    lateral = mpc.solve(problem).forces.sum(axis=0)[1]
    assert lateral == pytest.approx(-40.0, rel=0.15)


def test_the_sampling_mpc_rolls_out_under_the_estimated_wrench(config, robot_named):
    from tests.test_sampling import make, problem

    cfg = config("controller=naive", "controller.num_samples=64", "dtype=float64")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot, dtype="float64")
    p = problem(robot, cfg)
    params = torch.zeros(1, mpc.optimizer.dim, dtype=torch.float64)
    plain = mpc.kernel.costs(params, mpc.batch(p), mpc.batch(p).contact)
    p.external_wrench = np.array([0.0, 40.0, 0.0, 0.0, 0.0, 0.0])
    batch = mpc.batch(p)
    torch.testing.assert_close(batch.wrench, torch.as_tensor(p.external_wrench))
    assert mpc.kernel.costs(params, batch, batch.contact) > plain  # drifting sideways costs more


@pytest.mark.parametrize(("override", "field"), [("controller.observer.time_constant=0", "time_constant"),
                                                 ("controller.observer.max_force=-1", "max_force")])
def test_bad_observer_settings_are_refused(config, override, field):
    with pytest.raises(ConfigError, match=f"controller.observer.{field}"):
        config("controller.observer.enabled=true", override)


def test_the_oracle_hands_the_mpc_the_simulators_true_wrench_and_is_refused_elsewhere(config):
    """controller.observer.source=oracle, an upper bound for studies: the plan sees the disturbance itself."""
    cfg = config("controller=convex_mpc", "controller.observer.enabled=true", "controller.observer.source=oracle",
                 "scenario=lateral_push", "scenario.push.start=0.2", "scenario.push.duration=0.5", "duration=1.0")
    a = run_episode(cfg).log.arrays()
    np.testing.assert_array_equal(a["wrench_estimate"], a["disturbance"])  # the plan's wrench is the true one
    assert np.abs(a["disturbance"][:, 1]).max() == 40.0
    with pytest.raises(ConfigError, match="controller.observer.source"):
        config("controller.observer.source=truth")
    from quadsbs.control.locomotion import LocomotionController

    controller = LocomotionController.from_config(cfg, load_robot(cfg.robot))
    with pytest.raises(RuntimeError, match="oracle needs the simulator's wrench"):
        controller.compute_torques(controller.robot.nominal_state(), VelocityCommand(), 0.0)
    controller.warm_up()  # at rest, undisturbed: what `python -m quadsbs.kernels compile` runs before an episode
    np.testing.assert_array_equal(controller.true_wrench, np.zeros(6))
    controller.true_wrench = np.full(6, 9.0)  # a controller reused after an episode: still warmed up at rest
    controller.warm_up()
    np.testing.assert_array_equal(controller.true_wrench, np.zeros(6))
