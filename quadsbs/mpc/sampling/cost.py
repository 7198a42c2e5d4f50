"""The sampling MPCs' cost as weighted residuals (as in MJPC): its value is the sum of their squares.

One definition serves the sampled costs and the Gauss-Newton linearisation. Residuals keep the
samples as their last dimension.
"""

from __future__ import annotations

import numpy as np
import torch

from quadsbs.mpc.sampling.config import SamplingConfig


class TrackingCost:
    """State tracking, an optional force term, a knot regulariser and, with gait adaptation,
    rho (f - f_nominal)^2 on each sample's step frequency."""

    def __init__(self, cfg: SamplingConfig, device: torch.device, dtype: torch.dtype):
        w = cfg.weights

        def tensor(values) -> torch.Tensor:
            return torch.as_tensor(np.asarray(values, dtype=float), device=device, dtype=dtype)

        # Square roots of the diagonal weights: the cost is the sum of squared weighted residuals.
        self.state_root_weights = tensor(np.sqrt(w.state()))
        self.force_root_weights = tensor(np.sqrt(w.force))
        self.force_cost = bool(np.any(np.asarray(w.force) != 0))
        self.knot_root_weight = cfg.knot_weight ** 0.5
        self.frequency_weight = cfg.frequency_weight
        self.nominal_step_frequency = tensor(cfg.nominal_step_frequency)

    def state_residuals(self, components, reference: torch.Tensor) -> list[torch.Tensor]:
        """The 12 weighted state residuals, each (..., K), of state ``components`` (12 tensors (..., K))
        against ``reference`` (..., 12): one step (``components`` (K,), ``reference`` (12,)) or all."""
        residuals = []
        for i, (component, root) in enumerate(zip(components, self.state_root_weights.unbind(0), strict=True)):
            error = component - reference[..., i, None]
            if i == 8:  # yaw wraps
                error = torch.remainder(error + torch.pi, 2 * torch.pi) - torch.pi
            residuals.append(error * root)
        return residuals

    def input_residuals(self, forces: torch.Tensor, params: torch.Tensor) -> list[torch.Tensor]:
        """Weighted residuals of forces (N, 4, 3, K), when the force term is on, and of parameters (K, D)."""
        # Knots of a leg in swing do not change the forces; without this term they would random-walk
        # and hand a wild warm start to the leg's next stance.
        terms = [params.T * self.knot_root_weight]
        if self.force_cost:
            terms.append(forces * self.force_root_weights[None, None, :, None])
        return terms

    def residuals(self, states: torch.Tensor, reference: torch.Tensor, forces: torch.Tensor,
                  params: torch.Tensor) -> list[torch.Tensor]:
        """Weighted residuals, each (..., K), of states (N, 12, K) against ``reference`` (N, 12), forces
        (N, 4, 3, K) and parameters (K, D)."""
        # Pieces, not one concatenated tensor: a cat here makes the compiled tick slower (docs/architecture.md).
        return [*self.state_residuals(states.unbind(1), reference), *self.input_residuals(forces, params)]

    @staticmethod
    def total(terms: list[torch.Tensor]) -> torch.Tensor:
        """(K,) sum of the squared residuals of each sample."""
        return sum(term.square().reshape(-1, term.shape[-1]).sum(dim=0) for term in terms)

    def frequency_cost(self, frequencies: torch.Tensor) -> torch.Tensor:
        """(K,) rho (f - f_nominal)^2."""
        return self.frequency_weight * (frequencies - self.nominal_step_frequency).square()
