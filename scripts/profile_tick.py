"""Where a sampling tick's time goes: ``python scripts/profile_tick.py [--controller naive] [--samples 10000]``.

Times each part of one ``solve`` on the benchmark's problem, as the planner runs it (compiled ahead of
time with ``controller.solve.compile``, waiting for the compile): the problem as tensors, the draw, the
kernel (forces, rollout and cost in one loop over the samples, every stratum in one call), the optimizers'
update, the solution's forces copied to the host and the warm start's shift; then the whole tick.
Prints a table and writes JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from quadsbs.bench import build_case, machine
from quadsbs.files import write_json


def median_ms(function, repeats: int) -> float:
    function()  # compiles, if it is compiled
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="naive")
    parser.add_argument("--samples", type=int, default=10000)
    parser.add_argument("--horizon", type=int, default=12)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--out", type=Path, default=Path("profile_tick.json"))
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    mpc, problems = build_case(args.controller, "cpu", args.samples, args.horizon)
    for i in range(20):
        mpc.solve(problems[i % len(problems)])
    mpc.compile_now(problems[0])
    batch = mpc.batch(problems[0])
    samples, frequencies = mpc.sample(mpc.noise.next_key())
    strata = mpc.strata
    costs = mpc.score(samples, frequencies, batch)
    forces = mpc.kernels.functions.solution_forces
    parts = {
        "problem to tensors (batch)": lambda: mpc.batch(problems[0]),
        "draw": lambda: mpc.sample(mpc.noise.next_key()),
        "kernel (forces, rollout, cost)": lambda: mpc.score(samples, frequencies, batch),
        "optimizer update": lambda: strata.update(samples, costs, frequencies),
        "solution forces to host": lambda: forces(strata.current_mean(), strata.step_frequency, *batch).cpu().numpy(),
        "warm start shifted": lambda: strata.shift(mpc.spline.shift),
        "whole tick (solve)": lambda: mpc.solve(problems[0]),
    }
    rows = {name: median_ms(function, args.repeats) for name, function in parts.items()}
    print(f"{args.controller}, K = {args.samples:,}, N = {args.horizon}, {torch.get_num_threads()} threads, "
          f"compile={mpc.cfg.solve.compile}, median of {args.repeats}")
    for name, ms in rows.items():
        print(f"  {name:<38} {ms:7.3f} ms")
    write_json(args.out, {"machine": machine(), "controller": args.controller, "num_samples": args.samples,
                          "horizon": args.horizon, "threads": torch.get_num_threads(), "median_ms": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
