"""The ROS 2 nodes with real rclpy (discovery on this machine only, a domain of the test's own): message
checks, the controller's safety answers, and the controller walking the simulator node in lock-step."""

import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

# Before rclpy loads: DDS discovery stays on this machine, and a domain of this run's own (not 1: the
# Unitree tests' SDK, which may run beside these).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(2, 100)))
rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from quadsbs.motors import JointCommand  # noqa: E402
from quadsbs.ros.common import localhost_discovery  # noqa: E402
from quadsbs.ros.messages import (  # noqa: E402
    LOW_STATE,
    JointMap,
    RejectedMessage,
    joint_command_message,
    low_state_message,
    pack_low_state,
    read_contact,
    read_imu,
    read_joint_command,
    read_low_state,
    read_odometry,
)
from quadsbs.state import SensorReadings  # noqa: E402

BIN = Path(sys.executable).parent
JOINTS = [f"{leg}_{part}_joint" for leg in ("FL", "FR", "RL", "RR") for part in ("hip", "thigh", "calf")]


def test_the_nodes_keep_discovery_on_this_machine_unless_told_otherwise():
    env: dict[str, str] = {}
    assert localhost_discovery(env) == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    chosen = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}  # a user's sourced setup for a robot on the network
    assert localhost_discovery(chosen) == {} and chosen == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}


def test_joint_states_are_mapped_by_name_and_bad_ones_refused():
    joints = JointMap(JOINTS)
    shuffled = list(reversed(JOINTS))
    msg = JointState(name=shuffled, position=[float(i) for i in range(12)], velocity=[0.5 * i for i in range(12)])
    positions, velocities = joints.read(msg)
    np.testing.assert_array_equal(positions, np.arange(12)[::-1])
    np.testing.assert_array_equal(velocities, 0.5 * np.arange(12)[::-1])
    for bad, reason in ((JointState(name=[*JOINTS[:11], "tail_joint"], position=[0.0] * 12, velocity=[0.0] * 12),
                         "unknown joint names"),
                        (JointState(name=JOINTS, position=[0.0] * 11, velocity=[0.0] * 12), "11 positions"),
                        (JointState(name=JOINTS, position=[float("nan")] + [0.0] * 11, velocity=[0.0] * 12),
                         "non-finite")):
        with pytest.raises(RejectedMessage, match=reason):
            joints.read(bad)


def test_imu_and_odometry_are_read_in_their_frames():
    imu = Imu()
    imu.orientation.w = 0.0  # a zero quaternion: no orientation
    with pytest.raises(RejectedMessage, match="unit quaternion"):
        read_imu(imu)
    odom = Odometry()
    half = np.sqrt(0.5)
    odom.pose.pose.orientation.w, odom.pose.pose.orientation.z = half, half  # yawed 90 deg
    odom.twist.twist.linear.x = 1.0  # forward in the body frame (REP 105) ...
    _, _, velocity, _ = read_odometry(odom)
    np.testing.assert_allclose(velocity, [0.0, 1.0, 0.0], atol=1e-12)  # ... is +y in the world


def test_foot_contact_is_read_as_flags_or_as_forces_against_a_threshold():
    np.testing.assert_array_equal(read_contact(Float64MultiArray(data=[1.0, 0.0, 0.0, 1.0]), 0.5),
                                  [True, False, False, True])
    np.testing.assert_array_equal(read_contact(Float64MultiArray(data=[80.0, 5.0, 19.0, 120.0]), 20.0),
                                  [True, False, False, True])  # foot forces [N]
    for bad, why in (([1.0, 0.0, 1.0], "4 values"), ([1.0, float("nan"), 0.0, 1.0], "non-finite")):
        with pytest.raises(RejectedMessage, match=why):
            read_contact(Float64MultiArray(data=bad), 0.5)


@pytest.fixture
def ros_context():
    rclpy.init()
    yield
    rclpy.shutdown()


def test_low_state_and_joint_command_travel_in_one_message_each_and_bad_ones_are_refused():
    readings = SensorReadings(1.25, np.array([0.9, 0.1, 0.0, 0.0]) / np.hypot(0.9, 0.1), np.array([0.1, 0.2, 0.3]),
                              np.array([0.0, 0.5, 9.8]), np.linspace(-1, 1, 12), np.linspace(2, 3, 12),
                              np.array([80.0, 0.0, 3.0, 120.0]))  # a driver's foot forces [N]
    state = low_state_message(Float64MultiArray)
    pack_low_state(readings, state.values)
    read = read_low_state(state.message, threshold=20.0)
    assert read.time == 1.25
    for name in ("orientation", "angular_velocity", "specific_force", "joint_positions", "joint_velocities"):
        np.testing.assert_allclose(getattr(read, name), getattr(readings, name))
    np.testing.assert_array_equal(read.foot_contact, [True, False, False, True])
    for field, value, reason in (("joint_velocities", np.nan, "non-finite"), ("orientation", 0.0, "unit quaternion")):
        bad = low_state_message(Float64MultiArray)
        bad.values[:] = state.values
        bad.values[LOW_STATE[field]] = value
        with pytest.raises(RejectedMessage, match=reason):
            read_low_state(bad.message, 20.0)
    with pytest.raises(RejectedMessage, match="low_state needs 39 values"):
        read_low_state(Float64MultiArray(data=[0.0] * 12), 20.0)
    command = joint_command_message(Float64MultiArray)
    sent = JointCommand(np.full(12, 0.1), np.full(12, 0.2), np.full(12, 30.0), np.full(12, 1.0), np.full(12, -2.0))
    command.values[:] = sent.packed()
    np.testing.assert_array_equal(read_joint_command(command.message).packed(), sent.packed())
    assert [d.label for d in command.message.layout.dim] == ["position", "velocity", "kp", "kd", "torque"]
    for bad in ([0.0] * 12, [float("nan")] * 60, [0.0] * 24 + [-1.0] * 12 + [0.0] * 24):
        with pytest.raises(RejectedMessage):
            read_joint_command(Float64MultiArray(data=bad))


def test_the_controller_stands_down_without_fresh_sensors_and_counts_bad_messages(ros_context):
    from quadsbs.ros.controller_node import ControllerNode

    node = ControllerNode(parameter_overrides=[Parameter("trigger", value="joint_states"),
                                               Parameter("background_solve", value=False)])
    try:
        np.testing.assert_array_equal(node.command_for(0.0).torque, np.zeros(12))  # nothing heard yet
        assert node.standing_down
        bad = JointState(name=JOINTS, position=[float("nan")] * 12, velocity=[0.0] * 12)
        node._on_joint_state(bad)
        node._on_joint_state(JointState(name=["x"], position=[0.0], velocity=[0.0]))
        assert node.rejected["joint_states"] == 2 and node.joint_state is None
        node.joint_state = (node._wall() - 1.0, np.zeros(12), np.full(12, 0.3))  # a second old
        node.imu = (node._wall(), np.array([1.0, 0, 0, 0]), np.zeros(3), np.array([0, 0, 9.81]))
        np.testing.assert_allclose(node.command_for(0.0).torque, -node.damping * 0.3)  # damped stand-down
        # nothing reads foot_contact here (schedule stance, no perception): no callback a step for it
        assert "/foot_contact" not in [s.topic_name for s in node.subscriptions]
        node._on_contact(Float64MultiArray(data=[1.0, float("nan"), 0.0, 1.0]))
        node._on_contact(Float64MultiArray(data=[1.0] * 5))
        assert node.rejected["foot_contact"] == 2 and node.contact is None
    finally:
        node.destroy_node()


def test_with_measured_stance_the_filter_takes_fresh_foot_contact_and_else_the_schedule(ros_context):
    from quadsbs.ros.controller_node import ControllerNode

    node = ControllerNode(parameter_overrides=[Parameter("trigger", value="joint_states"),
                                               Parameter("background_solve", value=False),
                                               Parameter("overrides", value="estimator.contact=measured")])
    try:
        assert "/foot_contact" in [s.topic_name for s in node.subscriptions]
        node.joint_state = (node._wall(), node.robot.stance_joint_positions.copy(), np.zeros(12))
        node.imu = (node._wall(), np.array([1.0, 0, 0, 0]), np.zeros(3), np.array([0, 0, 9.81]))
        node.command_for(0.0)
        node.command_for(0.002)  # no foot_contact yet: the schedule's stance (standing: all four feet)
        assert node.estimator.stance_from_schedule == 2 and (node.estimator.in_stance > 0).all()
        node._on_contact(Float64MultiArray(data=[1.0, 0.0, 0.0, 1.0]))
        node.joint_state = (node._wall(), *node.joint_state[1:])
        node.imu = (node._wall(), *node.imu[1:])
        node.command_for(0.004)
        assert node.estimator.stance_from_schedule == 2
        np.testing.assert_array_equal(node.estimator.in_stance > 0, [True, False, False, True])
    finally:
        node.destroy_node()


CONTROLLER = [str(BIN / "quadsbs-ros-controller"), "--ros-args", "-p", "trigger:=joint_states", "-p",
              "use_sim_time:=true", "-p", "background_solve:=false"]
LOCK_STEP = ["-p", "stale_after:=1.0"]  # a slow simulator step must not read as an outage


def _start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(command, env={**os.environ, "PYTHONUNBUFFERED": "1"}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _stop(*processes: subprocess.Popen) -> list[str]:
    """Their output, once ended (SIGTERM: rclpy shuts down cleanly)."""
    for process in processes:
        if process.poll() is None:
            process.terminate()
    return [process.communicate(timeout=30)[0] for process in processes]


@pytest.mark.slow
def test_the_controller_node_walks_the_simulator_node_through_ros_topics_alone(tmp_path, ros_context):
    """Lock-step, 3 s at 0.5 m/s: with ground-truth odometry, then with the controller's own estimator
    on noisy sensors (no odometry), its stance from the gait schedule; then through the low-level
    interface (one low_state message in, one joint_command out per tick), the stance from low_state's
    foot contacts, the simulator's drivers closing the swing PD on joint targets."""
    noisy = ["-p", "odometry:=false", "-p", "overrides:=scenario.sensors.enabled=true"]
    stats = tmp_path / "stats.json"
    low_level = ["-p", "interface:=low_level", "-p", "trigger:=low_state", "-p", f"stats:={stats}",
                 "-p", "overrides:=estimator.contact=measured motors.command=joint_targets"]
    for name, sim_parameters, controller_parameters in (
            ("odometry", [], []), ("estimator", noisy, []),
            ("low level, joint targets", [*noisy, "-p", "interface:=low_level"], low_level)):
        summary = tmp_path / f"{name}.json"
        controller = _start([*CONTROLLER, *LOCK_STEP, *controller_parameters])
        node = rclpy.create_node("quadsbs_test_command")
        publisher = node.create_publisher(Twist, "cmd_vel", 10)
        command = Twist()
        command.linear.x = 0.5
        # The simulator starts once the controller hears cmd_vel: on a loaded machine discovery took long
        # enough that the robot stood for part of a 5 s run (1.93 m walked once in CI).
        deadline = time.monotonic() + 60
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        sim = _start([str(BIN / "quadsbs-ros-sim"), "--ros-args", "-p", "duration:=3.0", "-p", f"summary:={summary}",
                      *sim_parameters])
        try:
            deadline = time.monotonic() + 180
            while sim.poll() is None and time.monotonic() < deadline:
                publisher.publish(command)
                rclpy.spin_once(node, timeout_sec=0.02)
        finally:
            sim_log, controller_log = _stop(sim, controller)
            node.destroy_node()
        logs = f"{name}\n--- simulator:\n{sim_log[-2000:]}\n--- controller:\n{controller_log[-2000:]}"
        assert summary.exists(), logs
        outcome = json.loads(summary.read_text())
        assert not outcome["fell"] and outcome["sim_time"] == pytest.approx(3.0), (outcome, logs)
        # One answer per state; a state resent before the controller was discovered may get two.
        assert 1500 <= outcome["efforts_received"] <= 1500 + outcome["states_resent"], (outcome, logs)
        assert outcome["efforts_rejected"] == 0, (outcome, logs)
        assert outcome["end"][0] - outcome["start"][0] >= 1.1, (outcome, logs)  # 0.5 m/s for 3 s, from standing
        if controller_parameters:  # joint targets through the low-level interface, the feet's contact in each
            written = json.loads(stats.read_text())
            assert written["interface"] == "low_level" and written["motors"] == "joint_targets", written
            assert written["stance_from_schedule"] == 0 and not written["rejected"], (written, logs)
            # the state callback's CPU is a part of the process's
            cpu = written["cpu"]
            assert 0 < cpu["state_callback_per_tick_ms"] <= cpu["per_tick_ms"], written


def test_the_executor_parameter_is_checked_and_either_executor_runs_the_nodes_callbacks(ros_context):
    import functools

    from quadsbs.ros.common import EXECUTORS, choice_parameter, make_executor
    from quadsbs.validation import ConfigError

    bad = rclpy.create_node("quadsbs_test_bad", parameter_overrides=[Parameter("executor", value="x")])
    with pytest.raises(ConfigError, match=r"executor must be one of \['events', 'single_threaded'\]"):
        choice_parameter(bad, "executor", "single_threaded", EXECUTORS)
    bad.destroy_node()
    for kind in EXECUTORS:
        node = rclpy.create_node(f"quadsbs_test_{kind}")
        ticks: list[int] = []
        node.create_timer(0.005, functools.partial(ticks.append, 1))
        executor = make_executor(node, kind)
        deadline = time.monotonic() + 5.0
        while len(ticks) < 3 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        node.destroy_node()
        assert len(ticks) >= 3, kind


@pytest.mark.slow
def test_the_controller_node_on_the_events_executor_answers_and_ends_on_sigterm(ros_context):
    """With ``executor.spin()`` the EventsExecutor ran none of the node's callbacks (no efforts in a
    lock-step pair, rclpy 9.1.2); the node's own loop must answer a joint state, and end on SIGTERM."""
    controller = _start([*CONTROLLER, "-p", "executor:=events"])
    node = rclpy.create_node("quadsbs_test_events")
    answers: list[int] = []
    node.create_subscription(Float64MultiArray, "joint_efforts", lambda msg: answers.append(1), 10)
    states = node.create_publisher(JointState, "joint_states", 10)
    state = JointState(name=JOINTS, position=[0.0] * 12, velocity=[0.0] * 12)
    deadline = time.monotonic() + 120
    while not answers and controller.poll() is None and time.monotonic() < deadline:
        states.publish(state)  # no IMU: each answer is the stand-down
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    controller.terminate()
    try:
        output = controller.communicate(timeout=10)[0]
    except subprocess.TimeoutExpired:
        controller.kill()
        pytest.fail("still running 10 s after SIGTERM")
    assert answers, output[-3000:]
