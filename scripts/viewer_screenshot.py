"""Screenshot of the live viewer (``viewer=true``), taken from the X server it draws on.

    Xvfb :99 -screen 0 1280x800x24 &  DISPLAY=:99 python scripts/viewer_screenshot.py --out docs/viewer.png

Runs an episode with MuJoCo's viewer open, grabs the screen with ``xwd`` (Debian package x11-apps) at
``--at`` seconds of simulated time, crops it to the viewer's window and writes a PNG. Prints the frames
the viewer drew. The screen is read from X rather than from GL, since the passive viewer draws in its
own thread and context.
"""

from __future__ import annotations

import argparse
import os
import subprocess
from pathlib import Path

import numpy as np


def read_xwd(raw: bytes) -> np.ndarray:
    """(height, width, 3) uint8 RGB of an XWD dump of a 24-bit colour screen (Xvfb's), 3 or 4 bytes a pixel."""
    header = np.frombuffer(raw[:100], dtype=">u4")
    header_size, width, height, byte_order = int(header[0]), int(header[4]), int(header[5]), int(header[7])
    bits_per_pixel, bytes_per_line, colours = int(header[11]), int(header[12]), int(header[19])
    if bits_per_pixel not in (24, 32):
        raise ValueError(f"expected 24 or 32 bits per pixel, got {bits_per_pixel}")
    size = bits_per_pixel // 8  # Xvfb dumped 32 bits a pixel, and 24 once a GLX window was up
    start = header_size + 12 * colours  # after the window name and the colour map
    rows = np.frombuffer(raw[start:start + bytes_per_line * height], dtype=np.uint8).reshape(height, bytes_per_line)
    pixels = rows[:, :size * width].reshape(height, width, size)
    # byte_order 0 (LSBFirst): blue, green, red (, pad) in memory.
    return pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., [size - 3, size - 2, size - 1]]


def grab_screen(display: str) -> np.ndarray:
    """The X screen as RGB, cropped to the viewer's window, which an X server without a window manager
    (Xvfb) places at the top left: up to the last row and column that differ from the background at the
    bottom-right corner (the window's own top rows may be as black as the background)."""
    raw = subprocess.run(["xwd", "-root", "-silent", "-display", display], capture_output=True, check=True).stdout
    image = read_xwd(raw)
    drawn = np.any(image != image[-1, -1], axis=2)
    if not drawn.any():
        return image
    rows, columns = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    return image[:rows[-1] + 1, :columns[-1] + 1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("viewer.png"))
    parser.add_argument("--at", type=float, default=2.0, help="simulated time of the screenshot [s]")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("overrides", nargs="*", help="quadsbs config overrides, e.g. robot=go2")
    args = parser.parse_args()
    display = os.environ.get("DISPLAY")
    if not display:
        raise SystemExit("DISPLAY is not set: start an X server (Xvfb :99 &) and export DISPLAY=:99")

    import matplotlib.image

    from quadsbs.config import load_config
    from quadsbs.experiments.episode import run_episode

    cfg = load_config([f"duration={args.duration}", *args.overrides])
    shots: list[np.ndarray] = []

    def progress(t: float) -> None:  # called once per simulated second, with the viewer open
        if not shots and t >= args.at - 0.02:
            shots.append(grab_screen(display))

    result = run_episode(cfg, progress=progress, viewer=True)
    if not shots:
        raise SystemExit(f"the episode ended at {result.sim_time:.2f} s, before the screenshot at {args.at} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(args.out, shots[0])
    print(f"viewer drew {result.viewer_frames} frames over {result.sim_time:.2f} s "
          f"({result.wall_time:.1f} s wall); screenshot {shots[0].shape[1]}x{shots[0].shape[0]} -> {args.out}")


if __name__ == "__main__":
    main()
