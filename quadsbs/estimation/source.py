"""The state a controller is given, from a robot's sensor readings: orientation, angular velocity, joints and
foot contacts as read; base position and world velocity from the kinematic-inertial estimator, or from
outside (a simulator's true state, a motion-capture system, an odometry topic) while that is given.

One object for every host loop (simulated episodes, the ROS 2 controller node, the Unitree bridge), so that
each starts, feeds and falls back on the estimator the same way.
"""

from __future__ import annotations

import numpy as np

from quadsbs.estimation.kinematic_inertial import KinematicInertialEstimator
from quadsbs.state import RobotState, SensorReadings


class StateSource:
    def __init__(self, estimator: KinematicInertialEstimator | None, foot_radius: float, external: str = "external"):
        """``estimator``: None takes the base motion from outside at every call; ``foot_radius`` [m] places
        an estimate that is not told where it starts (:meth:`KinematicInertialEstimator.start_position`);
        ``external``: what the base motion from outside is called in :attr:`source` (e.g. "odometry")."""
        self.estimator, self.foot_radius, self._external = estimator, foot_radius, external
        self.source = "none yet"  # where the last state's base motion came from

    def restart(self) -> None:
        """The next reading starts the estimate anew (a new episode, a robot that stood up)."""
        if self.estimator is not None:
            self.estimator.time = None

    def state(self, readings: SensorReadings, planned_contact: np.ndarray,
              external: tuple[np.ndarray, np.ndarray] | None = None, start: np.ndarray | None = None) -> RobotState:
        """The controller's state for ``readings``; ``planned_contact`` (4,): the gait's stance legs, the
        estimator's stance unless it reads the contact flags. ``external``: base position and world velocity
        from outside, used while given; the estimator runs all the same, so that it takes over with its
        velocity tracked when they stop. ``start``: where a starting estimate begins (world; default: above
        the origin, its lowest foot on z = 0)."""
        if self.estimator is not None:
            if self.estimator.time is None:
                position = (self.estimator.start_position(readings, self.foot_radius) if start is None
                            else start)
                self.estimator.reset(position, readings)
            estimated = self.estimator.update(readings, planned_contact)
            if external is None:
                self.source = "kinematic-inertial estimator"
                return estimated
        elif external is None:
            raise ValueError("a StateSource without an estimator needs the base motion from outside (external)")
        self.source = self._external
        position, velocity = external
        return RobotState(position, readings.orientation, velocity, readings.angular_velocity,
                          readings.joint_positions, readings.joint_velocities, readings.foot_contact)
