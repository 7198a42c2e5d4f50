"""Where a sampling controller's cold compile goes: ``python scripts/profile_compile.py [--controller naive]``.

Builds the controller's kernel packages (``quadsbs/mpc/sampling/compiled.py``) in fresh, empty kernel
and inductor caches (unless ``--cache`` names a folder for both) and prints, per function, the export
and AOTInductor times and the graph's node count, the whole compile's wall time and the generated C++'s
line count; then the eager and the compiled tick (median of ``--repeats``). Writes JSON.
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
    first = time.perf_counter() - begin
    compiled_ms = tick_ms(mpc, args.repeats)
    phases = json.loads(next(cache.glob("*/done.json")).read_text())["timings"]
    cpp_lines = sum(len(p.read_text(errors="ignore").splitlines()) for p in cache.rglob("*.cpp"))
    print(f"{args.controller}, K = {args.samples:,}, N = {args.horizon}, {torch.get_num_threads()} threads")
    print(f"  cold compile of every function (helper process, first tick to compiled): {first:.1f} s; "
          f"generated C++ {cpp_lines:,} lines")
    for name, row in phases.items():
        print(f"    {name:<18} export {row['export_s']:6.1f} s  AOTInductor {row['compile_s']:6.1f} s  "
              f"{row['nodes']:5d} nodes")
    print(f"  tick: eager {eager_ms:.2f} ms, compiled {compiled_ms:.2f} ms (median)")
    write_json(args.out, {"machine": machine(), "controller": args.controller, "num_samples": args.samples,
                          "horizon": args.horizon, "threads": torch.get_num_threads(), "cold_compile_s": first,
                          "phases_s": phases, "cpp_lines": cpp_lines, "eager_tick_ms": eager_ms,
                          "compiled_tick_ms": compiled_ms})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
