"""Sampling optimizers: draw samples around a mean and update it from their costs.

Every optimizer works on flat parameter tensors (K, D), stored samples last ((D, K) in memory, the
layout the rollout kernel reads contiguously), and owns its state (the mean, and for CEM the
standard deviation), which is the warm start: the strata set each mean one control period on between
ticks. Each has its config class here, the schema of its ``conf/controller/<name>.yaml``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import torch

import quadsbs.units as units
from quadsbs.mpc.sampling.config import SamplingConfig
from quadsbs.mpc.sampling.noise import NoiseStream
from quadsbs.units import scaled
from quadsbs.validation import finite, positive, require


@dataclass
class NaiveOptimizerConfig:
    small_std: float = scaled(units.FORCE, 0.2)  # first third of the samples
    large_std: float = scaled(units.FORCE, 3.0)  # second third
    uniform_range: float = scaled(units.FORCE, 10.0)  # last third, uniform in +-range

    def __post_init__(self) -> None:
        positive(self, "controller.optimizer", "small_std", "large_std", "uniform_range")


@dataclass
class MPPIOptimizerConfig:
    noise_std: float = scaled(units.FORCE, 3.0)  # sampling standard deviation
    temperature: float = 1.0  # lambda

    def __post_init__(self) -> None:
        positive(self, "controller.optimizer", "noise_std", "temperature")


@dataclass
class CEMOptimizerConfig:
    noise_std: float = scaled(units.FORCE, 3.0)  # the standard deviation each tick starts from
    num_elites: int = 10
    std_min: float = scaled(units.FORCE, 0.2)  # standard deviation bounds
    std_max: float = scaled(units.FORCE, 5.0)

    def __post_init__(self) -> None:
        positive(self, "controller.optimizer", "noise_std")
        require(finite(self.std_max), "controller.optimizer.std_max", "must be finite", self.std_max)
        require(0 < self.std_min <= self.std_max, "controller.optimizer.std_min",
                "must be positive and at most controller.optimizer.std_max", (self.std_min, self.std_max))


@dataclass
class NaiveConfig(SamplingConfig):
    """The paper's naive sampling MPC (``controller=naive``)."""

    name: str = "naive"
    optimizer: NaiveOptimizerConfig = field(default_factory=NaiveOptimizerConfig)


@dataclass
class MPPIConfig(SamplingConfig):
    """The paper's MPPI (``controller=mppi``)."""

    name: str = "mppi"
    optimizer: MPPIOptimizerConfig = field(default_factory=MPPIOptimizerConfig)


@dataclass
class CEMConfig(SamplingConfig):
    """Cross-entropy method (``controller=cem``)."""

    name: str = "cem"
    optimizer: CEMOptimizerConfig = field(default_factory=CEMOptimizerConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(2 <= self.optimizer.num_elites <= self.samples_per_stratum, "controller.optimizer.num_elites",
                "must be at least 2 and at most the samples per step frequency", self.optimizer.num_elites)


class SamplingOptimizer(ABC):
    """``num_samples`` samples of ``scale.shape[0]`` parameters; ``scale`` is each parameter's noise scale."""

    def __init__(self, cfg: SamplingConfig, num_samples: int, scale: torch.Tensor):
        self.cfg, self.num_samples, self.scale = cfg, num_samples, scale
        self.dim = scale.shape[0]
        self._mean = torch.zeros_like(scale)

    @property
    def mean(self) -> torch.Tensor:
        """(D,) the current solution; set between ticks to warm start the next (the same plan, one period on)."""
        return self._mean

    @mean.setter
    def mean(self, mean: torch.Tensor) -> None:
        self._mean = mean

    def reset(self) -> None:
        self._mean.zero_()

    def start_tick(self) -> None:  # noqa: B027 - optional hook, most optimizers need nothing here
        """Called before a tick's iterations; the mean carries over as the warm start."""

    @property
    def std(self) -> torch.Tensor | None:
        """(D,) the standard deviation the draw uses in units of the noise scale, where it adapts; else None."""
        return None

    def sample(self, noise: NoiseStream) -> torch.Tensor:
        """(K, D) parameter samples around the current mean, stored samples last; sample 0 is the mean."""
        return self.draw(noise, self.num_samples, self._mean, self.std).T

    @abstractmethod
    def draw(self, noise: NoiseStream, count: int, mean: torch.Tensor, std: torch.Tensor | None) -> torch.Tensor:
        """(D, count) samples around ``mean`` (D,), column 0 the mean itself; ``std`` as :attr:`std` gives it.
        A pure function of its arguments and the config (no optimizer state is read), so that it compiles
        once for every count and every state."""

    @abstractmethod
    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        """Set the new mean from the samples' costs and return it."""

    @classmethod
    def update_strata(cls, optimizers: list[SamplingOptimizer], samples: torch.Tensor, costs: torch.Tensor) -> None:
        """Each of S ``optimizers``' :meth:`update` from its stratum of (D, S, K_s) ``samples`` and (S, K_s)
        ``costs``; an optimizer may do them all in one go."""
        for i, (optimizer, stratum_costs) in enumerate(zip(optimizers, costs, strict=True)):
            optimizer.update(samples[:, i].T, stratum_costs)

    @abstractmethod
    def average(self, values: torch.Tensor) -> torch.Tensor:
        """Per-sample ``values`` (K, ...) combined as the last update combined the samples (the chosen step
        frequency, say)."""

    @staticmethod
    def _around(mean: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """(D, K) samples of (D, K) ``steps`` from ``mean``; sample 0 is the mean."""
        steps[:, 0] = 0.0
        return mean[:, None] + steps

    def _gaussian(self, noise: NoiseStream, count: int, mean: torch.Tensor, std: torch.Tensor | float) -> torch.Tensor:
        """(D, count) samples of Gaussian steps with standard deviation ``std`` times the noise scale."""
        steps = noise.normal((self.dim, count), self.scale.dtype) * (std * self.scale)[:, None]
        return self._around(mean, steps)


class WeightedOptimizer(SamplingOptimizer):
    """An optimizer whose new mean is a weighted average of the samples."""

    @abstractmethod
    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        """(K,) non-negative weights summing to one: how much each sample counts in the new mean."""

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        self._last_weights = self.weights(costs)
        self._mean = self.average(samples)
        return self._mean

    def average(self, values: torch.Tensor) -> torch.Tensor:
        return torch.tensordot(self._last_weights, values, dims=1)


class NaiveOptimizer(SamplingOptimizer):
    """The paper's Algorithm 3: the best sample becomes the mean; the covariance never changes.

    Samples come in three equal groups around the mean, as in iit-DLSLab/Quadruped-PyMPC: small and
    large Gaussian steps and a uniform spread. Sample 0 is the mean itself, so on a static problem the
    best cost can never get worse.
    """

    cfg: NaiveConfig

    def draw(self, noise: NoiseStream, count: int, mean: torch.Tensor, std: torch.Tensor | None) -> torch.Tensor:
        k, cfg, dtype = count, self.cfg.optimizer, self.scale.dtype
        small, large = k // 3, 2 * k // 3
        gaussian = noise.normal((self.dim, large), dtype)
        uniform = noise.uniform((self.dim, k - large), dtype)
        steps = torch.cat([gaussian[:, :small] * cfg.small_std, gaussian[:, small:] * cfg.large_std,
                           (2.0 * uniform - 1.0) * cfg.uniform_range], dim=1) * self.scale[:, None]
        return self._around(mean, steps)

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        self._best = torch.argmin(costs)
        self._mean = samples[self._best]
        return self._mean

    @classmethod
    def update_strata(cls, optimizers: list[SamplingOptimizer], samples: torch.Tensor, costs: torch.Tensor) -> None:
        # Every stratum's best at once (argmin takes the first minimum, as each stratum's alone does).
        best = costs.argmin(dim=1)
        columns = best + torch.arange(0, costs.numel(), costs.shape[1], device=best.device)
        means = samples.reshape(samples.shape[0], -1).index_select(1, columns).T  # (S, D)
        for optimizer, stratum_best, mean in zip(optimizers, best.unbind(0), means.unbind(0), strict=True):
            optimizer._best, optimizer._mean = stratum_best, mean

    def average(self, values: torch.Tensor) -> torch.Tensor:
        return values[self._best]


class MPPIOptimizer(WeightedOptimizer):
    """The paper's Algorithm 4: exponential weights with temperature lambda and beta = the best cost."""

    cfg: MPPIConfig

    def draw(self, noise: NoiseStream, count: int, mean: torch.Tensor, std: torch.Tensor | None) -> torch.Tensor:
        return self._gaussian(noise, count, mean, self.cfg.optimizer.noise_std)

    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        return torch.softmax(-(costs - costs.min()) / self.cfg.optimizer.temperature, dim=0)


class CEMOptimizer(WeightedOptimizer):
    """Cross-entropy method: mean and standard deviation of the elite samples, the deviation kept in bounds.

    The deviation adapts over a tick's iterations and restarts at ``noise_std`` every tick: carried
    across ticks, it collapsed onto ``std_min`` within a few ticks and the robot fell.
    """

    cfg: CEMConfig

    def __init__(self, cfg: CEMConfig, num_samples: int, scale: torch.Tensor):
        super().__init__(cfg, num_samples, scale)
        self._std = torch.full_like(scale, cfg.optimizer.noise_std)

    @property
    def std(self) -> torch.Tensor:
        return self._std

    def start_tick(self) -> None:
        self._std.fill_(self.cfg.optimizer.noise_std)

    def draw(self, noise: NoiseStream, count: int, mean: torch.Tensor, std: torch.Tensor | None) -> torch.Tensor:
        return self._gaussian(noise, count, mean, std)

    def weights(self, costs: torch.Tensor) -> torch.Tensor:
        self._elites = torch.topk(costs, self.cfg.optimizer.num_elites, largest=False).indices
        return torch.zeros_like(costs).index_fill_(0, self._elites, 1.0 / self.cfg.optimizer.num_elites)

    def update(self, samples: torch.Tensor, costs: torch.Tensor) -> torch.Tensor:
        mean = super().update(samples, costs)
        elites = samples[self._elites]
        self._std = (elites.std(dim=0) / self.scale).clamp(self.cfg.optimizer.std_min, self.cfg.optimizer.std_max)
        return mean
