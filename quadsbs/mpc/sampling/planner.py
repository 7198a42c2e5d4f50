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
linearisation and the solution's forces are compiled ahead of time by a helper process
(``compiled.py``), for every sample count and thread count at once; the solves run the same functions
eagerly until the compiled ones are ready, then switch between two ticks. The optimizer updates and
the warm start stay eager (a few small ops). Samples are stored samples last (each stratum's (D, K_s)
contiguous), so that the kernel reads each parameter's K values contiguously.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import numpy as np
import torch

from quadsbs.dynamics.srbd import RigidBody
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.mpc.sampling.compiled import BackgroundCompile, KernelSpec
from quadsbs.mpc.sampling.config import SamplingConfig
from quadsbs.mpc.sampling.cost import TrackingCost
from quadsbs.mpc.sampling.gauss_newton import GaussNewtonCandidates
from quadsbs.mpc.sampling.kernel import RolloutBatch, RolloutKernel
from quadsbs.mpc.sampling.noise import NoiseSource, NoiseStream
from quadsbs.mpc.sampling.optimizers import OPTIMIZERS, SamplingOptimizer
from quadsbs.mpc.sampling.spline import ForceSpline

log = logging.getLogger(__name__)

_MAX_ITERATIONS = 100  # with a time budget
_EXAMPLE_SAMPLES = 97  # the sample count the functions are exported with: any count runs (a prime: no other size)


class SamplerFunctions(NamedTuple):
    """The tick's heavy functions, eager or compiled ahead of time (``compiled.py``); same arguments."""

    draw: Callable  # (key, like (K_s,), means (S, D), stds (S, D) | None, step frequency ()) -> samples, frequencies
    score: Callable  # (params (D, K), frequencies (K,) | None, *batch tensors) -> (K,) costs
    solution_forces: Callable  # (mean (D,), step frequency (), *batch tensors) -> (N, 4, 3)
    normal_equations: Callable | None  # (means (S, D), contact, *batch tensors) -> (S, D, D), (S, D)


def _stack(tensors: list[torch.Tensor]) -> torch.Tensor:
    """(S, ...) of S tensors; one as a view (a stack of one is a copy, on every tick)."""
    return tensors[0][None] if len(tensors) == 1 else torch.stack(tensors)


class SamplingMPC(PredictiveController):
    cfg: SamplingConfig

    def __init__(self, cfg: SamplingConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
                 dtype: str = "float32", seed: int = 0):
        super().__init__(cfg, mass)
        self.body_inertia = np.asarray(body_inertia, dtype=float)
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
        # A tensor whose length is the samples per stratum: the draw reads its count from it, so that one
        # compiled draw serves every count.
        self._count = torch.empty(cfg.samples_per_stratum, device=self.device, dtype=self.dtype)
        self.gauss_newton = (GaussNewtonCandidates(self.kernel, self._tensor(cfg.gauss_newton_steps),
                                                   cfg.gauss_newton_damping) if cfg.gauss_newton_steps else None)
        self.eager = self.sampler_functions(fused=False)
        self.functions = self.eager  # until the compiled ones are loaded
        self._background: BackgroundCompile | None = None
        self._last_tick = 0.0  # [s] the last solve's time, for the switch's log line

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
        """The problem as tensors on this controller's device; the wrench is there exactly when the
        observer is on (zero until it has an estimate), so that the compiled functions see one layout."""
        cfg, schedule = self.cfg, problem.schedule
        wrench = problem.external_wrench
        if cfg.disturbance_observer and wrench is None:
            wrench = np.zeros(6)
        return RolloutBatch(
            x0=self._tensor(problem.state.as_vector()), feet=self._tensor(problem.foot_positions),
            contact=torch.as_tensor(schedule.contact_sequence(cfg.horizon, cfg.dt), device=self.device),
            reference=self._tensor(reference_states(problem.reference, cfg.horizon, cfg.dt)),
            phases=self._tensor(schedule.phases) if cfg.gait_adaptation else None,
            duty_factor=self._tensor(schedule.duty_factor),
            wrench=None if wrench is None else self._tensor(wrench))

    @property
    def continuous_frequencies(self) -> bool:
        """Whether each sample draws its own step frequency from the set's range (one stratum)."""
        return self.cfg.gait_adaptation and len(self.optimizers) == 1

    def draw(self, key: torch.Tensor, like: torch.Tensor, means: torch.Tensor, stds: torch.Tensor | None,
             step_frequency: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """One iteration's samples (S, D, K_s), each stratum's (D, K_s) contiguous (samples last), around
        the strata's ``means`` (S, D) (``stds`` as the optimizers' ``std``), K_s = ``like``'s length; with
        continuously sampled step frequencies theirs (K,) (the mean, sample 0, and its Gauss-Newton
        candidates keep ``step_frequency``), else None. A pure function of its arguments."""
        noise = NoiseStream(key)
        count = like.shape[0]
        columns = [optimizer.draw(noise, count, means[i], None if stds is None else stds[i])
                   for i, optimizer in enumerate(self.optimizers)]
        samples = _stack(columns)
        if not self.continuous_frequencies:
            return samples, None
        low, high = self.frequency_set.min(), self.frequency_set.max()
        frequencies = low + (high - low) * noise.uniform((count,), self.dtype)
        frequencies[:1 + len(self.cfg.gauss_newton_steps)] = step_frequency
        return samples, frequencies

    def sample(self, key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """:meth:`draw` around the optimizers' current state, by the functions in use."""
        stds = [optimizer.std for optimizer in self.optimizers]
        return self.functions.draw(key, self._count, self.means, None if stds[0] is None else _stack(stds),
                                   self.step_frequency)

    def _score_flat(self, params: torch.Tensor, frequencies: torch.Tensor | None, *batch,
                    fused: bool = True) -> torch.Tensor:
        return self.kernel.score(params.T, frequencies, RolloutBatch(*batch), fused)

    def _solution_forces_flat(self, mean: torch.Tensor, step_frequency: torch.Tensor, *batch) -> torch.Tensor:
        return self.solution_forces(mean, RolloutBatch(*batch), step_frequency)

    def _normal_equations_flat(self, means: torch.Tensor, contact: torch.Tensor, *batch, fused: bool = True):
        return self.gauss_newton.normal_equations(means, RolloutBatch(*batch), contact, fused)

    def stratum_batches(self, batch: RolloutBatch) -> list[RolloutBatch] | None:
        """With strata, one batch per stratum whose contact sequence is that of its step frequency; else None."""
        if len(self.optimizers) == 1:
            return None
        contacts = self.kernel.contact(batch, self.frequency_set).unbind(-1)
        return [batch._replace(contact=contact) for contact in contacts]

    def score(self, samples: torch.Tensor, frequencies: torch.Tensor | None, batch: RolloutBatch,
              strata: list[RolloutBatch] | None) -> torch.Tensor:
        """(K,) costs of (S, D, K_s) ``samples``; ``frequencies`` as :meth:`draw` gives them, ``strata`` as
        :meth:`stratum_batches`. A stratum's samples all share one step frequency, hence one contact
        sequence: each stratum is scored as a fixed gait (the kernel's cheaper path) plus its frequency's
        cost, which gives the per-sample contact sequences' costs."""
        score = self.functions.score
        if strata is None:
            return score(samples[0], frequencies, *batch)
        costs = [score(stratum_samples, None, *stratum_batch)
                 for stratum_samples, stratum_batch in zip(samples, strata, strict=True)]
        frequency_costs = self.kernel.cost.frequency_cost(self.frequency_set)
        return (torch.stack(costs) + frequency_costs[:, None]).reshape(-1)

    def _candidate_contact(self, batch: RolloutBatch) -> torch.Tensor:
        """The contacts the Gauss-Newton linearisation uses: (N, 4), or with gait adaptation (N, 4, S), each
        stratum's mean under its own frequency's."""
        if not self.cfg.gait_adaptation:
            return batch.contact
        frequencies = self.frequency_set if len(self.optimizers) > 1 else self.step_frequency.reshape(1)
        return self.kernel.contact(batch, frequencies)

    def candidates(self, batch: RolloutBatch) -> torch.Tensor:
        """(S, L, D) Gauss-Newton candidates of each stratum's mean, each under its stratum's contacts."""
        means = self.means
        hessian, gradient = self.functions.normal_equations(means, self._candidate_contact(batch), *batch)
        return self.gauss_newton.candidates(means, hessian, gradient)

    def iterate(self, batch: RolloutBatch, stratum_batches: list[RolloutBatch] | None) -> None:
        """One optimizer iteration: sample (with the Gauss-Newton candidates as samples 1..L of each
        stratum; sample 0 stays the mean), score, update every stratum, choose the step frequency.
        ``stratum_batches``: ``self.stratum_batches(batch)``, made once per tick."""
        candidates = None if self.gauss_newton is None else self.candidates(batch)
        samples, frequencies = self.sample(self.noise.next_key())
        if candidates is not None:
            samples[:, :, 1:1 + candidates.shape[1]] = candidates.transpose(1, 2)
        costs = self.score(samples, frequencies, batch, stratum_batches)
        strata = len(self.optimizers)
        for optimizer, stratum_samples, stratum_costs in zip(self.optimizers, samples, costs.chunk(strata),
                                                             strict=True):
            optimizer.update(stratum_samples.T, stratum_costs)
        if self.cfg.gait_adaptation:
            if strata > 1:
                self._current = torch.argmin(costs) // self.cfg.samples_per_stratum  # stays a tensor: no sync
                self.step_frequency = self.frequency_set[self._current]
            else:
                self.step_frequency = self.optimizer.average(frequencies)

    def solution_forces(self, mean: torch.Tensor, batch: RolloutBatch, step_frequency: torch.Tensor) -> torch.Tensor:
        """(N, 4, 3) forces of the solution ``mean``, under ``step_frequency``'s contacts (with gait adaptation)."""
        contact = self.kernel.contact(batch, step_frequency.reshape(1)) if self.cfg.gait_adaptation \
            else batch.contact
        return self.spline.forces(mean[None], contact)[..., 0]

    @property
    def means(self) -> torch.Tensor:
        """(S, D) every stratum's mean."""
        return _stack([optimizer.mean for optimizer in self.optimizers])

    def _current_mean(self) -> torch.Tensor:
        return self.means[self._current]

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

    def sampler_functions(self, fused: bool) -> SamplerFunctions:
        """This planner's functions: ``fused`` as the helper compiles them (one loop over the samples), else
        as the eager path runs them (forces as whole tensors)."""
        normal_equations = None if self.gauss_newton is None else partial(self._normal_equations_flat, fused=fused)
        return SamplerFunctions(self.draw, partial(self._score_flat, fused=fused), self._solution_forces_flat,
                                normal_equations)

    def kernel_spec(self, batch: RolloutBatch) -> KernelSpec:
        """This controller's recipe for the helper: config, model and example arguments of each function
        at ``_EXAMPLE_SAMPLES`` samples (the count is a dynamic dimension), on the CPU."""
        contact = self._candidate_contact(batch).cpu()
        batch = RolloutBatch(*(None if v is None else v.cpu() for v in batch))
        k, d, strata = _EXAMPLE_SAMPLES, self.optimizers[0].dim, len(self.optimizers)
        means = torch.zeros(strata, d, dtype=self.dtype)
        stds = None if self.optimizers[0].std is None else torch.ones(strata, d, dtype=self.dtype)
        frequency = self.step_frequency.cpu()
        frequencies = torch.full((k,), float(frequency), dtype=self.dtype) if self.continuous_frequencies else None
        key, like = torch.zeros((), dtype=torch.int64), torch.empty(k, dtype=self.dtype)
        examples = {"draw": (key, like, means, stds, frequency),
                    "score": (torch.zeros(d, k, dtype=self.dtype), frequencies, *batch),
                    "solution_forces": (means[0], frequency, *batch)}
        if self.gauss_newton is not None:
            examples["normal_equations"] = (means, contact, *batch)
        return KernelSpec(self.cfg, self.mass, self.body_inertia, str(self.device),
                          str(self.dtype).removeprefix("torch."), k, examples)

    def _adopt(self, functions: dict[str, Callable] | None) -> None:
        """Serve the next solves with the compiled ``functions`` (by name), once there are some."""
        if functions is not None:
            self.functions = SamplerFunctions(**{name: functions.get(name) for name in SamplerFunctions._fields})
            self.compiled_after = time.perf_counter() - self._background.started

    def _check_compiled(self, batch: RolloutBatch) -> None:
        """Start the compile at the first tick; switch to the compiled functions between two ticks once
        they are there."""
        if self._background is None:
            self._background = BackgroundCompile(self.kernel_spec(batch))
        self._adopt(self._background.poll())

    def wait_until_compiled(self) -> None:
        """Block until the compiled functions serve (after a first tick has started their compile)."""
        if self._background is not None and self.functions is self.eager:
            self._adopt(self._background.wait())
            if self.functions is not self.eager:
                log.info("compiled sampling kernels ready %.1f s after the first tick", self.compiled_after)

    def compile_now(self, problem: MPCProblem) -> None:
        """Compile (or load from the cache) for ``problem``'s layout and use the compiled functions."""
        if self.cfg.compile and self._background is None:
            self._check_compiled(self.batch(problem))
        self.wait_until_compiled()

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        batch = self.batch(problem)
        eager_tick, switched = self._last_tick, False
        if self.cfg.compile and self.functions is self.eager:
            self._check_compiled(batch)
            switched = self.functions is not self.eager
        try:
            solution = self._solve_with(batch)
        except Exception:
            if self.functions is self.eager:
                raise
            log.exception("a compiled sampling function failed: back to the eager ones")
            self.functions, self._background.failed = self.eager, True
            solution = self._solve_with(batch)
        if self.cfg.compile and self.functions is self.eager:
            self.eager_ticks += 1
        elif switched:
            log.info("compiled sampling kernels in use %.1f s after the first tick; %s", self.compiled_after,
                     f"tick {1e3 * eager_tick:.1f} -> {1e3 * self._last_tick:.1f} ms" if self.eager_ticks
                     else f"loaded from the cache, first tick {1e3 * self._last_tick:.1f} ms")
        return solution

    def _solve_with(self, batch: RolloutBatch) -> MPCSolution:
        start = time.perf_counter()
        stratum_batches = self.stratum_batches(batch)
        for optimizer in self.optimizers:
            optimizer.start_tick()
        done = 0
        while self._iterations_fit(done, start):
            self.iterate(batch, stratum_batches)
            done += 1
        plan = self.functions.solution_forces(self._current_mean(), self.step_frequency, *batch)
        plan = plan.cpu().numpy().astype(float)
        step_frequency = float(self.step_frequency) if self.cfg.gait_adaptation else None
        for optimizer in self.optimizers:
            optimizer.shift(self.spline.shift)
        self._last_tick = time.perf_counter() - start
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status="ok", force_plan=plan,
                           step_frequency=step_frequency, iterations=done)
