"""Evaluate controllers over seeded episodes: ``python -m quadsbs.evaluate scenario=random_wrench_20
controllers=[convex_mpc,naive,naive_adaptive] episodes=50``.

Episode ``i`` runs with seed ``seed + i`` for every controller, so all controllers meet the same
disturbances. Each finished episode is written at once (``episodes/<controller>/seed_<n>.json`` and
``.npz``), and ``episodes.csv``, ``summary.json`` and ``summary.md`` are rewritten after it: an
interrupted evaluation keeps what it finished, and the same command (same ``hydra.run.dir``) resumes
it, running only the missing episodes. Figures at the end: controller-time and tracking-error box plots
(the paper's Fig. 3), success rates with their 95 % Wilson intervals and, for a scheduled push, the CoM
path and step frequency (Fig. 4).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.errors import MissingConfigException
from omegaconf import DictConfig, OmegaConf

from quadsbs.config import Config, EvaluationConfig, load_config, register_configs, to_config
from quadsbs.control.locomotion import LocomotionController
from quadsbs.experiments.episode import episode_file, run_episode
from quadsbs.experiments.metrics import episode_metrics, wilson_interval, write_json_atomic
from quadsbs.robots.description import load_robot
from quadsbs.validation import ConfigError

log = logging.getLogger("quadsbs")
register_configs()

CSV_COLUMNS = ("controller", "seed", "success", "fall_time", "fall_reason", "duration", "mean_cost",
               "mean_abs_vx_error", "mean_abs_vy_error", "mpc_median_ms", "mpc_p90_ms", "fallbacks",
               "friction_cone_violations", "mpc_overruns", "wall_time", "share_at_nominal_step_frequency",
               "max_step_frequency_during_push")


def controller_configs(evaluation: EvaluationConfig, overrides: list[str]) -> dict[str, Config]:
    """One full config per entry of ``evaluation.controllers``; ``controller.*`` overrides apply to each."""
    if any(o.lstrip("+~").startswith("controller=") for o in overrides):
        raise ConfigError("controller: an evaluation takes its controllers from controllers=[a,b,...]")
    controller_overrides = [o for o in overrides if o.lstrip("+~").startswith("controller.")]
    shared = {f.name: getattr(evaluation, f.name) for f in dataclasses.fields(Config)}
    configs = {}
    for name in evaluation.controllers:
        try:
            controller = load_config([f"controller={name}", *controller_overrides]).controller
        except MissingConfigException as error:  # its message lists the controller configs there are
            raise ConfigError(f"controllers: {error}") from None
        configs[name] = Config(**{**shared, "controller": controller})
    return configs


def _config_yaml(cfg: Config) -> str:
    """What must match for episodes to be comparable (plots and videos do not change an episode)."""
    return OmegaConf.to_yaml(OmegaConf.structured(dataclasses.replace(cfg, plots=True, render=False)))


def check_folder(out_dir: Path, configs: dict[str, Config]) -> None:
    """Record each controller's config; refuse to resume into a folder made with another one."""
    folder = out_dir / "configs"
    folder.mkdir(parents=True, exist_ok=True)
    for name, cfg in configs.items():
        path = folder / f"{name}.yaml"
        text = _config_yaml(cfg)
        if path.exists() and path.read_text() != text:
            raise ConfigError(
                f"{out_dir} holds episodes of '{name}' under another configuration ({path}); "
                "choose another hydra.run.dir or delete the folder")
        if not path.exists():
            path.write_text(text)


def pending_episodes(out_dir: Path, controllers: list[str], seeds: list[int]) -> list[tuple[str, int]]:
    """(controller, seed) pairs without a finished episode file, seed by seed (controllers interleaved)."""
    return [(c, s) for s in seeds for c in controllers if not episode_file(out_dir, c, s).exists()]


_worker_controllers: dict = {}  # per process: torch.compile compiles once per controller config


def _init_worker(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


def run_one(cfg: Config, controller_name: str, seed: int, out_dir: str) -> dict:
    """Run one episode and write its files; returns its CSV row. Controllers are reused per process."""
    cfg = dataclasses.replace(cfg, seed=seed)
    key = repr((cfg.robot, cfg.gait, cfg.controller, cfg.device, cfg.dtype, cfg.sim_dt))  # what builds one
    if key not in _worker_controllers:
        robot = load_robot(cfg.robot)
        _worker_controllers[key] = (robot, LocomotionController.from_config(cfg, robot))
    robot, controller = _worker_controllers[key]
    result = run_episode(cfg, robot, controller=controller)
    metrics = episode_metrics(result, cfg, robot.nominal_height)
    path = episode_file(Path(out_dir), controller_name, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    a = result.log.arrays()
    series = {k: a[k] for k in ("time", "base_position", "base_velocity_yaw", "command", "mpc_time",
                                "step_frequency", "disturbance")}
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **series)
    os.replace(tmp, path.with_suffix(".npz"))
    write_json_atomic(path, metrics)  # last: its presence marks the episode as finished
    return csv_row(controller_name, seed, metrics)


def csv_row(controller: str, seed: int, m: dict) -> dict:
    return {"controller": controller, "seed": seed, "success": m["success"], "fall_time": m["fall_time"],
            "fall_reason": m["fall_reason"], "duration": m["duration"], "mean_cost": m["mean_cost"],
            "mean_abs_vx_error": m["mean_abs_vx_error"], "mean_abs_vy_error": m["mean_abs_vy_error"],
            "mpc_median_ms": m["mpc_time_ms"]["median"], "mpc_p90_ms": m["mpc_time_ms"]["p90"],
            "fallbacks": m["fallbacks"], "friction_cone_violations": m["friction_cone_violations"],
            "mpc_overruns": m["mpc_overruns"], "wall_time": m["wall_time"],
            # Gait adaptation only (empty otherwise).
            "share_at_nominal_step_frequency": m.get("step_frequency", {}).get("share_at_nominal"),
            "max_step_frequency_during_push": m.get("step_frequency", {}).get("max_during_push")}


def load_rows(out_dir: Path, controllers: list[str], seeds: list[int]) -> dict[tuple[str, int], dict]:
    """CSV rows of the finished episodes, by (controller, seed)."""
    return {(c, s): csv_row(c, s, json.loads(episode_file(out_dir, c, s).read_text()))
            for s in seeds for c in controllers if episode_file(out_dir, c, s).exists()}


def summarize(rows: list[dict], controllers: list[str]) -> dict[str, dict]:
    """Per controller: episodes, successes, success rate with its 95 % Wilson interval, mean cost, errors."""
    summary = {}
    for name in controllers:
        mine = [r for r in rows if r["controller"] == name]
        if not mine:
            continue
        successes = sum(bool(r["success"]) for r in mine)
        low, high = wilson_interval(successes, len(mine))
        costs = np.array([r["mean_cost"] for r in mine if r["mean_cost"] is not None], dtype=float)
        summary[name] = {
            "episodes": len(mine), "successes": successes, "success_rate": successes / len(mine),
            "success_rate_ci95": [low, high],
            # How long episodes lasted: tells controllers apart when few succeed.
            "mean_survived_s": float(np.mean([r["fall_time"] if r["fall_time"] is not None else r["duration"]
                                              for r in mine])),
            "mean_cost": float(costs.mean()) if len(costs) else None,
            "mean_cost_std": float(costs.std(ddof=1)) if len(costs) > 1 else None,
            "mean_abs_vx_error": float(np.mean([r["mean_abs_vx_error"] for r in mine])),
            "mean_abs_vy_error": float(np.mean([r["mean_abs_vy_error"] for r in mine])),
            "share_at_nominal_step_frequency": _mean_or_none(r["share_at_nominal_step_frequency"] for r in mine),
            "mpc_median_ms": float(np.median([r["mpc_median_ms"] for r in mine if r["mpc_median_ms"] is not None])),
            "fallbacks": int(sum(r["fallbacks"] for r in mine)),
            "friction_cone_violations": float(np.mean([r["friction_cone_violations"] for r in mine])),
            "wall_time_s": float(sum(r["wall_time"] for r in mine)),
        }
    return summary


def _mean_or_none(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(np.asarray(values, dtype=float))) if values else None


def summary_markdown(summary: dict[str, dict]) -> str:
    lines = ["| controller | episodes | success % | 95 % CI | mean time up s | mean cost | mean abs vx error m/s |"
             " mean abs vy error m/s | MPC median ms | fallbacks | time at nominal step frequency % |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in summary.items():
        low, high = s["success_rate_ci95"]
        cost = "-" if s["mean_cost"] is None else f"{s['mean_cost']:.3f}"
        nominal = s["share_at_nominal_step_frequency"]
        nominal = "-" if nominal is None else f"{100 * nominal:.1f}"
        lines.append(f"| {name} | {s['episodes']} | {100 * s['success_rate']:.0f} | {100 * low:.0f}-{100 * high:.0f} | "
                     f"{s['mean_survived_s']:.2f} | {cost} | {s['mean_abs_vx_error']:.3f} | "
                     f"{s['mean_abs_vy_error']:.3f} | {s['mpc_median_ms']:.2f} | "
                     f"{s['fallbacks']} | {nominal} |")
    return "\n".join(lines) + "\n"


def write_tables(out_dir: Path, rows: list[dict], controllers: list[str], extra: dict) -> dict[str, dict]:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    tmp = out_dir / ".episodes.csv.tmp"
    tmp.write_text(buffer.getvalue())
    os.replace(tmp, out_dir / "episodes.csv")
    summary = summarize(rows, controllers)
    write_json_atomic(out_dir / "summary.json", {**extra, "controllers": summary})
    tmp = out_dir / ".summary.md.tmp"
    tmp.write_text(summary_markdown(summary))
    os.replace(tmp, out_dir / "summary.md")
    return summary


def evaluate(evaluation: EvaluationConfig, overrides: list[str], out_dir: Path) -> dict[str, dict]:
    configs = controller_configs(evaluation, overrides)
    check_folder(out_dir, configs)
    seeds = [evaluation.seed + i for i in range(evaluation.episodes)]
    todo = pending_episodes(out_dir, evaluation.controllers, seeds)
    total = len(seeds) * len(configs)
    done = total - len(todo)
    if done:
        log.info("resuming: %d of %d episodes already in %s", done, total, out_dir)
    extra = {"scenario": evaluation.scenario.name, "random_wrench_bound": evaluation.scenario.random_wrench_bound,
             "seeds": [seeds[0], seeds[-1]], "duration": evaluation.duration}
    rows = load_rows(out_dir, evaluation.controllers, seeds)

    def write() -> dict[str, dict]:
        ordered = [rows[(c, s)] for s in seeds for c in evaluation.controllers if (c, s) in rows]
        return write_tables(out_dir, ordered, evaluation.controllers, extra)

    start = time.perf_counter()
    workers = min(evaluation.workers, max(len(todo), 1))
    threads = max(1, (os.cpu_count() or 1) // workers)
    if workers == 1:
        _init_worker(threads)
        results = (((c, s), run_one(configs[c], c, s, str(out_dir))) for c, s in todo)
        _consume(results, rows, write, done, total, start)
    else:
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker, initargs=(threads,)) as pool:
            futures = {pool.submit(run_one, configs[c], c, s, str(out_dir)): (c, s) for c, s in todo}
            results = ((futures[f], f.result()) for f in as_completed(futures))
            _consume(results, rows, write, done, total, start)
    summary = write()
    if evaluation.plots:
        from quadsbs.experiments.figures import evaluation_figures

        evaluation_figures(out_dir, summary, seeds, evaluation.scenario)
    return summary


def _consume(results, rows: dict, write, done: int, total: int, start: float) -> None:
    """Log each finished episode and rewrite the tables with it."""
    for (controller, seed), row in results:
        done += 1
        rows[(controller, seed)] = row
        status = "ok" if row["success"] else f"FELL at {row['fall_time']:.2f} s"
        log.info("[%d/%d] %s seed %d: %s, mean cost %.3f, |vx err| %.3f (%.0f s elapsed)", done, total, controller,
                 seed, status, row["mean_cost"] or float("nan"), row["mean_abs_vx_error"], time.perf_counter() - start)
        write()


@hydra.main(config_path="../conf", config_name="evaluate", version_base=None)
def main(dict_cfg: DictConfig) -> None:
    try:
        evaluation = to_config(dict_cfg)
        assert isinstance(evaluation, EvaluationConfig)
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        summary = evaluate(evaluation, list(HydraConfig.get().overrides.task), out_dir)
    except ConfigError as error:
        log.error("invalid configuration: %s", error)
        sys.exit(2)
    log.info("\n%s", summary_markdown(summary))
    log.info("outputs in %s", out_dir)


if __name__ == "__main__":
    main()
