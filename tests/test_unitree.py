"""The Unitree bridge against a simulated robot that speaks Unitree's own low-level messages, over DDS on
the loopback interface (nothing leaves the machine): the motor order by name, the CRC, stand up, walk."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("unitree_sdk2py")

from quadsbs.config import load_config  # noqa: E402
from quadsbs.motors import JointCommand  # noqa: E402
from quadsbs.unitree.messages import MotorOrder, joint_command, readings, write_command  # noqa: E402


def test_our_joints_and_feet_map_to_unitrees_slots_by_name_and_a_command_round_trips():
    from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowCmd_, unitree_go_msg_dds__LowState_
    from unitree_sdk2py.utils.crc import CRC

    order = MotorOrder(list(load_config(["robot=go2"]).robot.joints))  # FL, FR, RL, RR; Unitree FR, FL, RR, RL
    np.testing.assert_array_equal(order.motors, [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8])
    np.testing.assert_array_equal(order.feet, [1, 0, 3, 2])
    command = JointCommand(*(np.arange(12.0) + 100 * row for row in range(5)))
    msg, crc = unitree_go_msg_dds__LowCmd_(), CRC()
    write_command(msg, command, order, crc)
    assert msg.crc == crc.Crc(msg) and msg.motor_cmd[0].q == 3.0  # our FR hip is Unitree's slot 0
    back = joint_command(msg, order)
    for name in ("position", "velocity", "kp", "kd", "torque"):
        np.testing.assert_allclose(getattr(back, name), getattr(command, name), rtol=1e-6)
    state = unitree_go_msg_dds__LowState_()
    state.foot_force = [50, 0, 0, 50]  # Unitree's FR and RL touch
    state.motor_state[0].q = 0.7
    sensed = readings(state, order, 1.0, 20.0)
    np.testing.assert_array_equal(sensed.foot_contact, [False, True, True, False])
    assert sensed.joint_positions[3] == pytest.approx(0.7)
    with pytest.raises(Exception, match="matches no single Unitree motor"):
        MotorOrder(["front_left_hip", *["x"] * 11])


@pytest.mark.slow
def test_the_bridge_stands_the_simulated_robot_up_and_walks_it(tmp_path):
    sim = subprocess.Popen([sys.executable, "-m", "quadsbs.unitree.sim", "--domain", "1", "--interface", "lo",
                            "--duration", "4.5", "--summary", str(tmp_path / "sim.json")],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    bridge = subprocess.run([sys.executable, "-m", "quadsbs.unitree.bridge", "--domain", "1", "--interface", "lo",
                             "--duration", "3", "--stats", str(tmp_path / "bridge.json"), "command.vx=0.3"],
                            capture_output=True, text=True, timeout=180)
    output = sim.communicate(timeout=60)[0]
    assert bridge.returncode == 0, bridge.stdout[-3000:] + bridge.stderr[-3000:]
    outcome, stats = (json.loads((tmp_path / name).read_text()) for name in ("sim.json", "bridge.json"))
    assert not outcome["fell"], output[-3000:]  # up 1.5 s, then 3 s of walking
    assert outcome["end"][0] - outcome["start"][0] > 0.6  # [m] at 0.3 m/s
    assert outcome["bad_crc"] == 0 and outcome["commands"] > 1500
    assert stats["controlled_ticks"] > 1000 and stats["stand_downs"] == 0
    assert "stand_up -> walk" in bridge.stderr + bridge.stdout
