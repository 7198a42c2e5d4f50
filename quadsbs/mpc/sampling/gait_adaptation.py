"""Gait frequency adaptation (the paper's section IV-C) as one component with the optimizer's interface.

Each sample also carries a step frequency theta_1, which sets its contact sequence, and the cost
rho (f - f_nominal)^2. The samples are split into strata, each with its own warm-started optimizer:

- ``FixedGait``: one stratum on the schedule's contact sequence (no adaptation);
- ``DiscreteFrequencies``: one stratum per frequency of the set. A force plan tuned to one contact
  sequence is a poor start for another, so a single shared mean never let a new frequency win
  (docs/architecture.md). Each sample carries its stratum's frequency, so that every stratum is scored
  in one call of the kernel (docs/bench.md: three calls were a fixed cost the samples did not hide);
- ``ContinuousFrequencies``: one stratum whose samples each draw a frequency in the set's range.

The planner sees only the interface: draw (a pure function, compiled ahead of time; its (D, S, K_s)
samples are one batch for the kernel, with the samples' frequencies), update, shift, the current mean and
the chosen step frequency, and the contacts the solution and the Gauss-Newton linearisation use. The
solution's frequency is the best stratum's (discrete) or the optimizer's combination of the samples'
(continuous).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from quadsbs.mpc.sampling.config import FrequencySampling, GaitAdaptationConfig
from quadsbs.mpc.sampling.kernel import RolloutBatch, RolloutKernel
from quadsbs.mpc.sampling.noise import NoiseStream
from quadsbs.mpc.sampling.optimizers import SamplingOptimizer


def _stack(tensors: list[torch.Tensor], dim: int = 0) -> torch.Tensor:
    """S tensors stacked along a new axis ``dim``; one as a view (a stack of one is a copy, on every tick)."""
    return tensors[0].unsqueeze(dim) if len(tensors) == 1 else torch.stack(tensors, dim)


class Strata:
    """The optimizers of the strata and the step frequency of the current solution.

    ``frequency_set`` (F,) and ``nominal`` () are tensors on the planner's device; ``reserved``: the
    samples at the front of each stratum that keep the current step frequency (the mean and its
    Gauss-Newton candidates)."""

    def __init__(self, optimizers: list[SamplingOptimizer], kernel: RolloutKernel, frequency_set: torch.Tensor,
                 nominal: torch.Tensor, reserved: int):
        self.optimizers, self.kernel, self.frequency_set, self.reserved = optimizers, kernel, frequency_set, reserved
        self.nominal = nominal
        self.step_frequency = nominal.clone()  # theta_1 of the current solution
        self._current = 0  # index of the stratum whose mean is the current solution

    @property
    def optimizer(self) -> SamplingOptimizer:
        """The optimizer holding the current solution."""
        return self.optimizers[self._current]

    @property
    def means(self) -> torch.Tensor:
        """(S, D) every stratum's mean."""
        return _stack([optimizer.mean for optimizer in self.optimizers])

    @property
    def stds(self) -> torch.Tensor | None:
        """(S, D) every stratum's adapted deviation, for optimizers that adapt one; else None."""
        stds = [optimizer.std for optimizer in self.optimizers]
        return None if stds[0] is None else _stack(stds)

    def start_tick(self) -> None:
        for optimizer in self.optimizers:
            optimizer.start_tick()

    def shift(self, transform: Callable[[torch.Tensor], torch.Tensor]) -> None:
        """Every stratum's warm start moved one control period on: its mean becomes ``transform``'s of it
        (one call for the (S, D) means)."""
        for optimizer, mean in zip(self.optimizers, transform(self.means), strict=True):
            optimizer.mean = mean

    def current_mean(self) -> torch.Tensor:
        return self.means[self._current]

    def reset(self) -> None:
        for optimizer in self.optimizers:
            optimizer.reset()
        self.step_frequency = self.nominal.clone()
        self._current = 0

    def draw(self, key: torch.Tensor, like: torch.Tensor, means: torch.Tensor, stds: torch.Tensor | None,
             step_frequency: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """One iteration's samples (D, S, K_s) around the strata's ``means`` (S, D) (``stds`` as
        :attr:`stds`), K_s = ``like``'s length: contiguous, so that all K = S K_s of them are one (D, K)
        batch, samples last, stratum after stratum. And the samples' step frequencies (K,) where they are
        not all the schedule's (else None). A pure function of its arguments."""
        noise = NoiseStream(key)
        count = like.shape[0]
        columns = [optimizer.draw(noise, count, means[i], None if stds is None else stds[i])
                   for i, optimizer in enumerate(self.optimizers)]
        return _stack(columns, dim=1), self.draw_frequencies(noise, count, step_frequency)

    def draw_frequencies(self, noise: NoiseStream, count: int, step_frequency: torch.Tensor) -> torch.Tensor | None:
        """Each sample's step frequency (K,), where they are not all the schedule's; else None."""
        return None

    def update(self, samples: torch.Tensor, costs: torch.Tensor, frequencies: torch.Tensor | None) -> None:
        """Every stratum's optimizer update, then the solution's step frequency."""
        type(self.optimizers[0]).update_strata(self.optimizers, samples, costs.view(len(self.optimizers), -1))
        self.choose_frequency(costs, frequencies)

    def choose_frequency(self, costs: torch.Tensor, frequencies: torch.Tensor | None) -> None:  # noqa: B027
        """Set :attr:`step_frequency` (and the current stratum) after an update; a fixed gait keeps it."""

    def contact(self, batch: RolloutBatch, step_frequency: torch.Tensor) -> torch.Tensor:
        """The solution's contacts (N, 4) under ``step_frequency``."""
        return batch.contact

    def candidate_contact(self, batch: RolloutBatch) -> torch.Tensor:
        """The contacts of the Gauss-Newton linearisation: (N, 4), or (N, 4, S), each stratum's mean under
        its own frequency's."""
        return batch.contact

    @property
    def chosen_frequency(self) -> float | None:
        """The step frequency the solution asks the gait for, or None (a fixed gait)."""
        return None


class FixedGait(Strata):
    """No adaptation: one stratum on the schedule's contact sequence."""


class _AdaptiveStrata(Strata):
    def contact(self, batch: RolloutBatch, step_frequency: torch.Tensor) -> torch.Tensor:
        return self.kernel.contact(batch, step_frequency.reshape(1))

    @property
    def chosen_frequency(self) -> float:
        return float(self.step_frequency)


class DiscreteFrequencies(_AdaptiveStrata):
    """One stratum per frequency of the set; the best sample's stratum gives the solution."""

    def draw_frequencies(self, noise: NoiseStream, count: int, step_frequency: torch.Tensor) -> torch.Tensor:
        return self.frequency_set[:, None].expand(-1, count).reshape(-1)

    def choose_frequency(self, costs: torch.Tensor, frequencies: torch.Tensor | None) -> None:
        self._current = torch.argmin(costs) // self.optimizers[0].num_samples  # stays a tensor: no sync
        self.step_frequency = self.frequency_set[self._current]

    def candidate_contact(self, batch: RolloutBatch) -> torch.Tensor:
        return self.kernel.contact(batch, self.frequency_set)


class ContinuousFrequencies(_AdaptiveStrata):
    """One stratum whose samples each draw a step frequency uniformly in the set's range."""

    def draw_frequencies(self, noise: NoiseStream, count: int, step_frequency: torch.Tensor) -> torch.Tensor:
        low, high = self.frequency_set.min(), self.frequency_set.max()
        frequencies = low + (high - low) * noise.uniform((count,), self.frequency_set.dtype)
        frequencies[:self.reserved] = step_frequency
        return frequencies

    def choose_frequency(self, costs: torch.Tensor, frequencies: torch.Tensor | None) -> None:
        self.step_frequency = self.optimizer.average(frequencies)

    def candidate_contact(self, batch: RolloutBatch) -> torch.Tensor:
        return self.kernel.contact(batch, self.step_frequency.reshape(1))


def make_strata(cfg: GaitAdaptationConfig, optimizers: list[SamplingOptimizer], kernel: RolloutKernel,
                device: torch.device, dtype: torch.dtype, reserved: int) -> Strata:
    """The strata ``cfg`` asks for, over ``optimizers`` (``cfg.strata`` of them)."""
    kind = (FixedGait if not cfg.enabled else
            DiscreteFrequencies if cfg.sampling == FrequencySampling.discrete else ContinuousFrequencies)
    frequency_set = torch.as_tensor(list(cfg.frequencies), dtype=torch.float64).to(device=device, dtype=dtype)
    nominal = torch.as_tensor(float(cfg.nominal), dtype=torch.float64).to(device=device, dtype=dtype)
    return kind(optimizers, kernel, frequency_set, nominal, reserved)
