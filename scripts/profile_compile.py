"""Where a sampling controller's cold compile goes: ``python scripts/profile_compile.py [--controller naive]``.

Builds the controller's kernel packages (``quadsbs/mpc/sampling/compiled.py``) in fresh, empty kernel
and inductor caches (unless ``--cache`` names a folder for both) and prints, per function, the export
and AOTInductor times and the graph's node count, the wall time until the first package (the rollout as
a loop over the horizon) serves and until every package does, and the generated C++'s line count; then
the eager tick, the tick with the loop (draw and forces compiled) and with every package (the rollout
unrolled), medians of ``--repeats``. Writes JSON (``first_set_s``, ``first_set_tick_ms``: the loop's).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="naive")
    parser.add_argument("--samples", type=int, default=10000)
    parser.add_argument("--horizon", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--cache", type=Path, default=None, help="inductor cache folder (default: a new, empty one)")
    parser.add_argument("--out", type=Path, default=Path("profile_compile.json"))
    args = parser.parse_args()
    cache = args.cache or Path(tempfile.mkdtemp(prefix="kernels_"))
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(cache / "inductor")  # before torch is imported
    os.environ["QUADSBS_KERNEL_CACHE"] = str(cache)

    import json

    import numpy as np
    import torch

    from quadsbs.bench import build_case, machine
    from quadsbs.files import write_json
    from quadsbs.mpc.sampling.compiled import DONE, load_packages
    from quadsbs.mpc.sampling.provider import SamplerFunctions

    start = time.perf_counter()
    mpc, problems = build_case(args.controller, "cpu", args.samples, args.horizon, compiled=True)
    eager, _ = build_case(args.controller, "cpu", args.samples, args.horizon, compiled=False)
    print(f"built in {time.perf_counter() - start:.1f} s; inductor cache {cache}")

    def tick_ms(controller, repeats: int) -> float:
        times = []
        for i in range(repeats):
            begin = time.perf_counter()
            controller.solve(problems[i % len(problems)])
            times.append(time.perf_counter() - begin)
        return 1e3 * float(np.median(times))

    eager_ms = tick_ms(eager, max(5, args.repeats // 10))
    begin = time.perf_counter()
    mpc.compile_now(problems[0])
    every = time.perf_counter() - begin
    if mpc.kernels.background.helper is not None:
        mpc.kernels.background.helper.wait()  # its exit, not a tick, should have the other core
    first = mpc.kernels.compiled_after  # from the compile's start until the first set served
    compiled_ms = tick_ms(mpc, args.repeats)
    folder = next(path.parent for path in cache.glob(f"*/{DONE}"))
    # The loop over the horizon, as served while the unrolled rollout compiles, in a controller of its own.
    first_set = load_packages(folder, ["score", "draw", "solution_forces"])
    eager.kernels.functions = SamplerFunctions(*(first_set.get(name) or function
                                                 for name, function in eager.kernels.eager._asdict().items()))
    loop_ms = tick_ms(eager, args.repeats)
    phases = json.loads((folder / DONE).read_text())["timings"]
    cpp_lines = sum(len(p.read_text(errors="ignore").splitlines()) for p in cache.rglob("*.cpp"))
    print(f"{args.controller}, K = {args.samples:,}, N = {args.horizon}, {torch.get_num_threads()} threads")
    print(f"  cold compile (helper process): the rollout as a loop over the horizon serving after {first:.1f} s, "
          f"every package after {every:.1f} s; generated C++ {cpp_lines:,} lines")
    for name, row in phases.items():
        print(f"    {name:<18} export {row['export_s']:6.1f} s  AOTInductor {row['compile_s']:6.1f} s  "
              f"{row['nodes']:5d} nodes")
    print(f"  tick (median): eager {eager_ms:.2f} ms, the loop with the draw and forces compiled {loop_ms:.2f} ms, "
          f"every package (the rollout unrolled) {compiled_ms:.2f} ms")
    write_json(args.out, {"machine": machine(), "controller": args.controller, "num_samples": args.samples,
                          "horizon": args.horizon, "threads": torch.get_num_threads(), "first_set_s": first,
                          "cold_compile_s": every, "phases_s": phases, "cpp_lines": cpp_lines,
                          "eager_tick_ms": eager_ms, "first_set_tick_ms": loop_ms, "compiled_tick_ms": compiled_ms})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
