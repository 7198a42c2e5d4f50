"""Per-call cost of the terrain work on the 500 Hz path: ``python scripts/profile_terrain.py``.

Times ``World.termination()`` (which measures against the local ground every simulation step) on flat
ground and on blocks, and ``LocomotionController.compute_torques`` (the ground estimate inside) with the
convex MPC between its solves, median of many calls.
"""

from profile_tick import median_ms  # scripts/ is on the path of a script

from quadsbs.config import load_config
from quadsbs.control.locomotion import LocomotionController
from quadsbs.robots.description import load_robot
from quadsbs.sim.terrain import Terrain
from quadsbs.sim.world import World


def median_us(function, repeats: int = 2000) -> float:
    return 1e3 * median_ms(function, repeats)


def main() -> None:
    for terrain in ("flat", "blocks"):
        cfg = load_config([f"terrain={terrain}"])
        robot = load_robot(cfg.robot)
        world = World(robot, terrain=Terrain(cfg.terrain, 0))
        world.reset(x=2.0)
        print(f"{terrain}: World.termination {median_us(world.termination):.1f} us")
    cfg = load_config(["terrain=flat"])
    robot = load_robot(cfg.robot)
    world, controller = World(robot), LocomotionController.from_config(cfg, robot)
    state = world.state()
    controller.compute_torques(state, cfg.command, 0.0)

    def between_solves() -> None:  # the same time again: no solve is due, the 500 Hz work alone
        controller.compute_torques(state, cfg.command, 0.0)

    estimator = controller.terrain
    for on in (True, False, True, False):  # alternating: the machine's speed drifts
        controller.terrain = estimator if on else None
        print(f"compute_torques between solves, ground estimate {'on' if on else 'off'}: "
              f"{median_us(between_solves):.1f} us")


if __name__ == "__main__":
    main()
