"""The ROS 2 node pair in real time: ``python scripts/bench_ros.py [--controllers convex_mpc naive] [--runs 10]``.

For each controller: ``quadsbs-ros-sim mode:=realtime`` and ``quadsbs-ros-controller`` as separate
processes, discovery on this machine, this process sending cmd_vel 0.5 m/s. By default the settings that
hold real time on a 2-core machine: the low-level interface (one ``low_state`` message in and one command
out per tick, the controller answering each state), rclpy's EventsExecutor, the MPC in a helper process.
``--interface standard`` uses the sensor topics (joint_states, imu, odom) and the controller's 500 Hz timer
on the simulator's /clock; ``--solve thread|inline`` puts the MPC beside the torque loop in a thread or
inside it; ``--motors joint_targets`` sends joint targets, which the simulator's drivers track every step.

Prints, per run, the torque loop's period (p50 / p99; 2 ms is on time), the age of the state each command
was computed from (its arrival to the command, wall clock), the solve time, the CPU time per tick of each
loop (controller process, simulator per step, MPC helper per solve; from /proc), overruns and whether the
robot stayed up; writes JSON. ``--floor``: before each run, the same two messages a tick exchanged by two
processes that do nothing else (``messaging_floor``): what rclpy and DDS alone cost each node per tick here.
Run it on a quiet machine: the nodes share its cores.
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
        real_time_factor: float = 1.0, executor: str = "events", interface: str = "low_level") -> dict:
    import rclpy
    from geometry_msgs.msg import Twist

    stats, summary = folder / f"{controller}_stats.json", folder / f"{controller}_sim.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # The low-level controller answers each state (its time in the message); the standard one ticks on a
    # timer on the simulator's /clock.
    timing = (["-p", "interface:=low_level", "-p", "trigger:=low_state"] if interface == "low_level"
              else ["-p", "use_sim_time:=true"])
    node_process = subprocess.Popen([str(BIN / "quadsbs-ros-controller"), "--ros-args", "-p",
                                     f"controller:={controller}", "-p", f"stats:={stats}", *timing,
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
        if "publishing joint_" in log[-1]:
            break
    threading.Thread(target=lambda: log.extend(node_process.stdout), daemon=True).start()  # keep its pipe from filling
    sim = subprocess.Popen([str(BIN / "quadsbs-ros-sim"), "--ros-args", "-p", "mode:=realtime", "-p",
                            f"duration:={duration}", "-p", f"summary:={summary}",
                            "-p", f"real_time_factor:={real_time_factor}", "-p", f"executor:={executor}",
                            "-p", f"interface:={interface}"], env=env,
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
    return {**json.loads(stats.read_text()), "controller": controller, "wall_s": wall, "sim": outcome}


def messaging_floor(duration: float, folder: Path, interface: str, executor: str) -> dict:
    """The messaging alone, as the pair exchanges it: a source publishing a ``low_state`` message every
    2 ms of wall time and an echo answering each with a joint command, both doing nothing else; the CPU
    time per message of each (from /proc), the least either node can cost per tick with rclpy and DDS on
    this machine. Only for the low-level interface (one message each way)."""
    if interface != "low_level":
        return {}
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    out = {role: folder / f"floor_{role}.json" for role in ("echo", "source")}
    echo = subprocess.Popen([sys.executable, __file__, "--role", "echo", "--duration", str(duration + 30),
                             "--executor", executor, "--out", str(out["echo"])], env=env)
    time.sleep(3)  # discovery
    subprocess.run([sys.executable, __file__, "--role", "source", "--duration", str(duration), "--executor",
                    executor, "--out", str(out["source"])], env=env, check=True)
    echo.wait(timeout=60)  # it ends a second after the source's last message
    return {role: json.loads(path.read_text()) for role, path in out.items() if path.exists()}


def _floor_role(role: str, duration: float, executor_kind: str, out: Path) -> None:
    """One side of :func:`messaging_floor`: CPU per message over ``duration`` seconds, written to ``out``."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from quadsbs.ros.common import CpuMeter, make_executor, sensor_qos
    from quadsbs.ros.messages import joint_command_message, low_state_message

    rclpy.init()
    node = rclpy.create_node(f"quadsbs_floor_{role}")
    mine, theirs = ("low_state", "joint_command") if role == "source" else ("joint_command", "low_state")
    message = (low_state_message if role == "source" else joint_command_message)(Float64MultiArray)
    publisher = node.create_publisher(Float64MultiArray, mine, 10)
    counts = {"received": 0, "last": 0.0}
    cpu = CpuMeter()

    def on_message(_msg) -> None:
        cpu.start()
        counts["received"] += 1
        counts["last"] = time.monotonic()
        if role == "echo":
            publisher.publish(message.message)

    node.create_subscription(Float64MultiArray, theirs, on_message, sensor_qos())
    executor = make_executor(node, executor_kind)
    start = time.monotonic()
    sent, period = 0, 0.002
    while time.monotonic() < start + duration and rclpy.ok():
        if role == "source":
            if sent == 0:
                cpu.start()
            publisher.publish(message.message)
            sent += 1
            while time.monotonic() < start + sent * period:
                executor.spin_once(timeout_sec=max(start + sent * period - time.monotonic(), 0.0))
        else:
            executor.spin_once(timeout_sec=0.1)
        if role == "echo" and counts["received"] and time.monotonic() > counts["last"] + 1.0:
            break  # the source has stopped
    events = sent if role == "source" else counts["received"]
    out.write_text(json.dumps({"role": role, "messages_sent": sent, "messages_received": counts["received"],
                               "cpu_per_message_ms": cpu.per(events)[0]}))
    node.destroy_node()
    rclpy.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controllers", nargs="+", default=["convex_mpc", "naive"])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--runs", type=int, default=1, help="runs of each controller")
    parser.add_argument("--solve", choices=["thread", "process", "inline"], default="process",
                        help="the MPC beside the torque loop in a thread or a helper process, or inside it")
    parser.add_argument("--overrides", default="", help="Hydra overrides for the controller node, space-separated")
    parser.add_argument("--real-time-factor", type=float, default=1.0,
                        help="sim time per wall time (0.25: the simulator runs at a quarter of real time)")
    parser.add_argument("--executor", choices=["single_threaded", "events"], default="events",
                        help="both nodes' rclpy executor")
    parser.add_argument("--interface", choices=["low_level", "standard"], default="low_level",
                        help="one low_state message each way per tick, or the sensor topics")
    parser.add_argument("--motors", choices=["effort", "joint_targets"], default="effort",
                        help="the controller's command: efforts, or joint targets the simulator's drivers track")
    parser.add_argument("--floor", action="store_true",
                        help="before each run, the messaging floor: the same messages with nothing else done")
    parser.add_argument("--out", type=Path, default=Path("bench_ros.json"))
    parser.add_argument("--role", choices=["echo", "source"], help=argparse.SUPPRESS)  # a floor's side
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.role:
        _floor_role(args.role, args.duration, args.executor, args.out)
        return
    import rclpy

    from quadsbs.bench import machine
    from quadsbs.files import write_json

    rclpy.init()
    overrides = " ".join(filter(None, [args.overrides, f"motors.command={args.motors}"]))
    rows = []
    print(f"{'controller':<28}{'period p50/p99 ms':>19}{'state age p50/p99':>19}{'solve p50':>10}"
          f"{'CPU ms: tick / step / solve':>29}{'overruns':>9}{'sim / wall s':>14}  outcome", flush=True)
    with tempfile.TemporaryDirectory() as folder:
        for controller in args.controllers:
            for _ in range(args.runs):
                floor = (messaging_floor(args.duration, Path(folder), args.interface, args.executor)
                         if args.floor else {})
                r = {**run(controller, args.duration, Path(folder), args.solve, overrides, args.real_time_factor,
                           args.executor, args.interface),
                     "messaging_floor": floor,
                     "solve_in": args.solve, "overrides": overrides, "real_time_factor": args.real_time_factor,
                     "executor": args.executor, "interface": args.interface}
                rows.append(r)
                write_json(args.out, {"machine": machine(), "duration_s": args.duration, "rows": rows})
                print(_line(r), flush=True)
    rclpy.shutdown()
    print(summary(rows, args.duration))


def summary(rows: list[dict], duration: float) -> str:
    """Per controller: runs walked, and the median over runs (min-max) of each loop's figures."""
    import numpy as np

    def spread(values: list) -> str:
        values = [v for v in values if v is not None]
        return f"{np.median(values):.2f} ({min(values):.2f}-{max(values):.2f})" if values else "-"

    lines = ["| controller | walked | period p50 / p99 ms | state age p50 / p99 ms | CPU ms: controller per tick "
             "| of it, its state callback | simulator per step | helper per solve | messaging floor: echo / source |",
             "|---|---|---|---|---|---|---|---|---|"]
    for controller in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == controller]
        walked = sum(not r["sim"]["fell"] for r in mine)
        lines.append(f"| {controller} | {walked} of {len(mine)} ({duration:g} s) "
                     f"| {spread([r['period']['p50_ms'] for r in mine])} / "
                     f"{spread([r['period']['p99_ms'] for r in mine])} "
                     f"| {spread([r['state_age']['p50_ms'] for r in mine])} / "
                     f"{spread([r['state_age']['p99_ms'] for r in mine])} "
                     f"| {spread([r['cpu']['per_tick_ms'] for r in mine])} "
                     f"| {spread([r['cpu'].get('state_callback_per_tick_ms') for r in mine])} "
                     f"| {spread([r['sim']['cpu_per_step_ms'] for r in mine])} "
                     f"| {spread([r['cpu']['helper_per_solve_ms'] for r in mine])} "
                     f"| {spread([_floor(r, 'echo') for r in mine])} / {spread([_floor(r, 'source') for r in mine])} |")
    return "\n".join(lines)


def _floor(r: dict, role: str) -> float | None:
    """CPU ms per message of one side of the run's messaging floor (None without ``--floor``)."""
    return r.get("messaging_floor", {}).get(role, {}).get("cpu_per_message_ms")


def _line(r: dict) -> str:
    def ms(value: float | None) -> str:
        return "-" if value is None else f"{value:.3f}"

    sim, cpu = r["sim"], r["cpu"]
    outcome = f"fell: {sim['fall_reason']}" if sim["fell"] else "no fall"
    return (f"{r['controller']:<28}{r['period']['p50_ms']:>9.2f} / {r['period']['p99_ms']:<7.2f}"
            f"{r['state_age']['p50_ms']:>8.2f} / {r['state_age']['p99_ms']:<8.2f}{r['solve']['p50_ms']:>8.2f}"
            f"{ms(cpu['per_tick_ms']):>13} / {ms(sim['cpu_per_step_ms'])} / {ms(cpu['helper_per_solve_ms']):<6}"
            f"{r['overruns']:>9}{sim['sim_time']:>7.1f} / {r['wall_s']:<5.1f}  {outcome}, "
            f"{sim['steps_behind']} steps late")


if __name__ == "__main__":
    main()
