"""Settings every predictive controller shares; each controller's config extends :class:`PredictiveConfig`.

Hydra composes ``conf/controller/<name>.yaml`` onto the config class that the controller registry
names (:mod:`quadsbs.mpc.registry`), so a key another controller uses is an unknown key here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from omegaconf import MISSING

from quadsbs.mpc.observer import ObserverConfig
from quadsbs.validation import finite, require

INERTIA_MODELS = ("composite", "lumped")


def _is_non_negative_number(text: str) -> bool:
    try:
        return math.isfinite(float(text)) and float(text) >= 0
    except ValueError:
        return False


@dataclass
class CostWeights:
    """Diagonal tracking weights on the single-rigid-body state and the forces; the defaults are the
    paper's (Turrisi et al.; iit-DLSLab/Quadruped-PyMPC)."""

    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 1500.0])  # x, y, z
    velocity: list[float] = field(default_factory=lambda: [200.0, 200.0, 200.0])  # vx, vy, vz
    orientation: list[float] = field(default_factory=lambda: [500.0, 500.0, 0.0])  # roll, pitch, yaw
    angular_rate: list[float] = field(default_factory=lambda: [20.0, 20.0, 50.0])  # wx, wy, wz
    force: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.001])  # fx, fy, fz (R)

    def __post_init__(self) -> None:
        for key in ("position", "velocity", "orientation", "angular_rate", "force"):
            values = list(getattr(self, key))
            require(len(values) == 3, f"controller.weights.{key}", "must have 3 values", values)
            require(finite(values) and all(v >= 0 for v in values), f"controller.weights.{key}",
                    "must be non-negative and finite", values)

    def state(self) -> list[float]:
        """The 12 state weights in :meth:`RigidBodyState.as_vector` order."""
        return [*self.position, *self.velocity, *self.orientation, *self.angular_rate]


@dataclass
class PredictiveConfig:
    """Horizon, rates, force bounds, model and cost of a predictive controller."""

    name: str = MISSING  # the registry name (quadsbs.mpc.registry.CONTROLLERS)
    horizon: int = 12  # N prediction steps
    dt: float = 0.02  # prediction step [s]
    frequency: float = 100.0  # how often the MPC is solved [Hz]
    friction_coefficient: float = 0.5  # mu of the friction pyramid/cone the controller enforces
    force_min: float = 0.0  # normal force bounds per stance leg [N]
    force_max_ratio: float = 1.0  # normal force upper bound, as a multiple of m g
    inertia: str = "composite"  # rigid-body inertia: "composite" (legs locked) or "lumped" (legs at the hips)
    weights: CostWeights = field(default_factory=CostWeights)
    # When a solve's forces reach the legs, in simulated time: "none" (at once, the simulation waits for
    # the controller), "measured" (after the solve's wall time), or a fixed number of milliseconds.
    latency: str = "none"
    # Beyond the paper: a momentum-based estimate of the external wrench, held constant over the horizon.
    disturbance_observer: bool = False
    observer: ObserverConfig = field(default_factory=ObserverConfig)

    def __post_init__(self) -> None:
        require(self.horizon >= 1, "controller.horizon", "must be a positive integer", self.horizon)
        for key in ("dt", "frequency", "friction_coefficient", "force_max_ratio"):
            value = getattr(self, key)
            require(finite(value) and value > 0, f"controller.{key}", "must be positive and finite", value)
        require(finite(self.force_min) and self.force_min >= 0, "controller.force_min",
                "must be non-negative and finite", self.force_min)
        require(self.inertia in INERTIA_MODELS, "controller.inertia", f"must be one of {INERTIA_MODELS}",
                self.inertia)
        require(self.latency in ("none", "measured") or _is_non_negative_number(self.latency), "controller.latency",
                "must be none, measured or a finite non-negative number of milliseconds", self.latency)

    @property
    def latency_seconds(self) -> float | None:
        """The fixed latency in seconds, or None for "measured"; "none" is zero."""
        if self.latency == "measured":
            return None
        return 0.0 if self.latency == "none" else float(self.latency) / 1000.0

    @property
    def adapts_gait(self) -> bool:
        """Whether the controller chooses the step frequency (sampling controllers with gait adaptation)."""
        return False

    @property
    def switches_frequency_in_swing(self) -> bool:
        """Whether the gait takes a chosen step frequency at once, re-timing swings in progress."""
        return False
