"""A plane of ground, z = h + s_x (x - x_0) + s_y (y - y_0), and the least-squares fit of one through points:
the geometry the simulator (the local ground under the trunk) and the controller (its ground estimate, the
footholds on it, the reference's tilt) share."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
