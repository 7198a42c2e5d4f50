"""Late touch-down: a leg the gait schedule puts down is taken as in stance only once its foot has found the
ground.

Until then it pushes nothing and keeps reaching down under its foothold (at ``reach_speed``), so that a
foot that lags its swing, or meets ground lower than planned, is not loaded in the air (where the stance
force would swing it back against an edge). Landed means: the measured contact flag, where the plant
gives one, or the foot's centre within ``tolerance`` of its planned touch-down height; after ``max_wait``
the leg is taken as down whatever it measures. A waiting leg keeps the foothold its swing aimed at: the
foothold reference of a leg the gait has put down is already its next step's, a stride on (stepping down,
a step lower), and chasing it would carry the foot over the edge it should land behind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import quadsbs.units as units
from quadsbs.units import scaled
from quadsbs.validation import positive


@dataclass
class TouchDownConfig:
    """``perception.touch_down``: a leg the gait puts down takes load only once its foot has found the ground."""

    enabled: bool = True
    tolerance: float = scaled(units.LENGTH, 0.01)  # of the foot's centre above its foothold that counts as landed
    max_wait: float = scaled(units.TIME, 0.1)  # after which a late leg is taken as down
    reach_speed: float = scaled(units.SPEED, 0.5)  # at which a late leg reaches on down

    def __post_init__(self) -> None:
        positive(self, "perception.touch_down", "tolerance", "max_wait", "reach_speed")


class TouchDownState(NamedTuple):
    contact: np.ndarray  # (4,) legs in stance that have found the ground
    targets: np.ndarray  # (4, 3) each leg's foothold: a waiting leg's its swing's, reached down by how long it waited


class TouchDown:
    def __init__(self, cfg: TouchDownConfig):
        self.tolerance, self.max_wait, self.reach_speed = cfg.tolerance, cfg.max_wait, cfg.reach_speed
        self.reset()

    def reset(self) -> None:
        self._down = np.ones(4, dtype=bool)
        self._waited = np.zeros(4)
        self._aimed = np.zeros((4, 3))  # each swing's last foothold (read only for a leg that has swung)
        self.late = 0  # touch-downs that waited for the ground

    def update(self, scheduled: np.ndarray, foot_height: np.ndarray, footholds: np.ndarray,
               measured: np.ndarray | None, elapsed: float) -> TouchDownState:
        """``scheduled`` (4,): the gait's stance legs; ``foot_height`` (4,) of the feet's centres, ``footholds``
        (4, 3) the foothold references of now (of the feet's centres, world)."""
        swinging = ~scheduled
        np.copyto(self._aimed, footholds, where=swinging[:, None])
        self._down[swinging] = False
        self._waited[swinging] = 0.0
        waiting = scheduled & ~self._down
        if not waiting.any():  # the usual tick: nothing to hold
            return TouchDownState(scheduled, footholds)
        landed = foot_height <= self._aimed[:, 2] + self.tolerance
        if measured is not None:
            landed |= measured
        self.late += int((waiting & ~landed & (self._waited == 0.0)).sum())
        self._down |= waiting & (landed | (self._waited >= self.max_wait))
        still = scheduled & ~self._down
        self._waited[still] += elapsed
        targets = np.where(still[:, None], self._aimed, footholds)
        targets[:, 2] -= np.where(still, self.reach_speed * self._waited, 0.0)
        return TouchDownState(scheduled & self._down, targets)
