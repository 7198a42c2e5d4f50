"""Blind terrain estimate: the ground as a plane through where the feet last stood.

Each foot's position is remembered while it is in stance; the plane z = h + s_x (x - x_0) + s_y (y - y_0)
is fitted through the four remembered feet by least squares and first-order filtered, its height taken
at the trunk (x_0, y_0). Like the paper's code (Quadruped-PyMPC's terrain estimator: pitch from the
feet, height from the mean foot height), but with both slopes and the height from one fit. The plane is
the feet's centres, a foot radius above the ground; what the controller needs from it is relative (the
reference height above it, footholds on it), so the offset cancels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadsbs.validation import finite, require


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
        require(finite(self.time_constant) and self.time_constant > 0, "terrain_estimate.time_constant",
                "must be positive and finite", self.time_constant)
        require(finite(self.pitch_ratio) and 0 <= self.pitch_ratio <= 1, "terrain_estimate.pitch_ratio",
                "must be within [0, 1]", self.pitch_ratio)
        require(finite(self.descent_raise) and 0 <= self.descent_raise <= 1, "terrain_estimate.descent_raise",
                "must be within [0, 1]", self.descent_raise)


@dataclass(frozen=True)
class GroundPlane:
    """z = height + slope[0] (x - origin[0]) + slope[1] (y - origin[1]), world frame [m]."""

    origin: np.ndarray  # (2,) where ``height`` is taken
    height: float
    slope: np.ndarray  # (2,) dz/dx, dz/dy

    def at(self, xy: np.ndarray) -> np.ndarray:
        """Heights of the plane at points (..., 2)."""
        return self.height + (np.asarray(xy)[..., :2] - self.origin) @ self.slope

    def normal(self) -> np.ndarray:
        """(3,) the plane's unit normal, pointing up (world)."""
        n = np.array([-self.slope[0], -self.slope[1], 1.0])
        return n / math.sqrt(float(n @ n))

    def slope_along(self, yaw: float) -> float:
        """dz/ds along the heading ``yaw`` (positive uphill)."""
        return math.cos(yaw) * self.slope[0] + math.sin(yaw) * self.slope[1]

    def tilt(self, yaw: float) -> tuple[float, float]:
        """(roll, pitch) [rad] of a trunk lying on the plane with heading ``yaw`` (ZYX Euler angles)."""
        c, s = math.cos(yaw), math.sin(yaw)
        return math.atan(-s * self.slope[0] + c * self.slope[1]), -math.atan(self.slope_along(yaw))


FLAT = GroundPlane(np.zeros(2), 0.0, np.zeros(2))


class TerrainEstimator:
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


def fit_plane(points: np.ndarray, origin: np.ndarray) -> GroundPlane:
    """The least-squares plane through points (n, 3) (feet, or the ground under the hips), its height taken
    at ``origin`` (2,); their mean height, level, if they lie on a line. The 3 x 3 normal equations by
    Cramer's rule on Python floats: this runs at the torque rate, where NumPy's small-array calls cost more
    than the arithmetic."""
    ox, oy = float(origin[0]), float(origin[1])
    n = su = sv = suu = svv = suv = sz = suz = svz = 0.0
    for x, y, z in points.tolist():
        u, v = x - ox, y - oy
        n, su, sv, sz = n + 1.0, su + u, sv + v, sz + z
        suu, svv, suv, suz, svz = suu + u * u, svv + v * v, suv + u * v, suz + u * z, svz + v * z
    # | n  su  sv  |   | h  |   | sz  |
    # | su suu suv | . | sx | = | suz |
    # | sv suv svv |   | sy |   | svz |
    minor_h = suu * svv - suv * suv
    det = n * minor_h - su * (su * svv - suv * sv) + sv * (su * suv - suu * sv)
    if abs(det) <= 1e-12 * max(n * suu * svv, 1e-12):
        return GroundPlane(np.array([ox, oy]), sz / n, np.zeros(2))
    height = (sz * minor_h - su * (suz * svv - suv * svz) + sv * (suz * suv - suu * svz)) / det
    sx = (n * (suz * svv - suv * svz) - sz * (su * svv - suv * sv) + sv * (su * svz - suz * sv)) / det
    sy = (n * (suu * svz - suz * suv) - su * (su * svz - suz * sv) + sz * (su * suv - suu * sv)) / det
    return GroundPlane(np.array([ox, oy]), height, np.array([sx, sy]))
