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

    def residuals(self, states: torch.Tensor, reference: torch.Tensor, forces: torch.Tensor,
                  params: torch.Tensor) -> list[torch.Tensor]:
        """Weighted residuals, each (..., K), of states (N, 12, K) against ``reference`` (N, 12), forces
        (N, 4, 3, K) and parameters (K, D)."""
        error = states - reference[:, :, None]
        yaw = torch.remainder(error[:, 8:9] + torch.pi, 2 * torch.pi) - torch.pi  # yaw wraps
        root = self.state_root_weights[None, :, None]
        # Pieces, not one concatenated tensor: a cat here makes the compiled tick slower (docs/architecture.md).
        terms = [error[:, :8] * root[:, :8], yaw * root[:, 8:9], error[:, 9:] * root[:, 9:]]
        if self.force_cost:
            terms.append(forces * self.force_root_weights[None, None, :, None])
        # Knots of a leg in swing do not change the forces; without this term they would random-walk
        # and hand a wild warm start to the leg's next stance.
        terms.append(params.T * self.knot_root_weight)
        return terms

    @staticmethod
    def total(terms: list[torch.Tensor]) -> torch.Tensor:
        """(K,) sum of the squared residuals of each sample."""
        return sum(term.square().reshape(-1, term.shape[-1]).sum(dim=0) for term in terms)

    def frequency_cost(self, frequencies: torch.Tensor) -> torch.Tensor:
        """(K,) rho (f - f_nominal)^2."""
        return self.frequency_weight * (frequencies - self.nominal_step_frequency).square()
