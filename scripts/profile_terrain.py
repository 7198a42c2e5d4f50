"""Per-call cost of the terrain work on the 500 Hz path: ``python scripts/profile_terrain.py``.

Times what the plant does around every simulation step, ``World.state()`` and ``World.termination()``
(the ground contacts read once per step and shared; height and tilt measured against the local ground),
on flat ground, blocks and stepping stones, and ``LocomotionController.compute_torques`` (the ground
estimate inside) with the convex MPC between its solves, median of many calls.
"""

from profile_tick import median_ms  # scripts/ is on the path of a script

from quadsbs.config import load_config
from quadsbs.control.locomotion import LocomotionController
from quadsbs.control.stages import GroundEstimate
from quadsbs.robots.description import load_robot
from quadsbs.sim.terrain import Terrain
from quadsbs.sim.world import World


def median_us(function, repeats: int = 2000) -> float:
    return 1e3 * median_ms(function, repeats)


def main() -> None:
    for terrain in ("flat", "blocks", "stones"):
        cfg = load_config([f"terrain={terrain}"])
        robot = load_robot(cfg.robot)
        world = World(robot, terrain=Terrain(cfg.terrain, 0))
        world.reset(x=2.0 if terrain == "blocks" else 0.0)

        def around_a_step(world: World = world) -> None:
            world._contacts = None  # as after World.step: the contacts are read anew
            world.state()
            world.termination()

        print(f"{terrain}: World.state + World.termination {median_us(around_a_step):.1f} us")
    cfg = load_config(["terrain=flat"])
    robot = load_robot(cfg.robot)
    world, controller = World(robot), LocomotionController.from_config(cfg, robot)
    state = world.state()
    controller.compute_torques(state, cfg.command, 0.0)

    def between_solves() -> None:  # the same time again: no solve is due, the 500 Hz work alone
        controller.compute_torques(state, cfg.command, 0.0)

    stages = controller.stages
    for on in (True, False, True, False):  # alternating: the machine's speed drifts
        controller.stages = [s for s in stages if on or not isinstance(s, GroundEstimate)]
        print(f"compute_torques between solves, ground estimate {'on' if on else 'off'}: "
              f"{median_us(between_solves):.1f} us")


if __name__ == "__main__":
    main()
