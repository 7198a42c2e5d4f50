"""Perceptive footholds: the height map the simulator gives is its ground, footholds leave edges, gaps and
the shank's way, swings clear what lies on their path, a late foot takes no load in the air, and the
perceptive controller walks up stairs a blind one cannot."""

import numpy as np
import pytest

from quadsbs.ground.perception import FootholdPerception, PerceptionConfig
from quadsbs.ground.touch_down import TouchDown, TouchDownConfig
from quadsbs.legs.swing import swing_reference
from quadsbs.plane import FLAT, GroundPlane
from quadsbs.sim.terrain import StonesConfig, Terrain
from quadsbs.sim.world import World
from quadsbs.validation import ConfigError
from tests.conftest import _robot

RADIUS, STEP = 0.02, 0.07
STILL = np.zeros(2)


def step_at(edge: float, rise: float):
    """A height map (what a robot's elevation map gives): ground 0 before x = ``edge``, ``rise`` after."""
    return lambda xy: np.where(np.asarray(xy)[:, 0] >= edge, rise, 0.0)


def choose_around(height_map, nominal: np.ndarray, yaw: float = 0.0, ground: GroundPlane = FLAT, pairs=(),
                  **settings):
    """One foothold choice around the ``nominal`` footholds (4, 3), every leg in stance, swings 0.2 m long."""
    perception = FootholdPerception(PerceptionConfig(enabled=True, **settings), RADIUS, STEP, pairs)
    start = nominal - [0.2, 0.0, 0.0]
    return perception.update(nominal, yaw, STILL, np.zeros(4), ground, start, np.zeros(4), np.ones(4, dtype=bool),
                             height_map)


def choose(height_map, nominal_x: float, yaw: float = 0.0, ground: GroundPlane = FLAT, **settings):
    """The front feet's footholds around x = ``nominal_x``, the rear ones far behind."""
    nominal = np.array([[nominal_x, 0.15, RADIUS], [nominal_x, -0.15, RADIUS], [-1.0, 0.15, RADIUS],
                        [-1.0, -0.15, RADIUS]])
    return choose_around(height_map, nominal, yaw, ground, **settings)


def stones_beside(y_start: float, size: float, pitch: float):
    """A height map of stones 0.2 m long every 0.3 m along x, ``size`` wide every ``pitch`` across from
    ``y_start``, over a pit 0.3 m deep."""
    def heights(xy):
        xy = np.asarray(xy)
        return np.where((np.mod(xy[:, 0], 0.3) < 0.2) & (np.mod(xy[:, 1] - y_start, pitch) < size), 0.0, -0.3)
    return heights


@pytest.mark.parametrize("robot", ["aliengo", "a1"])  # a1's geoms share MuJoCo's default group with the ground
def test_the_simulated_height_map_is_the_ground_under_the_robot(robot):
    world = World(_robot(robot), terrain=Terrain(StonesConfig(size=0.3), seed=2))
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(-0.4, 3.0, 400), rng.uniform(-0.3, 0.3, 400)])  # under the trunk and feet too
    assert np.allclose(world.ground_heights(xy), world.terrain.height(xy[:, 0], xy[:, 1]), atol=1e-9)


def test_flat_ground_leaves_the_nominal_foothold():
    chosen = choose(lambda xy: np.zeros(len(xy)), 0.3)
    assert np.allclose(chosen.footholds[:, 2], RADIUS) and np.allclose(chosen.footholds[:2, 0], 0.3)
    assert np.allclose(chosen.apex, RADIUS + STEP)


def test_a_foothold_on_an_edge_moves_off_it_by_the_margin():
    up = choose(step_at(0.31, 0.12), 0.3, margin=0.03)  # 1 cm before a riser
    x = up.footholds[:2, 0]
    assert np.all((x <= 0.31 - 0.03 + 1e-9) | (x >= 0.31 + 0.03 - 1e-9))
    assert np.all(np.abs(x - 0.3) <= 0.06 + 1e-9)  # the nearest safe cell, not any
    over = choose(step_at(0.31, 0.12), 0.45)  # on the upper step: the swing's path crosses the riser
    assert np.allclose(over.footholds[:2, 2], 0.12 + RADIUS) and np.allclose(over.apex[:2], 0.12 + RADIUS + STEP)


def test_stepping_down_keeps_the_shank_clear_of_the_edge_behind_the_foot():
    # Ground drops at x = 0.3: a foot just past it would have the upper edge against its shank.
    down = choose(step_at(0.3, -0.12), 0.32, shank_clearance=0.1, margin=0.03)
    x = down.footholds[:2, 0]
    assert np.all((x <= 0.3 - 0.03 + 1e-9) | (x >= 0.3 + 0.1 - 1e-9))
    # Facing the other way (yaw pi) the same drop lies ahead of the foot: no shank rule, only the margin.
    back = choose(lambda xy: np.where(np.asarray(xy)[:, 0] <= 0.3, -0.12, 0.0), 0.34, yaw=np.pi,
                  shank_clearance=0.1, margin=0.03)
    assert np.all(np.abs(back.footholds[:2, 0] - 0.34) < 0.031)


def test_a_foothold_over_a_gap_moves_onto_the_nearest_stone():
    def stones(xy):  # stones of 0.2 m with 0.1 m gaps along x, a pit 0.3 m deep between
        return np.where(np.mod(np.asarray(xy)[:, 0], 0.3) < 0.2, 0.0, -0.3)

    chosen = choose(stones, 0.25)  # the middle of a gap
    assert np.all(stones(chosen.footholds[:2]) == 0.0) and np.allclose(chosen.footholds[:2, 2], RADIUS)
    assert np.allclose(chosen.apex[:2], RADIUS + STEP)  # the pit is not what the swing must clear


def test_a_diagonal_pair_over_stones_keeps_its_midpoint_under_the_trunk():
    """Stones 0.2 m square, 0.1 m apart both ways, placed so each foot's nearest stone lies to its left: leg by
    leg, both feet of a diagonal move left and so does the midpoint the trunk balances over; chosen as a
    pair, one foot goes left and the other right, on stones, and the midpoint stays within a centimetre."""
    stones = stones_beside(0.2, 0.2, 0.3)
    nominal = np.array([[0.3, 0.15, RADIUS], [0.3, -0.15, RADIUS], [-0.2, 0.15, RADIUS], [-0.2, -0.15, RADIUS]])
    pairs = ((0, 3), (1, 2))

    def midpoint_shifts(pair_balance: float) -> np.ndarray:
        chosen = choose_around(stones, nominal, pairs=pairs, pair_balance=pair_balance).footholds
        assert np.all(stones(chosen) == 0.0)
        return np.array([abs(chosen[a, 1] + chosen[b, 1] - nominal[a, 1] - nominal[b, 1]) / 2 for a, b in pairs])

    assert np.all(midpoint_shifts(0.0) > 0.05)
    assert np.all(midpoint_shifts(16.0) < 0.01)


def test_nothing_safe_leaves_the_foothold_and_counts_it():
    perception = FootholdPerception(PerceptionConfig(enabled=True), RADIUS, STEP)
    nominal = np.zeros((4, 3))

    def checkerboard(xy):  # +-5 cm from one cell to the next
        cell = np.round(np.asarray(xy) / 0.03).astype(int)
        return np.where((cell[:, 0] + cell[:, 1]) % 2 == 0, 0.05, -0.05)

    perception.update(nominal, 0.0, STILL, np.zeros(4), FLAT, nominal, np.zeros(4), np.ones(4, dtype=bool),
                      checkerboard)
    assert perception.unsafe == 4


def test_a_held_choice_moves_with_nothing_and_frozen_swings_keep_theirs():
    perception = FootholdPerception(PerceptionConfig(enabled=True), RADIUS, STEP)
    nominal, contact = np.zeros((4, 3)), np.zeros(4, dtype=bool)
    first = perception.update(nominal, 0.0, STILL, np.zeros(4), FLAT, nominal, np.full(4, 0.8), contact,
                              step_at(10.0, 0.0))
    moved = nominal + [0.2, 0.0, 0.0]
    held = perception.update(moved, 0.0, STILL, np.zeros(4), FLAT, nominal, np.full(4, 0.9), contact, None,
                             refresh=False)
    assert np.array_equal(held.footholds, first.footholds)
    frozen = perception.update(moved, 0.0, STILL, np.zeros(4), FLAT, nominal, np.full(4, 0.9), contact,
                               step_at(10.0, 0.0))
    assert np.array_equal(frozen.footholds, first.footholds)  # past half the swing: not moved
    with pytest.raises(RuntimeError, match="height map"):
        FootholdPerception(PerceptionConfig(enabled=True), RADIUS, STEP).update(
            nominal, 0.0, STILL, np.zeros(4), FLAT, nominal, np.zeros(4), contact, None)


def test_the_foothold_is_searched_where_the_hip_will_be_at_touch_down():
    velocity, remaining = np.array([0.5, 0.0]), np.full(4, 0.2)
    perception = FootholdPerception(PerceptionConfig(enabled=True), RADIUS, STEP)
    nominal = np.zeros((4, 3))
    chosen = perception.update(nominal, 0.0, velocity, remaining, FLAT, nominal, np.zeros(4),
                               np.zeros(4, dtype=bool), lambda xy: np.zeros(len(xy)))
    assert np.allclose(chosen.footholds[:, 0], 0.1)


def test_impossible_perception_numbers_are_refused():
    for bad in (dict(cells=8), dict(resolution=0.0), dict(reach=-1.0), dict(freeze_after=1.5)):
        with pytest.raises(ConfigError, match=f"perception.{next(iter(bad))}"):
            PerceptionConfig(**bad)


def test_a_given_apex_is_the_height_at_mid_swing():
    lift, land = np.array([[0.0, 0.0, 0.02]]), np.array([[0.3, 0.0, 0.14]])
    position, velocity, _ = swing_reference(lift, land, 0.07, np.array([0.5]), 0.3, apex=np.array([0.3]))
    assert position[0, 2] == pytest.approx(0.3) and velocity[0, 2] == pytest.approx(0.0)
    end, _, _ = swing_reference(lift, land, 0.07, np.array([1.0]), 0.3, apex=np.array([0.3]))
    assert np.allclose(end, land)


def test_a_late_foot_takes_no_load_until_it_lands():
    touch = TouchDown(TouchDownConfig(tolerance=0.01, max_wait=0.1, reach_speed=0.5))
    swing, stance = np.zeros(4, dtype=bool), np.ones(4, dtype=bool)
    target = np.zeros((4, 3))
    touch.update(swing, np.full(4, 0.1), target, None, 0.002)  # all four in the air
    high = np.array([0.05, 0.005, 0.05, 0.05])
    state = touch.update(stance, high, target, None, 0.002)
    assert state.contact.tolist() == [False, True, False, False] and touch.late == 3
    state = touch.update(stance, high, target, np.array([True, False, False, False]), 0.01)  # a foot switch
    assert state.contact.tolist() == [True, True, False, False]
    assert state.targets[2, 2] == pytest.approx(-0.5 * 0.012)  # reaching down the longer it waits
    for _ in range(20):
        state = touch.update(stance, high, target, None, 0.01)
    assert state.contact.all()  # taken as down after max_wait


def test_a_waiting_foot_keeps_the_foothold_its_swing_aimed_at():
    """Once the gait puts a leg down, its foothold reference is the next step's (a stride on, a step lower
    going down stairs): a late foot must not chase it, nor be judged against its height."""
    touch = TouchDown(TouchDownConfig(tolerance=0.01, max_wait=0.1, reach_speed=0.5))
    swing, stance = np.zeros(4, dtype=bool), np.ones(4, dtype=bool)
    aimed = np.array([[0.3, 0.15, 0.0]] * 4)
    touch.update(swing, np.full(4, 0.05), aimed, None, 0.002)
    next_step = aimed + [0.2, 0.0, -0.12]
    state = touch.update(stance, np.full(4, 0.005), next_step, None, 0.002)  # landed on the aimed height
    assert state.contact.all() and np.array_equal(state.targets, next_step)
    touch.update(swing, np.full(4, 0.05), aimed, None, 0.002)
    state = touch.update(stance, np.full(4, 0.03), next_step, None, 0.01)  # 3 cm above: waiting
    assert not state.contact.any()
    assert np.allclose(state.targets[:, :2], aimed[:, :2]) and np.allclose(state.targets[:, 2], -0.005)


def test_the_perceptive_controller_climbs_stairs_the_blind_one_cannot():
    """12 cm stairs: the blind convex MPC falls on them, even with a high swing; with the height map it climbs."""
    from quadsbs.config import load_config
    from quadsbs.experiments.episode import run_episode

    stairs = ["terrain=stairs", "terrain.rise=0.12", "terrain.start=0.4", "terrain.placement=0.0", "command.vx=0.3",
              "duration=4"]
    blind = run_episode(load_config(["controller=convex_mpc", *stairs, "robot.swing.step_height=0.12"]))
    assert blind.fall_reason is not None
    perceptive = run_episode(load_config(["controller=convex_mpc", *stairs, "perception.enabled=true"]))
    assert perceptive.fall_reason is None
    assert perceptive.log.arrays()["ground"][-1, 0] >= 0.24 - 1e-6  # two steps up at least
    assert perceptive.counts.unsafe_footholds == 0


def test_the_measured_contact_flags_follow_the_simulation_step_by_step(config):
    """The state's foot contacts, read once per step and shared with the termination rules, are the
    contacts MuJoCo has after that step, while a trot lifts and puts down its feet."""
    from quadsbs.control.locomotion import LocomotionController

    cfg = config()
    world = World(_robot("aliengo"))
    controller = LocomotionController.from_config(cfg, world.robot)
    seen = set()
    for step in range(300):
        state = world.state()
        assert world.termination() is None
        geoms = world.data.contact.geom.reshape(-1)  # read afresh, not through the World
        touching = set(world.model.geom_bodyid[geoms].tolist())
        assert state.foot_contact.tolist() == [int(b) in touching for b in world.foot_bodies]
        seen.add(tuple(state.foot_contact.tolist()))
        world.step(controller.compute_torques(state, cfg.command, step * cfg.sim_dt))
    assert len(seen) >= 3  # four down, and diagonal pairs in the air


@pytest.mark.slow
def test_the_perceptive_controller_walks_down_12_cm_stairs_with_its_trunk_raised():
    """12 cm stairs down: with the trunk raised on the descent the convex MPC walks six steps down; level
    with the nominal height a shank meets the edge its foot has left (docs/results.md)."""
    from quadsbs.config import load_config
    from quadsbs.experiments.episode import run_episode

    down = ["controller=convex_mpc", "terrain=stairs", "terrain.rise=-0.12", "terrain.start=0.4",
            "terrain.placement=0.0", "command.vx=0.3", "perception.enabled=true", "duration=6"]
    raised = run_episode(load_config(down))
    assert raised.fall_reason is None
    assert raised.log.arrays()["ground"][-1, 0] <= -0.72 + 1e-6  # six steps down
    level = run_episode(load_config([*down, "terrain_estimate.descent_raise=0", "duration=3"]))
    assert level.fall_reason is not None and "calf" in level.fall_reason


@pytest.mark.slow
def test_diagonal_footholds_chosen_as_pairs_keep_the_convex_mpc_up_on_stepping_stones():
    """Stones beside the feet's lanes (seed 5): leg by leg a diagonal's feet both move the same way and the trunk
    tips over them (a rear calf into a gap at 2.9 s); chosen as pairs it walks on (docs/results.md)."""
    from quadsbs.config import load_config
    from quadsbs.experiments.episode import run_episode

    stones = ["controller=convex_mpc", "terrain=stones", "perception.enabled=true", "seed=5", "duration=4"]
    assert run_episode(load_config(stones)).fall_reason is None
    leg_by_leg = run_episode(load_config([*stones, "perception.pair_balance=0"]))
    assert leg_by_leg.fall_reason is not None and leg_by_leg.sim_time < 3.5


def test_only_a_front_and_a_rear_leg_choose_as_a_pair():
    def pairs(gait_pairs):
        return FootholdPerception(PerceptionConfig(enabled=True), RADIUS, STEP, gait_pairs).pairs

    assert pairs(((1, 2), (0, 3))) == ((1, 2), (0, 3))  # trot
    assert pairs(((2, 3), (0, 1))) == ()  # bound: the pairs stand across the heading
    assert FootholdPerception(PerceptionConfig(enabled=True, pair_balance=0.0), RADIUS, STEP, ((0, 3),)).pairs == ()


def test_a_pair_over_a_column_of_stones_under_the_trunk_keeps_its_width():
    """Feet lanes over the gaps beside a column of stones under the trunk (stones 0.24 m wide, gaps 0.1 m): the
    middle column's cells are 6 cm away, the outer ones' 12 cm, and both feet of a diagonal would step in,
    leaving no width to roll on; with the narrowing cost they step out."""
    stones = stones_beside(-0.12, 0.24, 0.34)
    nominal = np.array([[0.1, 0.14, RADIUS], [0.1, -0.14, RADIUS], [-0.2, 0.14, RADIUS], [-0.2, -0.14, RADIUS]])

    def widths(narrowing_weight: float) -> np.ndarray:
        chosen = choose_around(stones, nominal, pairs=((1, 2), (0, 3)), narrowing_weight=narrowing_weight).footholds
        assert np.all(stones(chosen) == 0.0)
        return np.array([chosen[0, 1] - chosen[3, 1], chosen[2, 1] - chosen[1, 1]])

    assert np.all(widths(0.0) < 0.2)
    assert np.all(widths(4.0) > 0.28)
