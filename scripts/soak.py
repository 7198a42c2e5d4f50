"""Soak benchmark: long closed-loop trots, the resident memory every 30 s and the MPC time per minute.

    python scripts/soak.py --controllers convex_mpc naive naive_gn --minutes 10 --samples 10000

Each controller trots aliengo on flat ground at 0.5 m/s in its own process (so its memory is its own),
without the episode log (whose growth is the log's, not the controller's). A run passes when the
resident memory grows less than ``--max-growth-mb`` from the end of the first minute to the end, the
robot does not fall, and the median MPC time of the last minute is within 10 % of the first minute's.
Prints a table and writes JSON (``--out``).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

SAMPLE_PERIOD = 30.0  # [s] of simulated time between memory readings
TIME_TOLERANCE = 0.10  # last minute's median MPC time against the first's


def resident_mb() -> float:
    """This process's resident set size [MB] (Linux /proc, else the peak from getrusage)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def soak(controller: str, minutes: float, samples: int, threads: int) -> dict:
    """Trot for ``minutes`` of simulated time under ``controller``; memory and MPC-time trace."""
    import torch

    from quadsbs.config import load_config
    from quadsbs.control.locomotion import LocomotionController
    from quadsbs.robots.description import load_robot
    from quadsbs.sim.terrain import Terrain
    from quadsbs.sim.world import World

    torch.set_num_threads(threads)
    overrides = [f"controller={controller}", "scenario=flat", "command.vx=0.5", f"duration={minutes * 60.0}"]
    sampling = hasattr(load_config(overrides).controller, "num_samples")
    cfg = load_config(overrides + [f"controller.num_samples={samples}"] if sampling else overrides)
    robot = load_robot(cfg.robot)
    world = World(robot, timestep=cfg.sim_dt, friction=cfg.scenario.friction, terrain=Terrain(cfg.terrain, cfg.seed))
    locomotion = LocomotionController.from_config(cfg, robot)
    locomotion.warm_up(world.state(), cfg.command)
    steps = int(round(cfg.duration / cfg.sim_dt))
    per_sample = int(round(SAMPLE_PERIOD / cfg.sim_dt))
    memory = [(0.0, resident_mb())]
    solve_times: list[list[float]] = [[]]  # per simulated minute
    fall, start = None, time.perf_counter()
    for step in range(steps):
        t = step * cfg.sim_dt
        torques = locomotion.compute_torques(world.state(), cfg.command, t)
        info = locomotion.last
        if info.mpc is not None:
            if t >= 60.0 * len(solve_times):
                solve_times.append([])
            solve_times[-1].append(info.mpc.solve_time)
        world.step(torques)
        fall = world.termination()
        if fall is not None:
            break
        if (step + 1) % per_sample == 0:
            memory.append(((step + 1) * cfg.sim_dt, resident_mb()))
            print(f"{controller}: t = {memory[-1][0]:.0f} s, RSS {memory[-1][1]:.0f} MB, "
                  f"{time.perf_counter() - start:.0f} s wall", flush=True)
    wall = time.perf_counter() - start
    after_first_minute = next((mb for t, mb in memory if t >= 60.0), memory[-1][1])
    medians = [1e3 * float(np.median(m)) for m in solve_times if m]
    return {
        "controller": controller, "samples": samples if sampling else None, "threads": threads,
        "sim_time": world.time, "wall_time": wall, "real_time_factor": world.time / wall, "fall": fall,
        "memory_mb": memory, "rss_after_first_minute_mb": after_first_minute,
        "growth_after_first_minute_mb": memory[-1][1] - after_first_minute,
        "mpc_median_ms_per_minute": medians,
        "mpc_time_change": medians[-1] / medians[0] - 1.0 if len(medians) > 1 else 0.0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--controllers", nargs="+", default=["convex_mpc", "naive", "naive_gn"])
    parser.add_argument("--minutes", type=float, default=10.0, help="simulated minutes per controller")
    parser.add_argument("--samples", type=int, default=10000)
    parser.add_argument("--workers", type=int, default=1, help="controllers soaked at once")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per controller")
    parser.add_argument("--max-growth-mb", type=float, default=50.0)
    parser.add_argument("--out", type=Path, default=Path("soak.json"))
    args = parser.parse_args(argv)
    if args.minutes <= 1.0:
        parser.error("--minutes must be more than 1 (the first minute is the reference)")
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn"), max_tasks_per_child=1) as pool:
        runs = list(pool.map(soak, args.controllers, [args.minutes] * len(args.controllers),
                             [args.samples] * len(args.controllers), [args.threads] * len(args.controllers)))
    for run in runs:
        run["passed"] = bool(run["fall"] is None and run["growth_after_first_minute_mb"] < args.max_growth_mb
                             and abs(run["mpc_time_change"]) <= TIME_TOLERANCE)
    from quadsbs.files import write_json

    write_json(args.out, {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                                      "python": sys.version.split()[0]},
                          "minutes": args.minutes, "max_growth_mb": args.max_growth_mb, "runs": runs})
    print(f"\n| controller | K | sim min | RSS at 1 min MB | RSS at end MB | growth MB | MPC median first / last "
          f"min ms | real-time factor | fall | passed |\n|{'---|' * 10}")
    for r in runs:
        print(f"| {r['controller']} | {r['samples'] or '-'} | {r['sim_time'] / 60:.1f} | "
              f"{r['rss_after_first_minute_mb']:.0f} | {r['memory_mb'][-1][1]:.0f} | "
              f"{r['growth_after_first_minute_mb']:+.1f} | "
              f"{r['mpc_median_ms_per_minute'][0]:.2f} / {r['mpc_median_ms_per_minute'][-1]:.2f} | "
              f"{r['real_time_factor']:.2f} | {r['fall'] or 'no'} | {'yes' if r['passed'] else 'NO'} |")
    print(f"wrote {args.out}")
    return 0 if all(r["passed"] for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
