"""Swing-foot reference: cubic splines from lift-off to touch-down, with an apex ``step_height`` above both."""

from __future__ import annotations

import numpy as np


def _cubic(p0: np.ndarray, p1: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic from p0 to p1 with zero end velocities over s in [0, 1]: value and d/ds, d2/ds2."""
    delta = p1 - p0
    return p0 + delta * (3 * s**2 - 2 * s**3), delta * (6 * s - 6 * s**2), delta * (6 - 12 * s)


def swing_reference(lift_off: np.ndarray, touch_down: np.ndarray, step_height: float, progress: float,
                    swing_duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame foot position, velocity and acceleration at ``progress`` in [0, 1] of the swing.

    Horizontal motion is one cubic; the height rises on one cubic to the apex at mid-swing and falls
    on another to touch-down, so the foot lifts and lands vertically with zero velocity.
    """
    s = float(np.clip(progress, 0.0, 1.0))
    horizontal = _cubic(lift_off[:2], touch_down[:2], s)
    apex = np.array([max(lift_off[2], touch_down[2]) + step_height])
    # Each vertical half runs over half the swing, so d/ds of it carries a factor 2.
    vertical = _cubic(lift_off[2:], apex, 2 * s) if s < 0.5 else _cubic(apex, touch_down[2:], 2 * s - 1)
    position = np.concatenate([horizontal[0], vertical[0]])
    velocity = np.concatenate([horizontal[1], 2 * vertical[1]]) / swing_duration
    acceleration = np.concatenate([horizontal[2], 4 * vertical[2]]) / swing_duration**2
    return position, velocity, acceleration
