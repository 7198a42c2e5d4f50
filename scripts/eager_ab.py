"""The eager path's arrangement against the fused one run eagerly: ``python scripts/eager_ab.py [CONTROLLER]``.

Alternates six runs of ten solves (after two) of the same eager controller (K = 10,000, N = 12), once
with the forces as whole tensors (``kernel.score(..., fused=False)``, what eager ticks run) and once with
the compiled arrangement's component tensors, and prints each median (ms).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from quadsbs.bench import build_case


def main() -> None:
    controller = sys.argv[1] if len(sys.argv) > 1 else "naive"
    mpc, problems = build_case(controller, "cpu", 10000, 12, compiled=False)
    arrangements = {"whole tensors": mpc.sampler_functions(fused=False), "fused": mpc.sampler_functions(fused=True)}
    medians: dict[str, list[float]] = {name: [] for name in arrangements}
    for _ in range(6):
        for name, functions in arrangements.items():
            mpc.kernels.functions = functions
            times = []
            for i in range(12):
                start = time.perf_counter()
                mpc.solve(problems[i % len(problems)])
                times.append(time.perf_counter() - start)
            medians[name].append(1e3 * float(np.median(times[2:])))
    for name, runs in medians.items():
        print(f"{controller}, eager, {name}: {np.median(runs):.1f} ms (runs {', '.join(f'{r:.1f}' for r in runs)})")


if __name__ == "__main__":
    main()
