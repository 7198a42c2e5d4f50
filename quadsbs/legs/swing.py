"""Swing-foot reference: cubic splines from lift-off to touch-down, with an apex ``step_height`` above both
(or at a given height, e.g. above the highest ground on the way)."""

from __future__ import annotations

import numpy as np

# d/ds and d2/ds2 of each axis's own parameter with respect to the swing's: the vertical halves run over
# half the swing each (parameter 2 s or 2 s - 1), so they carry factors 2 and 4.
_VELOCITY_SCALE = np.array([1.0, 1.0, 2.0])
_ACCELERATION_SCALE = np.array([1.0, 1.0, 4.0])


def _cubic(p0: np.ndarray, p1: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic from p0 to p1 with zero end velocities over s in [0, 1]: value and d/ds, d2/ds2."""
    delta = p1 - p0
    s2 = s * s  # what s**2 computes
    return p0 + delta * (3 * s2 - 2 * s**3), delta * (6 * s - 6 * s2), delta * (6 - 12 * s)


def swing_reference(lift_off: np.ndarray, touch_down: np.ndarray, step_height: float, progress: np.ndarray | float,
                    swing_duration: float, apex: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame foot position, velocity and acceleration at ``progress`` in [0, 1] of the swing.

    Horizontal motion is one cubic; the height rises on one cubic to the apex at mid-swing and falls
    on another to touch-down, so the foot lifts and lands vertically with zero velocity. Leading axes
    are legs: ``lift_off`` and ``touch_down`` (..., 3) with ``progress`` (...), all legs in one call;
    ``apex`` (...), if given, is each swing's apex height instead of ``step_height`` above the higher end.
    """
    s = np.minimum(np.maximum(np.asarray(progress, dtype=float), 0.0), 1.0)[..., None]  # np.clip: slower
    lift_z, touch_z = lift_off[..., 2:], touch_down[..., 2:]
    apex = np.maximum(lift_z, touch_z) + step_height if apex is None else np.asarray(apex, dtype=float)[..., None]
    rising = s < 0.5
    # The three axes in one cubic: x, y over s; z over the half it is in, lift-off -> apex over 2 s or
    # apex -> touch-down over 2 s - 1.
    start, end, axis_s = lift_off.astype(float), touch_down.astype(float), s.repeat(3, axis=-1)
    start[..., 2:] = np.where(rising, lift_z, apex)
    end[..., 2:] = np.where(rising, apex, touch_z)
    double = 2 * s
    axis_s[..., 2:] = np.where(rising, double, double - 1)
    position, d_ds, d2_ds2 = _cubic(start, end, axis_s)
    return position, d_ds * _VELOCITY_SCALE / swing_duration, d2_ds2 * _ACCELERATION_SCALE / swing_duration**2
