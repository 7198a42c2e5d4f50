"""The locomotion controller's per-tick stages, each one object with one small interface.

A tick begins with what every controller has (the gait's contacts, the legs' kinematics, the trunk as the
rigid body: ``Tick``); then each stage, in order, reads what the ones before it wrote and writes its own
part: the ground under the robot, the reference, the disturbance wrench, the footholds and what moves them
(the height map, a late touch-down). The MPC is solved on the result, the legs turn forces and footholds
into torques, and each stage sees the command that went to the motors (``applied``). A feature that is off
is a stage that is not in the list, so the controller's tick never asks which ones are on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from quadsbs.control.reference import Reference, VelocityReference
from quadsbs.gait import GaitSchedule
from quadsbs.ground.estimate import GroundEstimator
from quadsbs.ground.perception import FootholdPerception, HeightMap
from quadsbs.ground.touch_down import TouchDown
from quadsbs.legs.controller import LegCommand, LegController
from quadsbs.mpc.observer import WrenchObserver
from quadsbs.mpc.problem import RigidBodyState
from quadsbs.plane import FLAT, GroundPlane
from quadsbs.robots.kinematics import LegDynamics
from quadsbs.state import RobotState, VelocityCommand


@dataclass
class Tick:
    """What one call of the controller knows, filled in stage by stage (arrays leg order FL, FR, RL, RR; world)."""

    state: RobotState
    command: VelocityCommand
    time: float  # [s]
    elapsed: float  # [s] since the last good call
    gait: GaitSchedule
    contact: np.ndarray  # (4,) legs in stance: the gait's, until a stage holds a leg's swing
    dynamics: LegDynamics  # the legs' kinematics and dynamics of now
    euler: np.ndarray  # (3,) roll, pitch, yaw
    body: RigidBodyState
    due: bool  # a solve is due at this call
    ground: GroundPlane | None = None  # the ground estimate, None without one (z = 0)
    reference: Reference | None = None
    wrench: np.ndarray | None = None  # (6,) disturbance force and torque at the CoM the MPC plans with
    footholds: np.ndarray | None = None  # (4, 3) touch-down targets of the feet's centres
    apex: np.ndarray | None = None  # (4,) swing apex heights, where perception sets them
    waiting: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=bool))  # held at their swing's end


class Stage:
    """One part of the tick: ``plan`` before the solve, ``applied`` once the motors' command is known."""

    def reset(self) -> None:
        """A new episode."""

    def plan(self, tick: Tick) -> None:
        """Write this stage's part of ``tick``."""

    def applied(self, tick: Tick, command: LegCommand) -> None:
        """The command the legs sent this tick."""

    def counts(self) -> dict[str, int]:
        """What this stage counted since the episode began (fields of ``ControlCounts``)."""
        return {}


class GroundEstimate(Stage):
    """The blind ground plane through where the feet stood (``terrain_estimate``). With perception the plane
    runs through where the swing feet will land, not where they were: on stairs the trunk then rises with the
    step ahead instead of a step late."""

    def __init__(self, estimator: GroundEstimator, perceived: Callable[[], np.ndarray | None]):
        self.plane, self._perceived = estimator, perceived

    def reset(self) -> None:
        self.plane.reset()

    def plan(self, tick: Tick) -> None:
        feet, perceived = tick.dynamics.foot_positions, self._perceived()
        if perceived is not None:
            feet = np.where(tick.contact[:, None], feet, perceived)
        tick.ground = self.plane.update(feet, tick.contact | (perceived is not None), tick.state.base_position[:2],
                                        tick.elapsed)


class ReferenceStage(Stage):
    """The trunk's reference from the velocity command, over the ground of now."""

    def __init__(self, reference: VelocityReference):
        self.reference = reference

    def reset(self) -> None:
        self.reference.reset()

    def plan(self, tick: Tick) -> None:
        tick.reference = self.reference.update(tick.command, tick.body, tick.state.base_linear_velocity,
                                               tick.elapsed, tick.ground or FLAT)


class ObservedWrench(Stage):
    """The momentum observer's estimate of the disturbance (``controller.observer``)."""

    def __init__(self, observer: WrenchObserver, legs: LegController):
        self.observer, self.legs = observer, legs

    def reset(self) -> None:
        self.observer.reset()

    def plan(self, tick: Tick) -> None:
        tick.wrench = self.observer.update(tick.body, tick.elapsed).copy()

    def applied(self, tick: Tick, command: LegCommand) -> None:
        self.observer.apply(self.legs.applied_forces(tick.dynamics, tick.contact, command),
                            tick.dynamics.foot_positions, tick.body.position)


class TrueWrench(Stage):
    """``controller.observer.source=oracle``: the simulator's true disturbance, read before each tick from
    ``source`` (simulation only: an upper bound of what an observer could give)."""

    def __init__(self, source: Callable[[], np.ndarray | None]):
        self._source = source

    def plan(self, tick: Tick) -> None:
        wrench = self._source()
        if wrench is None:
            raise RuntimeError("controller.observer.source=oracle needs the simulator's wrench in "
                               "LocomotionController.true_wrench before each tick (simulation only)")
        tick.wrench = np.array(wrench, dtype=float)


class NominalFootholds(Stage):
    """The footholds of the Raibert-style heuristic on the ground of now (``quadsbs.legs.foothold``)."""

    def __init__(self, legs: LegController, reference: VelocityReference):
        self.legs, self.reference = legs, reference

    def plan(self, tick: Tick) -> None:
        tick.footholds = self.legs.footholds(tick.state.base_position, tick.euler[2], tick.gait.stance_duration,
                                             tick.reference.velocity, self.reference.average_velocity, tick.ground)


class PerceivedFootholds(Stage):
    """Footholds moved to safe cells of the height map and swing apexes over the path (``perception``); the
    map is read when the MPC is solved, so its footholds are what the MPC plans on."""

    def __init__(self, perception: FootholdPerception, legs: LegController,
                 height_map: Callable[[], HeightMap | None]):
        self.perception, self.legs, self._height_map = perception, legs, height_map

    def reset(self) -> None:
        self.perception.reset()

    def plan(self, tick: Tick) -> None:
        gait, contact = tick.gait, tick.contact
        progress = gait.swing_progress()
        start = np.where(contact[:, None], tick.dynamics.foot_positions, self.legs.lift_off)
        swing = gait.swing_duration if math.isfinite(gait.swing_duration) else 0.0  # a standing gait never swings
        touch_down_in = np.where(contact, 1.0, 1.0 - progress) * swing  # a stance leg's: were it to lift now
        tick.footholds, tick.apex = self.perception.update(
            tick.footholds, tick.euler[2], tick.reference.velocity[:2], touch_down_in, tick.ground or FLAT, start,
            progress, contact, self._height_map(), tick.due)

    def counts(self) -> dict[str, int]:
        return {"unsafe_footholds": self.perception.unsafe}


class LateTouchDown(Stage):
    """A leg the gait puts down before its foot has found the ground is held at its swing's end, reaching
    down, until it touches (``perception.touch_down``)."""

    def __init__(self, touch_down: TouchDown):
        self.touch_down = touch_down

    def reset(self) -> None:
        self.touch_down.reset()

    def plan(self, tick: Tick) -> None:
        landing = self.touch_down.update(tick.contact, tick.dynamics.foot_positions[:, 2], tick.footholds,
                                         tick.state.foot_contact, tick.elapsed)
        tick.waiting = tick.contact & ~landing.contact
        tick.contact, tick.footholds = landing.contact, landing.targets

    def counts(self) -> dict[str, int]:
        return {"late_touch_downs": self.touch_down.late}
