"""Force parametrisation of the sampling MPCs: spline knots -> feasible forces for a contact schedule.

Parameters of one sample: P knot values per force component and leg, (4, 3, P) flattened. Forces over
the horizon are the natural cubic spline through the knots, plus m g / n_stance on the vertical of each
stance leg; swing legs push nothing; then each force is made feasible (friction cone and normal force
bounds). Forces are component tensors over the samples (K,).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch
from scipy.interpolate import CubicSpline

from quadsbs.constants import GRAVITY
from quadsbs.dynamics.srbd import LegForces
from quadsbs.mpc.sampling.config import FrictionModel, SamplingConfig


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


def _onto_cone(radius: torch.Tensor, z: torch.Tensor, mu: float, f_min: float,
               f_max: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The projection of (radius, normal component) pairs onto {f_min <= f_n <= f_max, r <= mu f_n}: the
    factor on the tangential part and the new normal component.

    It lies on the cone's side or on one of the two disks that cut the cone: the cone-side candidate is the
    answer when its f_n is within bounds, otherwise the nearer of the two disk projections is. Divisions by
    constants are products with their reciprocals: vector division is slow, and these run per force.
    """
    # Onto the cone's side: radius a and height a / mu with a = mu (mu r + z) / (mu^2 + 1), or the apex.
    a = ((mu / (mu * mu + 1.0)) * (mu * radius + z)).clamp_min(0.0)
    inside = radius <= mu * z
    side_radius = torch.where(inside, radius, a)
    side_z = torch.where(inside, z, a * (1.0 / mu))
    side_ok = (side_z >= f_min) & (side_z <= f_max)
    bottom_radius = radius.clamp(max=mu * f_min)
    top_radius = radius.clamp(max=mu * f_max)
    bottom_nearer = ((radius - bottom_radius) ** 2 + (z - f_min) ** 2
                     <= (radius - top_radius) ** 2 + (z - f_max) ** 2)
    disk_radius = torch.where(bottom_nearer, bottom_radius, top_radius)
    disk_z = torch.where(bottom_nearer, f_min, f_max)
    new_radius = torch.where(side_ok, side_radius, disk_radius)
    new_z = torch.where(side_ok, side_z, disk_z)
    return new_radius / radius.clamp_min(1e-12), new_z


def project_to_friction_cone(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor, mu: float, f_min: float,
                             f_max: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Exact Euclidean projection of forces, given by their components, onto
    {f_min <= f_z <= f_max, |f_xy| <= mu f_z}. The projection keeps the horizontal direction, so it is
    computed on (radius, f_z) pairs."""
    scale, new_z = _onto_cone(torch.sqrt(x * x + y * y), z, mu, f_min, f_max)
    return x * scale, y * scale, new_z


def project_to_tilted_friction_cone(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor, normal: torch.Tensor,
                                    mu: float, f_min: float,
                                    f_max: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The same projection about the unit ``normal`` (3,) of the ground instead of world z: onto
    {f_min <= f.n <= f_max, |f - (f.n) n| <= mu f.n}."""
    nx, ny, nz = normal.unbind(0)
    f_n = nx * x + ny * y + nz * z
    tx, ty, tz = x - f_n * nx, y - f_n * ny, z - f_n * nz
    scale, new_n = _onto_cone(torch.sqrt(tx * tx + ty * ty + tz * tz), f_n, mu, f_min, f_max)
    return tx * scale + new_n * nx, ty * scale + new_n * ny, tz * scale + new_n * nz


def clip_to_friction_box(x: torch.Tensor, y: torch.Tensor, z: torch.Tensor, mu: float, f_min: float,
                         f_max: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The reference implementation's feasibility on force components: f_z clipped, then f_x and f_y each
    to +-mu f_z."""
    z = z.clamp(f_min, f_max)
    return torch.clamp(x, -mu * z, mu * z), torch.clamp(y, -mu * z, mu * z), z


class ForceSpline:
    """Knots (K, D = 4 * 3 * P) -> feasible world-frame forces over the horizon, as component tensors (K,)."""

    def __init__(self, cfg: SamplingConfig, mass: float, device: torch.device, dtype: torch.dtype):
        n, p = cfg.horizon, cfg.spline.num_knots
        self.horizon, self.num_knots, self.dim = n, p, 4 * 3 * p
        self.device, self.dtype = device, dtype
        span = (0.0, (n - 1) * cfg.dt)
        # Python floats: constants that torch.compile bakes into the kernel.
        self.step_weights = tuple(map(tuple, spline_matrix(p, np.arange(n) * cfg.dt, span).tolist()))  # (N, P)
        self.step_weight_rows = self._tensor(self.step_weights)  # the same as a tensor: read step by step in a loop
        # The same spline read one control period later: the warm start of the next tick.
        self.shift_matrix = self._tensor(spline_matrix(p, knot_times(p, n, cfg.dt) + 1.0 / cfg.solve.frequency, span))
        self.weight = mass * GRAVITY
        model = cfg.model
        self.mu, self.f_min = model.friction_coefficient, model.force_min
        self.f_max = model.force_max_ratio * mass * GRAVITY
        cone = model.friction_model == FrictionModel.cone
        self._feasible = project_to_friction_cone if cone else clip_to_friction_box

    def _tensor(self, array) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array, dtype=float), device=self.device, dtype=self.dtype)

    def knot_scale(self, horizontal_scale: float) -> torch.Tensor:
        """(D,) noise scale of each parameter: ``horizontal_scale`` on f_x and f_y knots, 1 on f_z knots."""
        scale = torch.tensor([horizontal_scale, horizontal_scale, 1.0], device=self.device, dtype=self.dtype)
        return scale[None, :, None].expand(4, 3, self.num_knots).reshape(-1)

    def feasible_about(self, normal: torch.Tensor | None):
        """The feasibility of each force: about world z, or about the ground's ``normal`` (3,)."""
        if normal is None:
            return self._feasible
        return lambda x, y, z, mu, f_min, f_max: project_to_tilted_friction_cone(x, y, z, normal, mu, f_min, f_max)

    def step_forces(self, params: torch.Tensor, contact: torch.Tensor,
                    normal: torch.Tensor | None = None) -> Iterator[LegForces]:
        """Per step the four legs' feasible forces (x, y, z), each (K,), of (K, D) parameters; ``contact``
        (N, 4) flags shared by all samples or (N, 4, K), one sequence per sample; ``normal`` (3,): the
        friction cone's axis, if not world z.

        Every force is a sum of P knots times constants, so torch.compile computes it where the rollout
        uses it and the (N, 4, 3, K) forces never exist in memory. The parameters should be stored
        samples last (``params.T`` contiguous), so that each knot's K values are read contiguously.
        """
        feasible = self.feasible_about(normal)
        knots = self.knot_rows(self.knot_groups(params))
        for weights, stance_now in zip(self.step_weights, contact.to(self.dtype).unbind(0), strict=True):
            yield self.legs_at(knots, weights, stance_now.unbind(0), feasible)

    def knot_groups(self, params: torch.Tensor) -> torch.Tensor:
        """(12, P, K) view of (K, D) parameters: the P knots of each (leg, component), leg-major."""
        return params.T.reshape(4 * 3, self.num_knots, params.shape[0])

    @staticmethod
    def knot_rows(groups: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
        """:meth:`knot_groups` as 12 tuples of P rows (K,)."""
        return [group.unbind(0) for group in groups.unbind(0)]

    def legs_at(self, knots: list[tuple[torch.Tensor, ...]], weights, stance, feasible) -> LegForces:
        """One step's four feasible leg forces (x, y, z), each (K,): ``knots`` from :meth:`knot_rows`,
        ``weights`` the step's P spline weights (floats, zeros skipped, or a (P,) tensor in a loop over the
        steps), ``stance`` 4 flags (floats or (K,)), ``feasible`` from :meth:`feasible_about`."""
        weights = weights.unbind(0) if isinstance(weights, torch.Tensor) else weights
        share = self.weight / (stance[0] + stance[1] + stance[2] + stance[3]).clamp_min(1.0)  # m g / n_stance
        legs = []
        for leg in range(4):
            x, y, z = (sum(w * knot for w, knot in zip(weights, knots[3 * leg + c], strict=True)
                           if not isinstance(w, float) or w != 0.0) for c in range(3))
            x, y, z = feasible(x, y, z + share * stance[leg], self.mu, self.f_min, self.f_max)
            legs.append((x * stance[leg], y * stance[leg], z * stance[leg]))
        return legs

    def forces(self, params: torch.Tensor, contact: torch.Tensor, normal: torch.Tensor | None = None) -> torch.Tensor:
        """(N, 4, 3, K) feasible forces of (K, D) parameters: :meth:`step_forces`' arithmetic on whole
        tensors (one product for the spline, the projection over every leg and step at once), the eager
        path's arrangement."""
        knots = self.knot_groups(params).unflatten(0, (4, 3))  # (4, 3, P, K)
        raw = torch.einsum("np,lcpk->nlck", self.step_weight_rows, knots)  # (N, 4, 3, K)
        stance = contact.to(self.dtype)
        stance = stance if stance.dim() == 3 else stance[..., None]  # (N, 4, K) or (N, 4, 1)
        share = self.weight / stance.sum(dim=1, keepdim=True).clamp_min(1.0)  # m g / n_stance
        x, y, z = self.feasible_about(normal)(raw[:, :, 0], raw[:, :, 1], raw[:, :, 2] + share * stance, self.mu,
                                               self.f_min, self.f_max)
        return torch.stack([x * stance, y * stance, z * stance], dim=2)

    def shift(self, params: torch.Tensor) -> torch.Tensor:
        """(..., D) knots of the same forces one control period later (held at the end)."""
        knots = params.reshape(*params.shape[:-1], 4, 3, self.num_knots)
        return (knots @ self.shift_matrix.T).reshape(params.shape)
