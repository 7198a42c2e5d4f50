"""The controller and our MuJoCo world in one loop paced to wall time, without ROS:
``python scripts/realtime_loop.py [--controller naive_adaptive_gn_observer] [--solve inline thread process]``.

Each step waits for its 2 ms slot (or runs late), computes torques with the solve inline, in a thread or
in a helper process (``LocomotionController.solve_in_background``), and steps the world: the real-time
question of docs/ros2.md with one process fewer than the ROS node pair. Prints one row per mode (outcome,
late steps, distance, step frequencies used) and writes JSON. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def run(controller: str, solve: str, duration: float) -> dict:
    from quadsbs import LocomotionController, VelocityCommand
    from quadsbs.sim.world import World

    built = LocomotionController.create(robot="aliengo", controller=controller, warm_up=True)
    if solve != "inline":
        built.solve_in_background(process=solve == "process")
    world = World(built.robot)
    period, steps = world.model.opt.timestep, int(round(duration / world.model.opt.timestep))
    late, frequencies, reason = 0, set(), None
    start = time.perf_counter()
    for k in range(steps):
        wait = start + k * period - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        else:
            late += 1
        world.step(built.compute_torques(world.state(), VelocityCommand(vx=0.5), world.time))
        frequencies.add(round(built.last.step_frequency, 2))
        reason = world.termination()
        if reason:
            break
    built.close()
    return {"controller": controller, "solve": solve, "sim_time_s": world.time, "fall_reason": reason,
            "late_steps": late, "steps": k + 1, "distance_m": float(world.state().base_position[0]),
            "step_frequencies_hz": sorted(frequencies), "mpc_fallbacks": built.counts.mpc_fallbacks,
            "wall_s": time.perf_counter() - start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="naive_adaptive_gn_observer")
    parser.add_argument("--solve", nargs="+", choices=["inline", "thread", "process"],
                        default=["inline", "thread", "process"])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=Path("realtime_loop.json"))
    args = parser.parse_args()

    from quadsbs.bench import machine
    from quadsbs.files import write_json

    rows = [run(args.controller, solve, args.duration) for solve in args.solve]
    print(f"{'controller':<28}{'solve':<9}{'late steps':>12}{'distance m':>12}  outcome")
    for r in rows:
        outcome = f"fell at {r['sim_time_s']:.2f} s: {r['fall_reason']}" if r["fall_reason"] else "no fall"
        print(f"{r['controller']:<28}{r['solve']:<9}{r['late_steps']:>6} / {r['steps']:<5}{r['distance_m']:>10.2f}"
              f"  {outcome}; step frequencies {r['step_frequencies_hz']} Hz")
    write_json(args.out, {"machine": machine(), "duration_s": args.duration, "rows": rows})


if __name__ == "__main__":
    main()
