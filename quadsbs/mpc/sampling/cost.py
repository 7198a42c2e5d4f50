"""The sampling MPCs' cost as weighted residuals (as in MJPC): its value is the sum of their squares.

One definition serves the sampled costs and the Gauss-Newton linearisation. Residuals are component
tensors over the samples (K,).
"""

from __future__ import annotations

import numpy as np
import torch

from quadsbs.dynamics.srbd import LegForces
from quadsbs.mpc.sampling.config import SamplingConfig


class TrackingCost:
    """State tracking, an optional force term, a knot regulariser and, with gait adaptation,
    rho (f - f_nominal)^2 on each sample's step frequency."""

    def __init__(self, cfg: SamplingConfig, device: torch.device, dtype: torch.dtype):
        w = cfg.weights

        def tensor(values) -> torch.Tensor:
            return torch.as_tensor(np.asarray(values, dtype=float), device=device, dtype=dtype)

        # Square roots of the diagonal weights, as Python floats (constants of the compiled kernel): the
        # cost is the sum of squared weighted residuals.
        self.state_root_weights = tuple(np.sqrt(np.asarray(w.state(), dtype=float)).tolist())
        self.force_root_weights = tuple(np.sqrt(np.asarray(w.force, dtype=float)).tolist())
        self.force_cost = bool(np.any(np.asarray(w.force) != 0))
        self.knot_root_weight = cfg.spline.knot_weight ** 0.5
        self.frequency_weight = cfg.gait_adaptation.weight
        self.nominal_step_frequency = tensor(cfg.gait_adaptation.nominal)

    def state_residuals(self, components, reference: torch.Tensor) -> list[torch.Tensor]:
        """The weighted state residuals, each (K,), of one step's state ``components`` (12 tensors (K,))
        against ``reference`` (12,); components of weight zero have none."""
        residuals = []
        for i, (component, root) in enumerate(zip(components, self.state_root_weights, strict=True)):
            if root == 0.0:
                continue
            error = component - reference[i]
            if i == 8:  # yaw wraps
                error = torch.remainder(error + torch.pi, 2 * torch.pi) - torch.pi
            residuals.append(error * root)
        return residuals

    def force_residuals(self, legs: LegForces) -> list[torch.Tensor]:
        """Weighted residuals of one step's four leg forces (x, y, z), when the force term is on."""
        if not self.force_cost:
            return []
        return [component * root for leg in legs for component, root in zip(leg, self.force_root_weights, strict=True)]

    def knot_residuals(self, params: torch.Tensor) -> list[torch.Tensor]:
        """The D weighted knot residuals, each (K,), of (K, D) parameters."""
        # Knots of a leg in swing do not change the forces; without this term they would random-walk
        # and hand a wild warm start to the leg's next stance.
        return [row * self.knot_root_weight for row in params.T.unbind(0)]

    @staticmethod
    def total(terms: list[torch.Tensor]) -> torch.Tensor:
        """(K,) sum of the squared residuals (each (K,) or a scalar)."""
        return sum(term.square() for term in terms)

    def frequency_cost(self, frequencies: torch.Tensor) -> torch.Tensor:
        """(K,) rho (f - f_nominal)^2."""
        return self.frequency_weight * (frequencies - self.nominal_step_frequency).square()
