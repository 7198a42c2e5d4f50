"""The locomotion controller as one object: measured state and a velocity command in, 12 torques out.

Per call: advance the gait schedule, evaluate the legs, update the reference, solve the predictive
controller when its period has elapsed (holding its forces in between, see ``scheduling.py``), and
turn forces and swing references into joint torques (``quadsbs.legs.controller``). It knows nothing
about the simulator, so the same object drives MuJoCo here, another simulator or a robot.

A bad sample (a non-finite value, a zero quaternion, a non-finite time or command) is not integrated
into anything: the last good tick's command is held, as a motor holds a command that was not renewed, and
the next good sample carries on as if the call had not happened. Time that
goes back, or jumps ahead by more than ``RESYNC_GAP`` MPC periods, restarts the clock there.

Example (the state contract: docs/integration.md)::

    from quadsbs import LocomotionController, RobotState, VelocityCommand

    controller = LocomotionController.create(robot="aliengo", controller="convex_mpc", sim_dt=0.002)
    torques = controller.compute_torques(state, VelocityCommand(vx=0.5), time=t)  # state: a RobotState
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from time import perf_counter
from typing import Any

import numpy as np
import torch

from quadsbs.config import Config, load_config
from quadsbs.control.helper import HelperProcess, MPCRecipe
from quadsbs.control.reference import VelocityReference, rigid_body_state
from quadsbs.control.scaling import scaled_to_robot
from quadsbs.control.scheduling import SolveScheduler
from quadsbs.control.solves import InlineSolves, ProcessSolves, SolveRunner, ThreadSolves
from quadsbs.control.stages import (
    GroundEstimate,
    LateTouchDown,
    NominalFootholds,
    ObservedWrench,
    PerceivedFootholds,
    ReferenceStage,
    Stage,
    Tick,
    TrueWrench,
)
from quadsbs.gait import GaitConfig, GaitSchedule, StepFrequencySwitch, paired_legs
from quadsbs.geometry import euler_zyx
from quadsbs.ground.estimate import GroundEstimator, TerrainEstimateConfig
from quadsbs.ground.perception import FootholdPerception, HeightMap, PerceptionConfig
from quadsbs.ground.touch_down import TouchDown
from quadsbs.legs.controller import LegCommand, LegController
from quadsbs.motors import JointCommand
from quadsbs.mpc.observer import WrenchObserver
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController, safe_forces
from quadsbs.mpc.registry import make_predictive_controller
from quadsbs.robots.description import RobotModel, load_robot
from quadsbs.robots.kinematics import LegDynamics
from quadsbs.state import RobotState, VelocityCommand
from quadsbs.threads import ThreadPolicy

log = logging.getLogger("quadsbs")


@dataclass(frozen=True)
class ControlCounts:
    """What went wrong since the episode began, each counted where it happens (``LocomotionController.counts``)."""

    mpc_fallbacks: int = 0  # solves answered with the safe force (failed, non-finite)
    torque_fallbacks: int = 0  # ticks whose torques were non-finite, replaced by stance torques
    overruns: int = 0  # solves whose latency exceeded the MPC period
    rejected_samples: int = 0  # calls with a bad sample, answered with the held forces
    time_resyncs: int = 0  # calls whose time went back or jumped ahead, where the clock restarted
    unsafe_footholds: int = 0  # perceptive foothold choices that found no safe cell (left at the nominal)
    late_touch_downs: int = 0  # legs the gait put down before their foot had found the ground (perception)


@dataclass
class ControlTick:
    """What the controller did at its last call (logs, plots, the viewer)."""

    contact: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))
    forces: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))  # acting on the stance legs (world)
    foot_positions: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))  # measured (world)
    footholds: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))  # touch-down targets (world)
    mpc: MPCSolution | None = None  # set on the calls where the MPC was solved
    torque_fallback: bool = False
    step_frequency: float = 0.0  # [Hz] of the gait after this call
    wrench_estimate: np.ndarray | None = None  # (6,) the disturbance observer's, when it is on (world)


# A time step longer than this many MPC periods restarts the clock instead of advancing the gait by it.
RESYNC_GAP = 10


class LocomotionController:
    def __init__(self, robot: RobotModel, gait: GaitConfig, mpc: PredictiveController, torque_period: float = 0.002,
                 threads: ThreadPolicy | None = None, terrain: TerrainEstimateConfig | None = None,
                 perception: PerceptionConfig | None = None):
        """``mpc.cfg`` sets the horizon, the MPC rate, the latency and the disturbance observer;
        ``torque_period`` is how often :meth:`compute_torques` is called [s]; ``threads`` sets torch's
        threads before each solve (default: torch's count now, fixed); ``terrain`` the blind ground
        estimate (default: on); ``perception`` the footholds from a height map (default: off; when on, set
        :attr:`height_map` before the first tick)."""
        self.robot, self.gait_config, self.mpc = robot, gait, mpc
        self.threads = threads or ThreadPolicy(torch.get_num_threads())
        self.scheduler = SolveScheduler(1.0 / mpc.cfg.solve.frequency, mpc.cfg.solve.latency_seconds, torque_period)
        self.legs = LegController(robot)
        # World x, y (n, 2) -> ground heights (n,), NaN unseen: the plant's height map, read at the MPC rate.
        self.height_map: HeightMap | None = None
        # controller.observer.source=oracle: the simulator's true disturbance, (6,) world force and torque at
        # the trunk's centre of mass, set before each tick in place of an observer's estimate
        self.oracle = mpc.cfg.observer.enabled and mpc.cfg.observer.source == "oracle"
        self.true_wrench: np.ndarray | None = None
        terrain = terrain or TerrainEstimateConfig()
        # The CoM's height above the ground estimate (the feet's centres, a foot radius up), or above z = 0.
        height = robot.nominal_height + robot.com_offset[2] - (robot.foot_radius if terrain.enabled else 0.0)
        self.reference = VelocityReference(height, follow_roll=terrain.follow_roll, pitch_ratio=terrain.pitch_ratio,
                                           descent_raise=terrain.descent_raise * robot.nominal_height)
        self.stages = self._stages(terrain, perception or PerceptionConfig(), paired_legs(gait.phase_offsets))
        adaptation = mpc.cfg.step_frequency_adaptation
        # When a chosen step frequency may re-time the swings in progress (else it waits for full stance).
        self.step_frequency_switch = StepFrequencySwitch() if adaptation is None else StepFrequencySwitch(
            adaptation.switch)
        # [Hz] the rate the sampler regularises towards (None: no gait adaptation)
        self.nominal_step_frequency = None if adaptation is None else adaptation.nominal
        # Inline; solve_in_background() puts them in a thread beside the torque loop or a helper process.
        self.solves: SolveRunner = InlineSolves(self._solve)
        self._recipe: MPCRecipe | None = None  # how from_config built the MPC, for a helper process
        self.reset()

    def _stages(self, terrain: TerrainEstimateConfig, perception: PerceptionConfig,
                pairs: tuple[tuple[int, int], ...]) -> list[Stage]:
        """The per-tick stages the config switches on, in the order a tick fills them (``stages.py``)."""
        robot, mpc = self.robot, self.mpc
        seen = (PerceivedFootholds(FootholdPerception(perception, robot.foot_radius, robot.step_height, pairs),
                                   self.legs, lambda: self.height_map)
                if perception.enabled else None)
        stages: list[Stage | None] = [
            GroundEstimate(GroundEstimator(terrain), lambda: None if seen is None else seen.perception.footholds)
            if terrain.enabled else None,
            ReferenceStage(self.reference),
            TrueWrench(lambda: self.true_wrench) if self.oracle
            else ObservedWrench(WrenchObserver(mpc.cfg.observer, robot.mass, robot.inertia(mpc.cfg.model.inertia)),
                                self.legs) if mpc.cfg.observer.enabled else None,
            NominalFootholds(self.legs, self.reference),
            seen,
            LateTouchDown(TouchDown(perception.touch_down))
            if perception.enabled and perception.touch_down.enabled else None,
        ]
        return [stage for stage in stages if stage is not None]

    def solve_in_background(self, process: bool = False) -> None:
        """From now on, run each MPC solve beside the torque loop, as on a robot: a call of
        :meth:`compute_torques` that finds a solve due starts it and returns at once, the legs keep the
        previous forces until it finishes, and its forces act from the first call after (at its start time
        plus its wall time, the ``controller.solve.latency=measured`` model in real time). Results then
        depend on the machine's timing; simulations that must reproduce leave this off.

        ``process``: in a helper process with its own copy of the MPC (built from the config, so only for a
        controller made by :meth:`create` or :meth:`from_config`) instead of a thread, so that the solve and
        the torque loop do not share Python's interpreter lock; returns once the helper's compiled kernels
        serve. Call :meth:`close` when done."""
        if self.solves.in_background:
            return
        if process and self._recipe is None:
            raise ValueError("solve_in_background(process=True) needs a controller made by create() or "
                             "from_config(): the helper process builds its MPC from the config")
        self.solves.shutdown()
        self.solves = ProcessSolves(HelperProcess(self._recipe), self.mpc) if process else ThreadSolves(self._solve)
        self.scheduler.latency = None  # a solve's forces land when it has finished
        if process:
            self.warm_up(wait=False)  # a first solve in the helper starts its kernels' load
            self.solves.wait_until_compiled()

    def close(self) -> None:
        """Stop the background solver (thread or helper process), if any; later solves run inline."""
        self.solves.shutdown()
        self.solves = InlineSolves(self._solve)
        self.scheduler.latency = self.mpc.cfg.solve.latency_seconds

    def _solve(self, problem: MPCProblem) -> MPCSolution:
        self.threads.update()
        return self.mpc.solve(problem)

    @classmethod
    def create(cls, robot: str = "aliengo", controller: str = "convex_mpc", sim_dt: float = 0.002, gait: str = "trot",
               overrides: Sequence[str] = (), warm_up: bool = True, height_map: HeightMap | None = None,
               **settings: Any) -> LocomotionController:
        """The controller for a simulator or a robot, in one call.

        ``robot``, ``controller`` and ``gait`` name configs (``conf/robot``, ``conf/controller``,
        ``conf/gait``); ``sim_dt`` is the period at which you call :meth:`compute_torques` [s] (your
        plant's control period; the MPC rate must divide its rate). Further settings as Hydra overrides
        (``overrides=["controller.num_samples=1000"]``) or as dotted keys with Python values
        (``**{"controller.num_samples": 1000, "robot.torques.passive_compensation": False, "seed": 3}``),
        checked by the same config classes as the command line: a typo, a wrong type or an impossible
        value raises naming the field, an unknown name lists the configs there are.

        ``warm_up`` runs (and forgets) one tick at the nominal stance and, for a sampling controller with
        ``controller.solve.compile=true``, returns only once its compiled kernels serve (built by a helper
        process the first time, loaded from the disk cache in seconds after), so that the first
        :meth:`compute_torques` of your loop is already fast. ``height_map``: the ground's heights for
        ``perception.enabled`` (:attr:`height_map`), which the warm-up tick reads already.
        """
        cfg = load_config([f"robot={robot}", f"controller={controller}", f"gait={gait}", *overrides],
                          {"sim_dt": sim_dt, **settings})
        built = cls.from_config(cfg, load_robot(cfg.robot))
        built.height_map = height_map
        if warm_up:
            log.info("warm-up took %.1f s", built.warm_up())
        return built

    @classmethod
    def from_config(cls, cfg: Config, robot: RobotModel) -> LocomotionController:
        """From a composed config (``quadsbs.config.load_config``; its scenario, command and duration are not
        used) and the robot it names; see :meth:`create` for the short way. The gait's, controller's and
        perception's settings are scaled to the robot's size here (``quadsbs.control.scaling``; unchanged on
        aliengo)."""
        cfg = scaled_to_robot(cfg, robot.similarity)
        c = cfg.controller
        mpc = make_predictive_controller(c, robot.mass, robot.inertia(c.model.inertia), device=cfg.device,
                                         dtype=cfg.dtype, seed=cfg.seed)
        gait = cfg.gait
        if c.step_frequency_adaptation is not None:  # start at the nominal rate the sampler regularises towards
            gait = dataclasses.replace(gait, step_frequency=c.step_frequency_adaptation.nominal)
        host_period = cfg.sim_dt * cfg.motors.steps_per_tick(cfg.sim_dt)
        built = cls(robot, gait, mpc, torque_period=host_period, threads=ThreadPolicy(cfg.threads),
                    terrain=cfg.terrain_estimate, perception=cfg.perception)
        built._recipe = MPCRecipe(c, robot.mass, robot.inertia(c.model.inertia), cfg.device, cfg.dtype, cfg.seed,
                                   cfg.threads)
        return built

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: gait, filters, warm starts and counters; ``seed`` reseeds a sampling MPC."""
        self.gait = GaitSchedule(self.gait_config)
        self._last_time: float | None = None
        # Until the first solve lands (with a latency model), stand on the weight shared over four legs.
        self.scheduler.reset(safe_forces(np.ones(4, dtype=bool), self.robot.weight))
        self.legs.reset()
        for stage in self.stages:
            stage.reset()
        # The last good sample's legs, command, and joint command (if asked for): what a refused sample holds.
        self._dynamics: LegDynamics | None = None
        self._leg_command: LegCommand | None = None
        self._joint_command: JointCommand | None = None
        self.rejected_samples = self.time_resyncs = 0
        self.solves.drain()  # a solve of the old episode finishes before the MPC restarts
        self.mpc.start_episode(seed)
        self.solves.start_episode(seed)
        self.last = ControlTick(step_frequency=self.gait.step_frequency)

    def warm_up(self, state: RobotState | None = None, command: VelocityCommand | None = None,
                wait: bool = True) -> float:
        """Run one tick and forget it; returns the wall time [s]. By default at the nominal stance, at rest.

        With ``controller.solve.compile=true`` that tick starts the sampler's compile; ``wait`` returns only
        once the compiled kernels serve (a robot does that before it is switched on, so an episode calls
        this before its clock and its latency model start); without, the controller ticks eagerly until
        they are ready and switches between two ticks.
        """
        start = perf_counter()
        if self.oracle:
            self.true_wrench = np.zeros(6)  # at rest, undisturbed: the warm-up's tick needs a true wrench too

        def tick() -> None:
            self.compute_torques(state or self.robot.nominal_state(), command or VelocityCommand(), 0.0)
            self.reset()

        self.threads.warm_up(tick)
        if wait:
            self.mpc.wait_until_compiled()
        return perf_counter() - start

    def compute_torques(self, state: RobotState, command: VelocityCommand, time: float) -> np.ndarray:
        """Joint torques (12, leg order FL, FR, RL, RR) for the measured ``state`` at ``time`` [s].

        A field of ``state`` with the wrong shape raises ValueError naming it.
        """
        tick = self._begin(state, command, time)
        if tick is None:
            return self._reject()
        for stage in self.stages:
            stage.plan(tick)
        solution = self._solve_when_due(tick)
        self.step_frequency_switch.take(tick.gait, None if solution is None else solution.step_frequency,
                                        tick.contact, tick.footholds[:, 2], self.legs.lift_off[:, 2])
        forces = self.scheduler.forces
        progress = np.where(tick.waiting, 1.0, tick.gait.swing_progress())  # after a switch re-timed the swings
        leg_command = self.legs.torques(tick.dynamics, tick.contact, forces, tick.footholds, progress,
                                        tick.gait.swing_duration, tick.state.joint_velocities, tick.apex)
        for stage in self.stages:
            stage.applied(tick, leg_command)
        self._dynamics, self._leg_command = tick.dynamics, leg_command
        self.last = ControlTick(contact=tick.contact, forces=np.where(tick.contact[:, None], forces, 0.0),
                                foot_positions=tick.dynamics.foot_positions, footholds=tick.footholds, mpc=solution,
                                torque_fallback=leg_command.fell_back, step_frequency=tick.gait.step_frequency,
                                wrench_estimate=tick.wrench)
        return leg_command.torques

    def _begin(self, state: RobotState, command: VelocityCommand, time: float) -> Tick | None:
        """The tick's start: the gait advanced to ``time``, the legs and the trunk of ``state``; None for a bad
        sample, which is not integrated into anything."""
        checked = state.checked()
        if checked is None or not (math.isfinite(time) and math.isfinite(command.vx) and math.isfinite(command.vy)
                                   and math.isfinite(command.yaw_rate)):
            return None
        if self._last_time is not None and not 0.0 <= time - self._last_time <= RESYNC_GAP * self.scheduler.period:
            self._last_time = None
            self.scheduler.restart()
            self.time_resyncs += 1
        elapsed = 0.0 if self._last_time is None else time - self._last_time
        self._last_time = time
        gait = self.gait
        gait.advance(elapsed)
        contact = gait.contact()
        euler = euler_zyx(checked.base_quaternion)
        return Tick(checked, command, time, elapsed, gait, contact, self.legs.observe(checked, contact), euler,
                    rigid_body_state(checked, euler, self.robot.com_offset), self.scheduler.due(time))

    def _solve_when_due(self, tick: Tick) -> MPCSolution | None:
        """Start a solve when one is due and none runs; the solution of the one that finished, if any."""
        if tick.due and not self.solves.busy:
            # A swing leg next pushes where it lands, so the MPC sees its foothold, not the foot in the air.
            feet = np.where(tick.contact[:, None], tick.dynamics.foot_positions, tick.footholds)
            self.solves.start(tick.time, MPCProblem(tick.body, feet, tick.gait.schedule(), tick.reference, tick.wrench,
                                                    None if tick.ground is None else tick.ground.normal()))
        finished = self.solves.finished()
        if finished is None:
            return None
        self.scheduler.submit(*finished)
        return finished[1]

    def compute_joint_command(self, state: RobotState, command: VelocityCommand, time: float) -> JointCommand:
        """The tick of :meth:`compute_torques` as a motor driver's joint command (``quadsbs.motors``): swing
        legs as joint targets with gains, the rest feed-forward; a refused sample holds the last one. For a
        plant whose drivers close the PD at every physics step (``motors.command``)."""
        refused = self.rejected_samples
        torques = self.compute_torques(state, command, time)
        if self.rejected_samples > refused or self._leg_command is None:  # the last joint command held
            return self._joint_command or JointCommand.effort(torques)
        self._joint_command = self.legs.joint_command(self._dynamics, self._leg_command, state.joint_positions,
                                                      state.joint_velocities)
        return self._joint_command

    @property
    def counts(self) -> ControlCounts:
        """What went wrong since the episode began."""
        return ControlCounts(mpc_fallbacks=self.mpc.fallbacks, torque_fallbacks=self.legs.fallbacks,
                             overruns=self.scheduler.overruns, rejected_samples=self.rejected_samples,
                             time_resyncs=self.time_resyncs,
                             **{k: v for stage in self.stages for k, v in stage.counts().items()})

    def _reject(self) -> np.ndarray:
        """Answer a bad sample without using it: the last good tick's torques, swing legs' included (before
        any good sample, no torque at all). Holding only the stance forces left the swing legs unpowered for
        a tick, and a marginal sampler then fell seconds later (docs/results.md, "faults")."""
        self.rejected_samples += 1
        self.last = dataclasses.replace(self.last, mpc=None, torque_fallback=False)
        return np.zeros(12) if self._leg_command is None else self._leg_command.torques.copy()
