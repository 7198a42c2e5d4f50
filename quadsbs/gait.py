"""Periodic gait schedule: one phase per leg in [0, 1), stance while phase < duty factor.

The phases are the state; the step frequency only sets how fast they advance, so changing the
frequency mid-run can never make a phase jump.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import MISSING

import quadsbs.units as units
from quadsbs.constants import MAX_STEP_FREQUENCY
from quadsbs.schedule import ContactSchedule, in_stance
from quadsbs.units import scaled
from quadsbs.validation import finite, require


@dataclass
class GaitConfig:
    """A periodic gait (the ``gait`` config group). ``step_frequency = 0`` freezes the phases (``stand``), which
    only makes sense with every leg in stance at its phase offset."""

    name: str = MISSING
    step_frequency: float = scaled(units.FREQUENCY, MISSING)
    duty_factor: float = MISSING  # share of the cycle a leg is in stance
    phase_offsets: list[float] = MISSING  # FL, FR, RL, RR, in cycles

    def __post_init__(self) -> None:
        require(0 <= self.step_frequency <= MAX_STEP_FREQUENCY, "gait.step_frequency",
                f"must be in [0, {MAX_STEP_FREQUENCY:g}] Hz", self.step_frequency)
        require(0 < self.duty_factor < 1, "gait.duty_factor", "must be in (0, 1)", self.duty_factor)
        offsets = list(self.phase_offsets)
        require(len(offsets) == 4 and finite(offsets), "gait.phase_offsets",
                "must have 4 finite values (FL, FR, RL, RR)", offsets)
        require(self.step_frequency > 0 or all(o % 1.0 < self.duty_factor for o in offsets), "gait.step_frequency",
                "must be positive when a leg starts in swing (at 0 Hz it would never land)", self.step_frequency)


def paired_legs(phase_offsets: list[float]) -> tuple[tuple[int, int], ...]:
    """The legs (indices, FL FR RL RR) that step together two by two: a trot's diagonals, a pace's sides, a
    bound's ends; none for a gait whose legs each step alone (a crawl)."""
    phases = np.round(np.mod(np.asarray(phase_offsets, dtype=float), 1.0), 6)
    groups = [tuple(int(leg) for leg in np.flatnonzero(phases == phase)) for phase in np.unique(phases)]
    return tuple(group for group in groups if len(group) == 2)


class GaitSchedule:
    def __init__(self, cfg: GaitConfig):
        self.name = cfg.name
        self.step_frequency = float(cfg.step_frequency)
        self.duty_factor = float(cfg.duty_factor)
        self.phases = np.mod(np.asarray(cfg.phase_offsets, dtype=float), 1.0)
        self._requested_frequency: float | None = None

    def advance(self, dt: float) -> None:
        self.phases = np.mod(self.phases + dt * self.step_frequency, 1.0)

    def set_step_frequency(self, step_frequency: float) -> None:
        if step_frequency < 0:
            raise ValueError(f"step_frequency must be non-negative, got {step_frequency}")
        self.step_frequency = float(step_frequency)

    def request_step_frequency(self, step_frequency: float) -> None:
        """Ask for a new rate; :meth:`apply_requested_step_frequency` switches to it in full stance. Asking for
        the rate of now withdraws a request still waiting."""
        self._requested_frequency = None if step_frequency == self.step_frequency else step_frequency

    @property
    def requested_step_frequency(self) -> float | None:
        """The rate asked for and not yet switched to (None: none)."""
        return self._requested_frequency

    def apply_requested_step_frequency(self, in_swing: bool = False) -> None:
        """Switch to the requested rate; unless ``in_swing``, only while all four feet are in stance.

        Phases never jump (only their rate changes). In full stance no swing is in progress whose duration
        the new rate would change; ``in_swing`` re-times the swings in progress instead (each keeps its
        progress, the rest of it runs at the new rate), as the predictive controller planned. Swing
        trajectories and footholds read the new T_sw, T_st from then on.
        """
        if self._requested_frequency is not None and (in_swing or self.contact().all()):
            self.set_step_frequency(self._requested_frequency)
            self._requested_frequency = None

    def contact(self) -> np.ndarray:
        """(4,) whether each leg is scheduled in stance now."""
        return in_stance(self.phases, self.duty_factor)

    def schedule(self) -> ContactSchedule:
        """The schedule from now, as the predictive controllers see it."""
        return ContactSchedule(self.phases.copy(), self.step_frequency, self.duty_factor)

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


class StepFrequencySwitch:
    """When the gait takes a step frequency the MPC chose (``gait_adaptation.switch``): ``full_stance`` the
    next time all four feet are down; ``immediate`` at once, the swings in progress re-timed (what the
    rollouts assumed); ``immediate_on_level`` at once while every swing in progress lands within ``level``
    [m] of its lift-off height, else at full stance (a swing re-timed on its way down a stair cut short its
    path over the edge, docs/results_terrain.md)."""

    def __init__(self, policy: str = "full_stance", level: float = 0.03):
        self.policy, self.level = policy, level

    def may_retime_swings(self, contact: np.ndarray, landing_height: np.ndarray, lift_off_height: np.ndarray) -> bool:
        """Whether a switch may re-time the swings in progress now; heights (4,) of each foothold and lift-off."""
        if self.policy == "immediate_on_level":
            swing = ~contact
            return bool(np.all(np.abs(landing_height[swing] - lift_off_height[swing]) <= self.level))
        return self.policy == "immediate"

    def take(self, gait: GaitSchedule, chosen: float | None, contact: np.ndarray, landing_height: np.ndarray,
             lift_off_height: np.ndarray) -> None:
        """Request the ``chosen`` rate (None: no new choice) and switch to a waiting one when the policy allows."""
        if chosen is not None:
            gait.request_step_frequency(chosen)
        if gait.requested_step_frequency is not None:  # the swings' check only when there is a switch to make
            gait.apply_requested_step_frequency(self.may_retime_swings(contact, landing_height, lift_off_height))
