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
