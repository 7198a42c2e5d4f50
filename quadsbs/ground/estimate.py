"""Blind ground estimate: the ground as a plane through where the feet last stood.

Each foot's position is remembered while it is in stance; the plane z = h + s_x (x - x_0) + s_y (y - y_0)
is fitted through the four remembered feet by least squares and first-order filtered, its height taken
at the trunk (x_0, y_0). Like the paper's code (Quadruped-PyMPC's terrain estimator: pitch from the
feet, height from the mean foot height), but with both slopes and the height from one fit. The plane is
the feet's centres, a foot radius above the ground; what the controller needs from it is relative (the
reference height above it, footholds on it), so the offset cancels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadsbs.plane import GroundPlane, fit_plane
from quadsbs.validation import finite, positive, require


@dataclass
class TerrainEstimateConfig:
    """``terrain_estimate``: the blind ground estimate of the locomotion controller."""

    enabled: bool = True
    time_constant: float = 0.1  # [s] of the first-order filter on the fitted plane
    follow_roll: bool = False  # tilt the trunk's reference with the ground's roll too (pitch always)
    # Of the ground's pitch the trunk's reference takes: below 1 the trunk stays more level than stairs
    # (pitched with 26 deg stairs down, the shanks slope with it and scrape the edges).
    pitch_ratio: float = 1.0
    # Stepping down, the trunk rises by this share of the nominal height per unit of the ground's downward
    # slope along the heading (up to a slope of 1/2): each shank then slopes down to its foot steeply enough
    # to pass over the edge the foot has just stepped off (docs/results_terrain.md, stairs down).
    descent_raise: float = 0.3

    def __post_init__(self) -> None:
        positive(self, "terrain_estimate", "time_constant")
        require(finite(self.pitch_ratio) and 0 <= self.pitch_ratio <= 1, "terrain_estimate.pitch_ratio",
                "must be within [0, 1]", self.pitch_ratio)
        require(finite(self.descent_raise) and 0 <= self.descent_raise <= 1, "terrain_estimate.descent_raise",
                "must be within [0, 1]", self.descent_raise)


class GroundEstimator:
    def __init__(self, cfg: TerrainEstimateConfig):
        self.cfg = cfg
        self.reset()

    def reset(self) -> None:
        self._feet: np.ndarray | None = None  # (4, 3) each foot's last stance position
        self.plane: GroundPlane | None = None

    def update(self, foot_positions: np.ndarray, contact: np.ndarray, base_xy: np.ndarray,
               elapsed: float) -> GroundPlane:
        """Take the feet (4, 3, world) and which are in stance; returns the filtered plane at ``base_xy``."""
        if self._feet is None:
            self._feet = foot_positions.copy()
        np.copyto(self._feet, foot_positions, where=contact[:, None])
        fitted = fit_plane(self._feet, base_xy)
        if self.plane is None:
            self.plane = fitted
        else:
            gain = min(elapsed / self.cfg.time_constant, 1.0)
            previous = float(self.plane.at(base_xy))
            self.plane = GroundPlane(base_xy.copy(), previous + gain * (fitted.height - previous),
                                     self.plane.slope + gain * (fitted.slope - self.plane.slope))
        return self.plane
