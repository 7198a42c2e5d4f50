"""The robot's sensors (IMU, encoders) and the kinematic-inertial state estimator, in closed loop."""

import dataclasses

import numpy as np
import pytest

from quadsbs.estimation.kinematic_inertial import EstimatorConfig, KinematicInertialEstimator
from quadsbs.experiments.episode import run_episode
from quadsbs.geometry import euler_zyx, rotation_from_quaternion
from quadsbs.sim.sensors import SensorConfig, Sensors
from quadsbs.state import SensorReadings
from quadsbs.validation import ConfigError

QUATERNION = np.array([np.cos(0.1), 0.0, np.sin(0.1), 0.0])  # pitched 0.2 rad


def _read(sensors, t=0.0, acceleration=(0.0, 0.0, 0.0)):
    return sensors.read(t, QUATERNION, np.array([0.1, -0.2, 0.3]), np.array(acceleration), np.linspace(-1, 1, 12),
                        np.full(12, 0.5))


def test_disabled_sensors_report_the_truth_and_the_accelerometer_feels_gravity():
    reading = _read(Sensors(SensorConfig(), seed=0))
    np.testing.assert_array_equal(reading.orientation, QUATERNION)
    np.testing.assert_array_equal(reading.joint_positions, np.linspace(-1, 1, 12))
    # At rest an accelerometer reads +g along the world's up axis, in its own frame.
    np.testing.assert_allclose(reading.specific_force, [-9.81 * np.sin(0.2), 0.0, 9.81 * np.cos(0.2)], atol=1e-12)


def test_sensor_errors_have_their_configured_size_and_the_delay_its_steps():
    cfg = SensorConfig(enabled=True, delay_steps=2)
    sensors = Sensors(cfg, seed=3)
    readings = [_read(sensors, t=0.002 * i) for i in range(2000)]
    assert [r.time for r in readings[:4]] == [0.0, 0.0, 0.0, 0.002]  # two steps late
    gyro = np.array([r.angular_velocity for r in readings]) - [0.1, -0.2, 0.3]
    np.testing.assert_allclose(gyro.mean(axis=0), sensors.gyro_bias, atol=4 * cfg.gyro_noise / np.sqrt(2000))
    assert np.all(np.abs(sensors.gyro_bias) <= cfg.gyro_bias)
    np.testing.assert_allclose(gyro.std(axis=0), cfg.gyro_noise, rtol=0.1)
    joints = readings[-1].joint_positions
    np.testing.assert_allclose(joints / cfg.encoder_resolution, np.round(joints / cfg.encoder_resolution), atol=1e-9)
    assert np.abs(joints - np.linspace(-1, 1, 12)).max() <= cfg.encoder_resolution / 2 + 1e-12
    tilt = np.array([euler_zyx(r.orientation)[:2] for r in readings]) - euler_zyx(QUATERNION)[:2]
    assert np.abs(tilt.mean(axis=0)).max() <= cfg.orientation_bias + 1e-3


def test_bad_sensor_and_estimator_settings_are_refused():
    with pytest.raises(ConfigError, match="scenario.sensors.gyro_noise"):
        SensorConfig(gyro_noise=-1.0)
    with pytest.raises(ConfigError, match="estimator.contact"):
        EstimatorConfig(contact="sometimes")


def test_standing_still_the_estimate_stays_put(robot_named):
    robot = robot_named("aliengo")
    estimator = KinematicInertialEstimator(robot, EstimatorConfig())
    start = robot.nominal_state()
    at_rest = SensorReadings(0.0, start.base_quaternion, np.zeros(3), np.array([0.0, 0.0, 9.81]),
                             start.joint_positions, np.zeros(12))
    estimator.reset(start.base_position, at_rest)
    for i in range(1, 500):
        state = estimator.update(dataclasses.replace(at_rest, time=0.002 * i), np.ones(4, dtype=bool))
    np.testing.assert_allclose(state.base_position, start.base_position, atol=1e-9)
    np.testing.assert_allclose(state.base_linear_velocity, 0.0, atol=1e-9)


@pytest.mark.parametrize("sensors", [False, True])
def test_trotting_on_the_estimate_tracks_and_the_estimate_follows_the_truth(config, sensors):
    cfg = config("controller=convex_mpc", "duration=3", "estimator.enabled=true",
                 f"scenario.sensors.enabled={str(sensors).lower()}")
    result = run_episode(cfg)
    assert result.fall_reason is None
    a = result.log.arrays()
    error = a["estimate_error"]
    assert np.isfinite(error).all()
    assert np.sqrt((error[:, 3:] ** 2).mean(axis=0)).max() < 0.07  # m/s, world x, y, z
    assert np.abs(error[:, :3]).max() < 0.08  # m after 3 s
    walked = a["base_velocity_yaw"][len(a["time"]) // 2:, 0]
    assert abs(walked.mean() - 0.5) < 0.06  # the commanded 0.5 m/s, on the estimate


def test_the_state_source_starts_the_estimate_takes_outside_motion_while_given_and_then_its_own(robot_named):
    """One state source for every host loop: the estimate starts where it is told (else a foot on z = 0),
    odometry or a simulator's truth is passed through while given with the readings' orientation and joints,
    and the estimate, run all the while, takes over when it stops; without an estimator it needs the outside."""
    from quadsbs.estimation.source import StateSource

    robot = robot_named("aliengo")
    start = robot.nominal_state()
    at_rest = SensorReadings(0.0, start.base_quaternion, np.zeros(3), np.array([0.0, 0.0, 9.81]),
                             start.joint_positions, np.zeros(12))
    stance = np.ones(4, dtype=bool)
    source = StateSource(KinematicInertialEstimator(robot, EstimatorConfig()), robot.foot_radius, "odometry")
    assert source.state(at_rest, stance, start=start.base_position).base_position == pytest.approx(
        start.base_position, abs=1e-9)
    outside = (np.array([5.0, 6.0, 0.4]), np.array([0.3, 0.0, 0.0]))
    given = source.state(dataclasses.replace(at_rest, time=0.002), stance, external=outside)
    assert source.source == "odometry"
    np.testing.assert_array_equal(given.base_position, outside[0])
    np.testing.assert_array_equal(given.base_quaternion, at_rest.orientation)
    own = source.state(dataclasses.replace(at_rest, time=0.004), stance)
    assert source.source == "kinematic-inertial estimator"
    np.testing.assert_allclose(own.base_position, start.base_position, atol=1e-6)  # not the odometry's
    source.restart()
    lowest = source.state(dataclasses.replace(at_rest, time=0.006), stance)  # told nothing: a foot on z = 0
    feet = KinematicInertialEstimator(robot, EstimatorConfig()).kinematics(at_rest)[0]
    assert lowest.base_position[:2] == pytest.approx([0.0, 0.0])
    assert lowest.base_position[2] == pytest.approx(
        robot.foot_radius - (feet @ rotation_from_quaternion(start.base_quaternion).T)[:, 2].min())
    with pytest.raises(ValueError, match="external"):
        StateSource(None, robot.foot_radius).state(at_rest, stance)


def test_the_filter_step_is_compiled_once_whatever_arrays_a_reading_holds(robot_named):
    """The compiled step is specialised on its arguments' types; a reading of read-only, strided or float32
    views (a message buffer), or at whole seconds, must not compile a second one in a running torque loop
    (seconds)."""
    from quadsbs.estimation.kinematic_inertial import _filter_step

    robot = robot_named("aliengo")
    estimator = KinematicInertialEstimator(robot, EstimatorConfig())
    start = robot.nominal_state()
    buffer = np.frombuffer(np.array([0.0, 9.0, 0.0, 9.0, 9.81, 9.0]).tobytes())  # read-only, every other value
    reading = SensorReadings(0.0, start.base_quaternion, buffer[::2] * 0.0, buffer[::2].astype(np.float32),
                             start.joint_positions, np.zeros(12))
    estimator.reset(start.base_position, reading)
    compiled = len(_filter_step.signatures)
    for i in range(1, 4):
        state = estimator.update(dataclasses.replace(reading, time=0.002 * i), np.ones(4, dtype=bool))
    estimator.reset(start.base_position, dataclasses.replace(reading, time=0))  # whole seconds: an integer dt
    estimator.update(dataclasses.replace(reading, time=1), np.ones(4, dtype=bool))
    assert len(_filter_step.signatures) == compiled  # compiled when the estimator was built, not since
    np.testing.assert_allclose(state.base_position, start.base_position, atol=1e-5)
