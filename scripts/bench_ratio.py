"""Two controller ticks timed alternately in one process, for a ratio that the machine's drift does not
bend: ``python scripts/bench_ratio.py naive:10000:12 naive_adaptive:10000:12 [--ticks 300]``.

Each case is CONTROLLER:SAMPLES:HORIZON (samples ignored for convex_mpc). On a shared or virtual machine
the speed moves by tens of percent from minute to minute (docs/architecture.md), so two cases run in
separate processes minutes apart can differ by more than the cases do; ticked alternately, A B A B,
both meet the same machine (and each finds the other's data in the caches, as a loop with other work
would). Prints both medians and p90s and B / A, and writes JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quadsbs.bench import build_case, machine
from quadsbs.files import write_json
from quadsbs.threads import ThreadPolicy


def build(case: str):
    controller, samples, horizon = case.split(":")
    return build_case(controller, "cpu", int(samples), int(horizon))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first")
    parser.add_argument("second")
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--threads", type=int, default=0, help="0: the automatic policy (quadsbs.threads)")
    parser.add_argument("--out", type=Path, default=Path("bench_ratio.json"))
    args = parser.parse_args()
    policy = ThreadPolicy(args.threads)
    cases = [build(case) for case in (args.first, args.second)]
    policy.warm_up(lambda: [mpc.solve(problems[-1]) for mpc, problems in cases])  # starts the compiles
    for mpc, _ in cases:
        mpc.wait_until_compiled()
    times: list[list[float]] = [[], []]
    for i in range(args.warmup + args.ticks):
        for which, (mpc, problems) in enumerate(cases):
            policy.update()
            start = time.perf_counter()
            mpc.solve(problems[i % len(problems)])
            if i >= args.warmup:
                times[which].append(1e3 * (time.perf_counter() - start))
    result = {"machine": machine(), "ticks": args.ticks, "threads": policy.threads, "cases": []}
    for case, ms in zip((args.first, args.second), times, strict=True):
        result["cases"].append({"case": case, "median_ms": float(np.median(ms)),
                                "p90_ms": float(np.percentile(ms, 90))})
        print(f"{case:<32} median {np.median(ms):7.2f} ms   p90 {np.percentile(ms, 90):7.2f} ms")
    result["ratio_of_medians"] = result["cases"][1]["median_ms"] / result["cases"][0]["median_ms"]
    print(f"second / first: {result['ratio_of_medians']:.2f}x (medians)")
    write_json(args.out, result)


if __name__ == "__main__":
    main()
