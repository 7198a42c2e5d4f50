"""Foothold reference, the paper's eq. (4): p_f = p_hip + (T_st / 2) v_ref + sqrt(z / g) (v - v_ref)."""

from __future__ import annotations

import math

import numpy as np

from quadsbs.constants import GRAVITY


def foothold_reference(base_position: np.ndarray, yaw: float, nominal_feet_body: np.ndarray,
                       stance_duration: float, velocity_reference: np.ndarray, velocity: np.ndarray,
                       com_height: float, max_capture_offset: float = 0.05,
                       max_step_offset: float = 0.3) -> np.ndarray:
    """(4, 2) world x, y touch-down targets.

    ``nominal_feet_body`` (4, 2): each foot under its hip in the body frame, lateral offset included
    (the p_hip of eq. 4). ``velocity_reference`` and ``velocity`` (2,) are world-frame horizontal
    velocities; ``velocity`` is a moving average, so the capture-point term reacts to pushes, not to
    the oscillation within a step. Both offsets are clipped so a bad estimate cannot throw a leg far.
    """
    if not math.isfinite(stance_duration):  # a standing gait never steps
        stance_duration = 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    hips = base_position[None, :2] + nominal_feet_body @ np.array([[c, -s], [s, c]]).T
    # np.clip is slower at 500 Hz than its minimum(maximum(...)).
    step = np.minimum(np.maximum(0.5 * stance_duration * velocity_reference, -max_step_offset), max_step_offset)
    capture = np.minimum(np.maximum(math.sqrt(max(com_height, 0.0) / GRAVITY) * (velocity - velocity_reference),
                                    -max_capture_offset), max_capture_offset)
    return hips + step + capture
