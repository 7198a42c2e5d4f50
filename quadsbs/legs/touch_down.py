"""Late touch-down: a leg the gait schedule puts down is taken as in stance only once its foot has found the
ground.

Until then it pushes nothing and keeps reaching down under its foothold (at ``reach_speed``), so that a
foot that lags its swing, or meets ground lower than planned, is not loaded in the air (where the stance
force would swing it back against an edge). Landed means: the measured contact flag, where the plant
gives one, or the foot's centre within ``tolerance`` of its planned touch-down height; after ``max_wait``
the leg is taken as down whatever it measures.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class TouchDownState(NamedTuple):
    contact: np.ndarray  # (4,) legs in stance that have found the ground
    reach: np.ndarray  # (4,) how far below its foothold each leg still waiting reaches [m]


class TouchDown:
    def __init__(self, tolerance: float, max_wait: float, reach_speed: float):
        self.tolerance, self.max_wait, self.reach_speed = tolerance, max_wait, reach_speed
        self.reset()

    def reset(self) -> None:
        self._down = np.ones(4, dtype=bool)
        self._waited = np.zeros(4)
        self.late = 0  # touch-downs that waited for the ground

    def update(self, scheduled: np.ndarray, foot_height: np.ndarray, touch_down_height: np.ndarray,
               measured: np.ndarray | None, elapsed: float) -> TouchDownState:
        """``scheduled`` (4,): the gait's stance legs; heights of the feet's centres and of their footholds (4,)."""
        swinging = ~scheduled
        self._down[swinging] = False
        self._waited[swinging] = 0.0
        waiting = scheduled & ~self._down
        landed = foot_height <= touch_down_height + self.tolerance
        if measured is not None:
            landed |= measured
        self.late += int((waiting & ~landed & (self._waited == 0.0)).sum())
        self._down |= waiting & (landed | (self._waited >= self.max_wait))
        still = scheduled & ~self._down
        self._waited[still] += elapsed
        return TouchDownState(scheduled & self._down, np.where(still, self.reach_speed * self._waited, 0.0))
