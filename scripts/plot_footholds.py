"""Where each foot landed, seen from above, on the episode's ground: ``python scripts/plot_footholds.py
controller=naive_adaptive_gn_observer terrain=stones perception.enabled=true seed=23 [--compare
perception.cells=9] [--last 3] [--out footholds.png]``.

Runs the episode of the given overrides (and, with ``--compare``, the same with those overrides added, in a
second panel) and draws the ground's height (the simulator's height map), the trunk's path, each touch-down
(filled: where the foot's centre was when its leg took load; hollow: the foothold its swing aimed at, a line
between the two when they differ by more than 2 cm) and, on a fall, where it ended (a red cross), over the
episode's last ``--last`` seconds. Prints each panel's outcome.
"""

from __future__ import annotations

import argparse
import logging

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadsbs.config import load_config  # noqa: E402
from quadsbs.control.locomotion import LocomotionController  # noqa: E402
from quadsbs.experiments.episode import make_world, run_episode  # noqa: E402
from quadsbs.robots.description import load_robot  # noqa: E402

LEGS = ("FL", "FR", "RL", "RR")
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def touch_downs(overrides: list[str]) -> dict:
    """One episode: the trunk's path, each touch-down (leg, landed, aimed) and the outcome."""
    cfg = load_config(overrides)
    robot = load_robot(cfg.robot)
    controller = LocomotionController.from_config(cfg, robot)
    compute = controller.compute_torques
    before, aimed = np.ones(4, dtype=bool), np.zeros((4, 3))
    path, landings = [], []

    def observed(state, command, time):
        nonlocal before, aimed
        torques = compute(state, command, time)
        tick = controller.last
        # A leg that has landed already reads its next step's foothold: the swing's is the tick's before.
        for leg in np.flatnonzero(tick.contact & ~before):
            landings.append((time, leg, tick.foot_positions[leg].copy(), aimed[leg].copy()))
        before, aimed = tick.contact.copy(), tick.footholds.copy()
        path.append((time, *state.base_position[:2]))
        return torques

    controller.compute_torques = observed
    result = run_episode(cfg, robot=robot, controller=controller)
    return {"cfg": cfg, "robot": robot, "path": np.array(path), "landings": landings,
            "fell": result.fall_reason is not None,
            "outcome": f"{result.fall_reason} at {result.sim_time:.2f} s" if result.fall_reason else
            f"walked {result.sim_time:.1f} s"}


def draw(ax, run: dict, title: str, last: float) -> None:
    since = run["path"][-1, 0] - last
    path = run["path"][run["path"][:, 0] >= since, 1:]
    x0, x1 = path[:, 0].min() - 0.4, path[:, 0].max() + 0.5
    y0, y1 = path[:, 1].mean() - 0.5, path[:, 1].mean() + 0.5
    xs, ys = np.arange(x0, x1, 0.005), np.arange(y0, y1, 0.005)
    gx, gy = np.meshgrid(xs, ys)
    world = make_world(run["cfg"], run["robot"])
    heights = world.ground_heights(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    image = ax.imshow(heights, origin="lower", extent=(x0, x1, y0, y1), cmap="Greys_r", interpolation="nearest")
    ax.plot(path[:, 0], path[:, 1], color="black", linewidth=1, label="trunk")
    for time, leg, landed, aimed in run["landings"]:
        if time < since:
            continue
        colour = COLOURS[leg]
        ax.plot(*landed[:2], "o", color=colour, markersize=4)
        ax.plot(*aimed[:2], "o", markerfacecolor="none", markeredgecolor=colour, markersize=6)
        if np.linalg.norm(landed[:2] - aimed[:2]) > 0.02:
            ax.plot([aimed[0], landed[0]], [aimed[1], landed[1]], color=colour, linewidth=0.8)
    if run["fell"]:
        ax.plot(*path[-1], "x", color="red", markersize=10, markeredgewidth=2)
    for leg, name in enumerate(LEGS):
        ax.plot([], [], "o", color=COLOURS[leg], label=name)
    ax.set_title(f"{title}: {run['outcome']}", fontsize=9)
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="upper left", fontsize=7, ncol=5)
    plt.colorbar(image, ax=ax, label="ground height [m]", fraction=0.02)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of the episode")
    parser.add_argument("--compare", nargs="*", default=None, help="overrides added for a second panel")
    parser.add_argument("--last", type=float, default=3.0, help="seconds before the episode's end drawn")
    parser.add_argument("--out", default="footholds.png")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")  # a first compile says what it does
    variants = [(" ".join(args.overrides), args.overrides)]
    if args.compare is not None:
        variants.append(("+ " + " ".join(args.compare), [*args.overrides, *args.compare]))
    runs = []
    for title, overrides in variants:
        print(f"running {title} ...", flush=True)
        runs.append((title, touch_downs(overrides)))
    fig, axes = plt.subplots(len(runs), 1, figsize=(12, 4.2 * len(runs)), squeeze=False)
    for ax, (title, run) in zip(axes[:, 0], runs, strict=True):
        print(f"{title}: {run['outcome']}")
        draw(ax, run, title, args.last)
    fig.tight_layout()
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
