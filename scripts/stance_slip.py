"""How far stance feet slip, and how far from vertical their forces are: ``python scripts/stance_slip.py
controller=naive_adaptive_gn_observer [overrides]``.

Runs one episode (6 s, 0.5 m/s, flat, perception on unless overridden) and prints per leg the mean and the
largest slip of a stance foot (its lift-off point minus its touch-down point, heading x and lateral), the
mean force on it and the mean tangential/normal ratio of that force, over the stances after the first second.
"""

from __future__ import annotations

import sys

import numpy as np

from quadsbs.config import load_config
from quadsbs.control.locomotion import LocomotionController
from quadsbs.experiments.episode import run_episode
from quadsbs.robots.description import load_robot

LEGS = ("FL", "FR", "RL", "RR")


def main(overrides: list[str]) -> None:
    cfg = load_config(["duration=6", "command.vx=0.5", "perception.enabled=true", *overrides])
    robot = load_robot(cfg.robot)
    controller = LocomotionController.from_config(cfg, robot)
    compute = controller.compute_torques
    before = np.ones(4, dtype=bool)
    landed: dict[int, np.ndarray] = {}
    slips: list[list[np.ndarray]] = [[] for _ in LEGS]
    forces: list[list[np.ndarray]] = [[] for _ in LEGS]

    def observed(state, command, time):
        nonlocal before
        torques = compute(state, command, time)
        tick = controller.last
        if time > 1.0:
            for leg in range(4):
                if tick.contact[leg] and not before[leg]:
                    landed[leg] = tick.foot_positions[leg].copy()
                elif before[leg] and not tick.contact[leg] and leg in landed:
                    slips[leg].append(tick.foot_positions[leg] - landed.pop(leg))
                if tick.contact[leg]:
                    forces[leg].append(tick.forces[leg].copy())
        before = tick.contact.copy()
        return torques

    controller.compute_torques = observed
    result = run_episode(cfg, robot=robot, controller=controller)
    print(f"{' '.join(overrides)}: {result.fall_reason or 'walked'} ({result.sim_time:.1f} s)")
    print("leg | mean slip x, y [cm] | largest |x| [cm] | mean force [N] | tangential/normal")
    for leg, name in enumerate(LEGS):
        slip, force = np.array(slips[leg]), np.array(forces[leg])
        ratio = np.mean(np.hypot(force[:, 0], force[:, 1]) / np.maximum(force[:, 2], 1.0))
        print(f"{name} | {100 * slip[:, 0].mean():.1f}, {100 * slip[:, 1].mean():.1f} | "
              f"{100 * np.abs(slip[:, 0]).max():.1f} | {np.round(force.mean(axis=0)).tolist()} | {ratio:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
