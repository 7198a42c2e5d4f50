"""quadsbs: sample-based stochastic predictive controllers for quadruped locomotion.

The public API, loaded on first use so that ``import quadsbs.dynamics.srbd`` (or the sampling MPC)
pulls in neither MuJoCo nor Pinocchio::

    from quadsbs import LocomotionController, RobotState, VelocityCommand, load_config, load_robot
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

_PUBLIC = {
    "LocomotionController": "quadsbs.control.locomotion",
    "RobotState": "quadsbs.state",
    "VelocityCommand": "quadsbs.state",
    "load_config": "quadsbs.config",
    "load_robot": "quadsbs.robots.description",
}

__all__ = ["LocomotionController", "RobotState", "VelocityCommand", "load_config", "load_robot"]

if TYPE_CHECKING:
    from quadsbs.config import load_config
    from quadsbs.control.locomotion import LocomotionController
    from quadsbs.robots.description import load_robot
    from quadsbs.state import RobotState, VelocityCommand


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'quadsbs' has no attribute {name!r}")
    return getattr(import_module(_PUBLIC[name]), name)
