"""MP4 of an episode from MuJoCo's offscreen renderer, a camera following the base.

Headless machines render through EGL (``MUJOCO_GL=egl``, which ``quadsbs.run`` sets when nothing else
is chosen): on Debian, ``apt install libegl1 libegl-mesa0 libgl1-mesa-dri`` gives Mesa's software
renderer, no GPU needed. Frames are encoded by the ffmpeg binary that the ``imageio-ffmpeg`` wheel
ships, so no system ffmpeg is needed either.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from quadsbs.files import commit, temporary_file


class VideoRecorder:
    def __init__(self, model: mujoco.MjModel, body: int, path: Path, fps: int = 30, width: int = 640,
                 height: int = 480):
        import imageio_ffmpeg

        self.path, self.period = Path(path), 1.0 / fps
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.renderer = mujoco.Renderer(model, height, width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = body
        self.camera.distance, self.camera.elevation, self.camera.azimuth = 2.0, -20.0, 135.0
        self.tmp = temporary_file(self.path, ".mp4")  # ffmpeg writes it frame by frame
        self.writer = imageio_ffmpeg.write_frames(str(self.tmp), (width, height), fps=fps, macro_block_size=8,
                                                  output_params=["-loglevel", "error"])
        self.writer.send(None)  # start ffmpeg
        self.next_time = 0.0

    def capture(self, data: mujoco.MjData) -> None:
        """Render a frame if one is due at ``data.time``."""
        if data.time + 1e-9 < self.next_time:
            return
        self.next_time += self.period
        self.renderer.update_scene(data, self.camera)
        self.writer.send(np.ascontiguousarray(self.renderer.render()))

    def close(self) -> Path:
        """Finish the file (it appears under its name only when complete)."""
        self.renderer.close()
        return commit(self.tmp, self.path, self.writer.close)

    def discard(self) -> None:
        """Stop without a file: the episode did not finish."""
        self.renderer.close()
        try:
            self.writer.close()
        finally:
            self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        """The file on a finished episode, none on an exception."""
        if kind is None:
            self.close()
        else:
            self.discard()
