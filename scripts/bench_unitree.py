"""The Unitree bridge in real time against the simulated robot, both on this machine, as separate processes on
the loopback interface: ``python scripts/bench_unitree.py [--runs 10] [--walk 10] [OVERRIDES]`` (default the
recommended preset on go2 at 0.5 m/s).

Each run starts ``quadsbs-unitree-sim`` and ``quadsbs-unitree`` (stand up 1.5 s, walk ``--walk`` s, lie down),
and reads both summaries: whether the robot fell while walking, how far it went, the commands the simulator
took, and the bridge's period and state age (wall time from a state's arrival to its command) p50 / p99
over the walk. Prints a table and writes JSON. Time it with nothing else running: it is real time.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from quadsbs.bench import machine
from quadsbs.files import write_json

_STAND = 1.5  # [s] the bridge's stand-up, given to it, and the simulator's run counts it


def one_run(folder: Path, walk: float, overrides: list[str]) -> dict:
    connection = ["--domain", "1", "--interface", "lo"]
    # The simulator's duration counts from the first command: stand-up and walk, ended before the lie-down.
    sim = subprocess.Popen([sys.executable, "-m", "quadsbs.unitree.sim", *connection, "--duration",
                            str(_STAND + walk + 0.3), "--summary", str(folder / "sim.json"), *overrides],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    bridge = subprocess.Popen([sys.executable, "-m", "quadsbs.unitree.bridge", *connection, "--duration", str(walk),
                               "--stand-s", str(_STAND), "--stats", str(folder / "bridge.json"), *overrides],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim_log = sim.communicate(timeout=900)[0]
    try:  # the bridge lies down and exits when its walk ends; after a fall it holds damping mode: stop it
        bridge_log = bridge.communicate(timeout=15)[0]
    except subprocess.TimeoutExpired:
        bridge.send_signal(signal.SIGTERM)
        bridge_log = bridge.communicate(timeout=60)[0]
    if not (folder / "sim.json").exists() or not (folder / "bridge.json").exists():
        raise SystemExit(f"a run failed:\n{bridge_log[-3000:]}\n{sim_log[-3000:]}")
    outcome, stats = (json.loads((folder / name).read_text()) for name in ("sim.json", "bridge.json"))
    return {"fell": outcome["fell"], "fall_reason": outcome["fall_reason"],
            "distance_m": outcome["end"][0] - outcome["start"][0], "commands": outcome["commands"],
            "steps_behind": outcome["steps_behind"], "controlled_ticks": stats["controlled_ticks"],
            "period_ms": stats["period_ms"], "state_age_ms": stats["state_age_ms"], "counts": stats["counts"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--walk", type=float, default=10.0, help="seconds of walking per run")
    parser.add_argument("--out", type=Path, default=Path("bench_unitree.json"))
    parser.add_argument("overrides", nargs="*", default=["controller=naive_adaptive_gn_observer", "command.vx=0.5"])
    args = parser.parse_args()
    runs = []
    print(f"{'run':>4} {'fell':>5} {'m':>6} {'period p50/p99 ms':>18} {'state age p50/p99 ms':>21} {'commands':>9}")
    for i in range(args.runs):
        with tempfile.TemporaryDirectory() as folder:
            run = one_run(Path(folder), args.walk, args.overrides)
        runs.append(run)
        p, a = run["period_ms"], run["state_age_ms"]
        print(f"{i:>4} {str(run['fell']):>5} {run['distance_m']:>6.2f} {p['p50']:>8.2f} / {p['p99']:<7.2f}"
              f" {a['p50']:>9.2f} / {a['p99']:<8.2f} {run['commands']:>9}", flush=True)
    walked = sum(not r["fell"] for r in runs)
    print(f"walked {args.walk:g} s in {walked} of {len(runs)} runs")
    write_json(args.out, {"machine": machine(), "overrides": args.overrides, "walk_s": args.walk,
                          "walked": walked, "runs": runs})


if __name__ == "__main__":
    main()
