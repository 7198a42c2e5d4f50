"""Sampling optimizers as small strategies over one rollout: draw samples around a mean, update from costs.

Every strategy works on flat parameter tensors (K, D) and keeps its state (the mean, and for CEM the
standard deviation) between ticks, which is the warm start.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import torch

from quadsbs.config import ControllerConfig
from quadsbs.mpc.noise import NoiseStream


class SamplingOptimizer(ABC):
    def __init__(self, cfg: ControllerConfig, dim: int, device: torch.device, dtype: torch.dtype):
        self.cfg, self.dim, self.device, self.dtype = cfg, dim, device, dtype
        self.mean = torch.zeros(dim, device=device, dtype=dtype)
        self.scale = torch.ones(dim, device=device, dtype=dtype)  # per-parameter noise scale

    def reset(self) -> None:
        self.mean.zero_()

    def start_tick(self) -> None:  # noqa: B027 - optional hook, most strategies need nothing here
        """Called before a tick's iterations; the mean carries over as the warm start."""

    @abstractmethod
    def sample(self, noise: NoiseStream) -> torch.Tensor:
        """(K, D) parameter samples; sample 0 is always the current mean."""

    @abstractmethod
    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        """(K,) non-negative weights summing to one: how much each sample counts in the new mean."""

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        """Set the new mean from the samples' costs and return it (the weights are kept for ``average``)."""
        self.last_weights = self.weights(costs)
        self.mean = self.average(samples)
        return self.mean

    def average(self, values: torch.Tensor) -> torch.Tensor:
        """Per-sample ``values`` (K, ...) weighted as in the last update (the chosen step frequency, say)."""
        return torch.tensordot(self.last_weights, values, dims=1)

    def _gaussian(self, noise: NoiseStream, std: torch.Tensor | float) -> torch.Tensor:
        steps = noise.normal((self.cfg.num_samples, self.dim), self.dtype) * (std * self.scale)
        steps[0] = 0.0
        return steps


class NaiveOptimizer(SamplingOptimizer):
    """The paper's Algorithm 3: the best sample becomes the mean; the covariance never changes.

    Samples come in three equal groups around the mean, as in the reference implementation: small
    and large Gaussian steps and a uniform spread. Sample 0 is the mean itself, so on a static problem
    the best cost can never get worse.
    """

    def sample(self, noise: NoiseStream) -> torch.Tensor:
        k, cfg = self.cfg.num_samples, self.cfg
        small, large = k // 3, 2 * k // 3
        gaussian = noise.normal((large, self.dim), self.dtype)
        uniform = noise.uniform((k - large, self.dim), self.dtype)
        steps = torch.cat([gaussian[:small] * cfg.naive_small_std, gaussian[small:] * cfg.naive_large_std,
                           (2.0 * uniform - 1.0) * cfg.naive_uniform_range]) * self.scale
        steps[0] = 0.0
        return self.mean + steps

    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        self._best = torch.argmin(costs)
        return torch.nn.functional.one_hot(self._best, costs.shape[0]).to(costs.dtype)

    def average(self, values: torch.Tensor) -> torch.Tensor:
        # The best row itself: the one-hot product gives the same and took 0.13 ms at 10,000 x 36, this 0.03.
        return values[self._best]


class MPPIOptimizer(SamplingOptimizer):
    """The paper's Algorithm 4: exponential weights with temperature lambda and beta = the best cost."""

    def sample(self, noise: NoiseStream) -> torch.Tensor:
        return self.mean + self._gaussian(noise, self.cfg.noise_std)

    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        return torch.softmax(-(costs - costs.min()) / self.cfg.temperature, dim=0)


class CEMOptimizer(SamplingOptimizer):
    """Cross-entropy method: mean and standard deviation of the elite samples, the deviation kept in bounds.

    The deviation adapts over a tick's iterations and restarts at ``noise_std`` every tick: carried
    across ticks, it collapsed onto ``std_min`` within a few ticks and aliengo fell in under a second.
    """

    def __init__(self, cfg: ControllerConfig, dim: int, device: torch.device, dtype: torch.dtype):
        super().__init__(cfg, dim, device, dtype)
        self.std = torch.full((dim,), cfg.noise_std, device=device, dtype=dtype)

    def start_tick(self) -> None:
        self.std.fill_(self.cfg.noise_std)

    def sample(self, noise: NoiseStream) -> torch.Tensor:
        return self.mean + self._gaussian(noise, self.std)

    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        self._elites = torch.topk(costs, self.cfg.num_elites, largest=False).indices
        return torch.zeros_like(costs).index_fill_(0, self._elites, 1.0 / self.cfg.num_elites)

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        mean = super().update(samples, costs)
        elites = samples[self._elites]
        self.std = (elites.std(dim=0) / self.scale).clamp(self.cfg.std_min, self.cfg.std_max)
        return mean


OPTIMIZERS: dict[str, type[SamplingOptimizer]] = {"naive": NaiveOptimizer, "mppi": MPPIOptimizer,
                                                 "cem": CEMOptimizer}
