import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from quadsbs import LocomotionController, VelocityCommand
from quadsbs.experiments.episode import run_episode
from quadsbs.experiments.metrics import episode_metrics
from quadsbs.sim.world import World


# The host loop at every physics step, and at half the physics rate with joint targets (the plant's drivers
# closing the swing PD between host ticks) or with efforts held.
@pytest.mark.parametrize("motors", [[], ["motors.command=joint_targets", "motors.host_rate=250"],
                                    ["motors.host_rate=250"]], ids=["500 Hz", "250 Hz joint targets", "250 Hz efforts"])
def test_aliengo_trots_and_tracks_the_command(config, robot_named, motors):
    cfg = config("duration=3.0", "command.vx=0.5", *motors)
    robot = robot_named("aliengo")
    result = run_episode(cfg, robot)
    assert result.fall_reason is None
    a = result.log.arrays()
    late = a["time"] > 1.5
    assert abs(a["base_velocity_yaw"][late, 0].mean() - 0.5) < 0.05
    assert np.abs(a["base_velocity_yaw"][late, 1]).mean() < 0.08
    assert abs(a["base_position"][:, 2].mean() - robot.nominal_height) < 0.03
    assert result.counts.mpc_fallbacks == 0 and result.counts.torque_fallbacks == 0
    # Trot: diagonal pairs alternate, so some ticks have exactly two legs in stance.
    assert (a["contact"].sum(axis=1) == 2).any()


def test_stand_holds_its_place(config, robot_named):
    cfg = config("gait=stand", "command.vx=0", "duration=2.0")
    result = run_episode(cfg, robot_named("aliengo"))
    metrics = episode_metrics(result, cfg, 0.35)
    assert not metrics["fell"]
    assert metrics["base_drift"] < 0.02


def test_non_finite_values_never_reach_the_motors(config, robot_named):
    cfg = config()
    robot = robot_named("aliengo")
    controller = LocomotionController.from_config(cfg, robot)
    state = World(robot).state()
    controller.compute_torques(state, VelocityCommand(0.5), 0.0)
    bad = dataclasses.replace(state, base_linear_velocity=np.full(3, np.nan))  # refused: the held forces answer
    torques = controller.compute_torques(bad, VelocityCommand(0.5), 0.002)
    assert np.all(np.isfinite(torques)) and controller.counts.rejected_samples == 1
    # Leg control that still produces non-finite torques (a singular leg, say) shares the weight instead.
    legs, stance = controller.legs, np.ones(4, dtype=bool)
    command = legs.torques(legs.observe(state, stance), stance, np.full((4, 3), np.nan), np.zeros((4, 3)),
                           np.zeros(4), 1.0, state.joint_velocities)
    assert command.fell_back and np.all(np.isfinite(command.torques)) and legs.fallbacks == 1
    assert not command.swing.any()  # a fallback's joint command is its torques alone


@pytest.mark.slow
def test_run_app_writes_metrics_and_plots(tmp_path):
    run = subprocess.run([sys.executable, "-m", "quadsbs.run", "duration=0.5", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("fell", "fall_time", "sim_time", "mean_abs_vx_error", "mean_abs_vy_error", "mean_base_height",
                "fallbacks", "mpc_iterations_mean"):
        assert key in metrics
    assert metrics["rejected_samples"] == 0 and metrics["time_resyncs"] == 0
    assert set(metrics["mpc_time_ms"]) == {"median", "p90", "max"}
    assert metrics["fell"] is False and metrics["sim_time"] > 0.49
    for png in ("velocity.png", "height_orientation.png", "forces_contacts.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.slow
def test_invalid_config_writes_no_results(tmp_path):
    run = subprocess.run([sys.executable, "-m", "quadsbs.run", "controller.horizon=0", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    assert "controller.horizon" in run.stderr + run.stdout
    assert not (tmp_path / "metrics.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["naive", "mppi", "cem", "naive_gn"])
def test_sampling_controllers_trot(config, robot_named, controller):
    cfg = config(f"controller={controller}", "controller.num_samples=1000", "duration=2.5", "command.vx=0.5")
    result = run_episode(cfg, robot_named("aliengo"))
    assert result.fall_reason is None
    a = result.log.arrays()
    late = a["time"] > 1.5
    assert abs(a["base_velocity_yaw"][late, 0].mean() - 0.5) < 0.1
    assert result.counts.mpc_fallbacks == 0


@pytest.mark.slow
def test_gauss_newton_candidates_carry_naive_sampling_through_a_lateral_push(config, robot_named):
    """40 N sideways from t = 0.5 s: naive sampling alone tips over, with the Gauss-Newton candidates it
    stays up and keeps its lateral drift bounded (1,000 samples, eager)."""
    outcomes = {}
    for controller in ("naive", "naive_gn"):
        cfg = config(f"controller={controller}", "controller.num_samples=1000", "scenario=lateral_push",
                     "scenario.push.start=0.5", "scenario.push.duration=2.0", "duration=3.0")
        outcomes[controller] = run_episode(cfg, robot_named("aliengo"))
    assert outcomes["naive"].fall_reason is not None
    result = outcomes["naive_gn"]
    assert result.fall_reason is None
    lateral = result.log.arrays()["base_velocity_yaw"][:, 1]
    assert abs(lateral).max() < 1.0  # [m/s]: 0.69 here; naive reached 1.56 m/s as it fell


def test_latency_holds_the_previous_forces_until_the_solve_lands(config, robot_named):
    from quadsbs.mpc.config import PredictiveConfig, SolveConfig
    from quadsbs.mpc.problem import MPCSolution, PredictiveController

    class CountingMPC(PredictiveController):
        """Our own interface: the n-th solve answers n newtons on every foot, vertically."""

        calls = 0

        def _solve(self, problem):
            CountingMPC.calls += 1
            forces = np.zeros((4, 3))
            forces[:, 2] = CountingMPC.calls
            return MPCSolution(forces, 0.0, "ok")

        def reset(self):
            pass

    robot = robot_named("aliengo")
    cfg = config("gait=stand")
    mpc = CountingMPC(PredictiveConfig(name="counting", solve=SolveConfig(latency="15")), robot.mass)
    controller = LocomotionController(robot, cfg.gait, mpc, torque_period=0.002)
    state = World(robot).state()
    seen = []
    for step in range(20):
        controller.compute_torques(state, VelocityCommand(), step * 0.002)
        seen.append(controller.last.forces[0, 2])
    # Until solve 1 lands the legs share the weight. Solve 1 at t = 0 lands at 16 ms (15 ms rounded up to
    # torque steps); the controller is busy until then, so solve 2 starts at 16 ms and lands at 32 ms;
    # solve 3 starts at 32 ms.
    np.testing.assert_allclose(seen, [robot.weight / 4] * 8 + [1.0] * 8 + [2.0] * 4)
    assert controller.counts.overruns == 3


def test_latency_setting_is_checked(config):
    from quadsbs.validation import ConfigError

    assert config("controller.solve.latency=measured").controller.solve.latency == "measured"
    assert config("controller.solve.latency=4.5").controller.solve.latency == "4.5"
    with pytest.raises(ConfigError, match="controller.solve.latency"):
        config("controller.solve.latency=soon")


@pytest.mark.slow
def test_render_writes_an_mp4_of_the_episode(tmp_path):
    """``render=true`` through the command line (EGL when headless); skipped where no EGL is installed."""

    import imageio_ffmpeg

    run = subprocess.run([sys.executable, "-m", "quadsbs.run", "render=true", "duration=0.5", "plots=false",
                          f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=300)
    if run.returncode != 0 and ("EGL" in run.stderr or "gladLoadGL" in run.stderr):
        pytest.skip(f"no offscreen OpenGL here: {run.stderr.strip().splitlines()[-1]}")
    assert run.returncode == 0, run.stderr[-2000:]
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "episode.mp4"))
    meta = next(reader)
    frames = [np.frombuffer(frame, np.uint8) for frame in reader]
    assert meta["size"] == (640, 480) and abs(len(frames) - 0.5 * 30) <= 1  # 30 per simulated second
    assert 20 < frames[-1].mean() < 235 and frames[-1].std() > 10  # a lit scene, not a blank image


@pytest.mark.slow
def test_an_episode_that_fails_leaves_no_video_and_no_temporary_file(tmp_path):
    """The MP4 appears only when complete: an error mid-episode removes the partial one. In a fresh process,
    since MuJoCo picks its OpenGL backend on import."""
    code = f"""
from pathlib import Path
from quadsbs.config import load_config
from quadsbs.experiments.episode import run_episode

def interrupt(t):
    raise KeyboardInterrupt

try:
    run_episode(load_config(["duration=2.0"]), progress=interrupt, video=Path({str(tmp_path)!r}) / "episode.mp4")
except KeyboardInterrupt:
    print("interrupted")
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "MUJOCO_GL": "egl"})
    if run.returncode != 0 and ("EGL" in run.stderr or "gladLoadGL" in run.stderr):
        pytest.skip(f"no offscreen OpenGL here: {run.stderr.strip().splitlines()[-1]}")
    assert run.returncode == 0 and "interrupted" in run.stdout, run.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_the_recommended_presets_force_cost_takes_the_push_of_its_feet_against_each_other(config, robot_named):
    """Forces that cancel between the feet move no rollout's trunk, so the sampler's best sample carries them
    unless a force cost says otherwise; the recommended preset's cost keeps its stance forces near the
    vertical (1,000 samples, eager, 2 s at 0.5 m/s)."""
    ratios = {}
    for force in ("[0.0,0.0,0.0]", "[0.01,0.01,0.0]"):
        cfg = config("controller=naive_adaptive_gn_observer", "controller.num_samples=1000", "duration=2",
                     "command.vx=0.5", f"controller.weights.force={force}")
        result = run_episode(cfg, robot_named("aliengo"))
        assert result.fall_reason is None
        a = result.log.arrays()
        f, late = a["forces"], a["time"] > 0.5
        loaded = late[:, None] & (f[..., 2] > 20.0)
        ratios[force] = float(np.median(np.hypot(f[..., 0], f[..., 1])[loaded] / f[..., 2][loaded]))
    assert ratios["[0.01,0.01,0.0]"] < 0.1 < ratios["[0.0,0.0,0.0]"]


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
@pytest.mark.parametrize("compiled", [False, True])
def test_on_cuda_the_sampler_trots_eager_and_compiled(config, robot_named, compiled, tmp_path, monkeypatch):
    monkeypatch.setenv("QUADSBS_KERNEL_CACHE", str(tmp_path))  # a CUDA compile of its own, waited for
    cfg = config("controller=naive", "controller.num_samples=10000", "device=cuda", "duration=2.5",
                 f"controller.solve.compile={str(compiled).lower()}")
    result = run_episode(cfg, robot_named("aliengo"))
    assert result.fall_reason is None and result.counts.mpc_fallbacks == 0
    assert result.eager_ticks == 0
    a = result.log.arrays()
    assert abs(a["base_velocity_yaw"][a["time"] > 1.5, 0].mean() - 0.5) < 0.1
