"""The Unitree bridge against its simulated robot in real time: the convex MPC trots it, and the bridge goes
to damping mode within its stale limit once the states stop. Serial (tests/conftest.py): the bound is tens of
milliseconds, which another test beside it would stretch."""

import json
import signal
import subprocess
import time

import pytest

from tests.test_unitree import _bridge, _sim  # first: it skips without Unitree's SDK


@pytest.mark.slow
@pytest.mark.serial  # in real time
def test_the_bridge_trots_the_simulated_robot_5_s_and_goes_to_damping_mode_once_its_states_stop(tmp_path):
    """In real time, the convex MPC: stand up, trot 5 s at 0.4 m/s; then the simulated robot is stopped
    (SIGTERM: it publishes nothing more and writes its summary) and the bridge must be in damping mode within
    the stale limit."""
    sim = _sim(tmp_path, 60)
    bridge = subprocess.Popen(_bridge(tmp_path, 0, "--stale-ms", "50", "controller=convex_mpc", "command.vx=0.4"),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        while bridge.poll() is None:
            lines.append(bridge.stdout.readline())
            if "stand_up -> walk" in lines[-1]:
                break
        time.sleep(5.2)
        sim.send_signal(signal.SIGTERM)
        stopped = time.time()
        output = sim.communicate(timeout=30)[0]
        time.sleep(1.0)
        bridge.send_signal(signal.SIGTERM)
        lines += bridge.communicate(timeout=30)[0].splitlines()
    finally:
        sim.kill()
        bridge.kill()
    assert bridge.returncode == 0, "".join(lines)[-3000:]
    outcome, stats = (json.loads((tmp_path / name).read_text()) for name in ("sim.json", "bridge.json"))
    assert not outcome["fell"], output[-3000:]
    assert outcome["end"][0] - outcome["start"][0] >= 1.5  # [m] in 5 s at 0.4 m/s, through the SDK's messages
    assert outcome["bad_crc"] == 0 and stats["bad_crc"] == 0
    # The rates a loaded 2-core machine gives (2,500 ticks on time; 1,068 in one slow run and 1,000 in one CI run,
    # which walked all the same: the drivers close the PD between commands); real time is the benchmarks' to
    # measure, this only that commands kept coming.
    assert outcome["commands"] > 500 and stats["controlled_ticks"] > 250
    said = [line for line in lines if "damping mode" in line]
    assert said and stats["stand_downs"] == 1, "".join(lines)[-3000:]
    stamp = time.mktime(time.strptime(said[0][1:20], "%Y-%m-%d %H:%M:%S")) + float(said[0][21:24]) / 1e3
    assert 0 < stamp - stopped < 0.05 + 0.1, said[0]  # the stale limit and a tick's scheduling
