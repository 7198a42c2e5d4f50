"""The per-robot tables of docs/robots.md and docs/results.md: ``python scripts/robots_table.py --derived``
(what each robot's model and the size rule give) and ``python scripts/robots_table.py ROOT`` (results).

``ROOT/<robot>/flat_<controller>`` (one 10 s trot) and ``ROOT/<robot>/wrench10_<controller>`` (20 seeds of
``scenario=random_wrench_10_scaled``), as ``quadsbs.evaluate`` writes them (the commands are in
docs/results.md). Prints a markdown table (flat: survived and tracking error; wrenches: successes with a
95 % Wilson interval and a two-sided Fisher test of each controller against the first), and writes
``ROOT/success_by_robot.png`` and ``ROOT/robots.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from scipy.stats import fisher_exact  # noqa: E402

from quadsbs.files import write_json  # noqa: E402


def _summary(folder: Path, controller: str) -> dict | None:
    path = folder / "summary.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text())["controllers"].get(controller)


def derived_table(robots: list[str]) -> None:
    """Each robot's numbers as loaded: mass, leg, size factors, height, stance, Froude speed, scaled step
    frequency, swing gains, motor limits."""
    from quadsbs.config import load_config
    from quadsbs.control.scaling import scaled_to_robot
    from quadsbs.robots.description import load_robot

    print("| robot | source | mass kg | leg m | lambda | mu | nominal height m | stance | speed m/s | "
          "step frequency Hz | swing kp / kd | motor limits N m (hip, thigh, knee) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in robots:
        cfg = load_config([f"robot={name}"])
        robot = load_robot(cfg.robot)
        s = robot.similarity
        stance = ("given" if cfg.robot.stance_joint_positions is not None
                  else "keyframe" if robot.path.suffix == ".xml" and cfg.robot.stance_from_keyframe else "IK")
        height = f"{robot.nominal_height:.3f}" + ("" if cfg.robot.nominal_height is None else " (given)")
        limits = ", ".join(f"{t:.0f}" for t in robot.torque_limits[:3])
        print(f"| {name} | {cfg.robot.source.replace('_', '-')} | {robot.mass:.1f} | {robot.leg_length:.3f} | "
              f"{s.length:.2f} | {s.mass:.2f} | {height} | {stance} | {0.5 * s.speed:.2f} | "
              f"{scaled_to_robot(cfg, s).gait.step_frequency:.2f} | {robot.swing_kp:.0f} / {robot.swing_kd:.1f} | "
              f"{limits} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, nargs="?", help="evaluation folders (not with --derived)")
    parser.add_argument("--derived", action="store_true", help="the robots' derived numbers, no results")
    parser.add_argument("--controllers", nargs="+", default=["convex_mpc", "naive_adaptive_gn_observer"])
    parser.add_argument("--robots", nargs="+", default=None,
                        help="default: every folder under ROOT (with --derived: every conf/robot), by name")
    args = parser.parse_args()
    if args.derived:
        conf = Path(__file__).resolve().parent.parent / "conf" / "robot"
        derived_table(args.robots or sorted(p.stem for p in conf.glob("*.yaml")))
        return
    if args.root is None:
        parser.error("give ROOT (evaluation folders) or --derived")
    robots = args.robots or [p.name for p in sorted(args.root.iterdir()) if p.is_dir()]
    rows = []
    for robot in robots:
        row = {"robot": robot}
        for c in args.controllers:
            flat, wrench = (_summary(args.root / robot / f"{kind}_{c}", c) for kind in ("flat", "wrench10"))
            row[c] = {"flat": flat, "wrench": wrench}
        command = args.root / robot / f"flat_{args.controllers[0]}" / "summary.json"
        row["vx"] = json.loads(command.read_text())["command"]["vx"] if command.is_file() else None
        rows.append(row)

    head = "| robot | speed m/s |" + "".join(
        f" {c}: flat 10 s, mean abs vx / vy error m/s | {c}: +-10 scaled, 20 seeds |" for c in args.controllers)
    print(head)
    print("|---|---|" + "---|---|" * len(args.controllers))
    for row in rows:
        cells = [row["robot"], "-" if row["vx"] is None else f"{row['vx']:.2f}"]
        reference = row[args.controllers[0]]["wrench"]
        for c in args.controllers:
            flat, wrench = row[c]["flat"], row[c]["wrench"]
            if flat is None:
                cells.append("-")
            else:
                walked = ("walked" if flat["successes"] == flat["episodes"]
                          else f"fell at {flat['mean_survived_s']:.1f} s")
                cells.append(f"{walked}, {flat['mean_abs_vx_error']:.3f} / {flat['mean_abs_vy_error']:.3f}")
            if wrench is None:
                cells.append("-")
                continue
            lo, hi = wrench["success_rate_ci95"]
            cell = f"{wrench['successes']}/{wrench['episodes']} ({100 * lo:.0f}-{100 * hi:.0f} %)"
            if c != args.controllers[0] and reference is not None:
                table = [[wrench["successes"], wrench["episodes"] - wrench["successes"]],
                         [reference["successes"], reference["episodes"] - reference["successes"]]]
                p = float(fisher_exact(table).pvalue)
                wrench["fisher_p_against_first"] = p
                cell += f", p = {p:.2g}"
            cells.append(cell)
        print("| " + " | ".join(cells) + " |")

    figure, axis = plt.subplots(figsize=(max(6.0, 0.6 * len(rows)), 3.5))
    width = 0.8 / len(args.controllers)
    for i, c in enumerate(args.controllers):
        xs, ys, errors = [], [], [[], []]
        for j, row in enumerate(rows):
            wrench = row[c]["wrench"]
            if wrench is None:
                continue
            lo, hi = wrench["success_rate_ci95"]
            xs.append(j + (i - (len(args.controllers) - 1) / 2) * width)
            ys.append(100 * wrench["success_rate"])
            errors[0].append(100 * (wrench["success_rate"] - lo))
            errors[1].append(100 * (hi - wrench["success_rate"]))
        axis.bar(xs, ys, width, yerr=errors, capsize=2, label=c)
    axis.set_xticks(range(len(rows)), [row["robot"] for row in rows], rotation=45, ha="right")
    axis.set_ylabel("success [%], 95 % interval")
    axis.set_title("+-10 N / N m random wrenches for aliengo's size, scaled to each robot")
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(args.root / "success_by_robot.png", dpi=120)
    write_json(args.root / "robots.json", rows)


if __name__ == "__main__":
    main()
