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

Beyond the paper, ``gauss_newton_steps`` adds candidates to each stratum's samples: the mean moved along
the Gauss-Newton direction of the cost's residuals, linearised by finite differences over D + 1
rollouts (docs/architecture.md: under a sustained push one iteration of 10,000 samples lags the optimum
of its own cost far behind, and this candidate closes most of that gap).

Speed: inside a tick, tensors keep the samples as their last dimension, so each operation runs over
contiguous K-vectors. With ``compile=true`` one torch.compile'd function draws the samples (a counter
hash, see ``noise.py``) and another builds and projects the forces, rolls out and scores them, chunk
after chunk of samples so that the working set stays in cache; the optimizer update and the warm start
stay eager (a few small ops). The eager path runs the same code.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from quadsbs.config import ControllerConfig
from quadsbs.dynamics.srbd import RigidBody
from quadsbs.dynamics.srbd import rollout as rigid_body_rollout
from quadsbs.gait import batched_contact_sequence
from quadsbs.mpc.base import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.mpc.forces import clip_to_friction_box, knot_times, project_to_friction_cone, spline_matrix
from quadsbs.mpc.noise import NoiseSource, NoiseStream
from quadsbs.mpc.optimizers import OPTIMIZERS, SamplingOptimizer
from quadsbs.robots.description import GRAVITY


class SamplingMPC(PredictiveController):
    def __init__(self, cfg: ControllerConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
                 dtype: str = "float32", seed: int = 0):
        super().__init__(mass)
        self.cfg = cfg
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.body = RigidBody.create(mass, body_inertia)
        n, p = cfg.horizon, cfg.num_knots
        span = (0.0, (n - 1) * cfg.dt)
        steps = np.arange(n) * cfg.dt
        self.spline = self._tensor(spline_matrix(p, steps, span))  # (N, P)
        self.shift = self._tensor(spline_matrix(p, knot_times(p, n, cfg.dt) + 1.0 / cfg.frequency, span))
        w = cfg.weights
        # Square roots of the diagonal weights: the cost is the sum of squared weighted residuals.
        self.state_root_weights = self._tensor(np.sqrt(np.concatenate([w.position, w.velocity, w.orientation,
                                                                       w.angular_rate])))
        self.force_root_weights = self._tensor(np.sqrt(w.force))
        self._force_cost = bool(np.any(np.asarray(w.force) != 0))  # off in the sampling configs
        scale = torch.tensor([cfg.horizontal_scale, cfg.horizontal_scale, 1.0], device=self.device,
                             dtype=self.dtype)
        scale = scale[None, :, None].expand(4, 3, p).reshape(-1)
        self.noise = NoiseSource(seed, self.device)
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
        chunk = cfg.rollout_chunk or max(131072 // cfg.horizon, 1)
        chunks = -(-cfg.num_samples // chunk)
        self._chunk = -(-cfg.num_samples // chunks)  # equal chunks; the last one is padded
        # Compiled once per shape (K, chunk, N and the contact layout are fixed); later ticks reuse them.
        # cpp_wrapper: the code between kernels is C++, not Python (measured at 10k x 12: median 5.0-5.7
        # against 5.9-6.3 ms, p90 5.4-6.4 against 10.4-10.8 ms; one-time compile ~60 s longer, cached).
        compiled = ((lambda f: torch.compile(f, dynamic=False, options={"cpp_wrapper": True})) if cfg.compile
                    else (lambda f: f))
        self._draw, self._score, self._plan = compiled(self.draw), compiled(self.score), compiled(self.plan)
        self._normal_equations = compiled(self.normal_equations)
        self.gauss_newton_step_sizes = self._tensor(cfg.gauss_newton_steps)

    @property
    def optimizer(self) -> SamplingOptimizer:
        """The optimizer holding the current solution."""
        return self.optimizers[self._current]

    def _tensor(self, array) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array, dtype=float), device=self.device, dtype=self.dtype)

    def reseed(self, seed: int) -> None:
        self.noise = NoiseSource(seed, self.device)

    def reset(self) -> None:
        for optimizer in self.optimizers:
            optimizer.reset()
        self.noise.reset()
        self.step_frequency = self.nominal.clone()
        self._current = 0

    def _forces(self, params: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
        """(N, 4, 3, K) feasible world-frame forces of (K, D) parameters; ``contact`` is (N, 4) or (K, N, 4)."""
        p = self.cfg.num_knots
        knots = params.T.reshape(4 * 3, p, -1).transpose(0, 1).reshape(p, -1)  # (P, 4 * 3 * K)
        # One matmul (N, P) @ (P, 4 * 3 * K). Written as a sum of P broadcast products for inductor to
        # fuse, the tick took 11 ms instead of 4 (strided reads of the knots).
        forces = (self.spline @ knots).reshape(self.cfg.horizon, 4, 3, -1)
        stance = contact.to(self.dtype)
        stance = stance.permute(1, 2, 0) if stance.dim() == 3 else stance.unsqueeze(-1)  # (N, 4, K or 1)
        share = self.mass * GRAVITY / stance.sum(dim=1, keepdim=True).clamp_min(1.0)  # m g / n_stance
        x, y, z = forces.unbind(2)
        forces = torch.stack([x, y, z + share * stance], dim=2)
        f_max = self.cfg.force_max_ratio * self.mass * GRAVITY
        forces = self._feasible(forces, self.cfg.friction_coefficient, self.cfg.force_min, f_max, dim=2)
        return forces * stance.unsqueeze(2)

    def forces(self, params: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
        """(K, N, 4, 3) feasible world-frame forces of (K, D) parameters; ``contact`` is (N, 4) or (K, N, 4)."""
        return self._forces(params, contact).permute(3, 0, 1, 2)

    def residuals(self, params: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                  reference: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        """Weighted residuals whose squares sum to the cost, each (..., K), and forces (N, 4, 3, K).

        ``reference`` (N, 12) holds the desired state after each step. No loop runs over samples.
        """
        forces = self._forces(params, contact)
        states = rigid_body_rollout(self.body, x0, forces, feet, self.cfg.dt)  # (N, 12, K)
        error = states - reference[:, :, None]
        yaw = torch.remainder(error[:, 8:9] + torch.pi, 2 * torch.pi) - torch.pi  # yaw wraps
        root = self.state_root_weights[None, :, None]
        # Pieces, not one concatenated tensor: a cat here made the compiled tick 60 % slower (measured).
        terms = [error[:, :8] * root[:, :8], yaw * root[:, 8:9], error[:, 9:] * root[:, 9:]]
        if self._force_cost:
            terms.append(forces * self.force_root_weights[None, None, :, None])
        # Knots of a leg in swing do not change the forces; without this term they would random-walk
        # and hand a wild warm start to the leg's next stance.
        terms.append(params.T * self.cfg.knot_weight ** 0.5)
        return terms, forces

    def rollout(self, params: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                reference: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Costs (K,) and forces (K, N, 4, 3) of (K, D) parameters from state ``x0`` (12,)."""
        terms, forces = self.residuals(params, x0, feet, contact, reference)
        cost = sum(term.square().reshape(-1, term.shape[-1]).sum(dim=0) for term in terms)
        return cost, forces.permute(3, 0, 1, 2)

    def gauss_newton_directions(self, means: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor,
                                contact: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
        """(S, D) Gauss-Newton steps from S means (S, D); ``contact`` (N, 4) or (S, N, 4), one per mean.

        The residuals are linearised by finite differences over D + 1 batched rollouts per mean (no
        autograd), then (J^T J + lambda I) delta = -J^T r; the projection onto the friction cone is part
        of the rollout, so a bound that is active gives no slope. Used as candidates among the samples,
        so a bad step is simply not chosen.
        """
        hessian, gradient = self._normal_equations(means, x0, feet, contact, reference)
        return -torch.linalg.solve(hessian, gradient)  # eager: inductor's C++ wrapper has no solve

    def normal_equations(self, means: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                         reference: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(S, D, D) J^T J + lambda I and (S, D) J^T r of the residuals at each of S means."""
        s, d = means.shape
        h = 1.0  # [N] the knots are forces; the cost is close to quadratic at this scale
        eye = torch.eye(d, dtype=means.dtype, device=means.device)
        probes = means[:, None, :] + torch.cat([means.new_zeros(1, d), h * eye])
        if contact.dim() == 3:
            contact = contact.repeat_interleave(d + 1, dim=0)
        terms, _ = self.residuals(probes.reshape(-1, d), x0, feet, contact, reference)
        r = torch.cat([term.reshape(-1, term.shape[-1]) for term in terms]).T.reshape(s, d + 1, -1)
        jacobian = (r[:, 1:] - r[:, :1]) / h  # (S, D, R): row i is d r / d knot i
        hessian = jacobian @ jacobian.transpose(1, 2) + self.cfg.gauss_newton_damping * eye
        return hessian, (jacobian @ r[:, 0, :, None])[..., 0]

    def sample_frequencies(self, noise: NoiseStream) -> torch.Tensor:
        """(K,) step frequencies: per stratum of a discrete set, or a continuous range (the mean, sample 0,
        and its Gauss-Newton candidates keep the current frequency, the rest uniform)."""
        if len(self.optimizers) > 1:
            return self.frequency_set.repeat_interleave(self.optimizers[0].cfg.num_samples)
        low, high = self.frequency_set.min(), self.frequency_set.max()
        frequencies = low + (high - low) * noise.uniform((self.cfg.num_samples,), self.dtype)
        frequencies[:1 + len(self.cfg.gauss_newton_steps)] = self.step_frequency
        return frequencies

    def draw(self, key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """One iteration's samples (K, D) and, with gait adaptation, their step frequencies (K,)."""
        noise = NoiseStream(key)
        samples = torch.cat([optimizer.sample(noise) for optimizer in self.optimizers])
        frequencies = self.sample_frequencies(noise) if self.cfg.gait_adaptation else None
        return samples, frequencies

    def score(self, samples: torch.Tensor, frequencies: torch.Tensor | None, x0: torch.Tensor, feet: torch.Tensor,
              contact: torch.Tensor, reference: torch.Tensor, phases: torch.Tensor | None,
              duty_factor: float | None) -> torch.Tensor:
        """Costs of a chunk of samples, with each sample's contact sequence under gait adaptation."""
        if frequencies is None:
            return self.rollout(samples, x0, feet, contact, reference)[0]
        contact = batched_contact_sequence(phases, frequencies, duty_factor, self.cfg.horizon, self.cfg.dt)
        costs = self.rollout(samples, x0, feet, contact, reference)[0]
        return costs + self.cfg.frequency_weight * (frequencies - self.nominal).square()

    def evaluate(self, key: torch.Tensor, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor,
                 reference: torch.Tensor, phases: torch.Tensor | None, duty_factor: float | None,
                 candidates: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """One iteration's samples (K, D), their costs (K,) and, with gait adaptation, step frequencies (K,).

        ``candidates`` (S, L, D), one row per stratum: they replace samples 1..L of their stratum (sample
        0 stays the mean; ``sample_frequencies`` gives them the mean's step frequency).
        """
        samples, frequencies = self._draw(key)
        if candidates is not None:
            strata, count = candidates.shape[:2]
            samples.view(strata, -1, samples.shape[1])[:, 1:1 + count] = candidates
        k, size = samples.shape[0], self._chunk
        costs = []
        for start in range(0, k, size):
            chunk = samples[start:start + size]
            chunk_frequencies = None if frequencies is None else frequencies[start:start + size]
            padding = size - chunk.shape[0]  # the last chunk is topped up with the first samples (same shape)
            if padding:
                chunk = torch.cat([chunk, samples[:padding]])
                if chunk_frequencies is not None:
                    chunk_frequencies = torch.cat([chunk_frequencies, frequencies[:padding]])
            costs.append(self._score(chunk, chunk_frequencies, x0, feet, contact, reference, phases, duty_factor))
        return samples, torch.cat(costs)[:k], frequencies

    def _candidates(self, x0: torch.Tensor, feet: torch.Tensor, contact: torch.Tensor, reference: torch.Tensor,
                    phases: torch.Tensor | None, duty_factor: float | None) -> torch.Tensor | None:
        """(S, L, D) means + step sizes x Gauss-Newton directions, each stratum under its own contacts."""
        steps = self.cfg.gauss_newton_steps
        if not steps:
            return None
        means = torch.stack([optimizer.mean for optimizer in self.optimizers])
        if self.cfg.gait_adaptation:
            frequencies = self.frequency_set if len(self.optimizers) > 1 else self.step_frequency.reshape(1)
            contact = batched_contact_sequence(phases, frequencies, duty_factor, self.cfg.horizon, self.cfg.dt)
        directions = self.gauss_newton_directions(means, x0, feet, contact, reference)
        return means[:, None] + self.gauss_newton_step_sizes[None, :, None] * directions[:, None]

    def plan(self, mean: torch.Tensor, contact: torch.Tensor, phases: torch.Tensor | None,
             duty_factor: float | None) -> torch.Tensor:
        """Forces (N, 4, 3) of the solution ``mean``, with the chosen step frequency appended: (N * 12 + 1,)."""
        if self.cfg.gait_adaptation:
            contact = batched_contact_sequence(phases, self.step_frequency.reshape(1), duty_factor,
                                               self.cfg.horizon, self.cfg.dt)
        forces = self._forces(mean[None], contact)[..., 0]
        return torch.cat([forces.reshape(-1), self.step_frequency.reshape(1)])

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        cfg = self.cfg
        x0 = self._tensor(problem.state.as_vector())
        feet = self._tensor(problem.foot_positions)
        contact = torch.as_tensor(np.asarray(problem.contact_sequence[: cfg.horizon]), device=self.device)
        reference = self._tensor(reference_states(problem.reference, cfg.horizon, cfg.dt))
        adapt = cfg.gait_adaptation
        phases = None
        if adapt:
            if problem.gait_phases is None or problem.duty_factor is None:
                raise ValueError("gait adaptation needs the gait phases and duty factor in the MPC problem")
            phases = self._tensor(problem.gait_phases)
        for optimizer in self.optimizers:
            optimizer.start_tick()
        for _ in range(cfg.iterations):
            candidates = self._candidates(x0, feet, contact, reference, phases, problem.duty_factor)
            samples, costs, frequencies = self.evaluate(self.noise.next_key(), x0, feet, contact, reference,
                                                        phases, problem.duty_factor, candidates)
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
                    self.step_frequency = self.optimizer.average(frequencies)
        # One host-device transfer per tick: the forces, with the chosen step frequency appended.
        host = self._plan(self._current_mean(), contact, phases, problem.duty_factor).cpu().numpy().astype(float)
        # Warm start: the next tick's horizon starts one control period later.
        for optimizer in self.optimizers:
            knots = optimizer.mean.reshape(4, 3, cfg.num_knots)
            optimizer.mean = (knots @ self.shift.T).reshape(-1)
        plan = host[:-1].reshape(cfg.horizon, 4, 3)
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status="ok", force_plan=plan,
                           step_frequency=float(host[-1]) if adapt else None)

    def _current_mean(self) -> torch.Tensor:
        if len(self.optimizers) == 1:
            return self.optimizers[0].mean
        return torch.stack([optimizer.mean for optimizer in self.optimizers])[self._current]
