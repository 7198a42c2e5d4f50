"""The live viewer (viewer=true) under a headless X server: it opens, draws frames, follows the keyboard's
command and closes without error. Skipped where Xvfb is not installed (Debian: apt-get install xvfb)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

needs_xvfb = pytest.mark.skipif(shutil.which("Xvfb") is None,
                                reason="Xvfb is not installed (Debian: apt-get install xvfb); the viewer needs X")


@pytest.fixture(scope="module")
def display():
    """A fresh Xvfb screen; it picks a free display number and writes it to the pipe."""
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "960x600x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    if not number:
        server.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    server.terminate()
    server.wait(timeout=10)


def _env(display: str) -> dict[str, str]:
    return {**os.environ, "DISPLAY": display}


@pytest.mark.slow
@needs_xvfb
def test_the_run_app_shows_the_episode_live(tmp_path, display):
    run = subprocess.run([sys.executable, "-m", "quadsbs.run", "viewer=true", "duration=2", "plots=false",
                          f"hydra.run.dir={tmp_path}"], env=_env(display), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    frames = int((tmp_path / "run.log").read_text().split("viewer: ")[1].split(" frames")[0])
    assert frames >= 100  # 60 a simulated second
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["fell"] is False and metrics["sim_time"] > 1.99


@pytest.mark.slow
@needs_xvfb
@pytest.mark.skipif(shutil.which("xwd") is None, reason="xwd is not installed (Debian: apt-get install x11-apps)")
def test_the_keyboard_steers_and_the_screen_shows_the_markers(display):
    code = f"""
import sys
sys.path.insert(0, {str(ROOT / 'scripts')!r})
import numpy as np
from viewer_screenshot import grab_screen
from quadsbs import VelocityCommand
from quadsbs.config import load_config
from quadsbs.robots.description import load_robot
from quadsbs.sim.viewer import LiveViewer
from quadsbs.sim.world import World

world = World(load_robot(load_config([]).robot))
live = LiveViewer(world.model, world.data, VelocityCommand(0.5), world.base_body)
for key in (265, 265, 263, 266):  # up, up, left, page up: what launch_passive's key_callback receives
    live._key(key)
print("steered", live.command)
live._key(269)  # end
print("stopped", live.command)
feet = world.data.xpos[world.foot_bodies]
for step in range(120):
    world.step(np.zeros(12))
    live.frame(world.time, feet, np.tile([0.0, 0.0, 150.0], (4, 1)), np.array([True, False, False, True]),
               feet + [0.1, 0.0, 0.0])
image = grab_screen({display!r})
print("frames", live.frames, "running", live.is_running(), "markers", live.handle.user_scn.ngeom)
print("shape", image.shape[0], image.shape[1], "std", float(image.std()))
live.close()
"""
    run = subprocess.run([sys.executable, "-c", code], env=_env(display), capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    out = run.stdout
    assert "steered VelocityCommand(vx=0.7, vy=0.1, yaw_rate=0.2)" in out
    assert "stopped VelocityCommand(vx=0.0, vy=0.0, yaw_rate=0.0)" in out
    # 120 steps of 2 ms at 60 frames a simulated second; two force arrows and two footholds.
    assert "frames 15 running True markers 4" in out
    height, width = (int(v) for v in out.split("shape ")[1].split()[:2])
    assert width >= 500 and height >= 300 and float(out.split("std ")[1].split()[0]) > 10  # a scene, not a blank
