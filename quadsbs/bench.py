"""Controller-tick benchmark: ``python -m quadsbs.bench [--samples 1000 10000 50000] [--devices cpu cuda]
[--threads T] [--load]``.

Each sampling case runs eager and with ``controller.solve.compile=true`` (the ahead-of-time compiled draw,
kernel and solution forces), with the ratio; the first tick (eager) and the time until the compiled
functions serve (a compile, or a load from the kernel cache) are reported apart.

One tick is one whole ``solve``: sampling, splines, feasibility, rollout, cost, update and the copy of
the forces back to the host (or, for the convex MPC, building and solving the QP). The problem is a
trotting aliengo with two legs in stance, perturbed each tick so that warm starts do not make it
trivial. Each (controller, device, K, N) runs in a fresh process, so the peak memory is its own.
Prints a table and writes ``bench.json``.

``--threads T`` sets torch's intra-op threads in each case; 0 (the default) is the controllers' own automatic
policy (:mod:`quadsbs.threads`), consulted before every tick as the closed loop does. ``--load`` runs
one competing process for the whole measurement, NumPy matrix products on one thread, the kind of load
a robot computer's state estimator or logger gives; it is stopped afterwards, also on an error or
Ctrl-C, and ends by itself if the benchmark dies. Both are recorded in every row.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from quadsbs.experiments.progress import progress_bar
from quadsbs.files import write_json


def _problem(robot, cfg, rng: np.random.Generator):
    from quadsbs.gait import GaitSchedule
    from quadsbs.mpc.problem import MPCProblem, Reference, RigidBodyState

    gait = GaitSchedule(cfg.gait)
    gait.advance(0.2)
    feet = robot.nominal_foot_positions.copy()
    feet[:, 2] = 0.0
    com = np.array([0.0, 0.0, robot.nominal_height + robot.com_offset[2]])
    state = RigidBodyState(com + rng.normal(0, 0.005, 3), np.array([0.5, 0.0, 0.0]) + rng.normal(0, 0.05, 3),
                           rng.normal(0, 0.02, 3), rng.normal(0, 0.1, 3))
    return MPCProblem(state, feet, gait.schedule(), Reference(com[:2].copy(), np.array([0.5, 0.0, 0.0]), 0.0, 0.0,
                                                              com[2]))


def spin() -> None:
    """The competing load: matrix products on one thread until stopped or the process that started it is gone."""
    parent = os.getppid()
    a = np.random.default_rng(0).random((200, 200))
    print("spinning", flush=True)
    while os.getppid() == parent:
        for _ in range(50):
            a = a @ a
            a /= np.abs(a).max()


@contextmanager
def competing_load(enabled: bool) -> Iterator[subprocess.Popen | None]:
    """One busy process (:func:`spin`) for as long as the block runs, when ``enabled``."""
    if not enabled:
        yield None
        return
    one_thread = {key: "1" for key in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    # Run from this checkout's root, so that ``-m`` finds this quadsbs whatever the working directory holds.
    process = subprocess.Popen([sys.executable, "-m", "quadsbs.bench", "--spin"], stdout=subprocess.PIPE,
                               text=True, env={**os.environ, **one_thread}, cwd=Path(__file__).resolve().parent.parent)
    try:
        if process.stdout.readline().strip() != "spinning":  # busy before the first case starts
            raise RuntimeError(f"the load process did not start (exit code {process.wait(timeout=5)})")
        yield process
    finally:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        process.stdout.close()


def build_case(controller: str, device: str, samples: int, horizon: int, compiled: bool = True,
               robot_name: str = "aliengo"):
    """The benchmark's controller (``samples`` ignored for the convex MPC) and its 16 perturbed problems, with
    the settings scaled to the robot as a closed loop has them."""
    from quadsbs.config import load_config
    from quadsbs.control.scaling import scaled_to_robot
    from quadsbs.mpc.registry import make_predictive_controller
    from quadsbs.robots.description import load_robot

    overrides = [f"robot={robot_name}", f"controller={controller}", f"controller.horizon={horizon}", f"device={device}"]
    if controller != "convex_mpc":
        overrides += [f"controller.num_samples={samples}", f"controller.solve.compile={str(compiled).lower()}"]
    cfg = load_config(overrides)
    robot = load_robot(cfg.robot)
    cfg = scaled_to_robot(cfg, robot.similarity)
    inertia = robot.inertia(cfg.controller.model.inertia)
    mpc = make_predictive_controller(cfg.controller, robot.mass, inertia, device=device,
                                     dtype=cfg.dtype, seed=0)
    rng = np.random.default_rng(0)
    return mpc, [_problem(robot, cfg, rng) for _ in range(16)]


def measure(controller: str, device: str, samples: int, horizon: int, ticks: int, warmup: int,
            compiled: bool = False, threads: int = 0, robot: str = "aliengo") -> dict:
    """Time ``ticks`` solves after ``warmup`` ones, in this process (the first tick compiles, if asked), with
    ``threads`` torch intra-op threads (0: automatic, :class:`quadsbs.threads.ThreadPolicy`)."""
    import torch

    from quadsbs.threads import ThreadPolicy

    policy = ThreadPolicy(threads)
    mpc, problems = build_case(controller, device, samples, horizon, compiled, robot)
    cuda = device.startswith("cuda")
    start = time.perf_counter()
    policy.warm_up(lambda: mpc.solve(problems[-1]))  # eager; a compiled controller starts its compile there
    first_tick = time.perf_counter() - start
    mpc.wait_until_compiled()
    times, thread_counts = [], {}
    for i in range(warmup + ticks):
        if cuda:
            torch.cuda.synchronize()
        threads_now = policy.update()
        start = time.perf_counter()
        solution = mpc.solve(problems[i % len(problems)])  # returns host forces: includes the sync
        elapsed = time.perf_counter() - start
        if i >= warmup:
            times.append(elapsed)
            thread_counts[threads_now] = thread_counts.get(threads_now, 0) + 1
    ms = 1e3 * np.asarray(times)
    peak = (torch.cuda.max_memory_allocated() if cuda else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
    return {
        "controller": controller, "robot": robot, "device": device,
        "num_samples": samples if controller != "convex_mpc" else None,
        "horizon": horizon, "path": "compiled" if compiled else "eager", "first_tick_s": first_tick,
        "compiled_after_s": mpc.compile_progress().compiled_after,
        "ticks": ticks, "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)),
        "max_ms": float(ms.max()), "peak_memory_mb": peak / 2**20,
        "memory_kind": "CUDA allocated" if cuda else "process max RSS", "fallbacks": mpc.fallbacks,
        "last_status": solution.status, "thread_policy": "auto" if threads == 0 else "fixed",
        "threads": "/".join(str(t) for t in sorted(thread_counts)),  # the counts the measured ticks ran with
        "ticks_per_thread_count": {str(t): n for t, n in sorted(thread_counts.items())},
    }


def machine() -> dict:
    import torch

    info = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_threads": torch.get_num_threads(), "torch": torch.__version__}
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                 if line.startswith("model name")]
        if names:
            info["cpu"] = f"{names[0]} ({len(names)} logical cores)"
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name()
    return info


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, nargs="+", default=[1000, 10000, 50000])
    parser.add_argument("--horizons", type=int, nargs="+", default=[12])
    parser.add_argument("--controllers", nargs="+", default=["naive", "mppi", "cem"])
    parser.add_argument("--robots", nargs="+", default=["aliengo"], help="conf/robot names (mass and inertia enter "
                        "the kernel, and the settings are scaled to each robot)")
    parser.add_argument("--devices", nargs="+", default=None, help="default: cpu, plus cuda when present")
    parser.add_argument("--paths", nargs="+", choices=["eager", "compiled"], default=["eager", "compiled"],
                        help="eager PyTorch and/or torch.compile of sampling and rollout (sampling controllers)")
    parser.add_argument("--ticks", type=int, default=100)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--threads", type=int, default=0,
                        help="torch intra-op threads (default 0: automatic, the cores other processes leave free)")
    parser.add_argument("--load", action="store_true",
                        help="run one busy competing process (NumPy work on one core) during the measurement")
    parser.add_argument("--out", type=Path, default=Path("bench.json"))
    parser.add_argument("--one", nargs=6, metavar=("ROBOT", "CONTROLLER", "DEVICE", "SAMPLES", "HORIZON", "PATH"),
                        help=argparse.SUPPRESS)  # internal: measure one case and print JSON
    parser.add_argument("--spin", action="store_true", help=argparse.SUPPRESS)  # internal: the competing load
    args = parser.parse_args(argv)
    if args.threads < 0:
        parser.error(f"--threads must be a non-negative integer, 0 for automatic (got {args.threads})")
    if args.spin:
        spin()
        return
    if args.one:
        robot, controller, device, samples, horizon, path = args.one
        print(json.dumps(measure(controller, device, int(samples), int(horizon), args.ticks, args.warmup,
                                 compiled=path == "compiled", threads=args.threads, robot=robot)))
        return

    import torch

    devices = args.devices or (["cpu", "cuda"] if torch.cuda.is_available() else ["cpu"])
    cases = [(r, "convex_mpc", "cpu", 0, n, "eager") for r in args.robots for n in args.horizons]
    cases += [(r, c, d, k, n, p) for r in args.robots for d in devices for c in args.controllers if c != "convex_mpc"
              for n in args.horizons for k in args.samples for p in args.paths]
    with competing_load(args.load):
        rows = run_cases(cases, args)
    failures = len(cases) - len(rows)
    if not rows:
        raise SystemExit(f"all {failures} cases failed: nothing written")
    print(f"wrote {args.out}" + (f" ({failures} of {len(cases)} cases failed)" if failures else ""))


def run_cases(cases: list[tuple], args: argparse.Namespace) -> list[dict]:
    """Each case in its own process; prints a table row and rewrites ``args.out`` after each."""
    rows = []
    header = (f"{'robot':<12} {'controller':<11} {'device':<7} {'samples':>8} {'N':>3} {'path':<9} {'threads':>7} "
              f"{'load':<5} {'median ms':>10} {'p90 ms':>8} {'vs eager':>8} {'peak MB':>8} {'1st tick s':>10}")
    print(header)
    print("-" * len(header))
    eager: dict[tuple, float] = {}
    with progress_bar(len(cases), description="cases", unit="case") as bar:
        for i, (robot, controller, device, samples, horizon, path) in enumerate(cases, 1):
            bar.set_postfix_str(f"{robot} {controller} {device} K={samples} N={horizon} {path}")
            run = subprocess.run([sys.executable, "-m", "quadsbs.bench", "--ticks", str(args.ticks), "--warmup",
                                  str(args.warmup), "--threads", str(args.threads), "--one", robot, controller, device,
                                  str(samples), str(horizon), path], capture_output=True, text=True)
            if run.returncode != 0:
                bar.write(f"[{i}/{len(cases)}] {robot} {controller} {device} K={samples} N={horizon} {path} failed:\n"
                          f"{run.stderr[-2000:]}")
                bar.update()
                continue
            row = json.loads(run.stdout.strip().splitlines()[-1])
            row["load"] = args.load
            key = (robot, controller, device, samples, horizon)
            if path == "eager":
                eager[key] = row["median_ms"]
            row["speedup_vs_eager"] = eager[key] / row["median_ms"] if key in eager else None
            rows.append(row)
            k = "-" if row["num_samples"] is None else f"{row['num_samples']:,}"
            ratio = "-" if row["speedup_vs_eager"] is None else f"{row['speedup_vs_eager']:.2f}x"
            load = "busy" if args.load else "-"
            threads = ("auto " if row["thread_policy"] == "auto" else "") + row["threads"]
            bar.write(f"{robot:<12} {controller:<11} {device:<7} {k:>8} {horizon:>3} {path:<9} {threads:>7} {load:<5} "
                      f"{row['median_ms']:>10.2f} {row['p90_ms']:>8.2f} {ratio:>8} {row['peak_memory_mb']:>8.0f} "
                      f"{row['first_tick_s']:>10.1f}")
            # Rewritten after every case: an interrupted benchmark keeps what it measured.
            write_json(args.out, {"machine": machine(), "ticks": args.ticks, "warmup": args.warmup, "load": args.load,
                                  "threads": args.threads, "results": rows})
            bar.update()
    return rows


if __name__ == "__main__":
    main()
