"""quadsbs: sample-based stochastic predictive controllers for quadruped locomotion.

The public API, loaded on first use so that ``import quadsbs.dynamics.srbd`` (or the sampling MPC)
pulls in neither MuJoCo nor Pinocchio::

    from quadsbs import LocomotionController, RobotState, VelocityCommand, load_config, load_robot
"""

from __future__ import annotations

import importlib.util
import sys
from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING

_PUBLIC = {
    "LocomotionController": "quadsbs.control.locomotion",
    "RobotState": "quadsbs.state",
    "VelocityCommand": "quadsbs.state",
    "load_config": "quadsbs.config",
    "load_robot": "quadsbs.robots.description",
}

__all__ = ["LocomotionController", "RobotState", "VelocityCommand", "load_config", "load_robot"]


def _configs_of_this_checkout() -> None:
    """In a checkout (this package beside ``conf/`` and ``pyproject.toml``), ``quadsbs.conf`` is that
    ``conf/``, whatever an editable install maps the name to: a second checkout or a worktree run with
    ``PYTHONPATH`` composes its own configs, so the code version its episodes record is the configs' too."""
    root = Path(__file__).resolve().parent.parent
    conf = root / "conf"
    if "quadsbs.conf" in sys.modules or not (conf / "config.yaml").is_file() or not (root / "pyproject.toml").is_file():
        return
    spec = importlib.util.spec_from_file_location("quadsbs.conf", conf / "__init__.py",
                                                  submodule_search_locations=[str(conf)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["quadsbs.conf"] = globals()["conf"] = module  # as an import would: in sys.modules and here
    spec.loader.exec_module(module)


_configs_of_this_checkout()

if TYPE_CHECKING:
    from quadsbs.config import load_config
    from quadsbs.control.locomotion import LocomotionController
    from quadsbs.robots.description import load_robot
    from quadsbs.state import RobotState, VelocityCommand


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'quadsbs' has no attribute {name!r}")
    return getattr(import_module(_PUBLIC[name]), name)
