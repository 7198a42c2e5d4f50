"""One closed-loop episode: MuJoCo state -> controller -> torques -> MuJoCo, logged at the MPC rate."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadsbs.config import Config
from quadsbs.control.locomotion import ControlCounts, LocomotionController
from quadsbs.estimation.kinematic_inertial import KinematicInertialEstimator
from quadsbs.estimation.source import StateSource
from quadsbs.geometry import euler_zyx, rotation_from_quaternion
from quadsbs.motors import JointCommand
from quadsbs.robots.description import RobotModel, load_robot
from quadsbs.sim.disturbances import Disturbance
from quadsbs.sim.plant import Plant
from quadsbs.sim.sensors import Sensors
from quadsbs.sim.terrain import Terrain
from quadsbs.sim.world import World
from quadsbs.state import RobotState


class EpisodeLog:
    """Time series sampled each time the MPC is solved, one row per solve.

    The rows live in arrays allocated for the whole episode (``capacity`` rows, doubled if ever full):
    small arrays kept from every tick would pin the C heap between the MPC's large per-tick tensors, and
    the process would grow by tens of MB per simulated second.
    """

    FIELDS: dict[str, tuple[tuple[int, ...], type]] = {
        "time": ((), float),
        "base_position": ((3,), float),
        "base_velocity_yaw": ((3,), float),  # (vx, vy, yaw rate) in the yaw frame
        "vertical_velocity": ((), float),  # world z velocity of the base
        "angular_velocity": ((3,), float),  # body frame
        "euler": ((3,), float),
        "command": ((3,), float),  # (vx, vy, yaw rate)
        "contact": ((4,), bool),
        "forces": ((4, 3), float),
        "mpc_time": ((), float),
        "mpc_iterations": ((), int),
        "step_frequency": ((), float),
        "disturbance": ((6,), float),  # external wrench on the base, world
        "wrench_estimate": ((6,), float),  # the observer's (NaN without one)
        "ground": ((3,), float),  # the local ground under the trunk: height, roll, pitch (World.local_ground)
        # what the controller saw less the truth: base position, then world velocity (NaN: it saw the truth)
        "estimate_error": ((6,), float),
    }

    def __init__(self, capacity: int):
        self._rows = {name: np.zeros((capacity, *shape), dtype) for name, (shape, dtype) in self.FIELDS.items()}
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def record(self, **row) -> None:
        """Append one row: a value for every field."""
        if row.keys() != self._rows.keys():
            raise ValueError(f"a row needs exactly the fields {list(self._rows)}, got {list(row)}")
        if self.size == len(self._rows["time"]):
            self._rows = {name: np.concatenate([rows, np.zeros_like(rows)]) for name, rows in self._rows.items()}
        for name, value in row.items():
            self._rows[name][self.size] = value
        self.size += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: rows[:self.size] for name, rows in self._rows.items()}


@dataclass
class EpisodeResult:
    log: EpisodeLog
    sim_time: float
    fall_reason: str | None
    wall_time: float
    counts: ControlCounts = field(default_factory=ControlCounts)  # what went wrong, as the controller counted it
    warm_up_time: float = 0.0  # [s] the untimed first tick (and, when waited for, the kernels' compile)
    compiled_after: float | None = None  # [s] from the first tick until compiled kernels served, if they did
    eager_ticks: int = 0  # sampling ticks solved eagerly while the compiled kernels were being built
    viewer_frames: int = 0  # frames the live viewer drew
    # [Hz] the rate the sampler's gait adaptation pulls towards, as scaled to the robot; None without adaptation
    nominal_step_frequency: float | None = None


_NO_ESTIMATE = np.full(6, np.nan)


def make_world(cfg: Config, robot: RobotModel) -> World:
    """The simulated world of ``cfg``: its step, ground friction, termination rule and seeded terrain."""
    return World(robot, timestep=cfg.sim_dt, friction=cfg.scenario.friction, termination=cfg.scenario.termination,
                 terrain=Terrain(cfg.terrain, cfg.seed))


def make_plant(cfg: Config, robot: RobotModel, duration: float | None = None) -> Plant:
    """The simulated robot of ``cfg``: its world, the scenario's disturbance over ``duration`` seconds
    (default ``cfg.duration``) and its sensors, seeded with ``cfg.seed``."""
    return Plant(make_world(cfg, robot), Disturbance(cfg.scenario, cfg.seed, duration or cfg.duration,
                                                     robot.similarity), Sensors(cfg.scenario.sensors, cfg.seed))


def make_state_source(cfg: Config, robot: RobotModel) -> StateSource:
    """The controller's state: the kinematic-inertial estimator's base motion with ``estimator.enabled``."""
    return StateSource(KinematicInertialEstimator(robot, cfg.estimator) if cfg.estimator.enabled else None,
                       robot.foot_radius)


def episode_file(out_dir: Path, controller: str, seed: int, suffix: str = ".json") -> Path:
    """Where an evaluation keeps one episode: its metrics (``.json``) or time series (``.npz``)."""
    return Path(out_dir) / "episodes" / controller / f"seed_{seed:04d}{suffix}"


def run_episode(cfg: Config, robot: RobotModel | None = None, progress: Callable[[float], None] | None = None,
                controller: LocomotionController | None = None, video: Path | None = None,
                viewer: bool = False, wait_for_compile: bool = True) -> EpisodeResult:
    """Simulate ``cfg.duration`` seconds (or until termination) and log it; ``video``: write an MP4 there.

    ``viewer``: show it live in MuJoCo's viewer, in real time, the command taken from its keyboard
    (``quadsbs.sim.viewer``); closing the window ends the episode.

    A ``controller`` built from the same config may be passed in to be reused (an evaluation does
    that): it is reset and reseeded with ``cfg.seed``. ``wait_for_compile``: with a compiled sampling
    controller, start the clock only once its compiled kernels serve; without, the first ticks run
    eagerly while a helper process compiles (results then differ from a waiting run by float rounding,
    which a closed loop amplifies).
    """
    import time as wall

    robot = robot or load_robot(cfg.robot)
    plant = make_plant(cfg, robot)
    world = plant.world
    if controller is None:
        controller = LocomotionController.from_config(cfg, robot)
    else:
        controller.reset(cfg.seed)
    controller.height_map = world.ground_heights  # read by perception, when it is on
    command = cfg.command
    steps = int(round(cfg.duration / cfg.sim_dt))
    log = EpisodeLog(capacity=int(np.ceil(cfg.duration * cfg.controller.solve.frequency)) + 2)
    # Without sensor models or an estimator the controller is given the true state; else what they make of it.
    source = make_state_source(cfg, robot) if cfg.estimator.enabled or cfg.scenario.sensors.enabled else None
    fall_reason = None
    # The host loop every few physics steps (motors.host_rate); between its ticks the plant holds its
    # efforts, or its drivers track the joint targets (motors.command).
    steps_per_tick = cfg.motors.steps_per_tick(cfg.sim_dt)
    joint_targets = cfg.motors.command == "joint_targets"
    motors: JointCommand | np.ndarray = np.zeros(12)
    warm_up_time = controller.warm_up(world.state(), command, wait=wait_for_compile)
    eager_before = controller.mpc.compile_progress().eager_ticks  # the warm-up's tick, forgotten, is not the episode's
    with ExitStack() as outputs:  # closed (a video discarded) however the loop ends
        recorder = live = None
        if video is not None:
            from quadsbs.sim.video import VideoRecorder

            recorder = outputs.enter_context(VideoRecorder(world.model, world.base_body, video))
        if viewer:
            from quadsbs.sim.viewer import LiveViewer

            live = outputs.enter_context(LiveViewer(world.model, world.data, command, world.base_body))
        start = wall.perf_counter()
        if progress is not None:
            progress(0.0)  # the first tick has returned
        for step in range(steps):
            t = step * cfg.sim_dt
            if live is not None:
                if not live.is_running():
                    break
                command = live.command
            info = controller.last
            if step % steps_per_tick == 0:
                state = world.state()
                seen = state if source is None else source.state(
                    plant.read(state), controller.last.contact, start=state.base_position,
                    external=None if cfg.estimator.enabled else (state.base_position, state.base_linear_velocity))
                if controller.oracle:
                    controller.true_wrench = plant.wrench()
                motors = (controller.compute_joint_command(seen, command, t) if joint_targets
                          else controller.compute_torques(seen, command, t))
                info = controller.last
                if info.mpc is not None:
                    _record(log, t, state, command, info, plant, None if source is None else seen)
                    if progress is not None and len(log) % 100 == 0:
                        progress(t)
            fall_reason = plant.step(motors)
            if recorder is not None:
                recorder.capture(world.data)
            if live is not None:
                live.frame(world.time, info.foot_positions, info.forces, info.contact, info.footholds)
            if fall_reason is not None:
                break
        wall_time = wall.perf_counter() - start
    compiled = controller.mpc.compile_progress()
    return EpisodeResult(log=log, sim_time=world.time, fall_reason=fall_reason, wall_time=wall_time,
                         counts=controller.counts, warm_up_time=warm_up_time,
                         compiled_after=compiled.compiled_after, eager_ticks=compiled.eager_ticks - eager_before,
                         viewer_frames=0 if live is None else live.frames,
                         nominal_step_frequency=controller.nominal_step_frequency)


def _record(log: EpisodeLog, t: float, state, command, info, plant: Plant, seen: RobotState | None) -> None:
    """One row of the episode log at an MPC solve: base motion in the yaw-aligned frame, forces, timing."""
    yaw = euler_zyx(state.base_quaternion)
    c, s = np.cos(yaw[2]), np.sin(yaw[2])
    v = state.base_linear_velocity
    omega_world = rotation_from_quaternion(state.base_quaternion) @ state.base_angular_velocity
    log.record(time=t, base_position=state.base_position,
               base_velocity_yaw=(c * v[0] + s * v[1], -s * v[0] + c * v[1], omega_world[2]),
               vertical_velocity=v[2], angular_velocity=state.base_angular_velocity, euler=yaw,
               command=(command.vx, command.vy, command.yaw_rate), contact=info.contact,
               forces=info.forces, mpc_time=info.mpc.solve_time, mpc_iterations=info.mpc.iterations,
               step_frequency=info.step_frequency, disturbance=plant.wrench(),
               wrench_estimate=_NO_ESTIMATE if info.wrench_estimate is None else info.wrench_estimate,
               ground=plant.world.local_ground(np.concatenate([state.base_position, state.base_quaternion])),
               estimate_error=_NO_ESTIMATE if seen is None else np.concatenate([
                   seen.base_position - state.base_position, seen.base_linear_velocity - v]))
