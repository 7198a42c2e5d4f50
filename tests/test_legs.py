import numpy as np
import pytest

from quadsbs.legs.foothold import foothold_reference
from quadsbs.legs.swing import swing_reference


def test_swing_starts_and_ends_at_rest_on_its_endpoints_with_the_step_height():
    lift_off, touch_down = np.array([0.1, 0.2, 0.02]), np.array([0.3, 0.15, 0.02])
    start = swing_reference(lift_off, touch_down, 0.07, 0.0, 0.25)
    end = swing_reference(lift_off, touch_down, 0.07, 1.0, 0.25)
    apex = swing_reference(lift_off, touch_down, 0.07, 0.5, 0.25)
    np.testing.assert_allclose(start[0], lift_off)
    np.testing.assert_allclose(end[0], touch_down)
    np.testing.assert_allclose(start[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(end[1], 0.0, atol=1e-12)
    assert apex[0][2] == pytest.approx(0.02 + 0.07)


@pytest.mark.parametrize("progress", [0.1, 0.3, 0.7, 0.9])
def test_swing_velocity_and_acceleration_are_derivatives_of_position(progress):
    lift_off, touch_down, duration = np.array([0.0, 0.0, 0.0]), np.array([0.2, -0.05, 0.01]), 0.25
    h = 1e-6

    def at(s):
        return swing_reference(lift_off, touch_down, 0.06, s, duration)

    velocity = (at(progress + h)[0] - at(progress - h)[0]) / (2 * h) / duration
    acceleration = (at(progress + h)[1] - at(progress - h)[1]) / (2 * h) / duration
    np.testing.assert_allclose(at(progress)[1], velocity, atol=1e-5)
    np.testing.assert_allclose(at(progress)[2], acceleration, atol=1e-3)


def test_foothold_is_under_the_hip_at_rest_and_steps_ahead_with_velocity():
    nominal = np.array([[0.24, 0.13], [0.24, -0.13], [-0.24, 0.13], [-0.24, -0.13]])
    base = np.array([1.0, 2.0, 0.35])
    still = foothold_reference(base, 0.0, nominal, 0.46, np.zeros(2), np.zeros(2), 0.35)
    np.testing.assert_allclose(still, base[:2] + nominal)
    moving = foothold_reference(base, 0.0, nominal, 0.46, np.array([0.5, 0.0]), np.array([0.5, 0.0]), 0.35)
    np.testing.assert_allclose(moving - still, [[0.5 * 0.46 * 0.5, 0.0]] * 4)
    # Slower than commanded: the capture-point term steps shorter, by sqrt(z / g) (v - v_ref).
    slow = foothold_reference(base, 0.0, nominal, 0.46, np.array([0.5, 0.0]), np.array([0.45, 0.0]), 0.35)
    np.testing.assert_allclose(slow - moving, [[np.sqrt(0.35 / 9.81) * -0.05, 0.0]] * 4)
    # Rotated with the yaw.
    turned = foothold_reference(base, np.pi / 2, nominal, 0.46, np.zeros(2), np.zeros(2), 0.35)
    np.testing.assert_allclose(turned[0], base[:2] + [-0.13, 0.24])


def _legs_of_a_trotting_robot(robot):
    """LegDynamics as a tick sees them (Pinocchio, LegKinematics' layouts), at a bent, moving pose."""
    from quadsbs.robots.kinematics import LegKinematics

    rng = np.random.default_rng(4)
    state = robot.nominal_state()
    kinematics = LegKinematics(robot)
    q, v = kinematics.configuration(state.base_position, state.base_quaternion, rng.normal(0, 0.3, 3),
                                    rng.normal(0, 0.5, 3), state.joint_positions + rng.normal(0, 0.1, 12),
                                    rng.normal(0, 2.0, 12))
    return kinematics.dynamics(q, v), rng


def test_the_compiled_leg_kernels_do_numpy_s_arithmetic_in_numpy_s_order(robot_named):
    """tau = -J^T f on stance legs, the swing legs' PD and feed-forward, and the joint targets' Newton step and
    gains: the same floats as the NumPy expressions they replaced, on the layouts a tick passes (where NumPy
    pairs a sum's terms as it did on the machines the tables were made on; to rounding elsewhere)."""
    from quadsbs.legs.torques import leg_torques, swing_joint_targets

    legs, rng = _legs_of_a_trotting_robot(robot_named("aliengo"))
    swing = np.array([False, True, True, False])
    forces, errors, accelerations = (rng.normal(0, 50, (4, 3)), rng.normal(0, 0.02, (2, 3)),
                                     rng.normal(0, 5, (2, 3)))
    velocity_errors = rng.normal(0, 0.2, (2, 3))
    jacobians = legs.jacobians[swing]
    got = leg_torques(legs.jacobians, forces, np.flatnonzero(swing), legs.mass_matrices, legs.nonlinear_torques,
                      errors, velocity_errors, legs.foot_bias_accelerations, accelerations, 500.0, 10.0)
    want = -np.einsum("...ji,...j->...i", legs.jacobians, forces)
    joint_accelerations = np.linalg.solve(jacobians, (accelerations - legs.foot_bias_accelerations[swing])[..., None])
    want[swing] = (np.einsum("...ji,...j->...i", jacobians, 500.0 * errors + 10.0 * velocity_errors)
                   + np.einsum("...ij,...j->...i", legs.mass_matrices[swing], joint_accelerations[..., 0])
                   + legs.nonlinear_torques[swing])
    # The kernels sum J^T f as NumPy's einsum did where the tables were made (AVX-512); elsewhere NumPy may pair
    # the terms otherwise, and then the floats agree to rounding only.
    j, f = legs.jacobians, forces
    pairs = np.array_equal(-np.einsum("...ji,...j->...i", j, f),
                           -((j[:, 0] * f[:, :1] + j[:, 2] * f[:, 2:]) + j[:, 1] * f[:, 1:2]))
    if pairs:
        np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)

    torques = rng.normal(0, 10, 12)
    q, qd = rng.normal(0, 1, 12), rng.normal(0, 1, 12)
    *targets, solved = swing_joint_targets(legs.jacobians, np.flatnonzero(swing), errors, velocity_errors,
                                           q.copy(), qd.copy(), torques, 500.0, 10.0)  # targets written in place
    step = np.linalg.solve(jacobians, np.stack([errors, velocity_errors], axis=-1))
    columns = (jacobians**2).sum(axis=1)
    position, velocity, torque = q.reshape(4, 3).copy(), qd.reshape(4, 3).copy(), torques.reshape(4, 3).copy()
    kp, kd = np.zeros((4, 3)), np.zeros((4, 3))
    position[swing] += step[..., 0]
    velocity[swing] += step[..., 1]
    kp[swing], kd[swing] = 500.0 * columns, 10.0 * columns
    torque[swing] -= np.einsum("...ji,...j->...i", jacobians, 500.0 * errors + 10.0 * velocity_errors)
    assert solved
    for name, a, b in zip(("position", "velocity", "kp", "kd", "torque"), targets,
                          (position, velocity, kp, kd, torque), strict=True):
        if pairs:
            np.testing.assert_array_equal(a, b.ravel(), err_msg=name)
        np.testing.assert_allclose(a, b.ravel(), rtol=1e-12, atol=1e-9, err_msg=name)


def test_a_singular_swing_leg_gets_least_squares_torques_and_an_effort_command(robot_named):
    from quadsbs.legs.controller import LegCommand, LegController

    robot = robot_named("aliengo")
    legs, rng = _legs_of_a_trotting_robot(robot)
    legs.jacobians[1, :, 2] = legs.jacobians[1, :, 1]  # FR's knee column equals its thigh's: singular
    controller = LegController(robot)
    contact = np.array([True, False, True, True])
    command = controller.torques(legs, contact, np.tile([0.0, 0.0, 80.0], (4, 1)), legs.foot_positions + 0.01,
                                 np.full(4, 0.5), 0.25, np.zeros(12))
    assert np.isfinite(command.torques).all() and not command.fell_back
    assert command.swing.tolist() == [False, True, False, False]
    motors = controller.joint_command(legs, command, np.zeros(12), np.zeros(12))
    np.testing.assert_array_equal(motors.torque, command.torques)  # as it is: no targets at a singularity
    assert not motors.kp.any() and isinstance(command, LegCommand)


def test_a_closed_loop_on_joint_targets_compiles_no_second_leg_kernel(config, robot_named):
    """The kernels are compiled for LegDynamics' layouts when a leg controller is built; an episode's ticks
    pass those types, so nothing compiles while the robot walks."""
    from quadsbs.experiments.episode import run_episode
    from quadsbs.legs.controller import LegController
    from quadsbs.legs.torques import leg_torques, swing_joint_targets

    LegController(robot_named("aliengo"))
    before = len(leg_torques.signatures), len(swing_joint_targets.signatures)
    result = run_episode(config("controller=convex_mpc", "duration=0.5", "motors.command=joint_targets"))
    assert result.fall_reason is None
    assert (len(leg_torques.signatures), len(swing_joint_targets.signatures)) == before
