"""Episode metrics, defined once (see docs/metrics.md)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from quadsbs.config import Config
from quadsbs.experiments.episode import EpisodeResult
from quadsbs.mpc.config import CostWeights
from quadsbs.sim.disturbances import push_interval

# The "mean cost" weights: the paper's default state weights Q (Turrisi et al.; iit-DLSLab/Quadruped-PyMPC),
# the same for every controller whatever weights it optimises with. Order of the error vector below.
_COST = CostWeights()
TRACKING_WEIGHTS = np.array([_COST.position[2], *_COST.velocity, *_COST.orientation[:2], *_COST.angular_rate])


def _distribution_ms(seconds: np.ndarray) -> dict[str, float | None]:
    if seconds.size == 0:
        return {"median": None, "p90": None, "max": None}
    ms = 1e3 * seconds
    return {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "max": float(ms.max())}


def step_frequency_summary(time: np.ndarray, frequency: np.ndarray, nominal: float,
                           push: tuple[float, float] | None = None) -> dict[str, Any]:
    """Share of ticks at the nominal step frequency and, with a push (start, end), how the rate reacted."""
    at_nominal = np.isclose(frequency, nominal)
    summary: dict[str, Any] = {"nominal": nominal, "share_at_nominal": float(at_nominal.mean()),
                               "mean": float(frequency.mean()), "max": float(frequency.max())}
    if push is not None:
        start, end = push
        during = (time >= start) & (time < end)
        summary["max_during_push"] = float(frequency[during].max()) if during.any() else None
        after = time >= end
        # Back at nominal: the first tick after the push from which the rate stays nominal to the end.
        off = np.flatnonzero(after & ~at_nominal)
        if not after.any():
            summary["back_to_nominal_after_push_s"] = None
        elif len(off) == 0:
            summary["back_to_nominal_after_push_s"] = 0.0
        elif off[-1] + 1 < len(time):
            summary["back_to_nominal_after_push_s"] = float(time[off[-1] + 1] - end)
        else:
            summary["back_to_nominal_after_push_s"] = None  # still off nominal at the end
    return summary


def tracking_cost(log: dict[str, np.ndarray], nominal_height: float) -> np.ndarray:
    """(ticks,) e^T Q e per MPC tick, e = (height above the local ground - nominal height, v - commanded v
    (vx, vy yaw frame; vz), roll and pitch to the local ground, body angular rate - (0, 0, commanded yaw
    rate)), Q = ``TRACKING_WEIGHTS``."""
    if len(log["time"]) == 0:
        return np.zeros(0)
    command, ground = log["command"], log["ground"]
    # How fast the ground under the trunk rises: the vertical velocity the robot should have.
    rising = np.gradient(ground[:, 0], log["time"]) if len(ground) > 1 else np.zeros(len(ground))
    error = np.column_stack([
        log["base_position"][:, 2] - log["ground"][:, 0] - nominal_height,
        log["base_velocity_yaw"][:, :2] - command[:, :2], log["vertical_velocity"] - rising,
        log["euler"][:, :2] - ground[:, 1:],
        log["angular_velocity"] - np.column_stack([np.zeros((len(command), 2)), command[:, 2]]),
    ])
    return (error**2) @ TRACKING_WEIGHTS


def friction_cone_violations(forces: np.ndarray, contact: np.ndarray, mu: float) -> float:
    """Share of stance-leg forces (ticks, 4, 3) outside {f_z >= 0, |f_xy| <= mu f_z} (relative slack 1e-6)."""
    stance = forces[contact.astype(bool)]
    if len(stance) == 0:
        return 0.0
    radius = np.linalg.norm(stance[:, :2], axis=1)
    slack = 1e-6 * np.linalg.norm(stance, axis=1) + 1e-9
    outside = (stance[:, 2] < -slack) | (radius > mu * stance[:, 2] + slack)
    return float(outside.mean())


def episode_metrics(result: EpisodeResult, cfg: Config, nominal_height: float) -> dict[str, Any]:
    """Tracking errors are means over every MPC tick of |base velocity - command| in the yaw-aligned frame."""
    a = result.log.arrays()
    velocity, command = a["base_velocity_yaw"], a["command"]
    error = np.abs(velocity - command) if len(velocity) else np.full((1, 3), np.nan)
    positions = a["base_position"]
    fell = result.fall_reason is not None
    cost = tracking_cost(a, nominal_height)
    metrics = {
        "success": not fell,
        "fell": fell,
        "fall_time": result.sim_time if fell else None,
        "fall_reason": result.fall_reason,
        "duration": cfg.duration,
        "sim_time": result.sim_time,
        "wall_time": result.wall_time,
        "real_time_factor": result.sim_time / result.wall_time if result.wall_time > 0 else None,
        "warm_up_s": result.warm_up_time,
        "compiled_after_s": result.compiled_after,  # from the first tick (None: never compiled in this run)
        "eager_ticks": result.eager_ticks,
        "mean_cost": float(cost.mean()) if len(cost) else None,
        "mean_abs_vx_error": float(error[:, 0].mean()),
        "mean_abs_vy_error": float(error[:, 1].mean()),
        "mean_abs_yaw_rate_error": float(error[:, 2].mean()),
        # above the local ground (World.local_ground)
        "mean_base_height": float((positions[:, 2] - a["ground"][:, 0]).mean()) if len(positions) else None,
        "nominal_height": nominal_height,
        "base_drift": float(np.linalg.norm(positions[-1, :2] - positions[0, :2])) if len(positions) else None,
        "mpc_time_ms": _distribution_ms(a["mpc_time"]),
        "mpc_solves": int(len(a["mpc_time"])),
        "mpc_iterations_mean": float(a["mpc_iterations"].mean()) if len(a["mpc_iterations"]) else None,
        "mpc_overruns": result.counts.overruns,
        "fallbacks": result.counts.mpc_fallbacks + result.counts.torque_fallbacks,
        **{name: n for name, n in dataclasses.asdict(result.counts).items() if name != "overruns"},
        "friction_cone_violations": friction_cone_violations(a["forces"], a["contact"],
                                                             cfg.controller.model.friction_coefficient)
        if len(a["forces"]) else 0.0,
        "latency": cfg.controller.solve.latency,
    }
    error = a["estimate_error"]
    if len(error) and np.isfinite(error).all():  # the controller saw an estimate
        metrics["estimation"] = {
            "velocity_rms_m_s": np.sqrt((error[:, 3:] ** 2).mean(axis=0)).tolist(),  # world x, y, z
            "position_error_final_m": error[-1, :3].tolist(),
            "position_error_max_m": float(np.linalg.norm(error[:, :3], axis=1).max()),
        }
    nominal = result.nominal_step_frequency  # the robot's, as the controller scaled it
    if nominal is not None and len(a["time"]):
        metrics["step_frequency"] = step_frequency_summary(a["time"], a["step_frequency"], nominal,
                                                           push_interval(cfg.scenario, cfg.seed))
    return metrics


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a success rate (95 % for the default z); (0, 1) without trials."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * np.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # Exactly 0 and 1 at the ends (rounding would put them a hair inside).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return float(low), float(high)
