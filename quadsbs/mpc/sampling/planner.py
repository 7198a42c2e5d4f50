"""Sampling MPC (the paper's sections III-IV): each tick, K force-spline samples are rolled out and
scored (``kernel.py``), the optimizers update their means, and the solution's forces go to the legs;
the means are then shifted one control period as the next tick's warm start.

The samples come in strata (``gait_adaptation.py``): one on the schedule's gait, or, with gait
adaptation, one per step frequency or one whose samples each carry their own. The planner sees only the
strata's interface, the same for all three.

Speed: with ``solve.compile=true`` the draw, the kernel (one loop over the samples), the Gauss-Newton
linearisation and the solution's forces are compiled ahead of time by a helper process
(``compiled.py``), for every sample count and thread count at once; the solves run the same functions
eagerly until the compiled ones are ready, then switch between two ticks (``provider.py`` decides which
serve). The optimizer updates and the warm start stay eager (a few small ops). Samples are stored samples
last ((D, S, K_s): every stratum's in one (D, K) batch), so that the kernel reads each parameter's K values
contiguously, all strata in one call.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial

import numpy as np
import torch

from quadsbs.dynamics.srbd import RigidBody
from quadsbs.mpc.config import FrictionNormal
from quadsbs.mpc.problem import CompileProgress, MPCProblem, MPCSolution, PredictiveController, reference_states
from quadsbs.mpc.sampling.compiled import KernelSpec
from quadsbs.mpc.sampling.config import SamplingConfig
from quadsbs.mpc.sampling.cost import TrackingCost
from quadsbs.mpc.sampling.gait_adaptation import make_strata
from quadsbs.mpc.sampling.gauss_newton import GaussNewtonCandidates
from quadsbs.mpc.sampling.kernel import RolloutBatch, RolloutKernel
from quadsbs.mpc.sampling.noise import NoiseSource
from quadsbs.mpc.sampling.optimizers import SamplingOptimizer
from quadsbs.mpc.sampling.provider import KernelProvider, SamplerFunctions
from quadsbs.mpc.sampling.spline import ForceSpline

_MAX_ITERATIONS = 100  # with a time budget
_UP = np.array([0.0, 0.0, 1.0])
_EXAMPLE_SAMPLES = 97  # the sample count the functions are exported with: any count runs (a prime: no other size)


def _map(function: Callable, value: torch.Tensor | None) -> torch.Tensor | None:
    """``function(value)``, or None for None (an argument a layout leaves out)."""
    return None if value is None else function(value)


class SamplingMPC(PredictiveController):
    cfg: SamplingConfig

    def __init__(self, cfg: SamplingConfig, mass: float, body_inertia: np.ndarray,
                 optimizer: type[SamplingOptimizer], device: str = "cpu", dtype: str = "float32", seed: int = 0):
        super().__init__(cfg, mass)
        self.body_inertia = np.asarray(body_inertia, dtype=float)
        self.optimizer_class = optimizer
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.spline = ForceSpline(cfg, mass, self.device, self.dtype)
        self.kernel = RolloutKernel(RigidBody.create(mass, body_inertia), self.spline,
                                    TrackingCost(cfg, self.device, self.dtype), cfg.horizon, cfg.dt)
        self.noise = NoiseSource(seed, self.device)
        scale = self.spline.knot_scale(cfg.spline.horizontal_scale)
        optimizers = [optimizer(cfg, cfg.samples_per_stratum, scale.clone()) for _ in range(cfg.strata)]
        self.strata = make_strata(cfg.gait_adaptation, optimizers, self.kernel, self.device, self.dtype,
                                  reserved=1 + len(cfg.gauss_newton.steps))
        # A tensor whose length is the samples per stratum: the draw reads its count from it, so that one
        # compiled draw serves every count.
        self._count = torch.empty(cfg.samples_per_stratum, device=self.device, dtype=self.dtype)
        self.gauss_newton = (GaussNewtonCandidates(self.kernel, self._tensor(cfg.gauss_newton.steps),
                                                   cfg.gauss_newton.damping) if cfg.gauss_newton.steps else None)
        self.kernels = KernelProvider(self.sampler_functions(fused=False), cfg.solve.compile)

    @property
    def optimizer(self) -> SamplingOptimizer:
        """The optimizer holding the current solution."""
        return self.strata.optimizer

    def _tensor(self, array) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array, dtype=float), device=self.device, dtype=self.dtype)

    def reseed(self, seed: int) -> None:
        self.noise = NoiseSource(seed, self.device)

    def reset(self) -> None:
        self.strata.reset()
        self.noise.reset()

    def batch(self, problem: MPCProblem) -> RolloutBatch:
        """The problem as tensors on this controller's device; the wrench is there exactly when the
        observer is on (zero until it has an estimate), and the ground's normal exactly when the friction
        cone is about it (world z until there is one), so that the compiled functions see one layout."""
        cfg, schedule = self.cfg, problem.schedule
        wrench = problem.external_wrench
        if cfg.observer.enabled and wrench is None:
            wrench = np.zeros(6)
        normal = None
        if cfg.model.friction_normal == FrictionNormal.ground:
            normal = _UP if problem.ground_normal is None else problem.ground_normal
        return RolloutBatch(
            x0=self._tensor(problem.state.as_vector()), feet=self._tensor(problem.foot_positions),
            contact=torch.as_tensor(schedule.contact_sequence(cfg.horizon, cfg.dt), device=self.device),
            reference=self._tensor(reference_states(problem.reference, cfg.horizon, cfg.dt)),
            phases=self._tensor(schedule.phases),
            duty_factor=self._tensor(schedule.duty_factor),
            wrench=None if wrench is None else self._tensor(wrench),
            normal=None if normal is None else self._tensor(normal))

    def sample(self, key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The strata's draw around the optimizers' current state, by the functions in use."""
        strata = self.strata
        return self.kernels.functions.draw(key, self._count, strata.means, strata.stds, strata.step_frequency)

    def _score_flat(self, params: torch.Tensor, frequencies: torch.Tensor | None, *batch, fused: bool = True,
                    loop: bool = False) -> torch.Tensor:
        return self.kernel.score(params.T, frequencies, RolloutBatch(*batch), fused, loop)

    def _solution_forces_flat(self, mean: torch.Tensor, step_frequency: torch.Tensor, *batch) -> torch.Tensor:
        return self.solution_forces(mean, RolloutBatch(*batch), step_frequency)

    def _normal_equations_flat(self, means: torch.Tensor, contact: torch.Tensor, *batch, fused: bool = True):
        return self.gauss_newton.normal_equations(means, RolloutBatch(*batch), contact, fused)

    def score(self, samples: torch.Tensor, frequencies: torch.Tensor | None, batch: RolloutBatch) -> torch.Tensor:
        """(K,) costs of (D, S, K_s) ``samples``, every stratum in one call of the kernel in use;
        ``frequencies`` as the draw gives them."""
        return self.kernels.functions.score(samples.reshape(samples.shape[0], -1), frequencies, *batch)

    def candidates(self, batch: RolloutBatch) -> torch.Tensor:
        """(S, L, D) Gauss-Newton candidates of each stratum's mean, each under its stratum's contacts."""
        means = self.strata.means
        hessian, gradient = self.kernels.functions.normal_equations(means, self.strata.candidate_contact(batch), *batch)
        return self.gauss_newton.candidates(means, hessian, gradient)

    def iterate(self, batch: RolloutBatch) -> None:
        """One optimizer iteration: sample (with the Gauss-Newton candidates as samples 1..L of each
        stratum; sample 0 stays the mean), score, update every stratum, choose the step frequency."""
        candidates = None if self.gauss_newton is None else self.candidates(batch)
        samples, frequencies = self.sample(self.noise.next_key())
        if candidates is not None:
            samples[:, :, 1:1 + candidates.shape[1]] = candidates.permute(2, 0, 1)
        costs = self.score(samples, frequencies, batch)
        self.strata.update(samples, costs, frequencies)

    def solution_forces(self, mean: torch.Tensor, batch: RolloutBatch, step_frequency: torch.Tensor) -> torch.Tensor:
        """(N, 4, 3) forces of the solution ``mean`` under the strata's contacts at ``step_frequency``."""
        return self.spline.forces(mean[None], self.strata.contact(batch, step_frequency), batch.normal)[..., 0]

    def _iterations_fit(self, done: int, start: float) -> bool:
        """Whether one more iteration is expected to end within the time budget (the mean so far)."""
        if done < self.cfg.solve.iterations:
            return True
        if self.cfg.solve.time_budget_ms <= 0 or done >= _MAX_ITERATIONS:
            return False
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        elapsed = time.perf_counter() - start
        return elapsed * (done + 1) / done <= 1e-3 * self.cfg.solve.time_budget_ms

    def sampler_functions(self, fused: bool) -> SamplerFunctions:
        """This planner's functions: ``fused`` as the helper compiles them (one loop over the samples), else
        as the eager path runs them (forces as whole tensors)."""
        normal_equations = None if self.gauss_newton is None else partial(self._normal_equations_flat, fused=fused)
        return SamplerFunctions(self.strata.draw, partial(self._score_flat, fused=fused), self._solution_forces_flat,
                                normal_equations)

    def compiled_functions(self) -> dict[str, Callable]:
        """What the helper compiles, by package name: the fused functions, the rollout both as a loop over
        the horizon (``score``: served first) and unrolled (``score_unrolled``: the fastest)."""
        functions = self.sampler_functions(fused=True)._asdict()
        return {**functions, "score": partial(self._score_flat, fused=True, loop=True),
                "score_unrolled": functions["score"]}

    def kernel_spec(self, batch: RolloutBatch) -> KernelSpec:
        """This controller's recipe for the helper: config, model and example arguments of each function
        at ``_EXAMPLE_SAMPLES`` samples (the count is a dynamic dimension), on the CPU."""
        k, d = _EXAMPLE_SAMPLES, self.optimizer.dim
        key = torch.zeros((), dtype=torch.int64, device=self.device)
        like = torch.empty(k, dtype=self.dtype, device=self.device)
        means, stds = torch.zeros_like(self.strata.means), _map(torch.ones_like, self.strata.stds)
        _, frequencies = self.strata.draw(key, like, means, stds, self.strata.step_frequency)
        key, like, means, stds, frequencies, frequency, contact = (
            _map(torch.Tensor.cpu, v) for v in (key, like, means, stds, frequencies, self.strata.step_frequency,
                                                self.strata.candidate_contact(batch)))
        batch = RolloutBatch(*(_map(torch.Tensor.cpu, v) for v in batch))
        # The score sees k samples of any strata (the draw gives S k): k stays the one dynamic size.
        score = (torch.zeros(d, k, dtype=self.dtype), _map(lambda f: f[:k], frequencies), *batch)
        # In the order of compiling: the loop over the horizon first (most of an eager tick, and a small
        # graph), the unrolled graphs last (minutes).
        examples = {"score": score, "draw": (key, like, means, stds, frequency),
                    "solution_forces": (means[0], frequency, *batch), "score_unrolled": score}
        if self.gauss_newton is not None:
            examples["normal_equations"] = (means, contact, *batch)
        return KernelSpec(self.cfg, self.mass, self.body_inertia, self.optimizer_class, str(self.device),
                          str(self.dtype).removeprefix("torch."), k, examples)

    def compile_progress(self) -> CompileProgress:
        return CompileProgress(self.kernels.compiled_after, self.kernels.eager_ticks)

    def wait_until_compiled(self) -> None:
        self.kernels.wait()

    def compile_now(self, problem: MPCProblem) -> None:
        """Compile (or load from the cache) for ``problem``'s layout and use the compiled functions."""
        if self.kernels.pending:
            self.kernels.poll(self.kernel_spec, self.batch(problem))
        self.kernels.wait()

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        return self.kernels.tick(self._solve_with, self.kernel_spec, self.batch(problem))

    def _solve_with(self, batch: RolloutBatch) -> MPCSolution:
        start = time.perf_counter()
        self.strata.start_tick()
        done = 0
        while self._iterations_fit(done, start):
            self.iterate(batch)
            done += 1
        plan = self.kernels.functions.solution_forces(self.strata.current_mean(), self.strata.step_frequency, *batch)
        plan = plan.cpu().numpy().astype(float)
        step_frequency = self.strata.chosen_frequency
        self.strata.shift(self.spline.shift)
        return MPCSolution(forces=plan[0].copy(), solve_time=0.0, status="ok", force_plan=plan,
                           step_frequency=step_frequency, iterations=done)
