"""Periodic gait schedule: one phase per leg in [0, 1), stance while phase < duty factor.

The phases are the state; the step frequency only sets how fast they advance, so changing the
frequency mid-run can never make a phase jump.
"""

from __future__ import annotations

import numpy as np
import torch

from quadsbs.config import GaitConfig


def contact_sequence(phases: np.ndarray, step_frequency: float, duty_factor: float, horizon: int,
                     dt: float) -> np.ndarray:
    """(horizon, 4) contact flags at t = 0, dt, ..., (horizon - 1) dt from the given leg phases."""
    steps = np.arange(horizon)[:, None] * dt * step_frequency
    return (np.mod(phases[None, :] + steps, 1.0) < duty_factor)


def batched_contact_sequence(phases: torch.Tensor, step_frequencies: torch.Tensor, duty_factor: float,
                             horizon: int, dt: float) -> torch.Tensor:
    """(K, horizon, 4) contact flags for K step frequencies (K,), all starting from the same leg phases (4,).

    Each sample's stance time D_f / f_s and swing time (1 - D_f) / f_s follow from its own frequency.
    """
    steps = torch.arange(horizon, device=phases.device, dtype=phases.dtype) * dt
    advanced = phases + steps[None, :, None] * step_frequencies[:, None, None]
    return torch.remainder(advanced, 1.0) < duty_factor


class GaitSchedule:
    def __init__(self, cfg: GaitConfig):
        self.name = cfg.name
        self.step_frequency = float(cfg.step_frequency)
        self.duty_factor = float(cfg.duty_factor)
        self.phases = np.mod(np.asarray(cfg.phase_offsets, dtype=float), 1.0)

    def advance(self, dt: float) -> None:
        self.phases = np.mod(self.phases + dt * self.step_frequency, 1.0)

    def set_step_frequency(self, step_frequency: float) -> None:
        if step_frequency < 0:
            raise ValueError(f"step_frequency must be non-negative, got {step_frequency}")
        self.step_frequency = float(step_frequency)

    def contact(self) -> np.ndarray:
        """(4,) whether each leg is scheduled in stance now."""
        return self.phases < self.duty_factor

    def contact_sequence(self, horizon: int, dt: float) -> np.ndarray:
        return contact_sequence(self.phases, self.step_frequency, self.duty_factor, horizon, dt)

    @property
    def stance_duration(self) -> float:
        """T_st = D_f / f_s [s] (infinite when standing)."""
        return self.duty_factor / self.step_frequency if self.step_frequency > 0 else float("inf")

    @property
    def swing_duration(self) -> float:
        """T_sw = (1 - D_f) / f_s [s] (infinite when standing)."""
        return (1 - self.duty_factor) / self.step_frequency if self.step_frequency > 0 else float("inf")

    def swing_progress(self) -> np.ndarray:
        """(4,) share of the swing completed, in [0, 1); 0 for stance legs."""
        progress = (self.phases - self.duty_factor) / (1 - self.duty_factor)
        return np.where(self.contact(), 0.0, progress)
