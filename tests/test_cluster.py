"""Evaluations on a real local Ray cluster (loopback only, usage reporting off): the same rows as local
workers, and every episode once when a worker dies mid-episode."""

import csv
import dataclasses
import os
import signal
import threading
import time
from pathlib import Path

import pytest

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"  # before ray is imported: nothing leaves the machine
ray = pytest.importorskip("ray")

from quadsbs.config import EvaluationConfig, RayConfig  # noqa: E402
from quadsbs.evaluate import run_evaluation  # noqa: E402

# Wall-clock columns: they differ between any two runs.
TIMING = {"wall_time", "mpc_median_ms", "mpc_p90_ms", "mpc_overruns"}


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _evaluation(config, duration: float, **fields) -> EvaluationConfig:
    base = config("scenario=random_wrench_20", f"duration={duration}", "plots=false")
    shared = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    return EvaluationConfig(**{**shared, "episodes": 4, "controllers": ["convex_mpc"], **fields})


def _rows(folder: Path) -> list[dict]:
    with open(folder / "episodes.csv") as f:
        return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]


@pytest.mark.slow
def test_ray_runs_the_episodes_that_local_workers_run(tmp_path, config, local_ray):
    run_evaluation(_evaluation(config, 0.6, workers=2), [], tmp_path / "local")
    run_evaluation(_evaluation(config, 0.6, executor="ray"), [], tmp_path / "ray")
    local, remote = _rows(tmp_path / "local"), _rows(tmp_path / "ray")
    assert [r["seed"] for r in remote] == ["0", "1", "2", "3"]
    assert remote == local  # success, fall, cost, tracking errors: the same digits
    assert len(list((tmp_path / "ray" / "episodes" / "convex_mpc").glob("seed_*.json"))) == 4


def _episode_workers() -> list[int]:
    """Ray worker processes running an episode now (Ray titles a worker with its task's name)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and (proc / "cmdline").read_bytes().startswith(b"ray::_ray_episode"):
                found.append(int(proc.name))
        except OSError:
            continue
    return found


@pytest.mark.slow
def test_an_episode_whose_worker_dies_runs_again_and_counts_once(tmp_path, config, local_ray):
    evaluation = _evaluation(config, 1.5, executor="ray", ray=RayConfig(max_retries=2))
    failure = []

    def evaluate():
        try:
            run_evaluation(evaluation, [], tmp_path)
        except BaseException as error:  # noqa: BLE001 - reported by the main thread
            failure.append(error)

    thread = threading.Thread(target=evaluate)
    thread.start()
    killed, deadline = None, time.monotonic() + 120
    while killed is None and time.monotonic() < deadline and thread.is_alive():
        workers = _episode_workers()
        if workers:
            time.sleep(0.5)  # mid-episode
            os.kill(workers[0], signal.SIGKILL)
            killed = workers[0]
        time.sleep(0.05)
    thread.join(300)
    assert killed is not None, "no worker was seen running an episode"
    assert not failure, failure
    rows = _rows(tmp_path)
    assert sorted(int(r["seed"]) for r in rows) == [0, 1, 2, 3]
    assert all(r["success"] == "True" for r in rows)
