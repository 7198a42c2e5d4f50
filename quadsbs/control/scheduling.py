"""When the predictive controller is solved, and when its forces reach the legs.

With a latency model the forces of a solve act only after its delay (rounded up to whole torque
periods) and the previous forces hold meanwhile, as on a robot; a solve slower than the MPC period
keeps the controller busy until it lands (an overrun).
"""

from __future__ import annotations

import numpy as np

from quadsbs.mpc.problem import MPCSolution


class SolveScheduler:
    def __init__(self, period: float, latency: float | None, torque_period: float):
        """``period``: MPC period [s]; ``latency``: seconds from a solve until its forces act (None: the
        solve's measured wall time); ``torque_period``: the leg controller's period [s]."""
        self.period, self.latency, self.torque_period = period, latency, torque_period
        self.reset(np.zeros((4, 3)))

    def reset(self, forces: np.ndarray) -> None:
        """Start over, holding ``forces`` (4, 3) until the first solve lands."""
        self.forces = forces
        self.overruns = 0
        self._next_time = -np.inf
        self._incoming: tuple[float, np.ndarray] | None = None  # (time they act, forces) of a solve in flight

    def restart(self) -> None:
        """The clock restarted: solve at the next call and drop a solve in flight (timed on the old clock)."""
        self._next_time = -np.inf
        self._incoming = None

    def due(self, time: float) -> bool:
        """Whether a solve should start at ``time`` (a solve in flight that has landed is applied first)."""
        self._land(time)
        return time >= self._next_time - 1e-9

    def submit(self, time: float, solution: MPCSolution) -> None:
        """The solve started at ``time`` returned ``solution``: schedule its forces and the next solve."""
        delay = solution.solve_time if self.latency is None else self.latency
        steps = int(np.ceil(delay / self.torque_period - 1e-9))
        self._incoming = (time + steps * self.torque_period, solution.forces)
        self._next_time = time + self.period
        if delay > self.period:
            self.overruns += 1
            self._next_time = self._incoming[0]  # the controller is busy until then
        self._land(time)  # with no latency they act at once

    def _land(self, time: float) -> None:
        if self._incoming is not None and time >= self._incoming[0] - 1e-9:
            self.forces, self._incoming = self._incoming[1], None
