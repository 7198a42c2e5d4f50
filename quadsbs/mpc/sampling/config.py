"""Settings shared by the sampling MPCs; each optimizer's config (``optimizers.py``) extends
:class:`SamplingConfig` with its own fields."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import quadsbs.units as units
from quadsbs.constants import MAX_STEP_FREQUENCY
from quadsbs.mpc.config import CostWeights, FrictionNormal, ModelConfig, PredictiveConfig, SolveConfig
from quadsbs.units import scaled
from quadsbs.validation import finite, non_negative, positive, require


class FrictionModel(StrEnum):
    cone = "cone"  # the exact projection onto the friction cone
    box = "box"  # f_z clipped, then f_x and f_y each to +-mu f_z (the reference implementation's)


@dataclass
class SamplingModelConfig(ModelConfig):
    friction_model: FrictionModel = FrictionModel.cone  # how each sampled force is made feasible

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.friction_normal == FrictionNormal.world or self.friction_model == FrictionModel.cone,
                "controller.model.friction_normal", "=ground needs controller.model.friction_model=cone",
                self.friction_normal)


@dataclass
class SamplingSolveConfig(SolveConfig):
    iterations: int = 1  # optimizer iterations per control tick (the least, with a time budget)
    # Anytime iterations: after ``iterations``, go on while the next one is expected to end within this
    # many milliseconds of the tick's start (0: off), so a faster machine buys more iterations.
    time_budget_ms: float = 0.0
    compile: bool = True  # compiled sampling, rollout and cost (false: the eager reference path)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.iterations >= 1, "controller.solve.iterations", "must be a positive integer", self.iterations)
        require(0 <= self.time_budget_ms < float("inf"), "controller.solve.time_budget_ms",
                "must be a non-negative number of milliseconds (0: off)", self.time_budget_ms)


@dataclass
class SplineConfig:
    """The force parametrisation (``controller.spline``)."""

    num_knots: int = 3  # P spline knots per force component and leg
    horizontal_scale: float = 0.333  # noise on f_x, f_y knots relative to f_z knots
    knot_weight: float = scaled(units.PER_SQUARED_FORCE, 1e-4)  # of knot values: keeps swing legs' knots from drifting

    def __post_init__(self) -> None:
        positive(self, "controller.spline", "horizontal_scale")
        non_negative(self, "controller.spline", "knot_weight")


@dataclass
class GaussNewtonConfig:
    """Beyond the paper: step sizes along a Gauss-Newton direction of the cost's residuals (linearised by
    finite differences over D + 1 rollouts), added as candidates among each stratum's samples."""

    steps: list[float] = field(default_factory=list)  # [] = off
    damping: float = scaled(units.PER_SQUARED_FORCE, 1e-2)  # lambda of (J^T J + lambda I), J^T J per N^2

    def __post_init__(self) -> None:
        require(finite(self.steps) and all(step > 0 for step in self.steps), "controller.gauss_newton.steps",
                "must all be positive and finite", list(self.steps))
        positive(self, "controller.gauss_newton", "damping")


class FrequencySampling(StrEnum):
    discrete = "discrete"  # one stratum per frequency of the set
    continuous = "continuous"  # each sample uniform in the set's range


class FrequencySwitch(StrEnum):
    """When the gait takes the chosen frequency."""

    full_stance = "full_stance"  # the next time all four feet are down
    immediate = "immediate"  # at once, swings in progress re-timed: what the rollouts assumed
    # At once while every swing in progress lands within 3 cm of its lift-off height, else at full stance:
    # a swing re-timed on its way down a stair cut short the path over the edge (docs/results_terrain.md).
    immediate_on_level = "immediate_on_level"


@dataclass
class GaitAdaptationConfig:
    """``controller.gait_adaptation``: whether and how the sampler chooses the step frequency."""

    enabled: bool = False
    frequencies: list[float] = scaled(units.FREQUENCY, default_factory=lambda: [1.3, 2.0, 2.4])  # the sampled set
    nominal: float = scaled(units.FREQUENCY, 1.3)  # the efficient rate the regulariser pulls towards
    weight: float = scaled(units.PER_SQUARED_RATE, 100.0)  # rho of rho (f - f_nominal)^2
    sampling: FrequencySampling = FrequencySampling.discrete
    switch: FrequencySwitch = FrequencySwitch.full_stance

    def __post_init__(self) -> None:
        frequencies = list(self.frequencies)
        require(len(frequencies) > 0, "controller.gait_adaptation.frequencies", "must not be empty", frequencies)
        require(all(0 < f <= MAX_STEP_FREQUENCY for f in frequencies), "controller.gait_adaptation.frequencies",
                f"must all be in (0, {MAX_STEP_FREQUENCY:g}] Hz", frequencies)
        require(any(abs(f - self.nominal) < 1e-9 for f in frequencies), "controller.gait_adaptation.frequencies",
                f"must contain the nominal {self.nominal} Hz", frequencies)
        non_negative(self, "controller.gait_adaptation", "weight")

    @property
    def strata(self) -> int:
        """Groups of samples with their own optimizer: one per frequency of a discrete set, else one."""
        discrete = self.enabled and self.sampling == FrequencySampling.discrete
        return len(self.frequencies) if discrete else 1


@dataclass
class SamplingConfig(PredictiveConfig):
    """K force-spline samples per iteration, rolled out through the single-rigid-body model; each
    optimizer's config (``optimizers.py``) adds its own ``optimizer`` group.

    The paper's sampling controllers have no force term in the cost; the composite inertia (legs locked)
    is what one iteration per tick can follow (docs/architecture.md).
    """

    num_samples: int = 10000  # K rollouts per iteration
    model: SamplingModelConfig = field(default_factory=SamplingModelConfig)
    weights: CostWeights = field(default_factory=lambda: CostWeights(force=[0.0, 0.0, 0.0]))
    solve: SamplingSolveConfig = field(default_factory=SamplingSolveConfig)
    spline: SplineConfig = field(default_factory=SplineConfig)
    gait_adaptation: GaitAdaptationConfig = field(default_factory=GaitAdaptationConfig)
    gauss_newton: GaussNewtonConfig = field(default_factory=GaussNewtonConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.num_samples >= 1, "controller.num_samples", "must be a positive integer", self.num_samples)
        # The spline's knots sit at distinct steps of the horizon, its first and last included (knot_times).
        require(self.horizon >= 2, "controller.horizon", "must be at least 2 for the force spline", self.horizon)
        require(1 <= self.spline.num_knots <= self.horizon, "controller.spline.num_knots",
                "must be a positive integer at most controller.horizon", self.spline.num_knots)
        require(self.num_samples >= self.strata * (len(self.gauss_newton.steps) + 1), "controller.num_samples",
                "must be at least the number of step frequencies x (1 + len(controller.gauss_newton.steps))",
                self.num_samples)

    @property
    def step_frequency_adaptation(self) -> GaitAdaptationConfig | None:
        return self.gait_adaptation if self.gait_adaptation.enabled else None

    @property
    def strata(self) -> int:
        return self.gait_adaptation.strata

    @property
    def samples_per_stratum(self) -> int:
        return self.num_samples // self.strata
