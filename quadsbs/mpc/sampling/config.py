"""Settings shared by the sampling MPCs; each optimizer's config (``optimizers.py``) extends
:class:`SamplingConfig` with its own fields."""

from __future__ import annotations

from dataclasses import dataclass, field

from quadsbs.constants import MAX_STEP_FREQUENCY
from quadsbs.mpc.config import CostWeights, PredictiveConfig
from quadsbs.validation import finite, require

FRICTION_MODELS = ("cone", "box")
FREQUENCY_SAMPLING = ("discrete", "continuous")
FREQUENCY_SWITCH = ("full_stance", "immediate")


@dataclass
class SamplingConfig(PredictiveConfig):
    """K force-spline samples per iteration, rolled out through the single-rigid-body model.

    The paper's sampling controllers have no force term in the cost; the composite inertia (legs locked)
    is what one iteration per tick can follow (docs/architecture.md).
    """

    inertia: str = "composite"
    weights: CostWeights = field(default_factory=lambda: CostWeights(force=[0.0, 0.0, 0.0]))
    num_samples: int = 10000  # K rollouts per iteration
    iterations: int = 1  # optimizer iterations per control tick (the least, with a time budget)
    # Anytime iterations: after ``iterations``, go on while the next one is expected to end within this
    # many milliseconds of the tick's start (0: off), so a faster machine buys more iterations.
    time_budget_ms: float = 0.0
    num_knots: int = 3  # P spline knots per force component and leg
    friction_model: str = "cone"  # "cone": exact projection onto the friction cone; "box": clip f_x, f_y
    horizontal_scale: float = 0.333  # noise on f_x, f_y knots relative to f_z knots
    knot_weight: float = 1e-4  # cost per N^2 of knot value: keeps knots of swing legs from drifting
    compile: bool = True  # torch.compile sampling, rollout and cost (false: the eager reference path)
    # Gait frequency adaptation (the paper's section IV-C): each sample also carries a step frequency.
    gait_adaptation: bool = False
    step_frequencies: list[float] = field(default_factory=lambda: [1.3, 2.0, 2.4])  # [Hz] the sampled set
    nominal_step_frequency: float = 1.3  # [Hz] the efficient rate the regulariser pulls towards
    frequency_weight: float = 100.0  # rho of rho (f - f_nominal)^2
    frequency_sampling: str = "discrete"  # "discrete": uniform over the set; "continuous": uniform in its range
    # When the gait takes the chosen frequency: "full_stance" (the next time all four feet are down) or
    # "immediate" (at once, swings in progress re-timed), which is what the rollouts assumed.
    frequency_switch: str = "full_stance"
    # Beyond the paper: step sizes along a Gauss-Newton direction of the cost's residuals (linearised by
    # finite differences over D + 1 rollouts), added as candidates among each stratum's samples; [] = off.
    gauss_newton_steps: list[float] = field(default_factory=list)
    gauss_newton_damping: float = 1e-2  # lambda of (J^T J + lambda I)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(self.num_samples >= 1, "controller.num_samples", "must be a positive integer", self.num_samples)
        require(self.iterations >= 1, "controller.iterations", "must be a positive integer", self.iterations)
        require(0 <= self.time_budget_ms < float("inf"), "controller.time_budget_ms",
                "must be a non-negative number of milliseconds (0: off)", self.time_budget_ms)
        # The spline's knots sit at distinct steps of the horizon, its first and last included (knot_times).
        require(self.horizon >= 2, "controller.horizon", "must be at least 2 for the force spline", self.horizon)
        require(1 <= self.num_knots <= self.horizon, "controller.num_knots",
                "must be a positive integer at most controller.horizon", self.num_knots)
        require(self.friction_model in FRICTION_MODELS, "controller.friction_model",
                f"must be one of {FRICTION_MODELS}", self.friction_model)
        for key in ("horizontal_scale", "gauss_newton_damping"):
            value = getattr(self, key)
            require(finite(value) and value > 0, f"controller.{key}", "must be positive and finite", value)
        for key in ("knot_weight", "frequency_weight"):
            value = getattr(self, key)
            require(finite(value) and value >= 0, f"controller.{key}", "must be non-negative and finite", value)
        require(finite(self.gauss_newton_steps) and all(step > 0 for step in self.gauss_newton_steps),
                "controller.gauss_newton_steps", "must all be positive and finite", list(self.gauss_newton_steps))
        frequencies = list(self.step_frequencies)
        require(len(frequencies) > 0, "controller.step_frequencies", "must not be empty", frequencies)
        require(all(0 < f <= MAX_STEP_FREQUENCY for f in frequencies), "controller.step_frequencies",
                f"must all be in (0, {MAX_STEP_FREQUENCY:g}] Hz", frequencies)
        require(any(abs(f - self.nominal_step_frequency) < 1e-9 for f in frequencies),
                "controller.step_frequencies", f"must contain the nominal {self.nominal_step_frequency} Hz",
                frequencies)
        require(self.frequency_sampling in FREQUENCY_SAMPLING, "controller.frequency_sampling",
                f"must be one of {FREQUENCY_SAMPLING}", self.frequency_sampling)
        require(self.frequency_switch in FREQUENCY_SWITCH, "controller.frequency_switch",
                f"must be one of {FREQUENCY_SWITCH}", self.frequency_switch)
        require(self.num_samples >= self.strata * (len(self.gauss_newton_steps) + 1), "controller.num_samples",
                "must be at least the number of step frequencies x (1 + len(controller.gauss_newton_steps))",
                self.num_samples)

    @property
    def adapts_gait(self) -> bool:
        return self.gait_adaptation

    @property
    def switches_frequency_in_swing(self) -> bool:
        return self.frequency_switch == "immediate"

    @property
    def strata(self) -> int:
        """Groups of samples with their own optimizer: one per frequency of a discrete set, else one."""
        return len(self.step_frequencies) if self.gait_adaptation and self.frequency_sampling == "discrete" else 1

    @property
    def samples_per_stratum(self) -> int:
        return self.num_samples // self.strata
