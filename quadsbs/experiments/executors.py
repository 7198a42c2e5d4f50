"""Where an evaluation's episodes run: in this process, in local worker processes, or as Ray tasks.

Every executor yields :class:`EpisodeOutput` (metrics and time series) back to the driver, which alone
writes the episode files and tables: a worker on another machine needs no shared disk, and a worker that
dies mid-episode leaves nothing half written. Ray retries an episode whose worker died
(``ray.max_retries``); a retried episode is the same seeded episode, so it counts once.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import os
import subprocess
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from quadsbs.config import Config, RayConfig
from quadsbs.control.locomotion import LocomotionController
from quadsbs.experiments.episode import run_episode
from quadsbs.experiments.metrics import episode_metrics
from quadsbs.robots.description import RobotModel, load_robot

log = logging.getLogger("quadsbs")

# The time series kept beside each episode's metrics (the figures read them).
SERIES = ("time", "base_position", "base_velocity_yaw", "command", "mpc_time", "step_frequency", "disturbance",
          "euler", "contact", "forces", "wrench_estimate")  # the last four: why an episode fell


@dataclass
class EpisodeOutput:
    """What one episode leaves: its metrics (``episode_metrics``) and time series (:data:`SERIES`)."""

    controller: str
    seed: int
    metrics: dict
    series: dict[str, np.ndarray]


@cache
def code_version() -> str:
    """The quadsbs that runs here: its version, and in a git checkout the commit (``.dirty`` with changes
    to the package's or the configs' tracked files; a new preset shows in the settings digest instead),
    so that every episode says what code made it."""
    try:
        release = version("quadsbs")
    except PackageNotFoundError:
        release = "unknown"
    source = Path(__file__).resolve().parents[2]
    try:
        top, commit = subprocess.run(["git", "-C", str(source), "rev-parse", "--show-toplevel", "--short=10", "HEAD"],
                                     capture_output=True, text=True, timeout=10, check=True).stdout.split()
        if Path(top).resolve() != source:  # an installed copy inside some other repository
            return release
        changed = subprocess.run(["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no", "--",
                                  "quadsbs", "conf"],
                                 capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return release
    return f"{release}+g{commit}{'.dirty' if changed else ''}"


def settings_yaml(cfg: Config) -> str:
    """What must match for episodes to be comparable, as YAML: plots, videos, the viewer and the thread
    count (how many cores ran it, which each executor sets) do not change an episode."""
    return OmegaConf.to_yaml(OmegaConf.structured(dataclasses.replace(cfg, plots=True, render=False, viewer=False,
                                                                      threads=0)))


def settings_digest(cfg: Config) -> str:
    """A short name of :func:`settings_yaml`: episodes with one digest ran the same settings."""
    return hashlib.sha256(settings_yaml(cfg).encode()).hexdigest()[:12]


class EpisodeRunner:
    """Runs episodes of the evaluation's controllers; builds each controller once, at its first episode
    (torch.compile then compiles once per controller and process)."""

    def __init__(self, configs: dict[str, Config]):
        self.configs = configs
        self.digests = {name: settings_digest(cfg) for name, cfg in configs.items()}
        self.built: dict[str, tuple[RobotModel, LocomotionController]] = {}

    def run(self, name: str, seed: int) -> EpisodeOutput:
        """Controller ``name``'s episode with seed ``seed``."""
        cfg = dataclasses.replace(self.configs[name], seed=seed)
        if name not in self.built:
            robot = load_robot(cfg.robot)
            self.built[name] = robot, LocomotionController.from_config(cfg, robot)
        robot, controller = self.built[name]
        result = run_episode(cfg, robot, controller=controller)
        a = result.log.arrays()
        metrics = {**episode_metrics(result, cfg, robot.nominal_height),
                   "settings": self.digests[name], "code_version": code_version()}
        return EpisodeOutput(name, seed, metrics, {k: a[k] for k in SERIES})


def local_episodes(configs: dict[str, Config], todo: list[tuple[str, int]], workers: int
                   ) -> Iterator[EpisodeOutput]:
    """The episodes ``todo`` in this process (``workers=1``) or in a pool of ``workers`` spawned
    processes, as they finish."""
    if workers == 1:
        runner = EpisodeRunner(configs)
        yield from (runner.run(c, s) for c, s in todo)
        return
    import multiprocessing

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_start_worker,
                             initargs=(configs,)) as pool:
        futures = [pool.submit(_run_in_worker, c, s) for c, s in todo]
        yield from (f.result() for f in as_completed(futures))


# A worker (pool process or Ray worker) keeps the runner of the configs it was given, so that its
# controllers are built once, not once per episode.
_worker_runner: EpisodeRunner | None = None
_worker_key: str | None = None


def _log_from_worker() -> None:
    """A worker's own log lines (the compile's progress, warnings) to its stderr, which the driver's
    terminal shows: a spawned process starts without the driver's logging setup."""
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO,
                            format="[%(asctime)s][%(name)s][%(levelname)s] worker %(process)d - %(message)s")


def _start_worker(configs: dict[str, Config]) -> None:
    global _worker_runner
    _log_from_worker()
    _worker_runner = EpisodeRunner(configs)


def _run_in_worker(name: str, seed: int) -> EpisodeOutput:
    assert _worker_runner is not None, "set by _start_worker"
    return _worker_runner.run(name, seed)


def _ray_episode(configs: dict[str, Config], key: str, name: str, seed: int) -> EpisodeOutput:
    """A Ray task: one episode, on the worker's runner for these configs (``key`` names them)."""
    global _worker_runner, _worker_key
    if _worker_key != key:
        _log_from_worker()
        _worker_runner, _worker_key = EpisodeRunner(configs), key
    assert _worker_runner is not None
    return _worker_runner.run(name, seed)


@contextlib.contextmanager
def ray_session(ray_cfg: RayConfig) -> Iterator[None]:
    """Ray connected for the block: the cluster at ``ray_cfg.address``, else one started here (loopback
    only, no dashboard, usage reporting off) and stopped after. Nested sessions share the outer one."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # before ray is imported: nothing leaves the machine
    import ray

    if ray.is_initialized():
        yield
        return
    if ray_cfg.address:
        ray.init(address=ray_cfg.address)
    else:
        ray.init(num_cpus=ray_cfg.num_cpus or os.cpu_count(), _node_ip_address="127.0.0.1", include_dashboard=False)
    log.info("ray: %g CPUs", ray.cluster_resources().get("CPU", 0))
    try:
        yield
    finally:
        ray.shutdown()


def ray_episodes(configs: dict[str, Config], todo: list[tuple[str, int]], ray_cfg: RayConfig
                 ) -> Iterator[EpisodeOutput]:
    """The episodes ``todo`` as Ray tasks of one CPU each, as they finish (:func:`ray_session`).

    Each node's workers share its kernel cache (``~/.cache/quadsbs/kernels``): the first worker to meet a
    sampling config compiles it, the others wait for it and load it, so a node compiles a config once.
    """
    with ray_session(ray_cfg):
        import ray

        key = " ".join(f"{name}:{settings_digest(cfg)}" for name, cfg in configs.items())
        shared = ray.put(configs)
        task = ray.remote(num_cpus=1, max_retries=ray_cfg.max_retries)(_ray_episode)
        pending = {task.remote(shared, key, c, s): (c, s) for c, s in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                pending.pop(ref)
                yield ray.get(ref)
