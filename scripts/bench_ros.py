"""The ROS 2 node pair in real time: ``python scripts/bench_ros.py [--controllers convex_mpc naive] [--duration 10]``.

For each controller: ``quadsbs-ros-sim mode:=realtime`` and ``quadsbs-ros-controller`` (timer at 500 Hz
on the simulator's /clock, the MPC beside it in a thread, ``--solve process`` in a helper process, or
``--solve inline`` inside it) as separate processes, discovery on this
machine, this process sending cmd_vel 0.5 m/s. Prints the torque loop's period (p50 / p99; 2 ms is on
time), the age of the joint state each effort was computed from (its arrival to the effort, wall clock),
the solve time, overruns and whether the robot stayed up; writes JSON. Run it on a quiet machine: the
nodes share its cores.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def run(controller: str, duration: float, folder: Path, solve: str, overrides: str = "",
        real_time_factor: float = 1.0, executor: str = "single_threaded") -> dict:
    import rclpy
    from geometry_msgs.msg import Twist

    stats, summary = folder / f"{controller}_stats.json", folder / f"{controller}_sim.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    node_process = subprocess.Popen([str(BIN / "quadsbs-ros-controller"), "--ros-args", "-p",
                                     f"controller:={controller}", "-p", f"stats:={stats}", "-p", "use_sim_time:=true",
                                     "-p", f"background_solve:={str(solve != 'inline').lower()}",
                                     "-p", f"solve_in_process:={str(solve == 'process').lower()}",
                                     "-p", f"executor:={executor}",
                                     # rcl refuses an empty parameter value
                                     *(["-p", f"overrides:={overrides}"] if overrides else [])],
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log = []  # the controller's output, shown if it writes no stats
    # The simulator steps only once efforts arrive: start it once the controller has warmed up.
    while node_process.poll() is None:
        log.append(node_process.stdout.readline())
        if "publishing joint_efforts" in log[-1]:
            break
    threading.Thread(target=lambda: log.extend(node_process.stdout), daemon=True).start()  # keep its pipe from filling
    sim = subprocess.Popen([str(BIN / "quadsbs-ros-sim"), "--ros-args", "-p", "mode:=realtime", "-p",
                            f"duration:={duration}", "-p", f"summary:={summary}",
                            "-p", f"real_time_factor:={real_time_factor}", "-p", f"executor:={executor}"], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = rclpy.create_node("quadsbs_bench_command")
    publisher = node.create_publisher(Twist, "cmd_vel", 10)
    command = Twist()
    command.linear.x = 0.5
    start = time.monotonic()
    while sim.poll() is None and time.monotonic() < start + 10 * duration / real_time_factor + 60:
        publisher.publish(command)
        rclpy.spin_once(node, timeout_sec=0.05)
    wall = time.monotonic() - start
    node.destroy_node()
    for process in (sim, node_process):
        if process.poll() is None:
            process.terminate()
        process.wait(timeout=60)
    if not stats.exists():
        raise SystemExit(f"{controller}: the controller node wrote no stats (exit {node_process.returncode}); "
                         "its output:\n" + "".join(log[-40:]))
    outcome = json.loads(summary.read_text())
    return {"controller": controller, "wall_s": wall, "sim": outcome, **json.loads(stats.read_text())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", nargs="+", default=["convex_mpc", "naive"])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--solve", choices=["thread", "process", "inline"], default="thread",
                        help="the MPC beside the torque loop in a thread or a helper process, or inside it")
    parser.add_argument("--overrides", default="", help="Hydra overrides for the controller node, space-separated")
    parser.add_argument("--real-time-factor", type=float, default=1.0,
                        help="sim time per wall time (0.25: the simulator runs at a quarter of real time)")
    parser.add_argument("--executor", choices=["single_threaded", "events"], default="single_threaded",
                        help="both nodes' rclpy executor")
    parser.add_argument("--out", type=Path, default=Path("bench_ros.json"))
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy

    from quadsbs.bench import machine
    from quadsbs.files import write_json

    rclpy.init()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for controller in args.controllers:
            rows.append({**run(controller, args.duration, Path(folder), args.solve, args.overrides,
                             args.real_time_factor, args.executor),
                         "solve_in": args.solve, "overrides": args.overrides,
                         "real_time_factor": args.real_time_factor, "executor": args.executor})
    rclpy.shutdown()
    print(f"{'controller':<14}{'period p50/p99 ms':>19}{'state age p50/p99 ms':>22}{'solve p50 ms':>14}"
          f"{'overruns':>10}{'sim s / wall s':>16}  outcome")
    for r in rows:
        sim = r["sim"]
        outcome = f"fell: {sim['fall_reason']}" if sim["fell"] else "no fall"
        print(f"{r['controller']:<14}{r['period']['p50_ms']:>9.2f} / {r['period']['p99_ms']:<7.2f}"
              f"{r['state_age']['p50_ms']:>11.2f} / {r['state_age']['p99_ms']:<8.2f}{r['solve']['p50_ms']:>12.2f}"
              f"{r['overruns']:>10}{sim['sim_time']:>9.1f} / {r['wall_s']:<5.1f}  {outcome}, "
              f"{sim['steps_behind']} steps late")
    write_json(args.out, {"machine": machine(), "duration_s": args.duration, "rows": rows})


if __name__ == "__main__":
    main()
