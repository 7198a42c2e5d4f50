"""Behaviour before and after a restructuring, bit for bit: ``python scripts/identity.py record base.npz``,
then, after the change, ``python scripts/identity.py compare base.npz``.

Runs a few short closed-loop episodes (the eager sampling path: the compiled one switches in at a time
that depends on the machine) under random wrenches (``--scenario NAME``: another scenario; overrides such as
``terrain=stones perception.enabled=true`` before it), and keeps every time series and every metric that is
not a wall-clock time. ``compare`` reruns them and lists every array that differs in any bit.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

CASES = ("convex_mpc", "mppi", "naive_adaptive", "naive_adaptive_gn_observer")
_CLOCK = ("time", "wall", "real_time", "mpc_time", "compiled", "warm_up", "overrun")  # machine-dependent


def run_cases(duration: float, scenario: str, extra: list[str]) -> dict[str, np.ndarray]:
    from quadsbs.config import load_config
    from quadsbs.experiments.episode import run_episode
    from quadsbs.experiments.metrics import episode_metrics
    from quadsbs.robots.description import load_robot

    arrays = {}
    for controller in CASES:
        # One torch thread: the automatic policy picks fewer on a busy machine, which changes reductions
        overrides = [f"controller={controller}", f"scenario={scenario}", f"duration={duration}", "seed=3",
                     "threads=1", *extra]
        if controller != "convex_mpc":
            overrides.append("controller.solve.compile=false")
        cfg = load_config(overrides)
        robot = load_robot(cfg.robot)
        result = run_episode(cfg, robot)
        for name, values in result.log.arrays().items():
            if name != "mpc_time":
                arrays[f"{controller}/{name}"] = values
        for name, value in _flatten(episode_metrics(result, cfg, robot.nominal_height)).items():
            if not any(word in name for word in _CLOCK):
                arrays[f"{controller}/metrics/{name}"] = np.asarray(value, dtype=object if value is None else None)
        print(f"{controller}: {len(result.log)} ticks, fell: {result.fall_reason}", flush=True)
    return arrays


def _flatten(metrics: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("record", "compare"))
    parser.add_argument("path", type=Path)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--scenario", default="random_wrench_5")
    parser.add_argument("overrides", nargs="*", help="more overrides for every case (a new feature switched off)")
    args = parser.parse_args()
    arrays = run_cases(args.duration, args.scenario, args.overrides)
    if args.mode == "record":
        np.savez(args.path, **arrays)
        print(f"wrote {len(arrays)} arrays to {args.path}")
        return
    reference = np.load(args.path, allow_pickle=True)
    differ = [name for name in reference.files
              if name not in arrays
              or not np.array_equal(reference[name], arrays[name], equal_nan=reference[name].dtype.kind in "fc")]
    added = sorted(set(arrays) - set(reference.files))
    print(f"{len(reference.files)} arrays, {len(differ)} differ" + "".join(f"\n  {name}" for name in differ)
          + (f"\n{len(added)} new: {', '.join(added)}" if added else ""))
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
