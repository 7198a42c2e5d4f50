"""The Unitree bridge against a simulated robot that speaks Unitree's own low-level messages, over DDS on
the loopback interface (nothing leaves the machine): the motor order by name, the CRC, refused states, stand up
and walk the recommended preset in lock-step (the convex MPC in real time and damping mode once states stop:
test_unitree_realtime.py)."""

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


def test_our_checksum_is_the_sdks_crc_of_states_and_commands():
    from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowCmd_, unitree_go_msg_dds__LowState_
    from unitree_sdk2py.utils.crc import CRC

    from quadsbs.unitree.crc import checksum

    ours, sdk, rng = checksum(), CRC(), np.random.default_rng(3)
    assert type(ours) is not CRC  # the fast one, on this Linux machine
    for _ in range(20):
        state, command = unitree_go_msg_dds__LowState_(), unitree_go_msg_dds__LowCmd_()
        state.tick, command.reserve = (int(v) for v in rng.integers(0, 2**32, 2))
        state.imu_state.quaternion = rng.normal(size=4).tolist()
        state.foot_force = rng.integers(0, 500, 4).tolist()
        for i in range(12):
            state.motor_state[i].q, state.motor_state[i].dq = rng.normal(size=2).tolist()
            command.motor_cmd[i].q, command.motor_cmd[i].tau, command.motor_cmd[i].kp = rng.normal(size=3).tolist()
        for msg in (state, command):
            assert ours.Crc(msg) == sdk.Crc(msg)


def test_a_state_with_a_nan_a_bad_quaternion_or_a_wild_joint_speed_is_not_one_to_act_on():
    from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowState_

    from quadsbs.unitree.messages import valid_readings

    order = MotorOrder(list(load_config(["robot=go2"]).robot.joints))
    state = unitree_go_msg_dds__LowState_()
    state.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
    assert valid_readings(readings(state, order, 0.0, 20.0))
    for field, value in (("q", float("nan")), ("dq", 1e4)):
        setattr(state.motor_state[2], field, value)
        assert not valid_readings(readings(state, order, 0.0, 20.0))
        setattr(state.motor_state[2], field, 0.0)
    state.imu_state.quaternion = [0.0, 0.0, 0.0, 0.0]
    assert not valid_readings(readings(state, order, 0.0, 20.0))


def test_the_bridge_refuses_and_counts_a_state_with_a_bad_crc_a_nan_or_a_joint_speed_out_of_range():
    from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowState_
    from unitree_sdk2py.utils.crc import CRC

    from quadsbs.unitree.bridge import StateGate

    gate = StateGate(MotorOrder(list(load_config(["robot=go2"]).robot.joints)), 20.0)
    state, crc = unitree_go_msg_dds__LowState_(), CRC()
    state.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
    state.tick = 1500
    state.crc = crc.Crc(state)
    assert gate.readings(state).time == 1.5 and gate.refused == {"bad_crc": 0, "invalid_states": 0}
    state.crc ^= 1
    assert gate.readings(state) is None and gate.refused == {"bad_crc": 1, "invalid_states": 0}
    for field, value in (("q", float("nan")), ("dq", 1e4)):
        setattr(state.motor_state[4], field, value)
        state.crc = crc.Crc(state)  # a good CRC on bad values
        assert gate.readings(state) is None
        setattr(state.motor_state[4], field, 0.0)
    assert gate.refused == {"bad_crc": 1, "invalid_states": 2}


def _sim(tmp_path, duration: float, *options: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "quadsbs.unitree.sim", "--domain", "1", "--interface", "lo",
                             "--duration", str(duration), "--summary", str(tmp_path / "sim.json"), *options],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _bridge(tmp_path, duration: float, *overrides: str) -> list[str]:
    return [sys.executable, "-m", "quadsbs.unitree.bridge", "--domain", "1", "--interface", "lo", "--duration",
            str(duration), "--stats", str(tmp_path / "bridge.json"), *overrides]


@pytest.mark.slow
def test_in_lock_step_the_bridge_trots_the_simulated_robot_5_s_on_the_recommended_preset(tmp_path):
    # Eager (CI has no compiled kernels for go2: their compile takes about 5 minutes), every solve at its tick:
    # sim time waits for each command, so the run is the one a fast enough machine would give in real time.
    sim = _sim(tmp_path, 6.8, "--lockstep")  # ended before the bridge has lain down again
    try:
        bridge = subprocess.run(_bridge(tmp_path, 5, "--lockstep", "--stale-ms", "2000",
                                        "controller=naive_adaptive_gn_observer", "controller.solve.compile=false",
                                        "command.vx=0.4"), capture_output=True, text=True, timeout=300)
        output = sim.communicate(timeout=60)[0]
    finally:
        sim.kill()
    assert bridge.returncode == 0, bridge.stdout[-3000:] + bridge.stderr[-3000:]
    outcome, stats = (json.loads((tmp_path / name).read_text()) for name in ("sim.json", "bridge.json"))
    assert not outcome["fell"], output[-3000:]
    assert outcome["end"][0] - outcome["start"][0] >= 1.5  # [m] in 5 s at 0.4 m/s, through the SDK's messages
    assert outcome["bad_crc"] == 0 and stats["stand_downs"] == 0 and stats["bad_crc"] == 0
    assert "stand_up -> walk" in bridge.stderr + bridge.stdout
    # 6.8 s, a state every 4 ms, each stepped on after its answer (a state resent after a lost command, or
    # damping sent before the first state came, is answered twice)
    assert outcome["steps"] == 3400 and outcome["commands"] >= 1700 and outcome["steps_behind"] == 0
    assert stats["controlled_ticks"] >= 1250 and stats["counts"]["mpc_fallbacks"] == 0
