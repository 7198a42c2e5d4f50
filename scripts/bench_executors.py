"""Evaluation throughput by executor: ``python scripts/bench_executors.py [--episodes 8] [--duration 3]``.

Runs the same evaluation (convex_mpc on flat ground, so that every episode lasts its full duration;
``--episodes`` seeds) with local workers 1 and 2 and on a Ray started here with 1 and 2 CPUs, each into a
fresh folder; prints episodes per minute
(wall time from the first episode submitted to the last table written, Ray's start excluded) and writes
JSON. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

from quadsbs.bench import machine
from quadsbs.config import EvaluationConfig, load_config
from quadsbs.evaluate import run_evaluation
from quadsbs.files import write_json


def evaluation(episodes: int, duration: float, **fields) -> EvaluationConfig:
    base = load_config(["controller=convex_mpc", "scenario=flat", f"duration={duration}", "plots=false"])
    shared = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    return EvaluationConfig(**{**shared, "episodes": episodes, "controllers": ["convex_mpc"], "seed": 1000,
                               **fields})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--out", type=Path, default=Path("bench_executors.json"))
    args = parser.parse_args()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    rows = []
    for executor, cpus in (("local", 1), ("local", 2), ("ray", 1), ("ray", 2)):
        if executor == "ray":
            ray.init(num_cpus=cpus, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False)
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            run_evaluation(evaluation(args.episodes, args.duration, executor=executor, workers=cpus), [], Path(folder))
            wall = time.perf_counter() - start
        if executor == "ray":
            ray.shutdown()
        rows.append({"executor": executor, "cpus": cpus, "episodes": args.episodes, "wall_s": wall,
                     "episodes_per_min": 60 * args.episodes / wall})
    print(f"{'executor':<10}{'CPUs':>5}{'episodes':>10}{'wall s':>9}{'episodes/min':>14}")
    for r in rows:
        print(f"{r['executor']:<10}{r['cpus']:>5}{r['episodes']:>10}{r['wall_s']:>9.1f}{r['episodes_per_min']:>14.1f}")
    write_json(args.out, {"machine": machine(), "duration_s": args.duration, "rows": rows})


if __name__ == "__main__":
    main()
