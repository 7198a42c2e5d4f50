"""The composed configuration: robot, gait, controller, scenario and command, each its group's dataclass.

Hydra composes ``conf/`` into these schemas, so an unknown key or a wrong type in a YAML file or an
override fails with the key named. The controller group's schema is the chosen controller's own config
class (:mod:`quadsbs.mpc.registry`). Values that type-check but make no physical sense (zero samples, a
duty factor of 1.5, ...) are refused in each class's ``__post_init__``, which runs when the composed
config is turned into objects by :func:`to_config`.
"""

from __future__ import annotations

import dataclasses
import logging
import re
import sys
import typing
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import torch
from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from quadsbs.estimation.kinematic_inertial import EstimatorConfig
from quadsbs.gait import GaitConfig
from quadsbs.ground.estimate import TerrainEstimateConfig
from quadsbs.ground.perception import PerceptionConfig
from quadsbs.motors import MotorConfig
from quadsbs.mpc.config import PredictiveConfig
from quadsbs.mpc.registry import CONTROLLERS, controller_entry
from quadsbs.robots.config import RobotConfig
from quadsbs.sim.disturbances import ScenarioConfig
from quadsbs.sim.terrain import TERRAINS, StairsConfig, TerrainConfig
from quadsbs.state import VelocityCommand
from quadsbs.validation import ConfigError, finite, positive, require

# conf/ of the checkout, installed as this package (pyproject.toml), so a wheel has it too.
CONF_MODULE = "quadsbs.conf"


STAIR_CLEARANCE = 0.04  # [m] a blind swing's apex above a stair's rise (the 8 cm stairs: 0.12 m)


@dataclass
class Config:
    robot: RobotConfig = MISSING
    gait: GaitConfig = MISSING
    controller: Any = MISSING  # the chosen controller's PredictiveConfig subclass
    scenario: ScenarioConfig = MISSING
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    terrain_estimate: TerrainEstimateConfig = field(default_factory=TerrainEstimateConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    # The controller's base position and velocity from the kinematic-inertial filter (off: the plant's)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    motors: MotorConfig = field(default_factory=MotorConfig)  # efforts or joint targets, the host loop's rate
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
    # quadsbs.run: start the episode only once the sampler's compiled kernels serve, so that a seed gives
    # one trajectory whether the cache was cold or warm (false: eager ticks until they are ready, then
    # the switch, at a moment machine load decides; evaluations always wait)
    wait_for_compile: bool = True

    def __post_init__(self) -> None:
        self._check_run()
        self._check_controller()
        self._fit_swing_to_terrain()

    def _fit_swing_to_terrain(self) -> None:
        """Blind on stairs up, a swing lifts the foot over the rise and a margin unless ``robot.swing.step_height``
        is set: the model's default (0.2 x hip height, 7 cm on aliengo) trips on the 8 cm steps, so the
        terrain brings what walking it needs (a perceptive controller takes each apex from its map)."""
        t = self.terrain
        if (isinstance(t, StairsConfig) and t.rise > 0 and not self.perception.enabled
                and self.robot.swing.step_height is None):
            self.robot.swing.step_height = t.rise + STAIR_CLEARANCE

    def _check_run(self) -> None:
        positive(self, "", "sim_dt")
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
        period = 1.0 / self.controller.solve.frequency
        require(finite(self.duration) and self.duration >= period, "duration",
                f"must be finite and at least one MPC period ({period:g} s)", self.duration)
        self.motors.steps_per_tick(self.sim_dt)  # the host rate divides the physics rate
        ratio = 1.0 / (self.controller.solve.frequency * self.sim_dt)
        require(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, "controller.solve.frequency",
                f"must divide the simulation rate 1/sim_dt = {1 / self.sim_dt:g} Hz", self.controller.solve.frequency)


@dataclass
class RayConfig:
    """``executor=ray``: where the Ray cluster is and how an episode is retried."""

    address: str | None = None  # a running cluster ("auto", "ray://host:10001"); None: start one here
    num_cpus: int = 0  # a Ray started here: its CPUs (0: all of this machine's)
    max_retries: int = 3  # runs of an episode whose worker died, after the first

    def __post_init__(self) -> None:
        require(self.num_cpus >= 0, "ray.num_cpus", "must be a non-negative integer (0: all)", self.num_cpus)
        require(self.max_retries >= 0, "ray.max_retries", "must be a non-negative integer", self.max_retries)


EXECUTORS = ("local", "ray")


@dataclass
class EvaluationConfig(Config):
    """``python -m quadsbs.evaluate``: ``episodes`` seeded episodes of each of ``controllers``.

    Its ``controller`` is the stand-in :func:`any_controller_schema`, which holds the ``controller.*``
    overrides of the command line; each listed controller's own config is checked when it is built.
    """

    episodes: int = 50
    controllers: list[str] = field(default_factory=lambda: ["convex_mpc", "naive", "naive_adaptive"])
    workers: int = 1  # executor=local: episodes run in parallel processes; torch threads are shared out between them
    # local: this machine's processes (workers); ray: one Ray task of one CPU per episode (pip install quadsbs[cluster])
    executor: str = "local"
    ray: RayConfig = field(default_factory=RayConfig)

    def __post_init__(self) -> None:
        self._check_run()
        require(self.episodes > 0, "episodes", "must be positive", self.episodes)
        require(self.seed + self.episodes <= 2**32, "episodes", "must keep the seeds seed + i below 2**32",
                self.episodes)
        require(len(self.controllers) > 0, "controllers", "must name at least one controller", self.controllers)
        require(len(set(self.controllers)) == len(self.controllers), "controllers", "must not repeat",
                self.controllers)
        require(self.workers > 0, "workers", "must be positive", self.workers)
        require(self.executor in EXECUTORS, "executor", f"must be one of {', '.join(EXECUTORS)}", self.executor)


@dataclass
class SearchParameter:
    """One setting of the tuned preset: ``controller.<key>``, drawn from [low, high]."""

    key: str = MISSING  # dotted, within the controller: observer.time_constant
    low: float = MISSING
    high: float = MISSING
    log: bool = False  # drawn uniformly in log(value)
    integer: bool = False

    def __post_init__(self) -> None:
        require(finite(self.low) and finite(self.high) and self.low < self.high, f"tune.space[{self.key}]",
                "needs finite low < high", (self.low, self.high))
        require(not self.log or self.low > 0, f"tune.space[{self.key}]", "log needs low > 0", self.low)


@dataclass
class TuningConfig:
    """``python -m quadsbs.tune``: an Optuna study of ``preset``'s settings ``space`` for success on the
    training seeds, then the best against ``preset`` on validation seeds disjoint from them."""

    preset: str = "naive_adaptive_gn_observer"  # the controller config tuned (conf/controller/)
    space: list[SearchParameter] = field(default_factory=list)
    trials: int = 8  # finished trials (complete or pruned) the study holds at the end
    train_seed: int = 1000  # training episodes: seeds train_seed ... + train_episodes - 1
    train_episodes: int = 20
    prune_after: int = 10  # a trial below the median of the others after this many episodes stops (0: never)
    validation_seed: int = 2000
    validation_episodes: int = 40  # 0: no validation
    name: str = ""  # of the preset written to conf/controller/ ("": <preset>_tuned)
    storage: str = ""  # Optuna RDB URL shared by the study's processes ("": sqlite in the output folder)
    sampler_seed: int = 0  # TPE's

    def __post_init__(self) -> None:
        require(self.trials > 0, "tune.trials", "must be positive", self.trials)
        require(self.train_episodes > 0, "tune.train_episodes", "must be positive", self.train_episodes)
        require(0 <= self.prune_after <= self.train_episodes, "tune.prune_after",
                "must be in [0, tune.train_episodes]", self.prune_after)
        require(self.validation_episodes >= 0, "tune.validation_episodes", "must be non-negative",
                self.validation_episodes)
        train = range(self.train_seed, self.train_seed + self.train_episodes)
        validation = range(self.validation_seed, self.validation_seed + self.validation_episodes)
        require(not set(train) & set(validation), "tune.validation_seed",
                f"must give seeds disjoint from the training seeds {train.start}-{train.stop - 1}",
                self.validation_seed)


@dataclass
class TuneConfig(EvaluationConfig):
    """``python -m quadsbs.tune``: the evaluation's settings (robot, scenario, executor, workers...) and the
    study's (``tune``); ``controllers``, ``episodes`` and ``seed`` are set by the study."""

    tune: TuningConfig = field(default_factory=TuningConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(bool(self.tune.space), "tune.space", "must name at least one setting", self.tune.space)


def _merged_schema(name: str, classes: list[type]) -> type:
    """A dataclass with every field of ``classes`` (the first one's default where two share a name); a
    field that is a dataclass in each of them is merged the same way."""
    fields, seen = [], {}
    for cls in classes:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            seen.setdefault(f.name, []).append((hints[f.name], f))
    for key, found in seen.items():
        kinds = [kind for kind, _ in found]
        if all(dataclasses.is_dataclass(kind) for kind in kinds) and len(set(kinds)) > 1:
            merged = _merged_schema(f"{name}_{key}", list(dict.fromkeys(kinds)))
            fields.append((key, merged, dataclasses.field(default_factory=merged)))
            continue
        kind, first = found[0]
        default = (dataclasses.field(default=first.default) if first.default is not dataclasses.MISSING
                   else dataclasses.field(default_factory=first.default_factory))
        fields.append((key, kind, default))
    return dataclasses.make_dataclass(name, fields)


@cache
def any_controller_schema() -> type:
    """A dataclass with every setting of every registered controller, nested groups merged: an
    evaluation's stand-in controller, so that its command line may carry the keys of any of its
    controllers (``controller.gait_adaptation.switch`` of a sampling one beside a convex MPC, say)."""
    return _merged_schema("AnyControllerConfig", [entry.config for entry in CONTROLLERS.values()])


def has_setting(schema: type, key: str) -> bool:
    """Whether the dataclass ``schema`` has the dotted setting ``key`` (``gait_adaptation.switch``)."""
    head, _, rest = key.partition(".")
    fields = {f.name: f for f in dataclasses.fields(schema)}
    if head not in fields:
        return False
    kind = typing.get_type_hints(schema)[head]
    return not rest or (dataclasses.is_dataclass(kind) and has_setting(kind, rest))


def register_configs() -> None:
    """Register the schemas with Hydra's ConfigStore: ``conf/config.yaml`` names ``quadsbs_schema``, each
    ``conf/controller/*.yaml`` its controller's ``/schema/controller/<name>``, each ``conf/terrain/*.yaml``
    its kind's ``/schema/terrain/<kind>``, and ``conf/evaluate.yaml`` the stand-in
    ``/schema/evaluation/any_controller``."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="quadsbs_schema", node=Config)
    cs.store(name="quadsbs_evaluation_schema", node=EvaluationConfig)
    cs.store(name="quadsbs_tune_schema", node=TuneConfig)
    for name, entry in CONTROLLERS.items():
        cs.store(group="schema/controller", name=name, node=entry.config)
    for kind, config in TERRAINS.items():
        cs.store(group="schema/terrain", name=kind, node=config)
    cs.store(group="schema/evaluation", name="any_controller", node=any_controller_schema())


def to_config(cfg: DictConfig | Config) -> Config:
    """Turn a composed config into validated dataclasses (raises ConfigError naming the field)."""
    if isinstance(cfg, Config):
        return cfg
    obj = OmegaConf.to_object(cfg)
    assert isinstance(obj, Config)
    return obj


# The flat keys of quadsbs 0.x and where they live now, per group; still read, with a warning, for one release.
RENAMED_KEYS = {
    "controller": {
        **{key: f"solve.{key}" for key in ("frequency", "latency", "iterations", "time_budget_ms", "compile")},
        **{key: f"model.{key}" for key in ("inertia", "friction_coefficient", "force_min", "force_max_ratio",
                                           "friction_model")},
        **{key: f"spline.{key}" for key in ("num_knots", "horizontal_scale", "knot_weight")},
        **{key: f"optimizer.{key}" for key in ("noise_std", "temperature", "num_elites", "std_min", "std_max")},
        **{f"naive_{key}": f"optimizer.{key}" for key in ("small_std", "large_std", "uniform_range")},
        "disturbance_observer": "observer.enabled",
        "step_frequencies": "gait_adaptation.frequencies",
        "nominal_step_frequency": "gait_adaptation.nominal",
        "frequency_weight": "gait_adaptation.weight",
        "frequency_sampling": "gait_adaptation.sampling",
        "frequency_switch": "gait_adaptation.switch",
        "gauss_newton_steps": "gauss_newton.steps",
        "gauss_newton_damping": "gauss_newton.damping",
    },
    "scenario": {
        "wrench": "push.wrench",
        **{f"wrench_{key}": f"push.{key}" for key in ("start", "duration", "start_jitter", "direction_jitter")},
        **{f"random_wrench_{key}": f"random_wrench.{key}" for key in ("bound", "start", "period", "hold", "axes",
                                                                      "hold_max")},
        "random_torque_frame": "random_wrench.torque_frame",
    },
    "robot": {
        "step_height": "swing.step_height",
        "swing_kp": "swing.kp",
        "swing_kd": "swing.kd",
        "torque_limits": "torques.limits",
        "torque_limit_scale": "torques.limit_scale",
        "passive_joint_compensation": "torques.passive_compensation",
    },
    "perception": {
        "late_touch_down": "touch_down.enabled",
        "touch_down_tolerance": "touch_down.tolerance",
        "touch_down_wait": "touch_down.max_wait",
        "reach_speed": "touch_down.reach_speed",
    },
}
_OLD_OVERRIDE = re.compile(rf"^(?P<prefix>[+~]{{0,2}})(?P<group>{'|'.join(RENAMED_KEYS)})\.(?P<key>\w+)(?P<rest>=.*)?$")


def upgrade_override(override: str) -> str:
    """``override`` with a renamed key (``controller.frequency_switch=immediate``,
    ``scenario.random_wrench_bound=10``) written as its new one (``controller.gait_adaptation.switch=immediate``,
    ``scenario.random_wrench.bound=10``), with a deprecation warning."""
    match = _OLD_OVERRIDE.match(override)
    if match is None:
        return override
    group, key, rest = match["group"], match["key"], match["rest"] or ""
    if group == "controller" and key == "gait_adaptation" and rest.lower() in ("=true", "=false"):
        new = "gait_adaptation.enabled"  # was a switch, now a group
    elif key in RENAMED_KEYS[group]:
        new = RENAMED_KEYS[group][key]
    else:
        return override
    warnings.warn(f"{group}.{key} is now {group}.{new} (the old name goes in the next release)",
                  DeprecationWarning, stacklevel=2)
    logging.getLogger("quadsbs").warning("%s.%s is deprecated: use %s.%s", group, key, group, new)
    return f"{match['prefix']}{group}.{new}{rest}"


def run_with_upgraded_keys(app: Callable[[], None]) -> None:
    """Run the Hydra ``app`` with the renamed keys of the command line written as the new ones."""
    sys.argv[1:] = [upgrade_override(argument) for argument in sys.argv[1:]]
    app()


def _upgrade_setting(key: str, value: Any) -> str:
    return upgrade_override(f"{key}={value}" if isinstance(value, bool) else key).partition("=")[0]


GROUPS = ("robot", "gait", "controller", "scenario", "terrain")


def load_config(overrides: list[str] | None = None, settings: Mapping[str, Any] | None = None) -> Config:
    """Compose ``conf/config.yaml`` with command-line style overrides (tests, notebooks, quadsbs.evaluate).

    ``settings`` maps dotted keys to Python values (``{"controller.num_samples": 1000}``), set after the
    overrides and checked by the same schemas: an unknown key or a wrong type raises ConfigError naming it.
    """
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    register_configs()
    overrides = [upgrade_override(o) for o in overrides or []]
    settings = {_upgrade_setting(key, value): value for key, value in (settings or {}).items()}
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
