"""Settings every predictive controller shares; each controller's config extends :class:`PredictiveConfig`.

Hydra composes ``conf/controller/<name>.yaml`` onto the config class that the controller registry
names (:mod:`quadsbs.mpc.registry`), so a key another controller uses is an unknown key here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from omegaconf import MISSING

import quadsbs.units as units
from quadsbs.units import scaled
from quadsbs.validation import finite, non_negative, one_of, positive, require


class Inertia(StrEnum):
    """Rigid-body inertia: the trunk with the legs locked in place, or with each leg a point mass at its hip."""

    composite = "composite"
    lumped = "lumped"


def _is_non_negative_number(text: str) -> bool:
    try:
        return math.isfinite(float(text)) and float(text) >= 0
    except ValueError:
        return False


class FrictionNormal(StrEnum):
    """The axis of the friction cone or pyramid."""

    world = "world"  # world z, as the paper's code has it
    ground = "ground"  # the estimated ground's normal (the plane through the feet)


@dataclass
class ModelConfig:
    """What the prediction assumes of the robot and the ground (``controller.model``)."""

    inertia: Inertia = Inertia.composite
    friction_coefficient: float = 0.5  # mu of the friction pyramid/cone the controller enforces
    friction_normal: FrictionNormal = FrictionNormal.world
    force_min: float = 0.0  # normal force bounds per stance leg [N]
    force_max_ratio: float = 1.0  # normal force upper bound, as a multiple of m g

    def __post_init__(self) -> None:
        positive(self, "controller.model", "friction_coefficient", "force_max_ratio")
        non_negative(self, "controller.model", "force_min")


@dataclass
class SolveConfig:
    """When the controller solves and when its forces reach the legs (``controller.solve``)."""

    frequency: float = 100.0  # how often the MPC is solved [Hz]
    # When a solve's forces reach the legs, in simulated time: "none" (at once, the simulation waits for
    # the controller), "measured" (after the solve's wall time), or a fixed number of milliseconds.
    latency: str = "none"

    def __post_init__(self) -> None:
        positive(self, "controller.solve", "frequency")
        require(self.latency in ("none", "measured") or _is_non_negative_number(self.latency),
                "controller.solve.latency", "must be none, measured or a finite non-negative number of milliseconds",
                self.latency)

    @property
    def latency_seconds(self) -> float | None:
        """The fixed latency in seconds, or None for "measured"; "none" is zero."""
        if self.latency == "measured":
            return None
        return 0.0 if self.latency == "none" else float(self.latency) / 1000.0


OBSERVER_SOURCES = ("estimate", "oracle")


@dataclass
class ObserverConfig:
    """The momentum-based wrench observer (``controller.observer``, beyond the paper; ``mpc/observer.py``)."""

    enabled: bool = False
    time_constant: float = scaled(units.TIME, 0.1)
    max_force: float = scaled(units.FORCE, 150.0)  # per component: a bad estimate cannot throw the plan
    max_torque: float = scaled(units.TORQUE, 50.0)  # per component
    # "estimate": the observer's; "oracle": the simulator's true disturbance, handed in each tick
    # (LocomotionController.true_wrench): an upper bound for studies, never a robot's setting
    source: str = "estimate"

    def __post_init__(self) -> None:
        one_of(self.source, "controller.observer.source", OBSERVER_SOURCES)
        positive(self, "controller.observer", "time_constant")
        non_negative(self, "controller.observer", "max_force", "max_torque")


@dataclass
class CostWeights:
    """Diagonal tracking weights on the single-rigid-body state and the forces; the defaults are the
    paper's (Turrisi et al.; iit-DLSLab/Quadruped-PyMPC)."""

    position: list[float] = scaled(units.PER_SQUARED_LENGTH, default_factory=lambda: [0.0, 0.0, 1500.0])  # x, y, z
    velocity: list[float] = scaled(units.PER_SQUARED_SPEED, default_factory=lambda: [200.0, 200.0, 200.0])  # vx, vy, vz
    orientation: list[float] = field(default_factory=lambda: [500.0, 500.0, 0.0])  # roll, pitch, yaw
    angular_rate: list[float] = scaled(units.PER_SQUARED_RATE, default_factory=lambda: [20.0, 20.0, 50.0])  # wx, wy, wz
    force: list[float] = scaled(units.PER_SQUARED_FORCE, default_factory=lambda: [0.1, 0.1, 0.001])  # fx, fy, fz (R)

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
    """Horizon, model, cost, solve rate and observer of a predictive controller; each group is its own
    dataclass, so that a controller's own settings nest beside them."""

    name: str = MISSING  # the registry name (quadsbs.mpc.registry.CONTROLLERS)
    horizon: int = 12  # N prediction steps
    dt: float = scaled(units.TIME, 0.02)  # prediction step
    model: ModelConfig = field(default_factory=ModelConfig)
    weights: CostWeights = field(default_factory=CostWeights)
    solve: SolveConfig = field(default_factory=SolveConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)

    def __post_init__(self) -> None:
        require(self.horizon >= 1, "controller.horizon", "must be a positive integer", self.horizon)
        positive(self, "controller", "dt")

    @property
    def step_frequency_adaptation(self):
        """The gait adaptation's settings (``GaitAdaptationConfig``) where the controller chooses the step
        frequency, else None."""
        return None
