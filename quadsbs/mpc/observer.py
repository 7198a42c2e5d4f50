"""Momentum-based estimate of the external wrench on the trunk (beyond the paper).

The single rigid body's momentum h = (m v, I_w omega) changes by the wrench of the foot forces the
legs applied, gravity, and whatever else pushes: ``estimate`` is that remainder, first-order filtered
with time constant ``time_constant``:

    w_hat' = (dh/dt - w_feet - m g - w_hat) / time_constant

It is the external wrench plus whatever the model gets wrong (the swing legs' own motion, say), which
is exactly what the predictive controllers must then plan against: they hold it constant over their
horizon. World frame: force at the CoM [N], torque about it [N m].
"""

from __future__ import annotations

import numpy as np

from quadsbs.constants import GRAVITY
from quadsbs.geometry import rotation_from_euler
from quadsbs.mpc.config import ObserverConfig
from quadsbs.mpc.problem import RigidBodyState


class WrenchObserver:
    def __init__(self, cfg: ObserverConfig, mass: float, body_inertia: np.ndarray):
        self.cfg, self.mass, self.body_inertia = cfg, mass, np.asarray(body_inertia, dtype=float)
        self._limit = np.array([cfg.max_force] * 3 + [cfg.max_torque] * 3)
        self.reset()

    def reset(self) -> None:
        self.estimate = np.zeros(6)
        self._momentum: np.ndarray | None = None
        self._applied = np.zeros(6)  # wrench of the foot forces and gravity over the current step

    def momentum(self, body: RigidBodyState) -> np.ndarray:
        """(6,) linear momentum m v and angular momentum R I R^T omega_world of the rigid body (world)."""
        rotation = rotation_from_euler(body.euler)
        inertia_world = rotation @ self.body_inertia @ rotation.T
        return np.concatenate([self.mass * body.velocity, inertia_world @ (rotation @ body.angular_velocity)])

    def update(self, body: RigidBodyState, elapsed: float) -> np.ndarray:
        """Take the state ``elapsed`` seconds after the previous call; returns the estimate (6,)."""
        momentum = self.momentum(body)
        if not np.all(np.isfinite(momentum)):  # a bad sample is skipped, not integrated
            return self.estimate
        if self._momentum is not None and elapsed > 0:
            residual = (momentum - self._momentum) / elapsed - self._applied - self.estimate
            self.estimate = np.clip(self.estimate + min(elapsed / self.cfg.time_constant, 1.0) * residual,
                                    -self._limit, self._limit)
        self._momentum = momentum
        return self.estimate

    def apply(self, forces: np.ndarray, feet: np.ndarray, com: np.ndarray) -> None:
        """The foot forces (4, 3) at ``feet`` (4, 3) that act until the next call, the CoM at ``com``."""
        force = forces.sum(axis=0) + np.array([0.0, 0.0, -self.mass * GRAVITY])
        r = feet - com
        # r x f leg by leg, written out: np.cross costs more than the torque loop can spare
        moment = np.stack([r[:, 1] * forces[:, 2] - r[:, 2] * forces[:, 1],
                           r[:, 2] * forces[:, 0] - r[:, 0] * forces[:, 2],
                           r[:, 0] * forces[:, 1] - r[:, 1] * forces[:, 0]], axis=1)
        applied = np.concatenate([force, moment.sum(axis=0)])
        if np.all(np.isfinite(applied)):
            self._applied = applied
