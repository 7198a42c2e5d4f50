"""Sampling MPC (the paper's sections III-IV): K force-spline samples rolled out through the batched
single-rigid-body model, scored by a quadratic tracking cost, and the sampling distribution updated
once per tick, warm-started from the previous tick's solution shifted by one control period.

Parameters of one sample: P knot values per force component and leg, (4, 3, P) flattened. Forces over
the horizon are the natural cubic spline through the knots, plus m g / n_stance on the vertical of
each stance leg; swing legs push nothing; then each force is made feasible (friction cone and normal
force bounds).

Gait adaptation adds a step frequency theta_1 per sample, which sets that sample's contact sequence,
and the cost rho (f - f_nominal)^2. With a discrete frequency set the samples are split evenly over
the set and each frequency keeps its own warm-started force mean: a force plan tuned to one contact
sequence is a poor start for another (measured under the lateral push: the 1.3 Hz plan scored 3x worse
at 2.0 Hz than a plan made for 2.0 Hz), so a single shared mean never let a new frequency win.
The chosen frequency is the best sample's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from quadsbs.config import ControllerConfig
from quadsbs.dynamics.srbd import RigidBody, derivative_from_wrench, wrench_map
from quadsbs.gait import batched_contact_sequence
from quadsbs.mpc.base import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.mpc.forces import clip_to_friction_box, knot_times, project_to_friction_cone, spline_matrix
from quadsbs.mpc.optimizers import OPTIMIZERS, SamplingOptimizer
from quadsbs.robots.description import GRAVITY


class SamplingMPC(PredictiveController):
    def __init__(self, cfg: ControllerConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
                 dtype: str = "float32", seed: int = 0):
        super().__init__(mass)
        self.cfg = cfg
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.body = RigidBody.create(mass, body_inertia, self.device, self.dtype)
        n, p = cfg.horizon, cfg.num_knots
        span = (0.0, (n - 1) * cfg.dt)
        steps = np.arange(n) * cfg.dt
        self.spline = self._tensor(spline_matrix(p, steps, span))  # (N, P)
        self.shift = self._tensor(spline_matrix(p, knot_times(p, n, cfg.dt) + 1.0 / cfg.frequency, span))
        w = cfg.weights
        self.state_weights = self._tensor(np.concatenate([w.position, w.velocity, w.orientation, w.angular_rate]))
        self.force_weights = self._tensor(w.force)
        scale = torch.tensor([cfg.horizontal_scale, cfg.horizontal_scale, 1.0], device=self.device,
                             dtype=self.dtype)
        scale = scale[None, :, None].expand(4, 3, p).reshape(-1)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self._feasible = project_to_friction_cone if cfg.friction_model == "cone" else clip_to_friction_box
        self.frequency_set = self._tensor(cfg.step_frequencies)
        self.nominal = self._tensor(cfg.nominal_step_frequency)
        self.step_frequency = self.nominal.clone()  # theta_1 of the current solution
        # One optimizer per stratum of samples: per frequency of a discrete set, else a single one.
        strata = len(cfg.step_frequencies) if cfg.gait_adaptation and cfg.frequency_sampling == "discrete" else 1
        stratum_cfg = dataclasses.replace(cfg, num_samples=cfg.num_samples // strata)
        self.optimizers = [OPTIMIZERS[cfg.name](stratum_cfg, 4 * 3 * p, self.device, self.dtype)
                           for _ in range(strata)]
        for optimizer in self.optimizers:
            optimizer.scale = scale.clone()
        self._current = 0  # index of the stratum whose mean is the current solution
        # Compiled once per shape (K, N and the contact layout are fixed per controller); later ticks reuse it.
        self._costs = torch.compile(self._rollout_costs, dynamic=False) if cfg.compile else self._rollout_costs

    def _rollout_costs(self, params: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                       reference: torch.Tensor) -> torch.Tensor:
        return self.rollout(params, x0, feet, contact, reference)[0]

    @property
    def optimizer(self) -> SamplingOptimizer:
        """The optimizer holding the current solution."""
        return self.optimizers[self._current]

    def sample_frequencies(self) -> torch.Tensor:
        """(K,) step frequencies of a continuous range: sample 0 keeps the current one, the rest uniform."""
        k = self.optimizers[0].cfg.num_samples
        low, high = self.frequency_set.min(), self.frequency_set.max()
        frequencies = low + (high - low) * torch.rand(k, generator=self.generator, device=self.device,
                                                      dtype=self.dtype)
        frequencies[0] = self.step_frequency
        return frequencies

    def _tensor(self, array) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array, dtype=float), device=self.device, dtype=self.dtype)

    def reset(self) -> None:
        for optimizer in self.optimizers:
            optimizer.reset()
        self.step_frequency = self.nominal.clone()
        self._current = 0

    def forces(self, params: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
        """(K, N, 4, 3) feasible world-frame forces of (K, D) parameters; ``contact`` is (N, 4) or (K, N, 4)."""
        knots = params.reshape(-1, 4, 3, self.cfg.num_knots)
        forces = torch.einsum("np,klcp->knlc", self.spline, knots)
        stance = contact.to(self.dtype)
        share = self.mass * GRAVITY / stance.sum(dim=-1, keepdim=True).clamp_min(1.0)  # m g / n_stance
        forces = forces + torch.nn.functional.pad((share * stance).unsqueeze(-1), (2, 0))
        f_max = self.cfg.force_max_ratio * self.mass * GRAVITY
        forces = self._feasible(forces, self.cfg.friction_coefficient, self.cfg.force_min, f_max)
        return forces * stance.unsqueeze(-1)

    def rollout(self, params: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                reference: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Costs (K,) and forces (K, N, 4, 3) of (K, D) parameters from state ``x0`` (12,).

        ``reference`` (N, 12) holds the desired state after each step. No loop runs over samples.
        """
        forces = self.forces(params, contact)
        wrench = forces.flatten(-2) @ wrench_map(feet)  # (K, N, 6): swing forces are already zero
        k_samples, dt, w = params.shape[0], self.cfg.dt, self.state_weights
        position, velocity, euler, rate = (part.expand(k_samples, 3) for part in x0.split(3))
        cost = torch.zeros(k_samples, device=self.device, dtype=self.dtype)
        for k in range(self.cfg.horizon):
            d_position, d_velocity, d_euler, d_rate = derivative_from_wrench(
                self.body, position, velocity, euler, rate, wrench[:, k, :3], wrench[:, k, 3:])
            position, velocity = position + dt * d_position, velocity + dt * d_velocity
            euler, rate = euler + dt * d_euler, rate + dt * d_rate
            ref = reference[k]
            euler_error = euler - ref[6:9]
            yaw_error = torch.remainder(euler_error[:, 2:] + torch.pi, 2 * torch.pi) - torch.pi  # yaw wraps
            error = torch.cat([position - ref[0:3], velocity - ref[3:6], euler_error[:, :2], yaw_error,
                               rate - ref[9:12]], dim=1)
            cost = cost + (error.square() * w).sum(dim=1)
        cost = cost + (forces * forces).sum(dim=(1, 2)) @ self.force_weights
        # Knots of a leg in swing do not change the forces; without this term they would random-walk
        # and hand a wild warm start to the leg's next stance.
        cost = cost + self.cfg.knot_weight * (params * params).sum(dim=1)
        return cost, forces

    def _frequencies(self) -> torch.Tensor:
        """(K,) step frequency of every sample, stratum after stratum."""
        if len(self.optimizers) > 1:
            per_stratum = self.optimizers[0].cfg.num_samples
            return self.frequency_set.repeat_interleave(per_stratum)
        return self.sample_frequencies()

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        cfg = self.cfg
        x0 = self._tensor(problem.state.as_vector())
        feet = self._tensor(problem.foot_positions)
        contact = torch.as_tensor(np.asarray(problem.contact_sequence[: cfg.horizon]), device=self.device)
        reference = self._tensor(reference_states(problem.reference, cfg.horizon, cfg.dt))
        adapt = cfg.gait_adaptation
        if adapt:
            if problem.gait_phases is None or problem.duty_factor is None:
                raise ValueError("gait adaptation needs the gait phases and duty factor in the MPC problem")
            phases = self._tensor(problem.gait_phases)
        for optimizer in self.optimizers:
            optimizer.start_tick()
        for _ in range(cfg.iterations):
            samples = torch.cat([optimizer.sample(self.generator) for optimizer in self.optimizers])
            if adapt:
                frequencies = self._frequencies()
                contact = batched_contact_sequence(phases, frequencies, problem.duty_factor, cfg.horizon, cfg.dt)
            costs = self._costs(samples, x0, feet, contact, reference)
            if adapt:
                costs = costs + cfg.frequency_weight * (frequencies - self.nominal).square()
            for optimizer, stratum_samples, stratum_costs in zip(
                    self.optimizers, samples.chunk(len(self.optimizers)), costs.chunk(len(self.optimizers)),
                    strict=True):
                optimizer.update(stratum_samples, stratum_costs)
            if adapt:
                best = torch.argmin(costs)
                if len(self.optimizers) > 1:
                    self._current = best // self.optimizers[0].cfg.num_samples  # stays a tensor: no sync
                    self.step_frequency = self.frequency_set[self._current]
                else:
                    self.step_frequency = self.optimizer.last_weights @ frequencies
        if adapt:
            contact = batched_contact_sequence(phases, self.step_frequency.reshape(1), problem.duty_factor,
                                               cfg.horizon, cfg.dt)[0]
        plan = self.forces(self._current_mean()[None], contact)[0]
        # Warm start: the next tick's horizon starts one control period later.
        for optimizer in self.optimizers:
            knots = optimizer.mean.reshape(4, 3, cfg.num_knots)
            optimizer.mean = (knots @ self.shift.T).reshape(-1)
        # One host-device transfer per tick: the forces, with the chosen step frequency appended.
        host = torch.cat([plan.reshape(-1), self.step_frequency.reshape(1)]).cpu().numpy().astype(float)
        plan = host[:-1].reshape(cfg.horizon, 4, 3)
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status="ok", force_plan=plan,
                           step_frequency=float(host[-1]) if adapt else None)

    def _current_mean(self) -> torch.Tensor:
        if len(self.optimizers) == 1:
            return self.optimizers[0].mean
        return torch.stack([optimizer.mean for optimizer in self.optimizers])[self._current]
