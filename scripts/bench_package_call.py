"""What calling the compiled packages costs: ``python scripts/bench_package_call.py naive:1000 naive_adaptive:1000
[--ticks 600]``.

Each case is CONTROLLER:SAMPLES (horizon 12, 2 threads, the benchmark's problems, waiting for the compile).
Ticks alternate, in one process, between the packages called as the planner calls them
(``compiled.CompiledFunction``: argument and result specs read once) and through torch's own call of each
package (the specs parsed from text and the arguments flattened on every call), so that both meet the same
machine. Prints both medians and writes JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from quadsbs.bench import build_case, machine
from quadsbs.files import write_json
from quadsbs.mpc.sampling.provider import SamplerFunctions


def torchs_call(function):
    """``function``'s package called torch's way, as the planner called it before ``CompiledFunction``."""
    if function is None:
        return None
    package = function.package
    return lambda *args: package(*(a.contiguous() if isinstance(a, torch.Tensor) else a for a in args))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="+")
    parser.add_argument("--ticks", type=int, default=600, help="both ways together")
    parser.add_argument("--out", type=Path, default=Path("package_call.json"))
    args = parser.parse_args()
    torch.set_num_threads(2)
    rows = []
    for case in args.cases:
        controller, samples = case.split(":")
        mpc, problems = build_case(controller, "cpu", int(samples), 12)
        mpc.compile_now(problems[0])
        for i in range(30):
            mpc.solve(problems[i % len(problems)])
        ours = mpc.kernels.functions
        ways = {"CompiledFunction": ours, "torch's call": SamplerFunctions(*(torchs_call(f) for f in ours))}
        times: dict[str, list[float]] = {name: [] for name in ways}
        for i in range(args.ticks):
            name = list(ways)[i % 2]
            mpc.kernels.functions = ways[name]
            start = time.perf_counter()
            mpc.solve(problems[i % len(problems)])
            times[name].append(time.perf_counter() - start)
        mpc.kernels.functions = ours
        medians = {name: 1e3 * float(np.median(t)) for name, t in times.items()}
        rows.append({"case": case, "median_ms": medians})
        print(f"{case:<34}" + "   ".join(f"{name} {ms:.3f} ms" for name, ms in medians.items()), flush=True)
    write_json(args.out, {"machine": machine(), "ticks": args.ticks, "threads": 2, "rows": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
