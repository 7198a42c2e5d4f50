"""Gauss-Newton candidates (beyond the paper): each stratum's mean moved along the damped Gauss-Newton
direction of the cost's residuals, added among the samples, so a bad step is simply not chosen.

The residuals are linearised by finite differences over D + 1 batched rollouts per mean (no
autograd); the friction projection is part of the rollout, so an active bound gives no slope.
"""

from __future__ import annotations

import torch

from quadsbs.mpc.sampling.kernel import RolloutBatch, RolloutKernel

_PROBE = 1.0  # [N] finite-difference step: the knots are forces and the cost is close to quadratic at this scale


class GaussNewtonCandidates:
    def __init__(self, kernel: RolloutKernel, step_sizes: torch.Tensor, damping: float):
        self.kernel, self.step_sizes, self.damping = kernel, step_sizes, damping

    @property
    def count(self) -> int:
        """Candidates per stratum."""
        return self.step_sizes.shape[0]

    def normal_equations(self, means: torch.Tensor, batch: RolloutBatch, contact: torch.Tensor,
                         fused: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """(S, D, D) J^T J + lambda I and (S, D) J^T r of the residuals at each of S means (S, D);
        ``contact`` (N, 4) or (N, 4, S), one per mean; ``fused`` as the kernel takes it."""
        s, d = means.shape
        h = _PROBE
        eye = torch.eye(d, dtype=means.dtype, device=means.device)
        probes = means[:, None, :] + torch.cat([means.new_zeros(1, d), h * eye])
        if contact.dim() == 3:
            contact = contact.repeat_interleave(d + 1, dim=-1)
        terms = self.kernel.residuals(probes.reshape(-1, d), batch, contact, fused)
        r = torch.stack(terms).T.reshape(s, d + 1, -1)
        jacobian = (r[:, 1:] - r[:, :1]) / h  # (S, D, R): row i is d r / d knot i
        hessian = jacobian @ jacobian.transpose(1, 2) + self.damping * eye
        return hessian, (jacobian @ r[:, 0, :, None])[..., 0]

    def candidates(self, means: torch.Tensor, hessian: torch.Tensor, gradient: torch.Tensor) -> torch.Tensor:
        """(S, L, D) the means (S, D) plus each of L step sizes times their Gauss-Newton direction
        -(J^T J + lambda I)^-1 J^T r, from :meth:`normal_equations` (compiled, or not)."""
        # Eager: a solve is no kernel to fuse. A stratum whose system is singular or not finite (a rollout
        # that blew up) gets no step: its candidates are its mean, and the tick goes on.
        solution, info = torch.linalg.solve_ex(hessian, gradient)
        usable = (info == 0) & torch.isfinite(solution).all(dim=-1)
        directions = torch.where(usable[:, None], -solution, torch.zeros_like(solution))
        return means[:, None] + self.step_sizes[None, :, None] * directions[:, None]
