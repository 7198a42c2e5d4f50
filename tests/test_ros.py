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

# Before rclpy loads: DDS discovery stays on this machine, and a domain of this run's own.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))
rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from quadsbs.ros.common import localhost_discovery  # noqa: E402
from quadsbs.ros.messages import JointMap, RejectedMessage, read_imu, read_odometry  # noqa: E402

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


@pytest.fixture
def ros_context():
    rclpy.init()
    yield
    rclpy.shutdown()


def test_the_controller_stands_down_without_fresh_sensors_and_counts_bad_messages(ros_context):
    from quadsbs.ros.controller_node import make_node

    node = make_node(parameter_overrides=[Parameter("trigger", value="joint_states"),
                                          Parameter("background_solve", value=False)])
    try:
        np.testing.assert_array_equal(node.torques(0.0), np.zeros(12))  # nothing heard yet
        assert node.standing_down
        bad = JointState(name=JOINTS, position=[float("nan")] * 12, velocity=[0.0] * 12)
        node._on_joint_state(bad)
        node._on_joint_state(JointState(name=["x"], position=[0.0], velocity=[0.0]))
        assert node.rejected["joint_states"] == 2 and node.joint_state is None
        node.joint_state = (node._now() - 1.0, np.zeros(12), np.full(12, 0.3))  # a second old
        node.imu = (node._now(), np.array([1.0, 0, 0, 0]), np.zeros(3), np.array([0, 0, 9.81]))
        np.testing.assert_allclose(node.torques(0.0), -node.damping * 0.3)  # damped stand-down
    finally:
        node.destroy_node()


def _walk(tmp_path: Path, *sim_parameters: str) -> dict:
    """The simulator node and the controller node in lock-step for 2 s of sim time, this process sending
    cmd_vel 0.5 m/s; returns the simulator's summary."""
    summary = tmp_path / "summary.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    controller = subprocess.Popen([str(BIN / "quadsbs-ros-controller"), "--ros-args", "-p", "trigger:=joint_states",
                                   "-p", "use_sim_time:=true", "-p", "background_solve:=false"],
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim = subprocess.Popen([str(BIN / "quadsbs-ros-sim"), "--ros-args", "-p", "duration:=2.0", "-p",
                            f"summary:={summary}", *sim_parameters],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = rclpy.create_node("quadsbs_test_command")
    publisher = node.create_publisher(Twist, "cmd_vel", 10)
    command = Twist()
    command.linear.x = 0.5
    try:
        deadline = time.monotonic() + 120
        while sim.poll() is None and time.monotonic() < deadline:
            publisher.publish(command)
            rclpy.spin_once(node, timeout_sec=0.02)
        assert sim.poll() == 0, sim.communicate(timeout=10)[0][-3000:]
    finally:
        for process in (sim, controller):
            process.terminate()
            process.wait(timeout=30)
        node.destroy_node()
    return json.loads(summary.read_text())


@pytest.mark.parametrize("odometry", ["true", "false"])
def test_the_controller_node_walks_the_simulator_node_in_lock_step(tmp_path, ros_context, odometry):
    """With ground-truth odometry, and without it (the controller's own state estimator)."""
    outcome = _walk(tmp_path, "-p", f"odometry:={odometry}")
    assert not outcome["fell"] and outcome["sim_time"] == pytest.approx(2.0)
    assert outcome["efforts_received"] == 1000 and outcome["efforts_rejected"] == 0
    distance = outcome["end"][0] - outcome["start"][0]
    assert 0.5 < distance < 1.2  # 0.5 m/s for 2 s, from standing
