"""The contact schedule a predictive controller plans over: leg phases now, step frequency, duty factor.

The gait module advances it in time; the controllers only read it, so they need not know the gait.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def in_stance(phases: np.ndarray, duty_factor: float) -> np.ndarray:
    """Whether each leg is in stance: its phase below the duty factor."""
    return phases < duty_factor


def contact_sequence(phases: np.ndarray, step_frequency: float, duty_factor: float, horizon: int,
                     dt: float) -> np.ndarray:
    """(horizon, 4) contact flags at t = 0, dt, ..., (horizon - 1) dt from the given leg phases."""
    steps = np.arange(horizon)[:, None] * dt * step_frequency
    return in_stance(np.mod(phases[None, :] + steps, 1.0), duty_factor)


@dataclass(frozen=True)
class ContactSchedule:
    """A periodic gait seen from now: leg ``phases`` (4,) in [0, 1), a leg is in stance while its phase
    is below ``duty_factor``; phases advance at ``step_frequency`` [Hz] (0: they stand still)."""

    phases: np.ndarray
    step_frequency: float
    duty_factor: float

    def contact(self) -> np.ndarray:
        """(4,) whether each leg is in stance now."""
        return in_stance(self.phases, self.duty_factor)

    def contact_sequence(self, horizon: int, dt: float) -> np.ndarray:
        """(horizon, 4) contact flags at t = 0, dt, ..., (horizon - 1) dt."""
        return contact_sequence(self.phases, self.step_frequency, self.duty_factor, horizon, dt)
