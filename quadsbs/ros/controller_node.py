"""``quadsbs-ros-controller``: the locomotion controller as a ROS 2 node (docs/ros2.md).

Two interfaces (``interface``). ``standard`` (default): subscribes ``joint_states`` (sensor_msgs/JointState,
joints mapped by name), ``imu`` (sensor_msgs/Imu), optionally ``odom`` (nav_msgs/Odometry: base pose and
twist from an external estimator; without fresh odometry the node's own kinematic-inertial filter gives
them) and optionally ``foot_contact`` (std_msgs/Float64MultiArray, a value per foot, FL, FR, RL, RR,
touching above ``contact_threshold``: the filter's stance with ``estimator.contact=measured``, the
schedule's while none is fresh; subscribed only with that or perception on). ``low_level``: one
``low_state`` message per tick carries joints, IMU and feet together, as a robot's low-level bus does
(std_msgs/Float64MultiArray, ``quadsbs.ros.messages.LOW_STATE_FIELDS``); the cheap path for real time.
Both take ``cmd_vel`` (geometry_msgs/Twist).

Publishes, at the torque rate (``motors.host_rate``, else ``1 / sim_dt`` of the config), with
``motors.command=effort`` (default) the 12 joint efforts on ``joint_efforts`` (std_msgs/Float64MultiArray,
our joint order, what ros2_control's forward command controller takes), with
``motors.command=joint_targets`` per joint position and velocity targets, gains and feed-forward torques
on ``joint_command`` (``quadsbs.motors.COMMAND_ROWS``: a motor driver's command, its PD closed at the
driver's rate); and ``diagnostics`` (diagnostic_msgs/DiagnosticArray) once a second.

The torque loop never waits for a solve: with ``background_solve`` (default) the MPC runs in a thread
beside it (``solve_in_process``: in a helper process, out of the torque loop's interpreter lock) and its
forces act when it finishes. ``trigger:=joint_states`` (or ``low_state``) computes one command per state
message (every ``1 / (host_rate sim_dt)``-th with a host rate) instead of on a timer, for a simulator in
lock-step (quadsbs-ros-sim) or a driver that publishes at the torque rate.

Safety: joint states or IMU older than ``stale_after`` seconds of wall time (or none yet) -> a damped
stand-down (each joint's torque -``stand_down_damping`` x its velocity; as joint targets, the drivers'
damping mode: zero stiffness, that damping), logged once per outage; once
joint states have come, a watchdog on the wall clock publishes it even when no message and no /clock
tick comes any more (a dead simulator or driver). In lock-step, set ``stale_after`` above the
simulator's slowest step, or a slow step reads as an outage. A message with a non-finite value, the
wrong length or unknown joint names -> rejected and counted, never used; no ``cmd_vel`` for
``command_timeout`` seconds -> a zero velocity command. ``stats`` names a JSON file written at
shutdown: the torque loop's period and the age of the joint state each effort was computed from (wall
clock), as percentiles.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from quadsbs.control.locomotion import LocomotionController
from quadsbs.estimation.kinematic_inertial import KinematicInertialEstimator
from quadsbs.estimation.source import StateSource
from quadsbs.motors import JointCommand
from quadsbs.robots.description import load_robot
from quadsbs.ros.common import (
    EXECUTORS,
    CpuMeter,
    choice_parameter,
    config_from_parameters,
    make_executor,
    number_parameter,
    run_node,
    sensor_qos,
)
from quadsbs.ros.messages import (
    JointMap,
    PackedMessage,
    RejectedMessage,
    joint_command_message,
    read_command,
    read_contact,
    read_imu,
    read_low_state,
    read_odometry,
    seconds,
)
from quadsbs.state import SensorReadings, VelocityCommand
from quadsbs.validation import require

TRIGGERS = ("timer", "joint_states", "low_state")
INTERFACES = ("standard", "low_level")


class ControllerNode(Node):
    """The node of the module docstring; its parameters are read and checked here, at construction."""

    def __init__(self, **node_options):
        super().__init__("quadsbs_controller", **node_options)
        cfg = config_from_parameters(self, {"robot": "aliengo", "controller": "convex_mpc", "gait": "trot"})
        self.trigger = choice_parameter(self, "trigger", "timer", TRIGGERS)
        self.interface = choice_parameter(self, "interface", "standard", INTERFACES)
        state_topic = "low_state" if self.interface == "low_level" else "joint_states"
        require(self.trigger in ("timer", state_topic), "trigger",
                f"must be timer or {state_topic} with interface {self.interface}", self.trigger)
        self.joint_targets = cfg.motors.command == "joint_targets"
        self.states_per_tick = cfg.motors.steps_per_tick(cfg.sim_dt)
        self._states = 0  # state messages since the start: a state trigger ticks on every states_per_tick-th
        self.executor_kind = choice_parameter(self, "executor", "single_threaded", EXECUTORS)
        self.stale_after = number_parameter(self, "stale_after", 0.05)
        self.command_timeout = number_parameter(self, "command_timeout", 0.5)
        self.damping = number_parameter(self, "stand_down_damping", 2.0, positive=False)
        self.contact_threshold = number_parameter(self, "contact_threshold", 0.5, positive=False)
        background = bool(self.declare_parameter("background_solve", True).value)
        in_process = bool(self.declare_parameter("solve_in_process", False).value)
        require(cfg.controller.observer.source != "oracle", "controller.observer.source",
                "oracle is for simulated episodes only: a node has no true wrench", cfg.controller.observer.source)
        self.robot = load_robot(cfg.robot)
        self.controller = LocomotionController.from_config(cfg, self.robot)
        self.get_logger().info(f"{cfg.robot.name}, {cfg.controller.name}: warming up (a first compile of a "
                               "sampling controller takes minutes; cached after)")
        self.get_logger().info(f"warm-up took {self.controller.warm_up():.1f} s")
        if background:
            self.controller.solve_in_background(process=in_process)
        self.estimator = KinematicInertialEstimator(self.robot, cfg.estimator)
        # Odometry while it is fresh, else the node's own estimate (which runs all the while, to take over).
        self.state_source = StateSource(self.estimator, self.robot.foot_radius, external="odometry")
        self.joints = JointMap(cfg.robot.joints)
        self.joint_state: tuple[float, np.ndarray, np.ndarray] | None = None  # (received, q, qd)
        self.imu: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.odometry: tuple[float, np.ndarray, np.ndarray] | None = None  # (received, position, velocity)
        self.contact: tuple[float, np.ndarray] | None = None  # (received, (4,) bool)
        self.command, self.command_time = VelocityCommand(), -np.inf
        self.rejected: collections.Counter[str] = collections.Counter()
        self.stand_downs = self.ticks = self.solves = 0
        self.standing_down = True
        self.solve_times: collections.deque[float] = collections.deque(maxlen=200)
        self.stats_path = self.declare_parameter("stats", "").value
        self.periods: list[float] = []  # wall time between controlled ticks [s]
        self.state_ages: list[float] = []  # wall time from a joint state's arrival to its efforts [s]
        self._last_tick: float | None = None
        self.cpu = CpuMeter()  # from the first controlled tick: the torque path's and the helper's CPU time
        self.state_callback_cpu = 0.0  # [s] of the main thread inside the low_state callback, from then on
        self._published = -np.inf  # wall time of the last efforts

        qos = sensor_qos()
        if self.interface == "low_level":
            self.create_subscription(Float64MultiArray, "low_state", self._on_low_state, qos)
        else:
            self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
            self.create_subscription(Imu, "imu", self._on_imu, qos)
            self.create_subscription(Odometry, "odom", self._on_odometry, qos)
            if cfg.estimator.contact == "measured" or cfg.perception.enabled:  # its readers: a callback a step
                self.create_subscription(Float64MultiArray, "foot_contact", self._on_contact, qos)
        self.create_subscription(Twist, "cmd_vel", self._on_command, 10)
        # One message for the run, written in place each tick.
        self._command_msg = (joint_command_message(Float64MultiArray) if self.joint_targets
                             else PackedMessage(Float64MultiArray, 12, [("joints", 12)]))
        self.commands = self.create_publisher(Float64MultiArray,
                                              "joint_command" if self.joint_targets else "joint_efforts", 10)
        self.diagnostics = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        if self.trigger == "timer":
            self.create_timer(cfg.sim_dt * self.states_per_tick, self._on_timer)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(min(self.stale_after / 2, 0.02), self._watchdog, clock=wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        self.get_logger().info(f"publishing {self.commands.topic_name.lstrip('/')} every "
                               f"{cfg.sim_dt * self.states_per_tick * 1e3:g} ms ({self.trigger}); "
                               f"joint order {cfg.robot.joints}")

    def _now(self) -> float:
        """The node's clock (sim time with use_sim_time): the controller's time."""
        return self.get_clock().now().nanoseconds * 1e-9

    @staticmethod
    def _wall() -> float:
        """Steady wall time: what staleness is measured in, whatever the node's clock does."""
        return time.monotonic()

    def _reject(self, topic: str, error: RejectedMessage) -> None:
        if not self.rejected[topic]:
            self.get_logger().warning(f"{topic}: message rejected: {error} (further ones counted)")
        self.rejected[topic] += 1

    def _on_joint_state(self, msg) -> None:
        try:
            q, qd = self.joints.read(msg)
        except RejectedMessage as error:
            self._reject("joint_states", error)
            return
        self.joint_state = (self._wall(), q, qd)
        if self.trigger == "joint_states":
            self._on_state(seconds(msg.header.stamp))

    def _on_low_state(self, msg) -> None:
        start = time.thread_time()
        try:
            readings = read_low_state(msg, self.contact_threshold)
        except RejectedMessage as error:
            self._reject("low_state", error)
            return
        wall = self._wall()
        self.joint_state = (wall, readings.joint_positions, readings.joint_velocities)
        self.imu = (wall, readings.orientation, readings.angular_velocity, readings.specific_force)
        self.contact = (wall, readings.foot_contact)
        if self.trigger == "low_state":
            self._on_state(readings.time)
        if self.cpu.started:
            self.state_callback_cpu += time.thread_time() - start

    def _on_state(self, stamp: float) -> None:
        """A state message came: tick on every ``states_per_tick``-th (the host rate)."""
        if self._states % self.states_per_tick == 0:
            self.tick(stamp)
        self._states += 1

    def _on_imu(self, msg) -> None:
        try:
            self.imu = (self._wall(), *read_imu(msg))
        except RejectedMessage as error:
            self._reject("imu", error)

    def _on_odometry(self, msg) -> None:
        try:
            position, _, velocity, _ = read_odometry(msg)
        except RejectedMessage as error:
            self._reject("odom", error)
            return
        self.odometry = (self._wall(), position, velocity)

    def _on_contact(self, msg) -> None:
        try:
            self.contact = (self._wall(), read_contact(msg, self.contact_threshold))
        except RejectedMessage as error:
            self._reject("foot_contact", error)

    def _on_command(self, msg) -> None:
        try:
            self.command, self.command_time = read_command(msg), self._wall()
        except RejectedMessage as error:
            self._reject("cmd_vel", error)

    def _on_timer(self) -> None:
        self.tick(self._now())

    def _if_fresh(self, received: tuple | None, wall: float) -> tuple | None:
        """An input (received, value, ...) if it came within ``stale_after`` of ``wall``, else None."""
        return received if received is not None and wall - received[0] <= self.stale_after else None

    def _fresh(self) -> bool:
        wall = self._wall()
        return self._if_fresh(self.joint_state, wall) is not None and self._if_fresh(self.imu, wall) is not None

    def _watchdog(self) -> None:
        """Tick when nothing else has for ``stale_after`` of wall time: a stand-down when the sensors went
        stale (no messages, no /clock any more), a control tick when they are fresh but the clock stands
        (a simulator that starts its clock at the first efforts). Silent before the first joint state
        (a lock-step simulator would take its efforts as answers)."""
        if self.joint_state is not None and (not self._fresh()
                                             or self._wall() - self._published > self.stale_after):
            self.tick(self._now())

    def tick(self, now: float) -> None:
        """One torque period: the controller's command, or a damped stand-down without fresh sensors."""
        command = self.command_for(now)
        self._command_msg.values[:] = command.packed() if self.joint_targets else command.torque
        self.commands.publish(self._command_msg.message)
        self._published = self._wall()

    def command_for(self, now: float) -> JointCommand:
        wall = self._wall()
        if not self._fresh():
            if not self.standing_down:
                self.stand_downs += 1
                self.get_logger().error("joint states or IMU stale or missing: damped stand-down")
            self.standing_down = True
            if self.joint_targets:  # the drivers' damping mode: they damp on their own fresh velocities
                return JointCommand.damping(self.damping)
            return JointCommand.effort(-self.damping * (np.zeros(12) if self.joint_state is None
                                                        else self.joint_state[2]))
        if self.standing_down:
            self.get_logger().info("sensors fresh: controlling")
            self.standing_down = False
        _, q, qd = self.joint_state
        _, orientation, angular_velocity, specific_force = self.imu
        contact, odometry = self._if_fresh(self.contact, wall), self._if_fresh(self.odometry, wall)
        touching = None if contact is None else contact[1]
        readings = SensorReadings(now, orientation, angular_velocity, specific_force, q, qd, touching)
        state = self.state_source.state(readings, self.controller.last.contact,
                                        external=None if odometry is None else odometry[1:])
        command = self.command if wall - self.command_time <= self.command_timeout else VelocityCommand()
        self.cpu.start()  # at the first controlled tick (then a no-op)
        if self.joint_targets:
            motors = self.controller.compute_joint_command(state, command, now)
        else:
            motors = JointCommand.effort(self.controller.compute_torques(state, command, now))
        if self.controller.last.mpc is not None:
            self.solve_times.append(self.controller.last.mpc.solve_time)
            self.solves += 1
        self.ticks += 1
        done = self._wall()
        if self._last_tick is not None:
            self.periods.append(done - self._last_tick)
        self._last_tick = done
        self.state_ages.append(done - self.joint_state[0])
        return motors

    def _publish_diagnostics(self) -> None:
        counts = self.controller.counts
        solves = np.array(self.solve_times) * 1e3
        values = {
            "ticks": self.ticks, "state source": self.state_source.source,
            "solve median ms": f"{np.median(solves):.2f}" if len(solves) else "-",
            "solve p90 ms": f"{np.percentile(solves, 90):.2f}" if len(solves) else "-",
            **{name.replace("_", " "): n for name, n in dataclasses.asdict(counts).items()},
            "rejected messages": sum(self.rejected.values()),
            **{f"rejected {topic}": n for topic, n in self.rejected.items()},
            "stand-downs": self.stand_downs,
            "stance from schedule (no fresh foot_contact)": self.estimator.stance_from_schedule,
            "estimator innovation rms m": f"{np.sqrt(np.mean(self.estimator.innovation[:12] ** 2)):.4f}",
        }
        status = DiagnosticStatus(name="quadsbs controller", hardware_id=self.robot.name,
                                  level=DiagnosticStatus.ERROR if self.standing_down else DiagnosticStatus.OK,
                                  message="stand-down: stale or missing sensors" if self.standing_down else "ok",
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics.publish(msg)

    def run(self) -> None:
        import rclpy

        executor = make_executor(self, self.executor_kind)
        while rclpy.ok():  # not executor.spin(): see make_executor
            executor.spin_once(timeout_sec=0.1)

    def finish(self) -> None:
        """Stop the background solver; write ``stats``, if asked for."""
        cpu = self.cpu.per(self.ticks, self.solves)  # before the helper ends
        self.controller.close()
        if not self.stats_path:
            return

        def percentiles(values: list[float]) -> dict[str, float | None]:
            v = 1e3 * np.asarray(values)
            return {f"p{q}_ms": float(np.percentile(v, q)) if len(v) else None for q in (50, 90, 99)}

        stats = {"trigger": self.trigger, "interface": self.interface,
                 "controller": self.get_parameter("controller").value,
                 "motors": "joint_targets" if self.joint_targets else "effort", "ticks": self.ticks,
                 "solves": self.solves,
                 "period": percentiles(self.periods), "state_age": percentiles(self.state_ages),
                 "solve": percentiles(list(self.solve_times)), "overruns": self.controller.counts.overruns,
                 "stand_downs": self.stand_downs, "stance_from_schedule": self.estimator.stance_from_schedule,
                 "rejected": dict(self.rejected),
                 # CPU time per torque tick (this process: messages, estimator, leg control, and the MPC
                 # too unless it solves in a helper process) and per solve in the helper process, if any;
                 # of the tick's, what the low_state callback took in the main thread (the message read,
                 # the controller, the command published): the rest is rclpy's executor, DDS and timers.
                 # Only where the ticks run in that callback (trigger low_state); else None
                 "cpu": {**dict(zip(("per_tick_ms", "helper_per_solve_ms"), cpu, strict=True)),
                         "state_callback_per_tick_ms": 1e3 * self.state_callback_cpu / self.ticks
                         if self.ticks and self.cpu.started and self.trigger == "low_state" else None}}
        with open(self.stats_path, "w") as f:
            json.dump(stats, f, indent=2)


def main() -> None:
    run_node(ControllerNode)


if __name__ == "__main__":
    main()
