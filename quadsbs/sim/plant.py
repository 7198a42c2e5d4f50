"""The simulated robot as a host loop sees a real one: ``read()`` its sensors, ``step(command)`` its motors
for one physics step, with the scenario's disturbance on the trunk and the termination rules checked after
each step. Simulated episodes, the ROS 2 simulator node and the Unitree simulator all run this one loop;
the true state stays at hand (``world``) for termination, logs and the oracle."""

from __future__ import annotations

import numpy as np

from quadsbs.motors import JointCommand
from quadsbs.sim.disturbances import Disturbance
from quadsbs.sim.sensors import Sensors
from quadsbs.sim.world import World
from quadsbs.state import RobotState, SensorReadings


class Plant:
    def __init__(self, world: World, disturbance: Disturbance, sensors: Sensors):
        self.world, self.disturbance, self.sensors = world, disturbance, sensors
        self.steps = 0  # physics steps taken
        self.fall_reason: str | None = None  # of the last step's termination check
        self._dt = world.model.opt.timestep
        self._wrench_step = -1  # the step whose disturbance was drawn

    @property
    def time(self) -> float:
        """[s] the step count's time (the world's clock accumulates rounding: the disturbance's times are exact)."""
        return self.steps * self._dt

    def wrench(self) -> np.ndarray:
        """(6,) the disturbance force and torque at the trunk (world) over the next step, drawn once a step."""
        if self._wrench_step != self.steps:
            self.world.wrench = self.disturbance.wrench(self.time, self.world.base_quaternion())
            self._wrench_step = self.steps
        return self.world.wrench

    def read(self, state: RobotState | None = None) -> SensorReadings:
        """What the robot's sensors give now (``scenario.sensors``: noise, bias, delay when enabled), from the
        true ``state`` (default: the world's now)."""
        world = self.world
        state = state or world.state()
        return self.sensors.read(world.time, state.base_quaternion, state.base_angular_velocity,
                                 world.base_acceleration(), state.joint_positions, state.joint_velocities,
                                 state.foot_contact)

    def step(self, command: JointCommand | np.ndarray) -> str | None:
        """One physics step under ``command``: a joint command (its PD closed on this step's joints, as motor
        drivers do) or 12 efforts [N m]; returns why the episode ends after it, or None."""
        self.wrench()
        if isinstance(command, JointCommand):
            self.world.drive(command)
        else:
            self.world.step(command)
        self.steps += 1
        self.fall_reason = self.world.termination()
        return self.fall_reason
