"""The composed configuration: robot, gait, controller, scenario and command, each its group's dataclass.

Hydra composes ``conf/`` into these schemas, so an unknown key or a wrong type in a YAML file or an
override fails with the key named. The controller group's schema is the chosen controller's own config
class (:mod:`quadsbs.mpc.registry`). Values that type-check but make no physical sense (zero samples, a
duty factor of 1.5, ...) are refused in each class's ``__post_init__``, which runs when the composed
config is turned into objects by :func:`to_config`.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import torch
from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from quadsbs.gait import GaitConfig
from quadsbs.mpc.config import PredictiveConfig
from quadsbs.mpc.registry import CONTROLLERS, controller_entry
from quadsbs.robots.config import RobotConfig
from quadsbs.sim.disturbances import ScenarioConfig
from quadsbs.state import VelocityCommand
from quadsbs.validation import ConfigError, finite, require

# conf/ of the checkout, installed as this package (pyproject.toml), so a wheel has it too.
CONF_MODULE = "quadsbs.conf"


@dataclass
class Config:
    robot: RobotConfig = MISSING
    gait: GaitConfig = MISSING
    controller: Any = MISSING  # the chosen controller's PredictiveConfig subclass
    scenario: ScenarioConfig = MISSING
    command: VelocityCommand = field(default_factory=VelocityCommand)
    duration: float = 10.0  # simulated time [s]
    seed: int = 0
    device: str = "cpu"  # torch device of the sampling controllers
    dtype: str = "float32"
    # torch intra-op threads; 0: automatic, the cores other processes leave free (quadsbs/threads.py)
    threads: int = 0
    sim_dt: float = 0.002  # MuJoCo step and torque-control period [s]
    plots: bool = True
    render: bool = False  # quadsbs.run: an MP4 of the episode (MuJoCo offscreen renderer, EGL when headless)
    viewer: bool = False  # quadsbs.run: MuJoCo's interactive viewer, real time, command from the keyboard
    # quadsbs.run: start the episode only once the sampler's compiled kernels serve (false: eager ticks
    # until they are ready, then the switch; evaluations always wait, so that seeds reproduce)
    wait_for_compile: bool = False

    def __post_init__(self) -> None:
        self._check_run()
        self._check_controller()

    def _check_run(self) -> None:
        require(finite(self.sim_dt) and self.sim_dt > 0, "sim_dt", "must be positive and finite", self.sim_dt)
        require(0 <= self.seed < 2**32, "seed", "must be in [0, 2**32) (larger seeds wrap)", self.seed)
        require(self.dtype in ("float32", "float64"), "dtype", "must be float32 or float64", self.dtype)
        require(self.threads >= 0, "threads", "must be a non-negative integer (0: automatic)", self.threads)
        require(self.device == "cpu" or self.device.startswith("cuda"), "device", "must be cpu or cuda[:N]",
                self.device)
        if self.device.startswith("cuda"):
            require(torch.cuda.is_available(), "device", "is cuda, but torch finds no CUDA device", self.device)

    def _check_controller(self) -> None:
        require(isinstance(self.controller, PredictiveConfig), "controller", "must be a controller config",
                self.controller)
        entry = controller_entry(self.controller.name)
        require(type(self.controller) is entry.config, "controller.name",
                f"names {entry.config.__name__}, not this {type(self.controller).__name__}", self.controller.name)
        period = 1.0 / self.controller.frequency
        require(finite(self.duration) and self.duration >= period, "duration",
                f"must be finite and at least one MPC period ({period:g} s)", self.duration)
        ratio = 1.0 / (self.controller.frequency * self.sim_dt)
        require(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, "controller.frequency",
                f"must divide the simulation rate 1/sim_dt = {1 / self.sim_dt:g} Hz", self.controller.frequency)


@dataclass
class EvaluationConfig(Config):
    """``python -m quadsbs.evaluate``: ``episodes`` seeded episodes of each of ``controllers``.

    Its ``controller`` is the stand-in :func:`any_controller_schema`, which holds the ``controller.*``
    overrides of the command line; each listed controller's own config is checked when it is built.
    """

    episodes: int = 50
    controllers: list[str] = field(default_factory=lambda: ["convex_mpc", "naive", "naive_adaptive"])
    workers: int = 1  # episodes run in parallel processes; torch threads are shared out between them

    def __post_init__(self) -> None:
        self._check_run()
        require(self.episodes > 0, "episodes", "must be positive", self.episodes)
        require(self.seed + self.episodes <= 2**32, "episodes", "must keep the seeds seed + i below 2**32",
                self.episodes)
        require(len(self.controllers) > 0, "controllers", "must name at least one controller", self.controllers)
        require(len(set(self.controllers)) == len(self.controllers), "controllers", "must not repeat",
                self.controllers)
        require(self.workers > 0, "workers", "must be positive", self.workers)


@cache
def any_controller_schema() -> type:
    """A dataclass with every setting of every registered controller (the first one's default where two
    share a name): an evaluation's stand-in controller, so that its command line may carry the keys of any
    of its controllers (``controller.frequency_switch`` of a sampling one beside a convex MPC, say)."""
    fields, seen = [], set()
    for entry in CONTROLLERS.values():
        hints = typing.get_type_hints(entry.config)
        for f in dataclasses.fields(entry.config):
            if f.name not in seen:
                seen.add(f.name)
                default = (dataclasses.field(default=f.default) if f.default is not dataclasses.MISSING
                           else dataclasses.field(default_factory=f.default_factory))
                fields.append((f.name, hints[f.name], default))
    return dataclasses.make_dataclass("AnyControllerConfig", fields)


def register_configs() -> None:
    """Register the schemas with Hydra's ConfigStore: ``conf/config.yaml`` names ``quadsbs_schema``, each
    ``conf/controller/*.yaml`` its controller's ``/schema/controller/<name>``, and ``conf/evaluate.yaml``
    the stand-in ``/schema/evaluation/any_controller``."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="quadsbs_schema", node=Config)
    cs.store(name="quadsbs_evaluation_schema", node=EvaluationConfig)
    for name, entry in CONTROLLERS.items():
        cs.store(group="schema/controller", name=name, node=entry.config)
    cs.store(group="schema/evaluation", name="any_controller", node=any_controller_schema())


def to_config(cfg: DictConfig | Config) -> Config:
    """Turn a composed config into validated dataclasses (raises ConfigError naming the field)."""
    if isinstance(cfg, Config):
        return cfg
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    return obj


GROUPS = ("robot", "gait", "controller", "scenario")


def load_config(overrides: list[str] | None = None, settings: Mapping[str, Any] | None = None) -> Config:
    """Compose ``conf/config.yaml`` with command-line style overrides (tests, notebooks, quadsbs.evaluate).

    ``settings`` maps dotted keys to Python values (``{"controller.num_samples": 1000}``), set after the
    overrides and checked by the same schemas: an unknown key or a wrong type raises ConfigError naming it.
    """
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    register_configs()
    if GlobalHydra.instance().is_initialized():  # inside a Hydra app (quadsbs.evaluate): its search path
        composed = compose(config_name="config", overrides=list(overrides or []))
    else:
        with initialize_config_module(config_module=CONF_MODULE, version_base=None):
            composed = compose(config_name="config", overrides=list(overrides or []))
    for key, value in (settings or {}).items():
        require(key not in GROUPS, key, f"is a config group: choose it with the override '{key}=NAME'", value)
        try:
            OmegaConf.update(composed, key, value, merge=True)
        except OmegaConfBaseException as error:
            raise ConfigError(f"{key}: {str(error).splitlines()[0]}") from None
    return to_config(composed)
