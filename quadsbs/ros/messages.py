"""ROS 2 messages to and from quadsbs's types, checked: a message that cannot be used raises
:class:`RejectedMessage` saying why (the nodes count it and carry on; it never reaches the controller).

Frames follow REP 103/105: ``sensor_msgs/Imu`` orientation body to world (x, y, z, w), angular velocity
and linear acceleration (specific force: +g up at rest) in the body frame; ``nav_msgs/Odometry`` pose in
its ``header.frame_id`` (the world / odom frame), twist in its ``child_frame_id`` (the body frame);
``geometry_msgs/Twist`` on ``cmd_vel`` in the yaw-aligned base frame (linear.x, linear.y, angular.z);
``std_msgs/Float64MultiArray`` on ``foot_contact``: one value per foot, FL, FR, RL, RR (0/1 flags, or foot
forces with a threshold in newtons).

The low-level interface carries a robot's whole state and whole command in one message each way per tick,
as a robot's own low-level bus does (Unitree's LowState and LowCmd): ``low_state`` and ``joint_command``,
both ``std_msgs/Float64MultiArray`` laid out as ``LOW_STATE_FIELDS`` and ``quadsbs.motors.COMMAND_ROWS``
(joints in the robot config's order), written into one message allocated once (:class:`PackedMessage`).
"""

from __future__ import annotations

import math

import numpy as np

from quadsbs.geometry import rotation_from_quaternion
from quadsbs.motors import COMMAND_ROWS, JointCommand
from quadsbs.state import SensorReadings, VelocityCommand, usable_quaternion_norm

# low_state's fields in order, with their sizes: the reading's time [s] (the plant's clock), joints (our
# order), the IMU's orientation body to world (w, x, y, z), gyroscope (body) and accelerometer (specific
# force, body), and one value per foot, FL, FR, RL, RR (contact flags or foot forces [N]).
LOW_STATE_FIELDS = (("time", 1), ("joint_positions", 12), ("joint_velocities", 12), ("orientation", 4),
                    ("angular_velocity", 3), ("specific_force", 3), ("foot_contact", 4))
LOW_STATE_SIZE = sum(size for _, size in LOW_STATE_FIELDS)
_OFFSETS = np.cumsum([0] + [size for _, size in LOW_STATE_FIELDS])
LOW_STATE = {name: slice(int(a), int(b)) for (name, _), a, b in zip(LOW_STATE_FIELDS, _OFFSETS[:-1], _OFFSETS[1:],
                                                                   strict=True)}
COMMAND_SIZE = 12 * len(COMMAND_ROWS)


class RejectedMessage(ValueError):
    """A message that cannot be used, and why."""


def seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` in seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.isfinite(values).all():
        raise RejectedMessage(f"{what} holds a non-finite value")
    return values


def _unit_quaternion(q, what: str) -> np.ndarray:
    """(w, x, y, z) of a geometry_msgs/Quaternion, normalised; refused unless its norm is within 10 % of 1."""
    wxyz = _finite(np.array([q.w, q.x, q.y, q.z], dtype=float), what)
    norm = float(np.linalg.norm(wxyz))
    if not usable_quaternion_norm(norm):
        raise RejectedMessage(f"{what} is not a unit quaternion (norm {norm:.3g})")
    return wxyz / norm


def _vector(v, what: str) -> np.ndarray:
    return _finite(np.array([v.x, v.y, v.z], dtype=float), what)


class JointMap:
    """Joint names of a message to our 12 joints (leg order FL, FR, RL, RR; hip, thigh, knee), by name."""

    def __init__(self, joints: list[str]):
        self.joints = list(joints)
        self._cache: tuple[tuple[str, ...], np.ndarray] | None = None

    def index(self, names: list[str]) -> np.ndarray:
        """Where each of our joints is in ``names``; a name we do not know, or one of ours missing, refuses."""
        key = tuple(names)
        if self._cache is None or self._cache[0] != key:
            unknown = sorted(set(names) - set(self.joints))
            if unknown:
                raise RejectedMessage(f"unknown joint names {unknown} (this robot's: {self.joints})")
            missing = [j for j in self.joints if j not in names]
            if missing:
                raise RejectedMessage(f"joints missing: {missing}")
            self._cache = key, np.array([names.index(j) for j in self.joints])
        return self._cache[1]

    def read(self, msg) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (12,) each, in our joint order, from a ``sensor_msgs/JointState``."""
        names = list(msg.name)
        if len(msg.position) != len(names) or len(msg.velocity) != len(names):
            raise RejectedMessage(f"{len(names)} names but {len(msg.position)} positions and {len(msg.velocity)} "
                                  "velocities")
        index = self.index(names)
        positions = _finite(np.asarray(msg.position, dtype=float)[index], "joint positions")
        velocities = _finite(np.asarray(msg.velocity, dtype=float)[index], "joint velocities")
        return positions, velocities


def read_imu(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(orientation w, x, y, z; angular velocity, body; specific force, body) of a ``sensor_msgs/Imu``."""
    return (_unit_quaternion(msg.orientation, "imu orientation"), _vector(msg.angular_velocity, "imu angular velocity"),
            _vector(msg.linear_acceleration, "imu linear acceleration"))


def read_odometry(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position world, orientation w, x, y, z, linear velocity world, angular velocity body) of a
    ``nav_msgs/Odometry`` whose twist is in the body frame (REP 105)."""
    pose, twist = msg.pose.pose, msg.twist.twist
    orientation = _unit_quaternion(pose.orientation, "odometry orientation")
    linear_body = _vector(twist.linear, "odometry linear velocity")
    return (_vector(pose.position, "odometry position"), orientation,
            rotation_from_quaternion(orientation) @ linear_body, _vector(twist.angular, "odometry angular velocity"))


def read_contact(msg, threshold: float) -> np.ndarray:
    """(4,) bool, FL, FR, RL, RR: which feet touch the ground, from a ``std_msgs/Float64MultiArray`` of four
    values (a foot touches where its value exceeds ``threshold``)."""
    values = np.asarray(msg.data, dtype=float)
    if values.shape != (4,):
        raise RejectedMessage(f"foot_contact needs 4 values (FL, FR, RL, RR), got {values.size}")
    return _finite(values, "foot_contact") > threshold


def read_command(msg) -> VelocityCommand:
    """The velocity command of a ``geometry_msgs/Twist``."""
    vx, vy, yaw_rate = msg.linear.x, msg.linear.y, msg.angular.z
    if not all(math.isfinite(v) for v in (vx, vy, yaw_rate)):
        raise RejectedMessage("cmd_vel holds a non-finite value")
    return VelocityCommand(vx=float(vx), vy=float(vy), yaw_rate=float(yaw_rate))


class PackedMessage:
    """One ``std_msgs/Float64MultiArray`` of ``size`` values, allocated once, its labelled layout set, and
    ``values``: a NumPy view of its data to write into before each publish."""

    def __init__(self, message_type, size: int, labels: list[tuple[str, int]]):
        from std_msgs.msg import MultiArrayDimension

        self.message = message_type()
        self.message.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n) for label, n in labels]
        self.message.data = np.zeros(size).tolist()
        self.values = np.frombuffer(self.message.data, dtype=np.float64)  # the message's own buffer


def low_state_message(message_type) -> PackedMessage:
    return PackedMessage(message_type, LOW_STATE_SIZE, list(LOW_STATE_FIELDS))


def joint_command_message(message_type) -> PackedMessage:
    return PackedMessage(message_type, COMMAND_SIZE, [(row, 12) for row in COMMAND_ROWS])


def pack_low_state(readings: SensorReadings, out: np.ndarray) -> None:
    """Write ``readings`` into ``out`` (LOW_STATE_SIZE,); their ``foot_contact``: flags, or a driver's foot
    forces."""
    for name, field in LOW_STATE.items():
        out[field] = getattr(readings, name)


def read_low_state(msg, threshold: float) -> SensorReadings:
    """The readings of a ``low_state`` message (a foot touches where its value exceeds ``threshold``);
    refused unless it holds LOW_STATE_SIZE finite values with a unit quaternion (within 10 %)."""
    values = np.frombuffer(msg.data, dtype=np.float64) if len(msg.data) else np.zeros(0)
    if values.shape != (LOW_STATE_SIZE,):
        raise RejectedMessage(f"low_state needs {LOW_STATE_SIZE} values ({', '.join(n for n, _ in LOW_STATE_FIELDS)})"
                              f", got {values.size}")
    _finite(values, "low_state")
    orientation = values[LOW_STATE["orientation"]]
    norm = math.sqrt(float(orientation @ orientation))
    if not usable_quaternion_norm(norm):
        raise RejectedMessage(f"low_state's orientation is not a unit quaternion (norm {norm:.3g})")
    return SensorReadings(float(values[0]), orientation / norm, values[LOW_STATE["angular_velocity"]].copy(),
                          values[LOW_STATE["specific_force"]].copy(), values[LOW_STATE["joint_positions"]].copy(),
                          values[LOW_STATE["joint_velocities"]].copy(), values[LOW_STATE["foot_contact"]] > threshold)


def read_joint_command(msg) -> JointCommand:
    """The ``JointCommand`` of a ``joint_command`` message (COMMAND_SIZE finite values, gains >= 0)."""
    try:
        return JointCommand.unpacked(np.frombuffer(msg.data, dtype=np.float64) if len(msg.data) else np.zeros(0))
    except ValueError as error:
        raise RejectedMessage(str(error)) from None
