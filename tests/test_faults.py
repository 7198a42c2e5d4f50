"""Fault injection: one bad sample in a trotting closed loop is refused, counted and forgotten."""

import dataclasses

import numpy as np
import pytest

from quadsbs import LocomotionController, VelocityCommand
from quadsbs.sim.world import World
from quadsbs.state import STATE_SHAPES, RobotState

CONTROLLERS = {"convex_mpc": [], "naive": ["controller=naive", "controller.num_samples=500"]}
FAULT_TIME = 0.5  # [s]
AFTER = 1.5  # [s] the robot must keep trotting this long after the fault


def _with(state: RobotState, name: str, index: int, value: float) -> RobotState:
    corrupted = getattr(state, name).copy()
    corrupted[index] = value
    return dataclasses.replace(state, **{name: corrupted})


# name: (state, time) -> the corrupted (state, time), and whether it is a rejected sample (else a resync)
FAULTS = {
    "nan_base_position": (lambda s, t: (_with(s, "base_position", 0, np.nan), t), True),
    "nan_quaternion": (lambda s, t: (_with(s, "base_quaternion", 2, np.nan), t), True),
    "zero_quaternion": (lambda s, t: (dataclasses.replace(s, base_quaternion=np.zeros(4)), t), True),
    "nan_linear_velocity": (lambda s, t: (_with(s, "base_linear_velocity", 1, np.nan), t), True),
    "inf_joint_velocity": (lambda s, t: (_with(s, "joint_velocities", 4, np.inf), t), True),
    "nan_time": (lambda s, t: (s, float("nan")), True),
    "inf_time": (lambda s, t: (s, float("inf")), True),
    "time_back": (lambda s, t: (s, t - 0.5), False),
}


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("fault", list(FAULTS))
def test_one_bad_sample_is_refused_counted_and_forgotten(config, robot_named, name, fault):
    cfg = config(*CONTROLLERS[name], "command.vx=0.5")
    robot = robot_named("aliengo")
    world = World(robot, timestep=cfg.sim_dt, friction=cfg.scenario.friction)
    controller = LocomotionController.from_config(cfg, robot)
    corrupt, rejected = FAULTS[fault]
    fault_step = int(round(FAULT_TIME / cfg.sim_dt))
    solves_after = 0
    for step in range(fault_step + int(round(AFTER / cfg.sim_dt))):
        t = step * cfg.sim_dt
        state = world.state()
        if step == fault_step:
            before = controller.counts
            state, t = corrupt(state, t)
        torques = controller.compute_torques(state, cfg.command, t)
        assert np.all(np.isfinite(torques)), f"non-finite torques at step {step}"
        info = controller.last
        if step > fault_step and info.mpc is not None and not info.mpc.fallback:
            solves_after += 1
        world.step(torques)
        assert world.termination() is None, f"fell {step * cfg.sim_dt - FAULT_TIME:.3f} s after the fault"
    info = controller.last
    # Time that goes back restarts the clock there; the true time then jumps ahead and restarts it again.
    counts = controller.counts
    assert (counts.rejected_samples, counts.time_resyncs) == ((1, 0) if rejected else (0, 2))
    assert counts.mpc_fallbacks == before.mpc_fallbacks and counts.torque_fallbacks == before.torque_fallbacks
    assert solves_after >= 0.95 * AFTER * cfg.controller.solve.frequency  # the MPC kept solving, none fell back
    assert np.all(np.isfinite(controller.reference.average_velocity)) and np.all(np.isfinite(controller.gait.phases))


@pytest.mark.parametrize("field", list(STATE_SHAPES))
def test_a_field_of_the_wrong_length_is_refused_with_its_name(config, robot_named, field):
    robot = robot_named("aliengo")
    controller = LocomotionController.from_config(config(), robot)
    state = dataclasses.replace(World(robot).state(), **{field: np.zeros(1)})  # would broadcast to any length
    with pytest.raises(ValueError, match=f"RobotState.{field}"):
        controller.compute_torques(state, VelocityCommand(), 0.0)


def test_a_bad_first_sample_commands_no_torque_and_a_scaled_quaternion_is_normalised(config, robot_named):
    robot = robot_named("aliengo")
    controller = LocomotionController.from_config(config(), robot)
    state = World(robot).state()
    torques = controller.compute_torques(state, VelocityCommand(), float("nan"))
    assert np.all(torques == 0.0) and controller.counts.rejected_samples == 1
    scaled = dataclasses.replace(state, base_quaternion=1.05 * state.base_quaternion)
    assert np.allclose(scaled.checked().base_quaternion, state.base_quaternion)
    controller.reset()
    reference = controller.compute_torques(state, VelocityCommand(), 0.0)
    controller.reset()
    assert np.allclose(controller.compute_torques(scaled, VelocityCommand(), 0.0), reference)
    assert controller.counts.rejected_samples == 0


@pytest.mark.slow
def test_a_refused_sample_leaves_the_run_as_if_the_call_had_not_happened(config, robot_named):
    """The paper's naive sampler at 1,000 samples, one NaN field at t = 1 s: the held command is the last
    good tick's, so the run is the one where that call never happened (the motors kept the last torques),
    to the last bit, and stays up for the 4 s (seed 3 fell at 3.1 s when a refusal held the stance forces
    alone and left the swing legs unpowered for a tick; docs/results.md, "faults")."""
    cfg = config("controller=naive", "controller.num_samples=1000", "seed=3", "threads=1")
    robot = robot_named("aliengo")
    paths = {}
    for fault in ("refused", "never made"):
        world = World(robot, timestep=cfg.sim_dt, friction=cfg.scenario.friction)
        controller = LocomotionController.from_config(cfg, robot)
        torques, path = np.zeros(12), []
        for step in range(int(round(4.0 / cfg.sim_dt))):
            state = world.state()
            if step != 500:
                torques = controller.compute_torques(state, VelocityCommand(0.5), step * cfg.sim_dt)
            elif fault == "refused":
                bad = _with(state, "base_linear_velocity", 0, np.nan)
                torques = controller.compute_torques(bad, VelocityCommand(0.5), step * cfg.sim_dt)
            world.step(torques)
            path.append(world.state().base_position)
            assert world.termination() is None, f"{fault}: fell at {world.time:.2f} s"
        assert controller.counts.rejected_samples == (fault == "refused")
        paths[fault] = np.array(path)
    np.testing.assert_array_equal(paths["refused"], paths["never made"])
