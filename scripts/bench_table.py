"""Print the README's benchmark table (Markdown) from bench.json files: python scripts/bench_table.py a.json [b.json]"""

import json
import sys


def main(paths: list[str]) -> None:
    runs = [json.load(open(p)) for p in paths]
    m = runs[0]["machine"]
    print(f"Machine: {m.get('cpu', m['processor'])}, {m['cpu_threads']} torch threads, torch {m['torch']}"
          + (f", GPU {m['gpu']}" if "gpu" in m else "")
          + f"; {runs[0]['ticks']} ticks after {runs[0]['warmup']} warm-up.\n")
    print("| controller | device | samples | N | path | threads | load | median ms | p90 ms | vs eager | peak MB "
          "| first tick s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in (r for run in runs for r in run["results"]):
        k = "-" if r["num_samples"] is None else f"{r['num_samples']:,}"
        ratio = "-" if r.get("speedup_vs_eager") is None else f"{r['speedup_vs_eager']:.2f}x"
        threads = r.get("threads", m["cpu_threads"])  # older files: the machine's torch threads
        load = "busy process" if r.get("load") else "-"
        print(f"| {r['controller']} | {r['device']} | {k} | {r['horizon']} | {r['path']} | {threads} | {load} | "
              f"{r['median_ms']:.2f} | "
              f"{r['p90_ms']:.2f} | {ratio} | {r['peak_memory_mb']:.0f} | {r['first_tick_s']:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:] or ["bench.json"])
