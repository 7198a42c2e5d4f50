import subprocess
import sys

import pytest
from hydra.errors import ConfigCompositionException

from quadsbs.validation import ConfigError


@pytest.mark.parametrize(("override", "field"), [
    ("controller.horizon=0", "controller.horizon"),
    ("controller.horizon=-3", "controller.horizon"),
    ("gait.duty_factor=1.5", "gait.duty_factor"),
    ("gait.duty_factor=0", "gait.duty_factor"),
    ("controller.dt=0", "controller.dt"),
    ("controller.frequency=333", "controller.frequency"),
    ("duration=-1", "duration"),
])
def test_impossible_values_are_refused_with_the_field_named(config, override, field):
    with pytest.raises(ConfigError, match=field):
        config(override)


def test_a_key_of_another_controller_is_unknown(config):
    with pytest.raises(ConfigCompositionException, match="controller.temperature") as error:
        config("controller=naive", "controller.temperature=2.0")  # an MPPI setting
    assert "not in 'NaiveConfig'" in str(error.value.__cause__)
    assert config("controller=mppi", "controller.temperature=2.0").controller.temperature == 2.0


def test_typos_and_wrong_types_fail_loudly(config):
    with pytest.raises(ConfigCompositionException, match="horizn") as typo:
        config("controller.horizn=3")
    assert "not in 'ConvexMPCConfig'" in str(typo.value.__cause__)
    with pytest.raises(ConfigCompositionException, match="horizon") as wrong_type:
        config("controller.horizon=abc")
    assert "abc" in str(wrong_type.value.__cause__)


def test_unknown_robot_lists_the_robots(tmp_path):
    run = subprocess.run([sys.executable, "-m", "quadsbs.run", "robot=nosuchrobot", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    for name in ("aliengo", "go2", "a1"):
        assert name in run.stderr


def test_defaults_compose(config):
    cfg = config()
    assert (cfg.robot.name, cfg.gait.name, cfg.controller.name, cfg.scenario.name) == (
        "aliengo", "trot", "convex_mpc", "flat")
    assert cfg.controller.horizon == 12 and cfg.controller.dt == pytest.approx(0.02)
