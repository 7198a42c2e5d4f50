"""Every predictive controller by name: its class, its config class (the schema of
``conf/controller/<name>.yaml``) and, for a sampling controller, its optimizer. Add a controller or an
optimizer here and it is a Hydra option and an evaluation entry."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadsbs.constants import GRAVITY
from quadsbs.mpc.config import PredictiveConfig
from quadsbs.mpc.convex import ConvexMPC, ConvexMPCConfig
from quadsbs.mpc.problem import PredictiveController
from quadsbs.mpc.sampling.optimizers import (
    CEMConfig,
    CEMOptimizer,
    MPPIConfig,
    MPPIOptimizer,
    NaiveConfig,
    NaiveOptimizer,
    SamplingOptimizer,
)
from quadsbs.mpc.sampling.planner import SamplingMPC
from quadsbs.validation import ConfigError, require


@dataclass(frozen=True)
class ControllerEntry:
    controller: type[PredictiveController]
    config: type[PredictiveConfig]
    optimizer: type[SamplingOptimizer] | None = None  # a sampling controller's

    def build(self, cfg: PredictiveConfig, mass: float, body_inertia: np.ndarray, device: str, dtype: str,
              seed: int) -> PredictiveController:
        if self.optimizer is None:  # NumPy controllers have no device, dtype or seed
            return self.controller(cfg, mass, body_inertia)
        return self.controller(cfg, mass, body_inertia, self.optimizer, device=device, dtype=dtype, seed=seed)


CONTROLLERS: dict[str, ControllerEntry] = {
    "convex_mpc": ControllerEntry(ConvexMPC, ConvexMPCConfig),
    "naive": ControllerEntry(SamplingMPC, NaiveConfig, NaiveOptimizer),
    "mppi": ControllerEntry(SamplingMPC, MPPIConfig, MPPIOptimizer),
    "cem": ControllerEntry(SamplingMPC, CEMConfig, CEMOptimizer),
}


def controller_entry(name: str) -> ControllerEntry:
    if name not in CONTROLLERS:
        raise ConfigError(f"controller.name must be one of {tuple(CONTROLLERS)} (got {name!r})")
    return CONTROLLERS[name]


def make_predictive_controller(cfg: PredictiveConfig, mass: float, body_inertia: np.ndarray, device: str = "cpu",
                               dtype: str = "float32", seed: int = 0) -> PredictiveController:
    """The predictive controller ``cfg`` configures (its class is the registry's for ``cfg.name``)."""
    entry = controller_entry(cfg.name)
    if not isinstance(cfg, entry.config):
        raise ConfigError(f"controller.name {cfg.name!r} needs a {entry.config.__name__}, got a {type(cfg).__name__}")
    force_max = cfg.model.force_max_ratio * mass * GRAVITY  # the bound needs the robot's mass, so it is checked here
    require(cfg.model.force_min <= force_max, "controller.model.force_min",
            f"must be at most controller.model.force_max_ratio x m g = {force_max:.1f} N", cfg.model.force_min)
    return entry.build(cfg, mass, body_inertia, device, dtype, seed)
