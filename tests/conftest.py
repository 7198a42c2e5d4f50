from functools import cache

import pytest

from quadsbs.config import Config, load_config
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
        return load_config(list(overrides))

    return make
