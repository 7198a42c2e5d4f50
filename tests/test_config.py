import dataclasses
import subprocess
import sys

import pytest
import torch
from hydra.errors import ConfigCompositionException

from quadsbs.control.locomotion import LocomotionController
from quadsbs.validation import ConfigError, non_negative, one_of, positive


@pytest.mark.parametrize(("override", "field"), [
    ("controller.horizon=0", "controller.horizon"),
    ("controller.horizon=-3", "controller.horizon"),
    ("gait.duty_factor=1.5", "gait.duty_factor"),
    ("gait.duty_factor=0", "gait.duty_factor"),
    ("controller.dt=0", "controller.dt"),
    ("controller.solve.frequency=333", "controller.solve.frequency"),
    ("duration=-1", "duration"),
    ("threads=-1", "threads"),
])
def test_impossible_values_are_refused_with_the_field_named(config, override, field):
    with pytest.raises(ConfigError, match=field):
        config(override)


# Per config class: non-finite values, values out of range, and pairs that cannot go together. Each case is
# space-separated overrides; the last one's key is the field that must be named.
REFUSED = {
    "Config": ["duration=inf", "duration=0.001", "sim_dt=nan", "seed=-1", "seed=4294967296"],  # 2**32 wraps to 0
    "VelocityCommand": ["command.vx=nan", "command.vy=inf", "command.yaw_rate=-inf"],
    "GaitConfig": ["gait.step_frequency=inf", "gait.step_frequency=1e6", "gait.phase_offsets=[0.5,nan,0.0,0.5]",
                   "gait=pace gait.step_frequency=0"],  # pace starts two legs in swing: they would never land
    "RobotConfig": ["robot.nominal_height=inf", "robot.swing.kp=nan", "robot.swing.step_height=inf",
                    "robot.torques.limit_scale=1.5", "robot.torques.limits=[1,2]"],
    "ScenarioConfig": ["scenario.friction=inf", "scenario.friction=nan", "scenario.push.wrench=[nan,0,0,0,0,0]",
                       "scenario.push.start=nan", "scenario.random_wrench.bound=inf",
                       "scenario=random_wrench_5 scenario.random_wrench.hold=3.0",
                       "scenario.random_wrench.axes=[1,1,nan,1,1,1]", "scenario.random_wrench.axes=[1,1]",
                       "scenario=random_wrench_paper scenario.random_wrench.hold_max=1.0",
                       "scenario.random_wrench.torque_frame=trunk", "scenario.termination=tilt"],
    "PerceptionConfig": ["perception.cells=4", "perception.touch_down.max_wait=0",
                         "perception.touch_down.reach_speed=nan"],
    "terrains": ["terrain=slope terrain.angle=50", "terrain=stairs terrain.steps=0", "terrain=flat terrain.width=0"],
    "PredictiveConfig": ["controller.dt=inf", "controller.solve.frequency=inf", "controller.solve.latency=inf",
                         "controller.solve.latency=nan", "controller.model.force_min=nan",
                         "controller.weights.position=[inf,0,0]",
                         "controller.observer.time_constant=inf"],
    "ConvexMPCConfig": ["controller.qp_solver=nosuchsolver", "controller.osqp.eps_abs=nan",
                        "controller.osqp.eps_rel=-1e-4", "controller.osqp.eps_rel=0 controller.osqp.eps_abs=0",
                        "controller.osqp.max_iter=0", "controller.osqp.check_termination=0",
                        "controller.osqp.scaling=-1"],
    "SamplingConfig": ["controller=naive controller.horizon=1",
                       "controller=naive controller.horizon=4 controller.spline.num_knots=5",
                       "controller=naive_adaptive controller.gait_adaptation.frequencies=[1.3,inf]",
                       "controller=naive_adaptive controller.gait_adaptation.frequencies=[1.3,20.0]",
                       "controller=naive controller.spline.knot_weight=inf"],
    "optimizers": ["controller=naive controller.optimizer.large_std=inf",
                   "controller=mppi controller.optimizer.temperature=inf",
                   "controller=mppi controller.optimizer.noise_std=nan",
                   "controller=cem controller.optimizer.std_max=inf",
                   "controller=cem controller.optimizer.std_min=6.0"],  # above std_max
}


@pytest.mark.parametrize("case", [case for cases in REFUSED.values() for case in cases])
def test_configs_that_cannot_run_are_refused_with_the_field_named(config, case):
    overrides = case.split()
    field = overrides[-1].split("=")[0]
    with pytest.raises(ConfigError, match=f"^{field.replace('.', r'[.]')} "):
        config(*overrides)


def test_meaningful_edge_values_are_accepted(config):
    assert config("gait=stand").gait.step_frequency == 0  # every leg stays in stance
    assert config("gait.step_frequency=0").gait.name == "trot"  # trot's phase offsets are all in stance: it stands
    assert config("seed=4294967295", "duration=0.01").seed == 2**32 - 1


def test_a_force_floor_above_the_force_ceiling_is_refused_when_the_mass_is_known(config, robot_named):
    cfg = config("controller.model.force_min=2000")  # above force_max_ratio x m g for aliengo
    with pytest.raises(ConfigError, match="controller.model.force_min"):
        LocomotionController.from_config(cfg, robot_named("aliengo"))


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without CUDA")
def test_cuda_without_cuda_is_refused(config):
    with pytest.raises(ConfigError, match="device"):
        config("device=cuda")


def test_a_key_of_another_controller_is_unknown(config):
    with pytest.raises(ConfigCompositionException, match="controller.optimizer.temperature") as error:
        config("controller=naive", "controller.optimizer.temperature=2.0")  # an MPPI setting
    assert "not in 'NaiveOptimizerConfig'" in str(error.value.__cause__)
    assert config("controller=mppi", "controller.optimizer.temperature=2.0").controller.optimizer.temperature == 2.0


def test_typos_and_wrong_types_fail_loudly(config):
    with pytest.raises(ConfigCompositionException, match="horizn") as typo:
        config("controller.horizn=3")
    assert "not in 'ConvexMPCConfig'" in str(typo.value.__cause__)
    with pytest.raises(ConfigCompositionException, match="horizon") as wrong_type:
        config("controller.horizon=abc")
    assert "abc" in str(wrong_type.value.__cause__)


@pytest.mark.slow
def test_unknown_robot_lists_the_robots(tmp_path):
    run = subprocess.run([sys.executable, "-m", "quadsbs.run", "robot=nosuchrobot", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    for name in ("aliengo", "go2", "a1", "spot", "anymal_c", "solo12", "hyqreal2"):
        assert name in run.stderr


def test_defaults_compose(config):
    cfg = config()
    assert (cfg.robot.name, cfg.gait.name, cfg.controller.name, cfg.scenario.name) == (
        "aliengo", "trot", "convex_mpc", "flat")
    assert cfg.controller.horizon == 12 and cfg.controller.dt == pytest.approx(0.02)


def test_a_renamed_key_still_works_for_one_release_and_says_its_new_name(config):
    with pytest.warns(DeprecationWarning) as warned:
        cfg = config("controller=naive", "controller.frequency_switch=immediate", "controller.gait_adaptation=true")
    messages = {str(w.message) for w in warned}
    assert any("controller.gait_adaptation.switch" in m for m in messages)
    assert any("controller.gait_adaptation.enabled" in m for m in messages)
    assert cfg.controller.gait_adaptation.switch == "immediate" and cfg.controller.gait_adaptation.enabled
    with pytest.warns(DeprecationWarning) as warned:
        cfg = config("scenario=random_wrench_5", "scenario.random_wrench_bound=7", "scenario.wrench_duration=1")
    assert {"scenario.random_wrench.bound", "scenario.push.duration"} <= {str(w.message).split()[3] for w in warned}
    with pytest.warns(DeprecationWarning, match="robot.swing.step_height"):
        assert config("robot.step_height=0.1").robot.swing.step_height == 0.1
    assert cfg.scenario.random_wrench.bound == 7.0 and cfg.scenario.push.duration == 1.0


def test_controller_settings_nest_by_component(config):
    """Each component's settings are a group of their own, so that no controller's top level grows long."""
    for name in ("naive", "naive_adaptive_gn_observer", "mppi", "cem", "convex_mpc"):
        assert len(dataclasses.fields(config(f"controller={name}").controller)) <= 12, name


@pytest.mark.parametrize("overrides, step_height", [
    (["terrain=stairs"], 0.12),  # blind up 8 cm: over the rise and a margin
    (["terrain=stairs", "terrain.rise=0.06"], 0.10),
    (["terrain=stairs", "terrain.rise=-0.08"], None),  # down: the model's default
    (["terrain=stairs", "perception.enabled=true"], None),  # each apex from the map
    (["terrain=stairs", "robot.swing.step_height=0.09"], 0.09),  # a setting wins
])
def test_blind_stairs_up_bring_the_swing_height_walking_them_needs(config, overrides, step_height):
    assert config(*overrides).robot.swing.step_height == pytest.approx(step_height)


def test_the_typed_validators_name_the_field_and_refuse_what_a_comparison_lets_through():
    box = dataclasses.make_dataclass("Box", [("a", float), ("b", float)])
    positive(box(1.0, 2.0), "x", "a", "b")
    non_negative(box(0.0, 0.0), "x", "a", "b")
    for value in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ConfigError, match=r"^x\.b must be positive and finite"):
            positive(box(1.0, value), "x", "a", "b")
    for value in (-1e-9, float("inf"), float("nan")):
        with pytest.raises(ConfigError, match=r"^b must be non-negative and finite"):
            non_negative(box(0.0, value), "", "b")
    with pytest.raises(ConfigError, match=r"^x\.kind must be one of \['flat', 'slope'\] \(got 'slop'\)"):
        one_of("slop", "x.kind", ("flat", "slope"))
