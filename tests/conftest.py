from functools import cache

import pytest

from quadsbs.config import Config, load_config
from quadsbs.mpc.sampling import SamplingConfig
from quadsbs.robots.description import RobotModel, load_robot


@cache
def _robot(name: str) -> RobotModel:
    return load_robot(load_config([f"robot={name}"]).robot)


@pytest.fixture
def robot_named():
    return _robot


@pytest.fixture
def config():
    def make(*overrides: str) -> Config:
        # Tests run the eager path (the reference) unless they ask for torch.compile: compiling a new
        # shape costs about 30 s.
        cfg = load_config(list(overrides))
        if isinstance(cfg.controller, SamplingConfig) and not any(o.startswith("controller.solve.compile=")
                                                                  for o in overrides):
            cfg = load_config([*overrides, "controller.solve.compile=false"])
        return cfg

    return make
