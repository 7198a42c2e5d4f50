"""Evaluations show a progress bar on a terminal and keep their plain log lines elsewhere."""

import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios

import pytest

EVALUATE = [sys.executable, "-m", "quadsbs.evaluate", "controllers=[convex_mpc]", "episodes=2", "duration=0.3",
            "scenario=flat", "plots=false"]


@pytest.mark.slow
def test_without_a_terminal_the_log_lines_stay_and_no_bar_is_drawn(tmp_path):
    run = subprocess.run([*EVALUATE, f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    out = run.stdout + run.stderr
    assert "[1/2] convex_mpc seed 0: ok" in out and "[2/2] convex_mpc seed 1: ok" in out
    assert "episodes:" not in out and "%|" not in out


@pytest.mark.slow
def test_on_a_terminal_a_bar_counts_episodes_and_successes(tmp_path):
    main, secondary = pty.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))  # a new pty has no size
    run = subprocess.Popen([*EVALUATE, f"hydra.run.dir={tmp_path}"], stdout=secondary, stderr=secondary)
    os.close(secondary)
    chunks = []
    while True:
        try:
            chunk = os.read(main, 65536)
        except OSError:  # the terminal closed with the process
            break
        if not chunk:
            break
        chunks.append(chunk)
    assert run.wait(timeout=300) == 0
    os.close(main)
    out = b"".join(chunks).decode(errors="replace")
    assert "episodes: 100%" in out and "2/2" in out and "convex_mpc 2/2 ok" in out
    assert "[2/2] convex_mpc seed 1: ok" in out  # the log lines, above the bar
