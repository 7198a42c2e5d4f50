"""External wrenches on the base: a scheduled push and seeded random wrenches (world frame, [N, N m]).

Each episode's random wrenches come from its own generator seeded with the episode seed, apart from
the controller's noise, so two controllers run with the same seed meet the same disturbances.
"""

from __future__ import annotations

import numpy as np

from quadsbs.config import ScenarioConfig

_STREAM = 0xD157  # keeps the disturbance stream apart from other uses of the episode seed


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
