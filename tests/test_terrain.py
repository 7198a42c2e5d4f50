"""Terrains: the height function the termination rules use is the ground MuJoCo simulates, the robot
starts standing on it, and the rules measure height and tilt against it."""

import mujoco
import numpy as np
import pytest

from quadsbs.sim.terrain import TERRAINS, StairsConfig, Terrain
from quadsbs.sim.world import World
from tests.conftest import _robot

CASES = {
    "slope_up": dict(kind="slope", angle=15.0),
    "slope_down": dict(kind="slope", angle=-10.0),
    "slope_across": dict(kind="slope", angle=15.0, across=True),
    "stairs_up": dict(kind="stairs", rise=0.12, tread=0.25, steps=6),
    "stairs_down": dict(kind="stairs", rise=-0.12, tread=0.25, steps=6),
    "blocks": dict(kind="blocks", height=0.1, size=0.3),
    "stones": dict(kind="stones", size=0.2, gap=0.1, depth=0.3),
    "rough": dict(kind="rough", amplitude=0.05, wavelength=0.4),
}


def terrain_config(case: str, **changes):
    """The case's config: its kind's class with the case's sizes."""
    sizes = dict(CASES[case])
    return TERRAINS[sizes.pop("kind")](name=case, **sizes, **changes)


def world_on(case: str, seed: int = 0) -> World:
    return World(_robot("aliengo"), terrain=Terrain(terrain_config(case), seed))


def ray_heights(world: World, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """MuJoCo's ground height under each point: a ray straight down from 3 m (static geoms only)."""
    heights, geom = [], np.zeros(1, dtype=np.int32)
    for px, py in zip(x, y, strict=True):
        distance = mujoco.mj_ray(world.model, world.data, np.array([px, py, 3.0]), np.array([0.0, 0.0, -1.0]),
                                 None, 1, world.base_body, geom)
        heights.append(3.0 - distance)
    return np.array(heights)


@pytest.mark.parametrize("case", list(CASES))
def test_the_height_function_is_the_ground_mujoco_simulates(case):
    world = world_on(case)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0.8, 7.5, 300), rng.uniform(-1.3, 1.3, 300)
    expected = world.terrain.height(x, y)
    measured = ray_heights(world, x, y)
    # Points within 2 mm of a vertical edge may land on either side; the heightfield's triangles depart
    # from bilinear interpolation by the cell's curvature.
    tolerance = 2e-3 if case == "rough" else 1e-6
    close = np.abs(measured - expected) <= tolerance
    assert close.mean() >= 0.98, f"{(~close).sum()} of 300 off: {measured[~close][:3]} vs {expected[~close][:3]}"


@pytest.mark.parametrize("case", ["slope_across", "stairs_down", "rough"])
def test_the_robot_starts_standing_on_the_ground(case):
    world = world_on(case)
    world.reset(x=4.0 if case == "stairs_down" else 0.0)  # the bottom of the stairs: 0.72 m down
    feet = world.data.geom_xpos[world._is_foot_geom]
    ground = world.terrain.height(feet[:, 0], feet[:, 1])
    clearance = feet[:, 2] - world.model.geom_rbound[world._is_foot_geom] - ground
    assert clearance.min() == pytest.approx(0.0, abs=1e-9)  # the lowest foot on its ground, none in it
    for _ in range(10):
        world.step(np.zeros(12))
    assert world.foot_contacts().sum() >= 2 and world.termination() is None


def test_height_and_tilt_are_measured_against_the_local_ground():
    world = world_on("stairs_down")
    world.reset(x=4.0)  # 0.72 m below z = 0: the base is below z = 0 and still stands
    assert world.state().base_position[2] < 0.0 and world.termination() is None
    ground, roll, pitch = world.local_ground(world.data.qpos[:7])
    assert ground == pytest.approx(-0.72) and roll == pytest.approx(0.0) and pitch == pytest.approx(0.0)
    world.data.qpos[2] = ground + 0.1  # 0.1 m above its ground: too low
    assert "base height" in world.termination()

    across = world_on("slope_across")
    _, roll, pitch = across.local_ground(across.data.qpos[:7])
    assert roll == pytest.approx(np.deg2rad(15.0), abs=1e-6) and pitch == pytest.approx(0.0, abs=1e-9)
    up = world_on("slope_up")
    up.reset(x=3.0)
    _, roll, pitch = up.local_ground(up.data.qpos[:7])
    assert pitch == pytest.approx(-np.deg2rad(15.0), abs=1e-6)  # nose up is negative pitch


def test_the_same_seed_gives_the_same_ground_and_another_seed_another():
    a, b, c = (Terrain(terrain_config("blocks"), seed) for seed in (3, 3, 4))
    points = np.linspace(1.0, 6.0, 50)
    assert np.array_equal(a.height(points, 0.1), b.height(points, 0.1))
    assert not np.array_equal(a.height(points, 0.1), c.height(points, 0.1))


def test_impossible_terrain_numbers_are_refused():
    from quadsbs.validation import ConfigError

    for kind, bad in (("stairs", dict(tread=0.0)), ("slope", dict(angle=60.0)), ("stairs", dict(steps=0)),
                      ("stones", dict(gap=-0.1)), ("flat", dict(width=0.0))):
        with pytest.raises(ConfigError, match=f"terrain.{next(iter(bad))}"):
            TERRAINS[kind](**bad)


def test_the_ground_estimate_is_the_plane_through_the_stance_feet():
    from quadsbs.ground.estimate import GroundEstimator, TerrainEstimateConfig

    slope = np.array([np.tan(np.deg2rad(10.0)), -0.05])
    feet = np.array([[0.3, 0.2, 0.0], [0.3, -0.2, 0.0], [-0.3, 0.2, 0.0], [-0.3, -0.2, 0.0]])
    feet[:, 2] = 0.5 + feet[:, :2] @ slope
    estimator = GroundEstimator(TerrainEstimateConfig(time_constant=0.1))
    plane = estimator.update(feet, np.ones(4, dtype=bool), np.zeros(2), 0.0)
    assert plane.height == pytest.approx(0.5) and np.allclose(plane.slope, slope)
    roll, pitch = plane.tilt(0.0)
    assert pitch == pytest.approx(-np.deg2rad(10.0)) and roll == pytest.approx(np.arctan(-0.05))
    normal = plane.normal()  # unit, up, at right angles to the plane's directions
    assert np.linalg.norm(normal) == pytest.approx(1.0) and normal[2] > 0
    assert abs(normal @ [1.0, 0.0, slope[0]]) < 1e-12 and abs(normal @ [0.0, 1.0, slope[1]]) < 1e-12
    lifted = feet + [0.0, 0.0, 0.3]  # swing feet do not move the estimate
    assert estimator.update(lifted, np.zeros(4, dtype=bool), np.zeros(2), 0.01).height == pytest.approx(0.5)
    higher = estimator.update(feet + [0.0, 0.0, 0.1], np.ones(4, dtype=bool), np.zeros(2), 0.05)
    assert higher.height == pytest.approx(0.55)  # half a time constant: filtered


def test_the_trunk_rises_stepping_down_and_only_then():
    """The height reference is the plane's height plus the nominal height, plus ``descent_raise`` per unit
    of downward slope along the heading (to a slope of 1/2): not uphill, not across, not on the flat."""
    from quadsbs.control.reference import VelocityReference
    from quadsbs.mpc.problem import RigidBodyState
    from quadsbs.plane import GroundPlane
    from quadsbs.state import VelocityCommand

    def height(slope, yaw=0.0):
        reference = VelocityReference(0.3, descent_raise=0.1)
        body = RigidBodyState(np.array([1.0, 0.0, 0.4]), np.zeros(3), np.array([0.0, 0.0, yaw]), np.zeros(3))
        plane = GroundPlane(np.zeros(2), 0.2, np.asarray(slope, dtype=float))
        reference_height = reference.update(VelocityCommand(0.3, 0.0, 0.0), body, np.zeros(3), 0.01, plane).height
        return reference_height - float(plane.at(body.position[:2]))

    assert height([0.0, 0.0]) == pytest.approx(0.3)
    assert height([0.4, 0.0]) == pytest.approx(0.3)  # uphill
    assert height([0.0, -0.4]) == pytest.approx(0.3)  # across
    assert height([-0.4, 0.0]) == pytest.approx(0.34)  # downhill
    assert height([-0.9, 0.0]) == pytest.approx(0.35)  # capped at a slope of 1/2
    assert height([0.4, 0.0], yaw=np.pi) == pytest.approx(0.34)  # facing the other way, the same plane is down


@pytest.mark.parametrize("terrain", [["terrain=slope", "terrain.angle=10"], ["terrain=stairs", "terrain.rise=0.04"]])
def test_the_blind_controller_climbs(config, terrain):
    """With the ground estimate the convex MPC walks up a 10 deg ramp and 4 cm stairs (without it, it fell
    on both: docs/results.md)."""
    from quadsbs.experiments.episode import run_episode
    from quadsbs.experiments.metrics import episode_metrics

    cfg = config(*terrain, "duration=4")
    result = run_episode(cfg)
    metrics = episode_metrics(result, cfg, 0.35)
    assert result.fall_reason is None and result.log.arrays()["base_position"][-1, 0] > 1.6
    assert abs(metrics["mean_base_height"] - 0.35) < 0.03  # above the ground, not above z = 0
    assert result.log.arrays()["ground"][-1, 0] > 0.08  # it did climb


def test_the_torque_rate_plane_fit_is_least_squares():
    from quadsbs.plane import fit_plane

    rng = np.random.default_rng(2)
    for _ in range(200):
        points, origin = rng.uniform(-0.5, 0.5, (4, 3)), rng.uniform(-1.0, 1.0, 2)
        design = np.column_stack([np.ones(4), points[:, :2] - origin])
        height, sx, sy = np.linalg.lstsq(design, points[:, 2], rcond=None)[0]
        plane = fit_plane(points, origin)
        assert plane.height == pytest.approx(height, abs=1e-7) and np.allclose(plane.slope, [sx, sy], atol=1e-7)
    on_a_line = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 2.0], [2.0, 2.0, 3.0], [3.0, 3.0, 1.0]])
    level = fit_plane(on_a_line, np.zeros(2))
    assert level.height == pytest.approx(1.75) and np.all(level.slope == 0.0)


def test_a_regular_terrain_is_placed_per_seed_so_seeds_are_not_copies():
    starts = {Terrain(StairsConfig(), seed).start for seed in range(5)}
    assert len(starts) == 5 and all(1.0 <= s <= 1.3 for s in starts)
    assert Terrain(StairsConfig(placement=0.0), 7).start == 1.0
    a, b = (Terrain(terrain_config("stones"), seed) for seed in (1, 2))
    assert not np.array_equal(a.height(1.6, np.linspace(-0.5, 0.5, 50)), b.height(1.6, np.linspace(-0.5, 0.5, 50)))


def test_a_stepping_stones_pit_is_not_the_ground_the_trunk_is_measured_against():
    world = World(_robot("aliengo"), terrain=Terrain(terrain_config("stones", placement=0.0), 0))
    pose = np.array([2.0, 0.0, 0.32, 1.0, 0.0, 0.0, 0.0])  # hips over stones and gaps alike
    ground, roll, pitch = world.local_ground(pose)
    assert ground == pytest.approx(0.0) and roll == pytest.approx(0.0) and pitch == pytest.approx(0.0)
    assert world.terrain.height(1.25, 0.0) == pytest.approx(-0.3)  # while the pit itself is 0.3 m down
