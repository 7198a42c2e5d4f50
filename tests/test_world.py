import numpy as np
import pytest

from quadsbs.experiments.episode import run_episode
from quadsbs.experiments.metrics import episode_metrics
from quadsbs.sim.world import World


@pytest.mark.parametrize("robot", ["aliengo", "go1"])  # go1's feet have the higher contact priority
def test_every_ground_contact_has_the_scenario_friction(robot_named, robot):
    for friction in (0.2, 1.0):
        world = World(robot_named(robot), friction=friction)
        for _ in range(50):
            world.step(np.zeros(12))
        sliding = world.data.contact.friction[:, :2]
        assert len(sliding) > 0 and np.all(sliding == friction)


def _foot_speeds(robot, friction: float) -> np.ndarray:
    """Mean foot speed [m/s] per 50 ms of a robot held in its stance by joint PD and pushed sideways by 0.3 m g,
    applied as if at the ground (the torque cancels its tipping moment), so only friction holds it."""
    world = World(robot, friction=friction)
    stance = robot.stance_joint_positions

    def hold(steps: int) -> None:
        for _ in range(steps):
            state = world.state()
            world.step(1000.0 * (stance - state.joint_positions) - 20.0 * state.joint_velocities)

    hold(100)
    world.wrench[1] = 0.3 * robot.weight
    world.wrench[3] = world.data.xipos[world.base_body, 2] * world.wrench[1]
    speeds = []
    for _ in range(10):
        feet = world.data.xpos[world.foot_bodies, :2].copy()
        hold(25)
        speeds.append(np.linalg.norm(world.data.xpos[world.foot_bodies, :2] - feet, axis=1).mean() / 0.05)
    assert world.termination() is None and world.foot_contacts().sum() >= 3
    return np.array(speeds)


def test_feet_slide_on_a_low_friction_floor_and_hold_on_a_high_friction_one(robot_named):
    robot = robot_named("aliengo")
    low, high = _foot_speeds(robot, 0.2), _foot_speeds(robot, 1.0)
    # Friction 0.2 cannot hold 0.3 m g: the feet accelerate. At 1.0 they only creep, at a steady speed, as
    # MuJoCo's soft contacts do under a sustained tangential force.
    assert low[-1] > 2 * low[1] and low[-1] > 0.4
    assert high[-1] < 0.15 and high[-1] < 1.5 * high[2]
    assert low[-1] > 4 * high[-1]


def test_an_unstable_simulation_ends_the_episode_as_a_failure(config, robot_named, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to MUJOCO_LOG.TXT in the working directory
    robot = robot_named("aliengo")
    world = World(robot)
    world.step(np.zeros(12))
    world.wrench[0] = np.nan  # MuJoCo resets the data and warns
    world.step(np.zeros(12))
    assert "unstable" in world.termination() and world.time == pytest.approx(0.004)
    cfg = config("duration=0.5", "scenario.push.wrench=[1e30,0,0,0,0,0]", "scenario.push.start=0.2",
                 "scenario.push.duration=0.1")
    result = run_episode(cfg, robot)
    metrics = episode_metrics(result, cfg, robot.nominal_height)
    assert "unstable" in result.fall_reason and not metrics["success"]
    assert metrics["fall_time"] == pytest.approx(0.202)


def test_the_plant_steps_under_the_scenarios_wrench_drawn_once_a_step_and_efforts_drive_as_an_effort_command(
        config, robot_named):
    """Episodes, the ROS 2 simulator and the Unitree simulator share one plant loop: the disturbance of
    each step drawn once at the step count's time, applied with the command, termination checked after."""
    from quadsbs.experiments.episode import make_plant
    from quadsbs.motors import JointCommand
    from quadsbs.sim.disturbances import Disturbance

    cfg = config("scenario=random_wrench_20", "scenario.random_wrench.start=0.2", "duration=1")
    robot = robot_named("aliengo")
    efforts, commanded = make_plant(cfg, robot), make_plant(cfg, robot)
    reference = Disturbance(cfg.scenario, cfg.seed, cfg.duration, robot.similarity)
    torques = np.linspace(-5.0, 5.0, 12)  # no stance: the robot sinks to the ground
    for step in range(200):
        drawn = efforts.wrench().copy()
        assert efforts.wrench() is efforts.world.wrench and np.array_equal(efforts.wrench(), drawn)  # once a step
        np.testing.assert_array_equal(drawn, reference.wrench(step * cfg.sim_dt, efforts.world.base_quaternion()))
        assert efforts.step(torques) == commanded.step(JointCommand.effort(torques))
    assert efforts.fall_reason is not None and "ground" in efforts.fall_reason  # checked after each step
    assert efforts.steps == 200 and efforts.time == pytest.approx(200 * cfg.sim_dt)
    assert np.abs(drawn).max() > 0  # the scenario pushes
    np.testing.assert_array_equal(efforts.world.data.qpos, commanded.world.data.qpos)
    truth = efforts.world.state()
    np.testing.assert_array_equal(efforts.read().joint_positions, truth.joint_positions)  # sensors off: the truth
