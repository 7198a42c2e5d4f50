"""What a robot's own sensors would report of the simulated state: an IMU and joint encoders, with noise,
bias, quantisation and delay (``scenario.sensors``), seeded per episode.

Defaults are those of a typical MEMS IMU of a legged robot (BMI088 class: gyroscope noise density about
0.014 deg/s/sqrt(Hz), accelerometer about 175 ug/sqrt(Hz), each read at the 500 Hz torque rate; biases of
a calibrated unit) with an onboard attitude filter, and 14-bit joint encoders.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from quadsbs.constants import GRAVITY
from quadsbs.geometry import quaternion_multiply, rotation_from_quaternion
from quadsbs.state import SensorReadings
from quadsbs.validation import non_negative, require

_STREAM = 0x5E45  # the sensors' draws, apart from the disturbances' and the controller's


@dataclass
class SensorConfig:
    """``scenario.sensors``: what the IMU and encoders add to the true state (standard deviations, per read)."""

    enabled: bool = False  # false: the controller (or estimator) reads the true state
    gyro_noise: float = 0.004  # [rad/s]
    gyro_bias: float = 0.005  # [rad/s] per axis, drawn once per episode in +-this
    accelerometer_noise: float = 0.03  # [m/s^2]
    accelerometer_bias: float = 0.05  # [m/s^2] per axis, drawn once per episode in +-this
    orientation_noise: float = 0.002  # [rad] per axis, the attitude filter's output
    orientation_bias: float = 0.005  # [rad] roll and pitch, drawn once per episode in +-this
    encoder_resolution: float = 2 * np.pi / 2**14  # [rad] joint positions are rounded to it
    joint_velocity_noise: float = 0.02  # [rad/s]
    delay_steps: int = 1  # readings reach the controller this many simulation steps late

    def __post_init__(self) -> None:
        non_negative(self, "scenario.sensors", "gyro_noise", "gyro_bias", "accelerometer_noise", "accelerometer_bias",
                     "orientation_noise", "orientation_bias", "encoder_resolution", "joint_velocity_noise")
        require(self.delay_steps >= 0, "scenario.sensors.delay_steps", "must be a non-negative integer",
                self.delay_steps)


def _small_rotation(angles: np.ndarray) -> np.ndarray:
    """The unit quaternion of the rotation vector ``angles`` (3,) [rad]."""
    angle = float(np.linalg.norm(angles))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * angles / angle])


class Sensors:
    """Reads the IMU and the encoders from the true state (``read`` once per simulation step); disabled,
    the readings are exact and current."""

    def __init__(self, cfg: SensorConfig, seed: int):
        self.cfg = cfg
        self.rng = np.random.default_rng([seed, _STREAM])
        c, draw = cfg, self.rng.uniform
        self.gyro_bias = draw(-c.gyro_bias, c.gyro_bias, 3)
        self.accelerometer_bias = draw(-c.accelerometer_bias, c.accelerometer_bias, 3)
        self.orientation_bias = _small_rotation(np.array([*draw(-c.orientation_bias, c.orientation_bias, 2), 0.0]))
        self._pending: deque[SensorReadings] = deque()

    def read(self, time: float, quaternion: np.ndarray, angular_velocity: np.ndarray,
             linear_acceleration: np.ndarray, joint_positions: np.ndarray, joint_velocities: np.ndarray,
             foot_contact: np.ndarray | None = None) -> SensorReadings:
        """The reading that reaches the controller now, from the true state at ``time``: body quaternion
        (w, x, y, z), body angular velocity, world linear acceleration of the base, joint positions and
        velocities. With a delay of n steps, the reading taken n reads ago (the first one until then)."""
        c, noise = self.cfg, self.rng.normal
        rotation = rotation_from_quaternion(quaternion)
        specific_force = rotation.T @ (np.asarray(linear_acceleration) + np.array([0.0, 0.0, GRAVITY]))
        contact = None if foot_contact is None else np.array(foot_contact, dtype=bool)
        if not c.enabled:
            return SensorReadings(time, np.array(quaternion, dtype=float), np.array(angular_velocity, dtype=float),
                                  specific_force, np.array(joint_positions, dtype=float),
                                  np.array(joint_velocities, dtype=float), contact)
        tilt = quaternion_multiply(self.orientation_bias, _small_rotation(noise(0.0, c.orientation_noise, 3)))
        steps = c.encoder_resolution
        reading = SensorReadings(
            time=time,
            orientation=quaternion_multiply(np.asarray(quaternion, dtype=float), tilt),
            angular_velocity=np.asarray(angular_velocity) + self.gyro_bias + noise(0.0, c.gyro_noise, 3),
            specific_force=specific_force + self.accelerometer_bias + noise(0.0, c.accelerometer_noise, 3),
            joint_positions=(np.round(np.asarray(joint_positions) / steps) * steps if steps > 0
                             else np.array(joint_positions, dtype=float)),
            joint_velocities=np.asarray(joint_velocities) + noise(0.0, c.joint_velocity_noise, 12),
            foot_contact=contact)
        self._pending.append(reading)
        if len(self._pending) > c.delay_steps + 1:
            self._pending.popleft()
        return self._pending[0]
