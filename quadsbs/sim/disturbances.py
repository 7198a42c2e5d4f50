"""External wrenches on the base: a scheduled push and seeded random wrenches (world frame, [N, N m]).

Each episode's random wrenches come from its own generator seeded with the episode seed, apart from
the controller's noise, so two controllers run with the same seed meet the same disturbances.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from omegaconf import MISSING

from quadsbs.validation import finite, require

_STREAM = 0xD157  # keeps the disturbance stream apart from other uses of the episode seed


@dataclass
class ScenarioConfig:
    """The world the robot is in and what is done to it (the ``scenario`` config group)."""

    name: str = MISSING
    friction: float = 1.0  # ground sliding friction coefficient
    wrench: list[float] = field(default_factory=lambda: [0.0] * 6)  # constant world-frame force, torque on the base
    wrench_start: float = 0.0  # [s]
    wrench_duration: float = 0.0  # [s]; 0: no wrench
    # Random wrenches (the paper's Fig. 3 and Table I): from random_wrench_start, every
    # random_wrench_period a new wrench, each component uniform in +-random_wrench_bound [N, N m],
    # acting for random_wrench_hold. Drawn from the episode seed: every controller meets the same ones.
    random_wrench_bound: float = 0.0  # 0: none
    random_wrench_start: float = 0.0  # [s]
    random_wrench_period: float = 2.0  # [s]
    random_wrench_hold: float = 2.0  # [s]

    def __post_init__(self) -> None:
        require(finite(self.friction) and self.friction > 0, "scenario.friction", "must be positive and finite",
                self.friction)
        require(len(self.wrench) == 6 and finite(self.wrench), "scenario.wrench", "must have 6 finite values",
                list(self.wrench))
        for key in ("wrench_start", "random_wrench_start"):
            require(finite(getattr(self, key)), f"scenario.{key}", "must be finite", getattr(self, key))
        for key in ("wrench_duration", "random_wrench_bound"):
            value = getattr(self, key)
            require(finite(value) and value >= 0, f"scenario.{key}", "must be non-negative and finite", value)
        require(finite(self.random_wrench_period) and self.random_wrench_period > 0, "scenario.random_wrench_period",
                "must be positive and finite", self.random_wrench_period)
        require(0 < self.random_wrench_hold <= self.random_wrench_period, "scenario.random_wrench_hold",
                "must be in (0, random_wrench_period]", self.random_wrench_hold)


def push_interval(scenario: ScenarioConfig) -> tuple[float, float] | None:
    """(start, end) [s] of the scheduled push, or None when there is none."""
    if scenario.wrench_duration <= 0:
        return None
    return scenario.wrench_start, scenario.wrench_start + scenario.wrench_duration


class Disturbance:
    """The scenario's wrench on the base as a function of time, for one episode of ``duration`` seconds."""

    def __init__(self, scenario: ScenarioConfig, seed: int, duration: float):
        self.scenario = scenario
        self.push = push_interval(scenario)
        bound = scenario.random_wrench_bound
        count = 0
        if bound > 0 and duration > scenario.random_wrench_start:
            count = int(np.ceil((duration - scenario.random_wrench_start) / scenario.random_wrench_period))
        rng = np.random.default_rng([seed, _STREAM])
        self.random_wrenches = rng.uniform(-bound, bound, size=(count, 6))  # one row per period

    def random_interval(self, index: int) -> tuple[float, float]:
        start = self.scenario.random_wrench_start + index * self.scenario.random_wrench_period
        return start, start + self.scenario.random_wrench_hold

    def wrench(self, time: float) -> np.ndarray:
        """(6,) force and torque on the base at ``time`` [s]."""
        total = np.zeros(6)
        if self.push is not None and self.push[0] <= time < self.push[1]:
            total += np.asarray(self.scenario.wrench, dtype=float)
        s = self.scenario
        if len(self.random_wrenches) and time >= s.random_wrench_start:
            index = int((time - s.random_wrench_start) // s.random_wrench_period)
            if index < len(self.random_wrenches) and time < self.random_interval(index)[1]:
                total += self.random_wrenches[index]
        return total
