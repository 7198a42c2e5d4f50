"""Episode metrics, defined once (see docs/metrics.md) and written atomically."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from quadsbs.experiments.episode import EpisodeResult


def _distribution_ms(seconds: np.ndarray) -> dict[str, float | None]:
    if seconds.size == 0:
        return {"median": None, "p90": None, "max": None}
    ms = 1e3 * seconds
    return {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "max": float(ms.max())}


def episode_metrics(result: EpisodeResult, nominal_height: float, duration: float) -> dict[str, Any]:
    """Tracking errors are means over every MPC tick of |base velocity - command| in the yaw-aligned frame."""
    a = result.log.arrays()
    velocity, command = a["base_velocity_yaw"], a["command"]
    error = np.abs(velocity - command) if len(velocity) else np.full((1, 3), np.nan)
    positions = a["base_position"]
    fell = result.fall_reason is not None
    return {
        "fell": fell,
        "fall_time": result.sim_time if fell else None,
        "fall_reason": result.fall_reason,
        "duration": duration,
        "sim_time": result.sim_time,
        "wall_time": result.wall_time,
        "real_time_factor": result.sim_time / result.wall_time if result.wall_time > 0 else None,
        "mean_abs_vx_error": float(error[:, 0].mean()),
        "mean_abs_vy_error": float(error[:, 1].mean()),
        "mean_abs_yaw_rate_error": float(error[:, 2].mean()),
        "mean_base_height": float(positions[:, 2].mean()) if len(positions) else None,
        "nominal_height": nominal_height,
        "base_drift": float(np.linalg.norm(positions[-1, :2] - positions[0, :2])) if len(positions) else None,
        "mpc_time_ms": _distribution_ms(a["mpc_time"]),
        "mpc_solves": int(len(a["mpc_time"])),
        "fallbacks": result.mpc_fallbacks + result.torque_fallbacks,
        "mpc_fallbacks": result.mpc_fallbacks,
        "torque_fallbacks": result.torque_fallbacks,
    }


def write_json_atomic(path: Path, data: Any) -> None:
    """Write to a temporary file beside ``path``, then rename: a reader never sees half a file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
