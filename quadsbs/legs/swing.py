"""Swing-foot reference: cubic splines from lift-off to touch-down, with an apex ``step_height`` above both."""

from __future__ import annotations

import numpy as np


def _cubic(p0: np.ndarray, p1: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic from p0 to p1 with zero end velocities over s in [0, 1]: value and d/ds, d2/ds2."""
    delta = p1 - p0
    return p0 + delta * (3 * s**2 - 2 * s**3), delta * (6 * s - 6 * s**2), delta * (6 - 12 * s)


def swing_reference(lift_off: np.ndarray, touch_down: np.ndarray, step_height: float, progress: np.ndarray | float,
                    swing_duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame foot position, velocity and acceleration at ``progress`` in [0, 1] of the swing.

    Horizontal motion is one cubic; the height rises on one cubic to the apex at mid-swing and falls
    on another to touch-down, so the foot lifts and lands vertically with zero velocity. Leading axes
    are legs: ``lift_off`` and ``touch_down`` (..., 3) with ``progress`` (...), all legs in one call.
    """
    s = np.clip(np.asarray(progress, dtype=float), 0.0, 1.0)[..., None]
    horizontal = _cubic(lift_off[..., :2], touch_down[..., :2], s)
    apex = np.maximum(lift_off[..., 2:], touch_down[..., 2:]) + step_height
    rising = s < 0.5
    # Each vertical half runs over half the swing, so d/ds of it carries a factor 2.
    vertical = [np.where(rising, up, down) for up, down in
                zip(_cubic(lift_off[..., 2:], apex, 2 * s), _cubic(apex, touch_down[..., 2:], 2 * s - 1), strict=True)]
    position = np.concatenate([horizontal[0], vertical[0]], axis=-1)
    velocity = np.concatenate([horizontal[1], 2 * vertical[1]], axis=-1) / swing_duration
    acceleration = np.concatenate([horizontal[2], 4 * vertical[2]], axis=-1) / swing_duration**2
    return position, velocity, acceleration
