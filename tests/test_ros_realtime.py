"""The ROS 2 nodes against the wall clock: the controller's stand-down when its simulator dies, within the
stale limit; the simulator in real time at its real-time factor. Serial (tests/conftest.py): their bounds are
milliseconds, which another test beside them would stretch."""

import time

import numpy as np
import pytest

from tests import test_ros  # first: it keeps DDS discovery on this machine before rclpy loads (or skips)

BIN, CONTROLLER, rclpy, ros_context = test_ros.BIN, test_ros.CONTROLLER, test_ros.rclpy, test_ros.ros_context
_start, _stop = test_ros._start, test_ros._stop

from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from quadsbs.ros.messages import seconds  # noqa: E402


@pytest.mark.slow
@pytest.mark.serial  # a wall-clock bound of milliseconds
@pytest.mark.usefixtures("ros_context")
def test_killing_the_simulator_sends_the_controller_to_its_stand_down_within_the_stale_limit():
    controller = _start([*CONTROLLER, "-p", "stale_after:=0.05"])
    sim = _start([str(BIN / "quadsbs-ros-sim"), "--ros-args", "-p", "duration:=0.0"])
    node = rclpy.create_node("quadsbs_test_listener")
    efforts: list[float] = []
    node.create_subscription(Float64MultiArray, "joint_efforts", lambda msg: efforts.append(time.monotonic()), 10)
    try:
        deadline = time.monotonic() + 120
        while len(efforts) < 200 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.02)
        assert len(efforts) >= 200, "the pair never ran"
        sim.kill()
        killed, killed_epoch = time.monotonic(), time.time()
        sim.wait(timeout=10)
        # A second of stand-downs; up to five where the machine is loaded (in about 25 full-suite runs, twice only
        # the first came within one second, and once, in CI, only one came within two).
        while time.monotonic() < killed + 1.0 or (time.monotonic() < killed + 5.0
                                                  and sum(t > killed + 0.01 for t in efforts) < 3):
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        controller_log = _stop(controller)[0]
        node.destroy_node()
    after = [t - killed for t in efforts if t > killed + 0.01]  # past what was in flight
    # When the controller stood down, by its own log's stamp (system time): the arrivals at this third process
    # add delivery and this process's scheduling (once, in a full suite, all came in a burst 1.0 s late).
    # The first after the kill: on a loaded machine a lock-step pause before it can trip the stale limit too.
    said = [float(line.split("] [")[1].split("]")[0]) - killed_epoch for line in controller_log.splitlines()
            if "damped stand-down" in line]
    said = [t for t in said if t > 0]
    assert said, controller_log[-3000:]
    stood_down = said[0]
    report = (f"stand-down logged {stood_down:.3f} s after the kill, efforts heard at {after[:5]}\n"
              f"{controller_log[-3000:]}")
    assert 0 < stood_down < 0.05 + 0.025 + 0.2, report  # the stale limit, a watchdog period, scheduling
    assert len(after) >= 3, report  # and the efforts keep coming


@pytest.mark.serial  # the first state's delivery in milliseconds
@pytest.mark.usefixtures("ros_context")
def test_the_simulator_in_real_time_follows_its_real_time_factor_and_publishes_each_state_once():
    """Sim time at half of wall time; every published state is a new one (an effort arriving between two
    steps wakes the loop but sends nothing); a step's /clock comes after its state, so that a controller on a
    timer computes from that step's state, not the one before."""
    import threading

    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from quadsbs.ros.sim_node import SimNode
    from quadsbs.validation import ConfigError

    for bad in ("fast", 0.0, float("inf")):
        with pytest.raises(ConfigError, match="real_time_factor must be"):
            SimNode(parameter_overrides=[Parameter("real_time_factor", value=bad)])
    sim = SimNode(parameter_overrides=[Parameter("mode", value="realtime"), Parameter("duration", value=0.2),
                                       Parameter("real_time_factor", value=0.5),
                                       Parameter("effort_timeout", value=1)])  # an integer is taken as well
    stamps: list[float] = []  # of the states heard
    heard: list[float] = []  # wall time of each
    driver = rclpy.create_node("quadsbs_test_driver")
    efforts = driver.create_publisher(Float64MultiArray, "joint_efforts", 10)

    def answer(msg: JointState) -> None:
        stamps.append(seconds(msg.header.stamp))
        heard.append(time.monotonic())
        efforts.publish(Float64MultiArray(data=[0.0] * 12))

    driver.create_subscription(JointState, "joint_states", answer, 100)
    # At each /clock, the stamp of the latest state heard (subscribed after joint_states: a wait that finds
    # both runs the joint state first, as a timer fires only on the wait after its clock's).
    clock_and_state: list[tuple[float, float]] = []
    driver.create_subscription(Clock, "/clock", lambda msg: clock_and_state.append(
        (seconds(msg.clock), stamps[-1] if stamps else -1.0)), 100)
    executor = SingleThreadedExecutor()
    executor.add_node(driver)
    spinning = threading.Thread(target=executor.spin, daemon=True)
    spinning.start()
    try:
        sim.run()
        ended = time.monotonic()
        time.sleep(0.2)  # the last states in flight
    finally:
        executor.shutdown()
        sim.destroy_node()
        driver.destroy_node()
    assert sim.world.time == pytest.approx(0.2) and sim.real_time_factor == 0.5
    first = next(i for i, t in enumerate(stamps) if t > 0)  # the clock starts with the first efforts
    stepped = stamps[first:]
    assert len(stepped) == len(set(stepped)), "a state was published twice"
    # 0.2 s of sim time at half speed: at least 0.4 s of wall time from the first step's state on, less two
    # steps' 8 ms (the first step's own, and the first state's delivery to this thread: 0.395 s was measured
    # once; at full speed it would be 0.2 s).
    assert ended - heard[first] >= 0.4 - 0.008
    ticking = [(clock, state) for clock, state in clock_and_state if clock > 0]
    assert len(ticking) >= 50
    # 1.0 here; with /clock published first 0.6 (the rest found the step before's state)
    assert np.mean([state == clock for clock, state in ticking]) >= 0.9
