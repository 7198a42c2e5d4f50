"""Base position and world velocity from an IMU and leg kinematics: a linear Kalman filter over the base
and the four feet, after the MIT Cheetah 3's (Bledt et al., IROS 2018), as legged robots use it.

State (world frame): base position p, base velocity v and the four foot positions. Prediction: the
accelerometer's specific force rotated by the IMU's orientation, plus gravity, drives v; a stance foot
stays where it is (a small random walk for slip), a swing foot may go anywhere. Measurements, per leg:
the foot relative to the base from the joint encoders (Pinocchio forward kinematics, rotated to the world
by the IMU's orientation), and, for a stance foot, the base velocity that keeps the foot still
(v = -R (w x r + J qdot), less the rolling of the round foot: its centre moves while the point on the
ground stays). A swing leg's measurements get a very large variance, so the filter ignores
them and lets its foot follow the kinematics; so do a leg's in the first ``stance_settle`` seconds of its
stance (the MIT filter's trust ramp): a foot the gait puts down is often still descending, and taken as
still it would lift the estimate, which then drifts upwards. Which legs stand comes from the gait schedule (what the
controller planned) or from the readings' measured contact flags (``contact=measured``; the schedule's for a
reading without flags, counted in ``stance_from_schedule``).

Orientation and angular velocity are the IMU's (its attitude filter and gyroscope), passed through.
Absolute position is not observable from these sensors: the estimate starts where it is told
(:meth:`reset`) and drifts slowly; the controller uses heights relative to the stance feet, so a drift
moves the whole picture, not the robot's height above its feet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit

from quadsbs.constants import GRAVITY
from quadsbs.geometry import rotation_from_quaternion, skew
from quadsbs.jit import prepare
from quadsbs.robots.description import RobotModel
from quadsbs.state import RobotState, SensorReadings
from quadsbs.validation import finite, non_negative, one_of, positive, require

CONTACT_SOURCES = ("schedule", "measured")
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class EstimatorConfig:
    """``estimator``: the controller's base position and velocity from this filter instead of the plant's
    true state. Noise terms are standard deviations: process noise per sqrt(second), measurements per read."""

    enabled: bool = False
    contact: str = "schedule"  # which legs stand: the gait's plan, or the readings' measured foot_contact
    accelerometer_noise: float = 0.5  # [m/s^2/sqrt(s)] drives the velocity's uncertainty
    position_noise: float = 0.01  # [m/sqrt(s)]
    stance_foot_noise: float = 0.02  # [m/sqrt(s)] a stance foot's slip
    swing_foot_noise: float = 100.0  # [m/sqrt(s)]
    kinematics_noise: float = 0.005  # [m] a foot's position relative to the base, from the joints
    foot_velocity_noise: float = 0.1  # [m/s] the base velocity that keeps a stance foot still
    swing_noise_factor: float = 1e4  # a swing leg's measurement noise, as a multiple of the stance leg's
    stance_settle: float = 0.06  # [s] a leg counts as swinging this long into its stance

    def __post_init__(self) -> None:
        one_of(self.contact, "estimator.contact", CONTACT_SOURCES)
        positive(self, "estimator", "accelerometer_noise", "position_noise", "stance_foot_noise", "swing_foot_noise",
                 "kinematics_noise", "foot_velocity_noise")
        require(finite(self.swing_noise_factor) and self.swing_noise_factor >= 1, "estimator.swing_noise_factor",
                "must be at least 1", self.swing_noise_factor)
        non_negative(self, "estimator", "stance_settle")


class KinematicInertialEstimator:
    """The filter of the module docstring for one robot. Call :meth:`reset` with the starting pose, then
    :meth:`update` with every sensor reading (at the torque rate)."""

    P, V = slice(0, 3), slice(3, 6)  # the base's blocks of the state; foot i at 6 + 3 i

    def __init__(self, robot: RobotModel, cfg: EstimatorConfig):
        self.cfg = cfg
        self.model = robot.pin_model
        self.data = self.model.createData()
        joints = [self.model.joints[self.model.getJointId(n)] for n in robot.config.joints]
        self._q_index = np.array([j.idx_q for j in joints])
        self._v_index = np.array([j.idx_v for j in joints])
        self._feet = [self.model.getFrameId(n) for n in robot.config.feet]
        self._q = pin.neutral(self.model)  # base at the origin, unrotated: kinematics in the body frame
        self._v = np.zeros(self.model.nv)
        # Measurement model: rows 0-11 the feet relative to the base (f_i - p), rows 12-23 the base
        # velocity from each stance foot (v).
        h = np.zeros((24, 18))
        for i in range(4):
            h[3 * i:3 * i + 3, self.P] = -np.eye(3)
            h[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = np.eye(3)
            h[12 + 3 * i:15 + 3 * i, self.V] = np.eye(3)
        self._h = h
        # Constants of the per-read arithmetic, made once (the update runs at the torque rate).
        self._eye = np.eye(18)
        self._gravity = np.array([0.0, 0.0, GRAVITY])
        self._rolling = skew(np.array([0.0, 0.0, -robot.foot_radius]))  # w @ this = w x (ground point - centre)
        self._base_noise = np.array([cfg.position_noise] * 3 + [cfg.accelerometer_noise] * 3) ** 2
        self._f, self._f_dt = np.eye(18), 0.0  # the transition of the last dt
        self.x = np.zeros(18)
        self.p = np.eye(18)
        self.time: float | None = None
        self.innovation = np.zeros(24)  # of the last update, stance rows only (swing rows zero)
        self._measured_stance = cfg.contact == "measured"
        self.stance_from_schedule = 0  # reads that wanted measured stance and had no contact flags
        eye, feet = np.eye(18), np.zeros((4, 3))
        prepare("estimator", _filter_step, lambda: (np.zeros(18), eye, eye, np.zeros((24, 18)), eye, 1.0,
                                                    np.ones(4, dtype=bool), np.eye(3), np.zeros(3), np.zeros(3),
                                                    np.ones(6), 1.0, 1.0, feet, feet, feet, np.zeros(3), np.eye(3),
                                                    1.0, 1.0, 1.0))

    def reset(self, position: np.ndarray, readings: SensorReadings) -> None:
        """Start at base ``position`` (world), at rest, the feet where the kinematics put them."""
        rotation = rotation_from_quaternion(readings.orientation)
        feet, _, _ = self.kinematics(readings)
        self.x = np.concatenate([position, np.zeros(3), (np.asarray(position) + feet @ rotation.T).ravel()])
        self.p = np.diag([1e-6] * 3 + [1e-4] * 3 + [1e-4] * 12)
        self.time = readings.time
        self.in_stance = np.zeros(4)  # [s] since each leg's stance began

    def start_position(self, readings: SensorReadings, foot_radius: float) -> np.ndarray:
        """Where a robot's estimate starts when nothing says where it is: above the origin, its lowest foot
        (a sphere of ``foot_radius``) on z = 0."""
        feet, _, _ = self.kinematics(readings)
        lowest = (feet @ rotation_from_quaternion(readings.orientation).T)[:, 2].min()
        return np.array([0.0, 0.0, foot_radius - lowest])

    def kinematics(self, readings: SensorReadings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Feet relative to the base, their linear and angular velocities from the joints alone, body frame,
        (4, 3) each."""
        self._q[self._q_index] = readings.joint_positions
        self._v[self._v_index] = readings.joint_velocities
        pin.forwardKinematics(self.model, self.data, self._q, self._v)
        pin.updateFramePlacements(self.model, self.data)
        positions = np.array([self.data.oMf[f].translation for f in self._feet])
        twists = [pin.getFrameVelocity(self.model, self.data, f, _WORLD_ALIGNED) for f in self._feet]
        return positions, np.array([t.linear for t in twists]), np.array([t.angular for t in twists])

    def update(self, readings: SensorReadings, planned: np.ndarray) -> RobotState:
        """Fold in one reading; ``planned`` (4,) bool: the gait's stance legs, the filter's stance unless it
        takes the readings' measured flags. Returns the state the controller is to use."""
        if self.time is None:
            raise RuntimeError("call reset() with the starting pose first")
        cfg = self.cfg
        contact = planned
        if self._measured_stance:
            if readings.foot_contact is None:
                self.stance_from_schedule += 1
            else:
                contact = readings.foot_contact
        dt = readings.time - self.time
        self.time = readings.time
        self.in_stance = np.where(contact, self.in_stance + max(dt, 0.0), 0.0)
        stance = np.asarray(contact, dtype=bool) & (self.in_stance >= self.cfg.stance_settle)
        rotation = rotation_from_quaternion(readings.orientation)
        if dt > 0 and dt != self._f_dt:
            self._f, self._f_dt = self._eye.copy(), dt
            self._f[self.P, self.V] = dt * self._eye[:3, :3]
        feet, foot_velocities, foot_rates = self.kinematics(readings)
        omega = np.array(readings.angular_velocity, dtype=float)  # the step's and the state's (not written)
        self.p, self.innovation = _filter_step(
            self.x, self.p, self._f, self._h, self._eye, float(dt), stance, rotation,
            np.array(readings.specific_force, dtype=float), self._gravity, self._base_noise, cfg.stance_foot_noise,
            cfg.swing_foot_noise, feet, foot_velocities, foot_rates, omega, self._rolling, cfg.swing_noise_factor,
            cfg.kinematics_noise, cfg.foot_velocity_noise)
        return RobotState(base_position=self.x[self.P].copy(), base_quaternion=np.array(readings.orientation),
                          base_linear_velocity=self.x[self.V].copy(), base_angular_velocity=omega,
                          joint_positions=np.array(readings.joint_positions),
                          joint_velocities=np.array(readings.joint_velocities), foot_contact=readings.foot_contact)

    @property
    def foot_positions(self) -> np.ndarray:
        """(4, 3) world: where the filter holds the feet."""
        return self.x[6:].reshape(4, 3).copy()


@njit(cache=True)
def _filter_step(x: np.ndarray, p: np.ndarray, f: np.ndarray, h: np.ndarray, eye: np.ndarray, dt: float,
                 stance: np.ndarray, rotation: np.ndarray, specific_force: np.ndarray, gravity: np.ndarray,
                 base_noise: np.ndarray, stance_foot_noise: float, swing_foot_noise: float, feet: np.ndarray,
                 foot_velocities: np.ndarray, foot_rates: np.ndarray, omega: np.ndarray, rolling_skew: np.ndarray,
                 swing_noise_factor: float, kinematics_noise: float,
                 foot_velocity_noise: float) -> tuple[np.ndarray, np.ndarray]:
    """One read's prediction (when ``dt`` > 0) and measurement update of the filter of the module docstring:
    updates ``x`` in place; returns the new covariance and the innovation, its swing legs' rows zero. Compiled
    (numba), because the update runs at the torque rate and NumPy's per-call cost on 18 x 18 matrices is most
    of its time; each product is the BLAS call NumPy makes, on arrays laid out as NumPy lays them out, so the
    floats are NumPy's."""
    if dt > 0:
        acceleration = rotation @ specific_force - gravity
        x[0:3] += x[3:6] * dt + 0.5 * acceleration * dt * dt
        x[3:6] += acceleration * dt
        process = np.empty(18)
        process[:6] = base_noise
        for i in range(4):
            process[6 + 3 * i:9 + 3 * i] = (stance_foot_noise if stance[i] else swing_foot_noise) ** 2
        p = f @ p @ f.T + np.diag(process * dt)
    w = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
    relative = feet @ rotation.T  # (4, 3) world
    centre = (foot_velocities + feet @ w.T) @ rotation.T  # foot centre's velocity less the base's
    # The point of the foot on the ground, r below its centre, is the one that stays still.
    rolling = ((foot_rates + omega) @ rotation.T) @ rolling_skew
    still = -(centre + rolling)  # the base velocity that keeps each foot's ground point still
    z = np.empty(24)
    z[:12] = relative.ravel()
    z[12:] = still.ravel()
    r = np.empty(24)
    for i in range(4):
        factor = 1.0 if stance[i] else swing_noise_factor
        r[3 * i:3 * i + 3] = factor * kinematics_noise
        r[12 + 3 * i:15 + 3 * i] = factor * foot_velocity_noise
    r = r ** 2
    innovation = z - h @ x
    hp = h @ p
    s = hp @ h.T + np.diag(r)
    # P H^T S^-1 (S and P symmetric), transposed from C order as in NumPy, so that gain @ innovation runs
    # NumPy's BLAS kernel
    gain = np.ascontiguousarray(np.linalg.solve(s, hp)).T
    x += gain @ innovation
    p = (eye - gain @ h) @ p
    for i in range(4):
        if not stance[i]:
            innovation[3 * i:3 * i + 3] = 0.0
            innovation[12 + 3 * i:15 + 3 * i] = 0.0
    return 0.5 * (p + p.T), innovation
