"""``quadsbs-ros-sim``: our MuJoCo world behind the controller node's topics (docs/ros2.md).

Publishes, every simulation step, with ``interface:=standard`` (default) ``joint_states``, ``imu`` (through
``scenario.sensors``: noise, bias, delay when enabled), ground-truth ``odom`` (``odometry:=false`` leaves
it out, so that the controller estimates its state) and ``foot_contact`` (each foot's contact flag, 1 or
0, as foot switches would give it); with ``interface:=low_level`` all of it but odometry in one
``low_state`` message (``quadsbs.ros.messages.LOW_STATE_FIELDS``); and ``/clock`` (sim time). Applies the
efforts it receives on ``joint_efforts``, or the joint commands on ``joint_command`` with their PD closed
at every physics step, as a robot's motor drivers do; the scenario's disturbances and terrain act as in
``quadsbs.run``. It steps only once the first command has arrived.

``mode:=lockstep`` (default): each step waits for the efforts answering its state (the controller with
``trigger:=joint_states``), so a run reproduces whatever the machine's speed; if none come within
``effort_timeout`` seconds of wall time the state is sent again (counted). ``mode:=realtime``: sim time
follows wall time with the latest efforts, as a robot would run: each wake runs the steps that wall time
asks for (several when late, counted as ``steps_behind``) and publishes the state after them;
``real_time_factor`` (default 1) below 1 slows sim time against wall time (0.25: a sim second in four
wall seconds), to give a slow machine's controller the time a faster one would have.

``duration`` (sim seconds, 0: until stopped) ends the run, as does a fall; ``summary`` names a JSON file
for the run's outcome (fall, distance, messages).
"""

from __future__ import annotations

import json
import time

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from quadsbs.experiments.episode import make_plant
from quadsbs.geometry import rotation_from_quaternion
from quadsbs.motors import JointCommand
from quadsbs.robots.description import load_robot
from quadsbs.ros import common
from quadsbs.ros.messages import RejectedMessage, low_state_message, pack_low_state, read_joint_command

MODES = ("lockstep", "realtime")
INTERFACES = ("standard", "low_level")


class SimNode(Node):
    """The node of the module docstring; its parameters are read and checked here, at construction."""

    def __init__(self, **node_options):
        super().__init__("quadsbs_sim", **node_options)
        cfg = common.config_from_parameters(self, {"robot": "aliengo"})
        self.mode = common.choice_parameter(self, "mode", "lockstep", MODES)
        self.interface = common.choice_parameter(self, "interface", "standard", INTERFACES)
        self.duration = common.number_parameter(self, "duration", 0.0, positive=False)
        self.with_odometry = bool(self.declare_parameter("odometry", True).value)
        self.effort_timeout = common.number_parameter(self, "effort_timeout", 1.0)
        self.summary_path = self.declare_parameter("summary", "").value
        self.real_time_factor = common.number_parameter(self, "real_time_factor", 1.0)
        self.executor_kind = common.choice_parameter(self, "executor", "single_threaded", common.EXECUTORS)
        self.cfg = cfg
        robot = load_robot(cfg.robot)
        self.plant = make_plant(cfg, robot, self.duration or 3600.0)
        self.world = self.plant.world
        self.joint_names = list(cfg.robot.joints)
        self.command: JointCommand | None = None  # the latest efforts or joint command
        self.received = self.rejected = self.resends = 0
        self.fall_reason: str | None = None
        self.start = self.world.state().base_position.copy()
        self.clock = self.create_publisher(Clock, "/clock", 10)
        if self.interface == "low_level":
            self.low_state = self.create_publisher(Float64MultiArray, "low_state", 10)
            self._low_state_msg = low_state_message(Float64MultiArray)  # one message, written in place
        else:
            self.joint_states = self.create_publisher(JointState, "joint_states", 10)
            self.imu = self.create_publisher(Imu, "imu", 10)
            self.odom = self.create_publisher(Odometry, "odom", 10)
            self.foot_contact = self.create_publisher(Float64MultiArray, "foot_contact", 10)
        self.create_subscription(Float64MultiArray, "joint_efforts", self._on_efforts, 10)
        self.create_subscription(Float64MultiArray, "joint_command", self._on_joint_command, 10)
        self.steps_behind = 0  # real time: steps run late, to catch up with wall time
        self.cpu = common.CpuMeter()  # from the first command, before the clock starts: CPU time per physics step
        self.get_logger().info(f"{robot.name} on {cfg.terrain.name}, scenario {cfg.scenario.name}, {self.mode}, "
                               f"step {cfg.sim_dt * 1e3:g} ms")

    def _on_efforts(self, msg) -> None:
        data = np.asarray(msg.data, dtype=float)
        if data.shape != (12,) or not np.isfinite(data).all():
            self.rejected += 1
            return
        self._take(JointCommand.effort(data))

    def _on_joint_command(self, msg) -> None:
        try:
            command = read_joint_command(msg)
        except RejectedMessage:
            self.rejected += 1
            return
        self._take(command)

    def _take(self, command: JointCommand) -> None:
        if self.command is None:
            self.cpu.start()  # here, not at the first step: reading /proc there would delay its state
        self.command = command
        self.received += 1

    def _stamp(self):
        t = self.world.time
        sec = int(t)
        return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))

    def publish_state(self) -> None:
        world, stamp = self.world, self._stamp()
        state = world.state()
        reading = self.plant.read(state)
        if self.interface == "low_level":
            pack_low_state(reading, self._low_state_msg.values)
            self.low_state.publish(self._low_state_msg.message)  # a lock-step controller answers it
        else:
            self._publish_standard(stamp, state, reading)
        # Last: a controller on a timer fires on the new time, and should find this step's state there,
        # not the step before's.
        self.clock.publish(Clock(clock=stamp))

    def _publish_standard(self, stamp, state, reading) -> None:
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = stamp, "base"
        w, x, y, z = reading.orientation
        imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z = w, x, y, z
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = reading.angular_velocity
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = reading.specific_force
        self.imu.publish(imu)
        if self.with_odometry:
            odom = Odometry()
            odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, "world", "base"
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            p.x, p.y, p.z = state.base_position
            q.w, q.x, q.y, q.z = state.base_quaternion
            linear_body = rotation_from_quaternion(state.base_quaternion).T @ state.base_linear_velocity
            odom.twist.twist.linear.x, odom.twist.twist.linear.y, odom.twist.twist.linear.z = linear_body
            odom.twist.twist.angular.x, odom.twist.twist.angular.y, odom.twist.twist.angular.z = (
                state.base_angular_velocity)
            self.odom.publish(odom)
        self.foot_contact.publish(Float64MultiArray(data=reading.foot_contact.astype(float).tolist()))
        joints = JointState(name=self.joint_names, position=reading.joint_positions.tolist(),
                            velocity=reading.joint_velocities.tolist())
        joints.header.stamp = stamp
        self.joint_states.publish(joints)  # a lock-step controller answers it

    def step(self) -> None:
        self.fall_reason = self.plant.step(self.command)

    def finished(self) -> bool:
        return self.fall_reason is not None or (self.duration > 0 and self.world.time >= self.duration - 1e-9)

    def run_realtime(self) -> None:
        import rclpy

        executor = common.make_executor(self, self.executor_kind)
        dt, started = self.cfg.sim_dt / self.real_time_factor, None  # wall seconds per step
        while rclpy.ok() and not self.finished():
            if self.command is None:  # wait for the controller before the clock starts
                self.publish_state()
                executor.spin_once(timeout_sec=0.01)
                continue
            started = time.monotonic() - self.world.time / self.real_time_factor if started is None else started
            due = int((time.monotonic() - started) / dt + 1e-9)
            done = int(round(self.world.time / self.cfg.sim_dt))
            if due > done:  # a wake for an effort that came early publishes nothing new
                self.steps_behind += due - done - 1
                for _ in range(due - done):
                    self.step()
                    if self.finished():
                        break
                self.publish_state()
            executor.spin_once(timeout_sec=max(started + (due + 1) * dt - time.monotonic(), 0.0))

    def run_lockstep(self) -> None:
        import rclpy

        executor = common.make_executor(self, self.executor_kind)
        while rclpy.ok() and not self.finished():
            before = self.received
            self.publish_state()
            sent = time.monotonic()
            while self.received == before and rclpy.ok():
                executor.spin_once(timeout_sec=0.05)
                if self.received == before and time.monotonic() - sent > self.effort_timeout:
                    self.resends += 1
                    self.publish_state()
                    sent = time.monotonic()
            self.step()

    def run(self) -> None:
        if self.mode == "lockstep":
            self.run_lockstep()
        else:
            self.run_realtime()
        if self.fall_reason is not None:
            self.get_logger().error(f"the robot fell: {self.fall_reason} at {self.world.time:.2f} s")

    def finish(self) -> None:
        """Write ``summary``, if asked for."""
        if not self.summary_path:
            return
        end = self.world.state().base_position
        steps = int(round(self.world.time / self.cfg.sim_dt))
        outcome = {"sim_time": self.world.time, "fell": self.fall_reason is not None,
                   "fall_reason": self.fall_reason, "start": self.start.tolist(), "end": end.tolist(),
                   "efforts_received": self.received, "efforts_rejected": self.rejected,
                   "states_resent": self.resends, "steps_behind": self.steps_behind,
                   "real_time_factor": self.real_time_factor, "steps": steps,
                   "cpu_per_step_ms": self.cpu.per(steps)[0]}
        with open(self.summary_path, "w") as f:
            json.dump(outcome, f, indent=2)
        self.get_logger().info(f"summary: {outcome}")


def main() -> None:
    common.run_node(SimNode)


if __name__ == "__main__":
    main()
