"""Run one closed-loop episode: ``python -m quadsbs.run robot=aliengo controller=convex_mpc command.vx=0.5``.

Writes, in Hydra's run folder: ``metrics.json``, ``timeseries.npz``, PNG plots (velocity vs
command, height and orientation, forces and contact schedule) and with ``render=true`` ``episode.mp4``.
Files appear only once complete.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless by default (render=true); MuJoCo reads it on import

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from quadsbs.config import register_configs, run_with_upgraded_keys, to_config
from quadsbs.experiments.episode import run_episode
from quadsbs.experiments.metrics import episode_metrics
from quadsbs.experiments.plots import plot_episode
from quadsbs.experiments.progress import process_age
from quadsbs.files import write_json, write_npz
from quadsbs.mpc.sampling.compiled import helpers
from quadsbs.robots.description import load_robot
from quadsbs.sim.disturbances import push_interval
from quadsbs.validation import ConfigError

log = logging.getLogger("quadsbs")
register_configs()


def summary(metrics: dict) -> str:
    status = f"FELL at {metrics['fall_time']:.2f} s ({metrics['fall_reason']})" if metrics["fell"] else "no fall"
    mpc = metrics["mpc_time_ms"]
    timing = "n/a" if mpc["median"] is None else f"median {mpc['median']:.2f} ms, p90 {mpc['p90']:.2f} ms"
    return (f"{status}; sim {metrics['sim_time']:.2f} s in {metrics['wall_time']:.1f} s wall "
            f"(real-time factor {metrics['real_time_factor']:.2f})\n"
            f"  |vx error| {metrics['mean_abs_vx_error']:.3f} m/s, |vy error| {metrics['mean_abs_vy_error']:.3f} m/s, "
            f"mean height {metrics['mean_base_height']:.3f} m (nominal {metrics['nominal_height']:.3f})\n"
            f"  MPC {timing}; fallbacks {metrics['fallbacks']}"
            + (f"\n  step frequency: {metrics['step_frequency']}" if "step_frequency" in metrics else "")
            + _estimation_summary(metrics) + _compile_summary(metrics))


def _estimation_summary(metrics: dict) -> str:
    if "estimation" not in metrics:
        return ""
    e = metrics["estimation"]
    rms = ", ".join(f"{v:.3f}" for v in e["velocity_rms_m_s"])
    drift = ", ".join(f"{v:.3f}" for v in e["position_error_final_m"])
    return f"\n  state estimate: velocity error rms ({rms}) m/s, final position error ({drift}) m"


def _compile_summary(metrics: dict) -> str:
    """When compiled sampling kernels took over, or that they never did."""
    if metrics["compiled_after_s"] is not None:
        return (f"\n  compiled sampling kernels served after {metrics['compiled_after_s']:.1f} s "
                f"({metrics['eager_ticks']} eager ticks before)")
    if metrics["eager_ticks"]:
        return f"\n  {metrics['eager_ticks']} eager ticks (the compiled kernels were not ready)"
    return ""


@hydra.main(config_path="pkg://quadsbs.conf", config_name="config", version_base=None)
def hydra_main(dict_cfg: DictConfig) -> None:
    try:
        cfg = to_config(dict_cfg)
    except ConfigError as error:
        log.error("invalid configuration: %s", error)
        sys.exit(2)
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    robot = load_robot(cfg.robot)
    log.info("%s | %s gait | %s | %s | command vx=%.2f vy=%.2f yaw_rate=%.2f | %.1f s",
             robot.name, cfg.gait.name, cfg.controller.name, cfg.scenario.name,
             cfg.command.vx, cfg.command.vy, cfg.command.yaw_rate, cfg.duration)
    def progress(t: float) -> None:
        age = process_age()
        log.info("  t = %.1f / %.1f s%s", t, cfg.duration, "" if age is None else f" ({age:.1f} s since start)")

    result = run_episode(cfg, robot, progress=progress,
                         video=out_dir / "episode.mp4" if cfg.render else None, viewer=cfg.viewer,
                         wait_for_compile=cfg.wait_for_compile)
    if cfg.viewer:
        log.info("viewer: %d frames drawn", result.viewer_frames)
    metrics = episode_metrics(result, cfg, robot.nominal_height)
    write_npz(out_dir / "timeseries.npz", **result.log.arrays())
    write_json(out_dir / "metrics.json", metrics)
    if cfg.plots:
        nominal_frequency = result.nominal_step_frequency
        adaptive = "" if nominal_frequency is None else " + gait adaptation"
        title = f"{robot.name} {cfg.gait.name} {cfg.controller.name}{adaptive}"
        push = push_interval(cfg.scenario, cfg.seed)
        plot_episode(result.log, out_dir, title, robot.nominal_height, push, nominal_frequency)
    log.info(summary(metrics))
    log.info("outputs in %s", out_dir)
    if running := helpers():  # a helper outlives its run: say so, since it loads the machine meanwhile
        log.info("%d kernel compile(s) go on in the background: python -m quadsbs.kernels status (or cancel)",
                 len(running))


def main() -> None:
    """The command (``python -m``, the console script)."""
    run_with_upgraded_keys(hydra_main)


if __name__ == "__main__":
    main()
