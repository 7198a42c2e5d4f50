"""The fast kernel of the sampling MPCs: parameters in, costs out, for one batch of samples.

``RolloutKernel.score`` is a pure function of the parameters and one small ``RolloutBatch``: feasible
forces from the spline, the batched single-rigid-body rollout, the residual cost. Every quantity in it
is a component tensor over the K samples, so the compiler turns it into one loop over the samples, in
which each sample's forces, states and residuals stay in registers; with the horizon unrolled (the
fastest) or as a loop over its steps (a graph of one step, which compiles in a fraction of the time).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch._higher_order_ops import scan

from quadsbs.dynamics.srbd import RigidBody, leg_forces, leg_wrenches, stacked_wrenches
from quadsbs.dynamics.srbd import rollout_steps as rigid_body_rollout_steps
from quadsbs.mpc.sampling.cost import TrackingCost
from quadsbs.mpc.sampling.spline import ForceSpline


class RolloutBatch(NamedTuple):
    """What one tick's rollouts start from, as tensors on the planner's device."""

    x0: torch.Tensor  # (12,) rigid-body state now
    feet: torch.Tensor  # (4, 3) world foot positions, held over the horizon
    contact: torch.Tensor  # (N, 4) bool, the contact sequence at the schedule's current step frequency
    reference: torch.Tensor  # (N, 12) desired states after each step
    phases: torch.Tensor | None  # (4,) leg phases now; with gait adaptation only
    duty_factor: float
    wrench: torch.Tensor | None = None  # (6,) estimated external wrench (world force, torque about the CoM)
    normal: torch.Tensor | None = None  # (3,) the friction cone's axis (the ground's normal), if not world z


def contact_sequences(phases: torch.Tensor, step_frequencies: torch.Tensor, duty_factor: float, horizon: int,
                      dt: float) -> torch.Tensor:
    """(horizon, 4, K) contact flags for K step frequencies (K,), all starting from the same leg phases (4,);
    samples last, as the kernel reads them.

    Each sample's stance time D_f / f_s and swing time (1 - D_f) / f_s follow from its own frequency.
    """
    steps = torch.arange(horizon, device=phases.device, dtype=phases.dtype) * dt
    advanced = phases[None, :, None] + steps[:, None, None] * step_frequencies[None, None, :]
    # The phase modulo 1 as x - floor(x), exactly torch.remainder(x, 1.0)'s floats: compiled, one rounding
    # instruction where remainder's vector form takes an fmod and two divisions, per sample, leg and step.
    return advanced - torch.floor(advanced) < duty_factor


class RolloutKernel:
    def __init__(self, body: RigidBody, spline: ForceSpline, cost: TrackingCost, horizon: int, dt: float):
        self.body, self.spline, self.cost, self.horizon, self.dt = body, spline, cost, horizon, dt

    def contact(self, batch: RolloutBatch, frequencies: torch.Tensor) -> torch.Tensor:
        """(N, 4, K) contact sequences of K step frequencies from the batch's leg phases."""
        return contact_sequences(batch.phases, frequencies, batch.duty_factor, self.horizon, self.dt)

    def step_residuals(self, params: torch.Tensor, batch: RolloutBatch, contact: torch.Tensor, fused: bool = True):
        """Per step, the weighted residuals (each (K,) or a scalar) of (K, D) parameters under ``contact``
        (N, 4) or (N, 4, K): the state's against the reference and, with the force term on, the forces'.

        ``fused``: every force as components summed leg by leg (one loop once compiled); else the eager
        arrangement, the forces as whole (N, 4, 3, K) tensors (the same arithmetic in far fewer ops)."""
        if fused:
            step_forces = list(self.spline.step_forces(params, contact, batch.normal))
            wrenches = leg_wrenches(step_forces, batch.feet)
        else:
            forces = self.spline.forces(params, contact, batch.normal)
            step_forces, wrenches = list(leg_forces(forces)), stacked_wrenches(forces, batch.feet)
        steps = rigid_body_rollout_steps(self.body, batch.x0, wrenches, self.dt, batch.wrench)
        for reference, legs, components in zip(batch.reference, step_forces, steps, strict=True):
            yield [*self.cost.state_residuals(components, reference), *self.cost.force_residuals(legs)]

    def residuals(self, params: torch.Tensor, batch: RolloutBatch, contact: torch.Tensor,
                  fused: bool = True) -> list[torch.Tensor]:
        """All weighted residuals, each (K,), of (K, D) parameters under ``contact`` (N, 4) or (N, 4, K)."""
        k = params.shape[0]
        terms = self.cost.knot_residuals(params)
        for step in self.step_residuals(params, batch, contact, fused):
            terms.extend(step)
        return [term.expand(k) for term in terms]

    def costs(self, params: torch.Tensor, batch: RolloutBatch, contact: torch.Tensor, fused: bool = True,
              loop: bool = False) -> torch.Tensor:
        """(K,) costs of (K, D) parameters under ``contact`` (N, 4) or (N, 4, K): the sum of the squares of
        :meth:`residuals`, added up step by step as the rollout goes; ``loop``: the fused arrangement as a
        loop over the horizon instead of unrolled."""
        cost = self.cost.total(self.cost.knot_residuals(params))
        if fused and loop:
            return cost + self._scanned_step_costs(params, batch, contact)
        for step in self.step_residuals(params, batch, contact, fused):
            cost = cost + self.cost.total(step)
        return cost

    def _scanned_step_costs(self, params: torch.Tensor, batch: RolloutBatch, contact: torch.Tensor) -> torch.Tensor:
        """(K,) the steps' share of :meth:`costs`, as a loop over the horizon (torch's ``scan``): the graph
        holds one step, so that its compile does not grow with the horizon (docs/architecture.md)."""
        # A view, not the input itself: AOTInductor frees a graph input handed to its loop after one step.
        knots = self.spline.knot_groups(params)
        feasible = self.spline.feasible_about(batch.normal)

        def step(carry, inputs):
            state, cost = carry
            weights, stance, reference = inputs
            legs = self.spline.legs_at(self.spline.knot_rows(knots), weights, stance.unbind(0), feasible)
            components = next(rigid_body_rollout_steps(self.body, state, leg_wrenches([legs], batch.feet), self.dt,
                                                       batch.wrench))
            cost = cost + self.cost.total([*self.cost.state_residuals(components, reference),
                                           *self.cost.force_residuals(legs)])
            # scan wants an output per step; the cost is all that is kept.
            return (torch.stack(torch.broadcast_tensors(*components)), cost), torch.zeros((), dtype=cost.dtype)

        k = params.shape[0]
        state = batch.x0[:, None].expand(12, k).contiguous()  # the carry keeps one layout from step to step
        (_, cost), _ = scan(step, (state, params.new_zeros(k)),
                            (self.spline.step_weight_rows, contact.to(params.dtype), batch.reference))
        return cost

    def score(self, params: torch.Tensor, frequencies: torch.Tensor | None, batch: RolloutBatch,
              fused: bool = True, loop: bool = False) -> torch.Tensor:
        """(K,) costs; with ``frequencies`` (K,) each sample has its own contact sequence and frequency cost."""
        if frequencies is None:
            return self.costs(params, batch, batch.contact, fused, loop)
        costs = self.costs(params, batch, self.contact(batch, frequencies), fused, loop)
        return costs + self.cost.frequency_cost(frequencies)
