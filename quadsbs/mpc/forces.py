"""Force parametrisation and feasibility for the sampling MPCs (batched, PyTorch)."""

from __future__ import annotations

import numpy as np
import torch
from scipy.interpolate import CubicSpline


def knot_times(num_knots: int, horizon: int, dt: float) -> np.ndarray:
    """Knot times spread evenly over the horizon's steps, first and last step included."""
    return np.linspace(0.0, (horizon - 1) * dt, num_knots)


def spline_matrix(num_knots: int, times: np.ndarray, knot_span: tuple[float, float]) -> np.ndarray:
    """(len(times), num_knots) W such that W @ knots is the natural cubic spline through the knots at ``times``.

    The spline is linear in its knot values, so evaluating it for K samples is one matrix product.
    Times outside the knot span hold the end value (no extrapolation of the cubic).
    """
    knots = np.linspace(*knot_span, num_knots)
    if num_knots == 1:
        return np.ones((len(times), 1))
    if num_knots == 2:
        s = np.clip((times - knots[0]) / (knots[1] - knots[0]), 0.0, 1.0)
        return np.stack([1 - s, s], axis=1)
    spline = CubicSpline(knots, np.eye(num_knots), bc_type="natural")
    return spline(np.clip(times, knots[0], knots[-1]))


def project_to_friction_cone(forces: torch.Tensor, mu: float, f_min: float, f_max: float,
                             dim: int = -1) -> torch.Tensor:
    """Exact Euclidean projection of forces (x, y, z along ``dim``) onto {f_min <= f_z <= f_max, |f_xy| <= mu f_z}.

    The projection keeps the horizontal direction, so it is computed on (radius, f_z) pairs. It lies on
    the cone's side or on one of the two disks that cut the cone: the cone-side candidate is the answer
    when its f_z is within bounds, otherwise the nearer of the two disk projections is.
    """
    x, y, z = forces.unbind(dim)
    radius = torch.sqrt(x * x + y * y)
    # Onto the cone's side: radius a and height a / mu with a = mu (mu r + z) / (mu^2 + 1), or the apex.
    a = (mu * (mu * radius + z) / (mu * mu + 1.0)).clamp_min(0.0)
    inside = radius <= mu * z
    side_radius = torch.where(inside, radius, a)
    side_z = torch.where(inside, z, a / mu)
    side_ok = (side_z >= f_min) & (side_z <= f_max)
    bottom_radius = radius.clamp(max=mu * f_min)
    top_radius = radius.clamp(max=mu * f_max)
    bottom_nearer = ((radius - bottom_radius) ** 2 + (z - f_min) ** 2
                     <= (radius - top_radius) ** 2 + (z - f_max) ** 2)
    disk_radius = torch.where(bottom_nearer, bottom_radius, top_radius)
    disk_z = torch.where(bottom_nearer, f_min, f_max)
    new_radius = torch.where(side_ok, side_radius, disk_radius)
    new_z = torch.where(side_ok, side_z, disk_z)
    scale = new_radius / radius.clamp_min(1e-12)
    return torch.stack([x * scale, y * scale, new_z], dim=dim)


def clip_to_friction_box(forces: torch.Tensor, mu: float, f_min: float, f_max: float, dim: int = -1) -> torch.Tensor:
    """The reference implementation's feasibility: f_z clipped, then f_x and f_y each to +-mu f_z."""
    x, y, z = forces.unbind(dim)
    z = z.clamp(f_min, f_max)
    return torch.stack([torch.clamp(x, -mu * z, mu * z), torch.clamp(y, -mu * z, mu * z), z], dim=dim)
