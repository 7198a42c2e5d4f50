"""MuJoCo's interactive viewer on the world, in real time, with the velocity command on the keyboard.

``quadsbs.run viewer=true`` opens it (``mujoco.viewer.launch_passive``: the episode loop steps the
physics, the viewer only draws). Keys: up / down arrow vx -+ 0.1 m/s, left / right arrow vy +- 0.1 m/s,
page up / page down yaw rate +- 0.2 rad/s, end: stop (all zero); the mouse moves the camera as usual.
Drawn on top: each stance foot's ground force as an arrow (0.2 m per 100 N) and each swing leg's
foothold as a sphere, with the command and the time in a corner. It needs a display (an X server;
headless, ``Xvfb``).
"""

from __future__ import annotations

import threading
import time

import mujoco
import mujoco.viewer
import numpy as np

from quadsbs.state import VelocityCommand

# [m/N] connector length per newton. MuJoCo (4.0.1) draws an arrow connector half as long as its ends are
# apart (measured beside a box of known size), so on screen this is 0.2 m per 100 N.
FORCE_SCALE = 0.004
FRAME_PERIOD = 1.0 / 60.0  # [s] of simulated time between frames
# GLFW key codes (what launch_passive's key_callback receives): change of (vx, vy, yaw rate) per press.
KEYS = {265: (0.1, 0.0, 0.0), 264: (-0.1, 0.0, 0.0),  # up, down
        263: (0.0, 0.1, 0.0), 262: (0.0, -0.1, 0.0),  # left, right: vy to the left is positive
        266: (0.0, 0.0, 0.2), 267: (0.0, 0.0, -0.2)}  # page up, page down: yaw to the left is positive
STOP_KEY = 269  # end
_FORCE_RGBA = np.array([0.9, 0.2, 0.1, 0.9], dtype=np.float32)
_FOOTHOLD_RGBA = np.array([0.1, 0.6, 1.0, 0.8], dtype=np.float32)


class LiveViewer:
    """A passive viewer of ``model`` / ``data``; :meth:`frame` draws and paces the loop to real time."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, command: VelocityCommand, base_body: int):
        self._lock = threading.Lock()
        self._command = np.array([command.vx, command.vy, command.yaw_rate], dtype=float)
        before = set(threading.enumerate())
        self.handle = mujoco.viewer.launch_passive(model, data, key_callback=self._key, show_left_ui=False,
                                                   show_right_ui=False)
        # The viewer's own thread, joined on close: left running into interpreter exit, GLFW's teardown
        # segfaulted (mujoco 4.0.1).
        self._threads = [t for t in threading.enumerate() if t not in before]
        # Shadows and reflections off: software GL (Mesa under Xvfb) spent most of each frame on them.
        self.handle.user_scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.handle.user_scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.handle.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.handle.cam.trackbodyid = base_body
        self.handle.cam.distance, self.handle.cam.elevation, self.handle.cam.azimuth = 2.0, -20.0, 135.0
        self.frames = 0
        self._next_frame = 0.0
        self._wall_start: float | None = None
        self._sim_start = 0.0

    def _key(self, keycode: int) -> None:
        with self._lock:
            if keycode == STOP_KEY:
                self._command[:] = 0.0
            elif keycode in KEYS:
                self._command += KEYS[keycode]

    @property
    def command(self) -> VelocityCommand:
        """The command as the keyboard left it."""
        with self._lock:
            vx, vy, yaw_rate = (round(float(v), 6) for v in self._command)
        return VelocityCommand(vx, vy, yaw_rate)

    def is_running(self) -> bool:
        return self.handle.is_running()

    def frame(self, sim_time: float, foot_positions: np.ndarray, forces: np.ndarray, contact: np.ndarray,
              footholds: np.ndarray) -> bool:
        """At most every ``FRAME_PERIOD`` of simulated time: wait for the wall clock to catch up with
        ``sim_time``, draw the markers (world frame: forces on the stance feet, footholds of the swing
        legs) and hand the frame over. Returns whether a frame was drawn."""
        if sim_time + 1e-9 < self._next_frame:
            return False
        self._next_frame += FRAME_PERIOD  # on a fixed grid, or frames would come a torque step late each time
        if self._next_frame <= sim_time:
            self._next_frame = sim_time + FRAME_PERIOD
        now = time.perf_counter()
        if self._wall_start is None or now - self._wall_start > sim_time - self._sim_start + 0.1:
            # First frame, or more than 0.1 s behind real time (a slow controller): re-anchor, do not race.
            self._wall_start, self._sim_start = now, sim_time
        else:
            time.sleep(max(0.0, sim_time - self._sim_start - (now - self._wall_start)))
        command = self.command
        with self.handle.lock():
            scene = self.handle.user_scn
            scene.ngeom = 0
            for leg in range(4):
                if contact[leg]:
                    _add(scene, mujoco.mjtGeom.mjGEOM_ARROW, _FORCE_RGBA, 0.015, foot_positions[leg],
                         foot_positions[leg] + FORCE_SCALE * forces[leg])
                else:
                    _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, _FOOTHOLD_RGBA, 0.025, footholds[leg])
        # set_texts takes the viewer's lock itself, so it stays outside the block above.
        self.handle.set_texts((None, mujoco.mjtGridPos.mjGRID_TOPLEFT, "vx\nvy\nyaw rate\nt",
                               f"{command.vx:+.2f} m/s\n{command.vy:+.2f} m/s\n"
                               f"{command.yaw_rate:+.2f} rad/s\n{sim_time:.2f} s"))
        self.handle.sync()
        self.frames += 1
        return True

    def close(self) -> None:
        self.handle.close()
        for thread in self._threads:
            thread.join(timeout=5.0)

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        self.close()


def _add(scene: mujoco.MjvScene, kind: mujoco.mjtGeom, rgba: np.ndarray, size: float, start: np.ndarray,
         end: np.ndarray | None = None) -> None:
    """Append one marker to ``scene``: a sphere of radius ``size`` at ``start``, or an arrow ``start`` -> ``end``."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.full(3, size), np.asarray(start, dtype=float), np.eye(3).ravel(), rgba)
    if end is not None:
        mujoco.mjv_connector(geom, kind, size, np.asarray(start, dtype=float), np.asarray(end, dtype=float))
    scene.ngeom += 1
