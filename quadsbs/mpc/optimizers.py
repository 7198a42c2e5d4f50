"""Sampling optimizers as small strategies over one rollout: draw samples around a mean, update from costs.

Every strategy works on flat parameter tensors (K, D) and keeps its state (the mean, and for CEM the
standard deviation) between ticks, which is the warm start.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import torch

from quadsbs.config import ControllerConfig


class SamplingOptimizer(ABC):
    def __init__(self, cfg: ControllerConfig, dim: int, device: torch.device, dtype: torch.dtype):
        self.cfg, self.dim, self.device, self.dtype = cfg, dim, device, dtype
        self.mean = torch.zeros(dim, device=device, dtype=dtype)
        self.scale = torch.ones(dim, device=device, dtype=dtype)  # per-parameter noise scale

    def reset(self) -> None:
        self.mean.zero_()

    @abstractmethod
    def sample(self, generator: torch.Generator) -> torch.Tensor:
        """(K, D) parameter samples; sample 0 is always the current mean."""

    @abstractmethod
    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        """Set the new mean from the samples' costs and return it."""

    def _noise(self, generator: torch.Generator, std: torch.Tensor | float) -> torch.Tensor:
        k = self.cfg.num_samples
        noise = torch.randn(k, self.dim, generator=generator, device=self.device, dtype=self.dtype)
        noise = noise * (std * self.scale)
        noise[0] = 0.0
        return noise


class NaiveOptimizer(SamplingOptimizer):
    """The paper's Algorithm 3: the best sample becomes the mean; the covariance never changes.

    Samples come in three equal groups around the mean, as in the reference implementation: small
    and large Gaussian steps and a uniform spread. Sample 0 is the mean itself, so on a static problem
    the best cost can never get worse.
    """

    def sample(self, generator: torch.Generator) -> torch.Tensor:
        k, cfg = self.cfg.num_samples, self.cfg
        small, large = k // 3, 2 * k // 3
        noise = torch.empty(k, self.dim, device=self.device, dtype=self.dtype)
        noise[:large].normal_(generator=generator)
        noise[:small] *= cfg.naive_small_std
        noise[small:large] *= cfg.naive_large_std
        noise[large:].uniform_(-cfg.naive_uniform_range, cfg.naive_uniform_range, generator=generator)
        noise *= self.scale
        noise[0] = 0.0
        return self.mean + noise

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        self.mean = samples[torch.argmin(costs)]
        return self.mean


class MPPIOptimizer(SamplingOptimizer):
    """The paper's Algorithm 4: exponential weights with temperature lambda and beta = the best cost."""

    def sample(self, generator: torch.Generator) -> torch.Tensor:
        return self.mean + self._noise(generator, self.cfg.noise_std)

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        weights = torch.softmax(-(costs - costs.min()) / self.cfg.temperature, dim=0)
        self.mean = weights @ samples
        return self.mean


class CEMOptimizer(SamplingOptimizer):
    """Cross-entropy method: mean and standard deviation of the elite samples, the deviation kept in bounds."""

    def __init__(self, cfg: ControllerConfig, dim: int, device: torch.device, dtype: torch.dtype):
        super().__init__(cfg, dim, device, dtype)
        self.std = torch.full((dim,), cfg.noise_std, device=device, dtype=dtype)

    def reset(self) -> None:
        super().reset()
        self.std.fill_(self.cfg.noise_std)

    def sample(self, generator: torch.Generator) -> torch.Tensor:
        return self.mean + self._noise(generator, self.std)

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        elites = samples[torch.topk(costs, self.cfg.num_elites, largest=False).indices]
        self.mean = elites.mean(dim=0)
        std = elites.std(dim=0) / self.scale
        self.std = std.clamp(self.cfg.std_min, self.cfg.std_max)
        return self.mean


OPTIMIZERS: dict[str, type[SamplingOptimizer]] = {"naive": NaiveOptimizer, "mppi": MPPIOptimizer,
                                                 "cem": CEMOptimizer}
