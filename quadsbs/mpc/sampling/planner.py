"""Sampling MPC (the paper's sections III-IV): each tick, K force-spline samples are rolled out and
scored (``kernel.py``), the optimizers update their means, and the solution's forces go to the legs;
the means are then shifted one control period as the next tick's warm start.

Gait adaptation adds a step frequency theta_1 per sample, which sets that sample's contact sequence,
and the cost rho (f - f_nominal)^2. With a discrete frequency set the samples are split evenly into
strata, one per frequency, each with its own warm-started optimizer: a force plan tuned to one contact
sequence is a poor start for another, so a single shared mean never let a new frequency win
(docs/architecture.md). The chosen frequency is the best sample's. A stratum's samples share one
contact sequence, so each stratum is rolled out as a fixed gait.

Speed: with ``compile=true`` the draw, the kernel (one loop over the samples), the Gauss-Newton
linearisation and the solution's forces are torch.compile'd; the optimizer updates and the warm start
stay eager (a few small ops). The eager path runs the same code. Samples are stored samples last
((D, K) in memory), so that the kernel reads each parameter's K values contiguously.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from quadsbs.dynamics.srbd import RigidBody
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.mpc.sampling.config import SamplingConfig
from quadsbs.mpc.sampling.cost import TrackingCost
from quadsbs.mpc.sampling.gauss_newton import GaussNewtonCandidates
from quadsbs.mpc.sampling.kernel import RolloutBatch, RolloutKernel
from quadsbs.mpc.sampling.noise import NoiseSource, NoiseStream
from quadsbs.mpc.sampling.optimizers import OPTIMIZERS, SamplingOptimizer
from quadsbs.mpc.sampling.spline import ForceSpline

_MAX_ITERATIONS = 100  # with a time budget


# Inductor fuses at most this many nodes into one kernel (its default, 64, cut the rollout into several
# loops that passed every intermediate through memory).
_MAX_FUSION_SIZE = 4096


def compile_options() -> dict[str, object]:
    """Inductor's options: its C++ wrapper, so that the code between kernels is C++, not Python, and
    fusion without the default size limit."""
    return {"cpp_wrapper": True, "max_fusion_size": _MAX_FUSION_SIZE}


def _compiler(enabled: bool) -> Callable[[Callable], Callable]:
    """torch.compile once per shape (K, N and the contact layout are fixed), or the function itself."""
    if not enabled:
        return lambda function: function
    options = compile_options()
    return lambda function: torch.compile(function, dynamic=False, options=options)


class SamplingMPC(PredictiveController):
    cfg: SamplingConfig

    def __init__(self, cfg: SamplingConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
                 dtype: str = "float32", seed: int = 0):
        super().__init__(cfg, mass)
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.spline = ForceSpline(cfg, mass, self.device, self.dtype)
        self.kernel = RolloutKernel(RigidBody.create(mass, body_inertia), self.spline,
                                    TrackingCost(cfg, self.device, self.dtype), cfg.horizon, cfg.dt)
        self.noise = NoiseSource(seed, self.device)
        scale = self.spline.knot_scale(cfg.horizontal_scale)
        self.optimizers: list[SamplingOptimizer] = [OPTIMIZERS[type(cfg)](cfg, cfg.samples_per_stratum, scale.clone())
                                                    for _ in range(cfg.strata)]
        self.frequency_set = self._tensor(cfg.step_frequencies)
        self.step_frequency = self._tensor(cfg.nominal_step_frequency)  # theta_1 of the current solution
        self._current = 0  # index of the stratum whose mean is the current solution
        compiled = _compiler(cfg.compile)
        self._sample, self._score = compiled(self.sample), compiled(self.kernel.score)
        self._solution_forces = compiled(self.solution_forces)
        self.gauss_newton = (GaussNewtonCandidates(self.kernel, self._tensor(cfg.gauss_newton_steps),
                                                   cfg.gauss_newton_damping, compiled)
                             if cfg.gauss_newton_steps else None)

    @classmethod
    def create(cls, cfg: SamplingConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
               dtype: str = "float32", seed: int = 0) -> SamplingMPC:
        return cls(cfg, mass, body_inertia, device=device, dtype=dtype, seed=seed)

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
        self.step_frequency = self._tensor(self.cfg.nominal_step_frequency)
        self._current = 0

    def batch(self, problem: MPCProblem) -> RolloutBatch:
        """The problem as tensors on this controller's device."""
        cfg, schedule = self.cfg, problem.schedule
        return RolloutBatch(
            x0=self._tensor(problem.state.as_vector()), feet=self._tensor(problem.foot_positions),
            contact=torch.as_tensor(schedule.contact_sequence(cfg.horizon, cfg.dt), device=self.device),
            reference=self._tensor(reference_states(problem.reference, cfg.horizon, cfg.dt)),
            phases=self._tensor(schedule.phases) if cfg.gait_adaptation else None,
            duty_factor=schedule.duty_factor,
            wrench=None if problem.external_wrench is None else self._tensor(problem.external_wrench))

    def sample_frequencies(self, noise: NoiseStream) -> torch.Tensor:
        """(K,) step frequencies from the continuous range of the set (the mean, sample 0, and its
        Gauss-Newton candidates keep the current frequency, the rest uniform)."""
        low, high = self.frequency_set.min(), self.frequency_set.max()
        frequencies = low + (high - low) * noise.uniform((self.cfg.num_samples,), self.dtype)
        frequencies[:1 + len(self.cfg.gauss_newton_steps)] = self.step_frequency
        return frequencies

    def sample(self, key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """One iteration's samples (K, D), stratum after stratum, stored samples last, and with continuously
        sampled step frequencies theirs (K,); else None (with strata, a sample's frequency is its stratum's)."""
        noise = NoiseStream(key)
        columns = [optimizer.sample(noise).T for optimizer in self.optimizers]  # (D, K_s) each
        samples = (columns[0] if len(columns) == 1 else torch.cat(columns, dim=1)).T  # a cat of one is a copy
        continuous = self.cfg.gait_adaptation and len(self.optimizers) == 1
        return samples, self.sample_frequencies(noise) if continuous else None

    def stratum_batches(self, batch: RolloutBatch) -> list[RolloutBatch] | None:
        """With strata, one batch per stratum whose contact sequence is that of its step frequency; else None."""
        if len(self.optimizers) == 1:
            return None
        contacts = self.kernel.contact(batch, self.frequency_set).unbind(-1)
        return [batch._replace(contact=contact) for contact in contacts]

    def score(self, samples: torch.Tensor, frequencies: torch.Tensor | None, batch: RolloutBatch,
              strata: list[RolloutBatch] | None) -> torch.Tensor:
        """(K,) costs; ``frequencies`` as :meth:`sample` gives them, ``strata`` as :meth:`stratum_batches`.
        A stratum's samples all share one step frequency, hence one contact sequence: each stratum is
        scored as a fixed gait (the kernel's cheaper path) plus its frequency's cost, which gives the
        per-sample contact sequences' costs."""
        if strata is None:
            return self._score(samples, frequencies, batch)
        costs = [self._score(stratum_samples, None, stratum_batch)
                 for stratum_samples, stratum_batch in zip(samples.chunk(len(strata)), strata, strict=True)]
        frequency_costs = self.kernel.cost.frequency_cost(self.frequency_set)
        return (torch.stack(costs) + frequency_costs[:, None]).reshape(-1)

    def candidates(self, batch: RolloutBatch) -> torch.Tensor:
        """(S, L, D) Gauss-Newton candidates of each stratum's mean, each under its stratum's contacts."""
        means = torch.stack([optimizer.mean for optimizer in self.optimizers])
        contact = batch.contact
        if self.cfg.gait_adaptation:
            frequencies = self.frequency_set if len(self.optimizers) > 1 else self.step_frequency.reshape(1)
            contact = self.kernel.contact(batch, frequencies)
        return self.gauss_newton.candidates(means, batch, contact)

    def iterate(self, batch: RolloutBatch, stratum_batches: list[RolloutBatch] | None) -> None:
        """One optimizer iteration: sample (with the Gauss-Newton candidates as samples 1..L of each
        stratum; sample 0 stays the mean), score, update every stratum, choose the step frequency.
        ``stratum_batches``: ``self.stratum_batches(batch)``, made once per tick."""
        candidates = None if self.gauss_newton is None else self.candidates(batch)
        samples, frequencies = self._sample(self.noise.next_key())
        if candidates is not None:
            strata, count = candidates.shape[:2]
            samples.unflatten(0, (strata, -1))[:, 1:1 + count] = candidates
        costs = self.score(samples, frequencies, batch, stratum_batches)
        strata = len(self.optimizers)
        for optimizer, stratum_samples, stratum_costs in zip(
                self.optimizers, samples.chunk(strata), costs.chunk(strata), strict=True):
            optimizer.update(stratum_samples, stratum_costs)
        if self.cfg.gait_adaptation:
            if strata > 1:
                self._current = torch.argmin(costs) // self.cfg.samples_per_stratum  # stays a tensor: no sync
                self.step_frequency = self.frequency_set[self._current]
            else:
                self.step_frequency = self.optimizer.average(frequencies)

    def solution_forces(self, mean: torch.Tensor, batch: RolloutBatch) -> torch.Tensor:
        """(N, 4, 3) forces of the solution ``mean``, under the chosen step frequency's contacts."""
        contact = self.kernel.contact(batch, self.step_frequency.reshape(1)) if self.cfg.gait_adaptation \
            else batch.contact
        return self.spline.forces(mean[None], contact)[..., 0]

    def _current_mean(self) -> torch.Tensor:
        if len(self.optimizers) == 1:
            return self.optimizers[0].mean
        return torch.stack([optimizer.mean for optimizer in self.optimizers])[self._current]

    def _iterations_fit(self, done: int, start: float) -> bool:
        """Whether one more iteration is expected to end within the time budget (the mean so far)."""
        if done < self.cfg.iterations:
            return True
        if self.cfg.time_budget_ms <= 0 or done >= _MAX_ITERATIONS:
            return False
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        elapsed = time.perf_counter() - start
        return elapsed * (done + 1) / done <= 1e-3 * self.cfg.time_budget_ms

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        start = time.perf_counter()
        batch = self.batch(problem)
        stratum_batches = self.stratum_batches(batch)
        for optimizer in self.optimizers:
            optimizer.start_tick()
        done = 0
        while self._iterations_fit(done, start):
            self.iterate(batch, stratum_batches)
            done += 1
        plan = self._solution_forces(self._current_mean(), batch).cpu().numpy().astype(float)
        step_frequency = float(self.step_frequency) if self.cfg.gait_adaptation else None
        for optimizer in self.optimizers:
            optimizer.shift(self.spline.shift)
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status="ok", force_plan=plan,
                           step_frequency=step_frequency, iterations=done)
