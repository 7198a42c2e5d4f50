"""Joint-target commands: the driver's PD and the swing legs' targets from the leg controller (closed loop at
a host rate below the physics rate: test_closed_loop.py)."""

import dataclasses

import numpy as np
import pytest

from quadsbs.config import load_config
from quadsbs.legs.controller import LegController
from quadsbs.motors import JointCommand, MotorConfig
from quadsbs.validation import ConfigError


def test_a_joint_command_packs_and_its_driver_closes_the_pd():
    rng = np.random.default_rng(0)
    command = JointCommand(*(rng.normal(size=12) for _ in range(2)), rng.uniform(0, 50, 12), rng.uniform(0, 2, 12),
                           rng.normal(size=12))
    q, qd = rng.normal(size=12), rng.normal(size=12)
    pd = command.kp * (command.position - q) + command.kd * (command.velocity - qd)
    np.testing.assert_allclose(command.torques(q, qd), command.torque + pd)
    again = JointCommand.unpacked(command.packed())
    for row in ("position", "velocity", "kp", "kd", "torque"):
        np.testing.assert_array_equal(getattr(again, row), getattr(command, row))
    efforts = JointCommand.effort(np.arange(12.0))
    np.testing.assert_array_equal(efforts.torques(q, qd), np.arange(12.0))  # no gains: the torque, exactly
    for bad, reason in ((np.zeros(59), "60 finite"), (np.full(60, np.nan), "60 finite"),
                        (np.concatenate([np.zeros(24), -np.ones(12), np.zeros(24)]), "gains")):
        with pytest.raises(ValueError, match=reason):
            JointCommand.unpacked(bad)


def test_motor_settings_are_checked_with_the_field_named():
    assert MotorConfig(host_rate=250).steps_per_tick(0.002) == 2
    assert MotorConfig().steps_per_tick(0.002) == 1
    with pytest.raises(ConfigError, match=r"motors.command must be one of \['effort', 'joint_targets'\]"):
        load_config(["motors.command=torque"])
    with pytest.raises(ConfigError, match="motors.host_rate must divide the physics rate"):
        load_config(["motors.host_rate=300"])
    with pytest.raises(ConfigError, match="motors.host_rate"):
        load_config(["motors.host_rate=-1"])


def test_a_swing_legs_joint_targets_put_its_foot_on_the_swing_reference(robot_named):
    """One Newton step of inverse kinematics: the targets' foot lies much nearer the reference than the
    measured foot; at the measured state the driver's swing force pulls the way the Cartesian PD's does, and
    a stance leg's torque is its torque exactly."""
    robot = robot_named("aliengo")
    legs = LegController(robot)
    state = robot.nominal_state()
    contact = np.array([False, True, True, False])  # a trot's diagonal pair in the air
    dynamics = legs.observe(state, np.ones(4, dtype=bool))
    legs.observe(state, contact)  # the pair lifts off here
    targets = dynamics.foot_positions + np.array([0.06, 0.0, 0.0])
    forces = np.tile([0.0, 0.0, robot.weight / 2], (4, 1))
    command = legs.torques(dynamics, contact, forces, targets, np.full(4, 0.3), 0.25, state.joint_velocities)
    motor = legs.joint_command(dynamics, command, state.joint_positions, state.joint_velocities)
    swing = ~contact
    moved = state.joint_positions.copy()
    moved.reshape(4, 3)[swing] = motor.position.reshape(4, 3)[swing]
    reached = legs.observe(dataclasses.replace(state, joint_positions=moved), contact).foot_positions
    before = np.linalg.norm(command.position_error, axis=1)
    after = np.linalg.norm(dynamics.foot_positions[swing] + command.position_error - reached[swing], axis=1)
    assert (before > 0.01).all() and (after < 0.1 * before).all(), (before, after)  # 4.7 cm -> 3 mm here
    driver = motor.torques(state.joint_positions, state.joint_velocities)
    np.testing.assert_allclose(driver.reshape(4, 3)[contact], command.torques.reshape(4, 3)[contact])
    assert (motor.kp.reshape(4, 3)[contact] == 0).all() and (motor.kp.reshape(4, 3)[swing] > 0).all()
    # Per-joint gains lose the PD's coupling between joints (a joint's torque may even change sign), but the
    # foot force they make, J^-T tau, still pulls towards the reference: J^-T diag(J^T K J) J^-1 is positive
    # definite.
    cartesian = (command.torques - motor.torque).reshape(4, 3)[swing]  # J^T (kp e_p + kd e_v)
    joint = (driver - motor.torque).reshape(4, 3)[swing]
    jt = dynamics.jacobians[swing].transpose(0, 2, 1)
    pull = np.linalg.solve(jt, joint[..., None])[..., 0]
    wanted = np.linalg.solve(jt, cartesian[..., None])[..., 0]
    cosine = (pull * wanted).sum(axis=1) / np.linalg.norm(pull, axis=1) / np.linalg.norm(wanted, axis=1)
    assert (cosine > 0.5).all(), cosine
