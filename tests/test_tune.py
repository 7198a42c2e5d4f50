"""python -m quadsbs.tune: a real (small) Optuna study of a preset, its written preset and validation."""

import dataclasses
import json
import subprocess
import sys
import uuid
from importlib import import_module
from pathlib import Path

import pytest

pytest.importorskip("optuna")

from quadsbs.config import CONF_MODULE, SearchParameter, TuneConfig, TuningConfig, load_config  # noqa: E402
from quadsbs.tune import TUNED_MARK, run_study  # noqa: E402
from quadsbs.validation import ConfigError  # noqa: E402


@pytest.fixture
def preset_name():
    name = f"test_tuned_{uuid.uuid4().hex[:8]}"
    yield name
    (Path(import_module(CONF_MODULE).__file__).parent / "controller" / f"{name}.yaml").unlink(missing_ok=True)


def _tuning(config, name: str, **fields) -> TuneConfig:
    base = config("controller=convex_mpc_observer", "scenario=random_wrench_20", "duration=0.4", "plots=false")
    shared = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    tuning = TuningConfig(preset="convex_mpc_observer", name=name, trials=3, train_episodes=2, prune_after=0,
                          validation_seed=100, validation_episodes=2,
                          space=[SearchParameter(key="observer.time_constant", low=0.05, high=0.2, log=True)],
                          **fields)
    return TuneConfig(**shared, tune=tuning)


@pytest.mark.slow
def test_a_study_tunes_writes_a_preset_that_loads_and_validates_it_on_other_seeds(tmp_path, config, preset_name):
    record = run_study(_tuning(config, preset_name), [], tmp_path)
    trials = record["trials"]
    assert len(trials) == 3 and trials[0]["params"] == {"observer.time_constant": 0.1}  # the preset as it is
    assert all(t["state"] == "COMPLETE" and t["episodes"] == 2 for t in trials)
    best = max(trials, key=lambda t: t["value"])
    assert record["best_trial"] == best["number"]
    text = (tmp_path / f"{preset_name}.yaml").read_text()
    assert text.startswith(TUNED_MARK)
    tuned = load_config([f"controller={preset_name}"]).controller
    assert tuned.observer.time_constant == pytest.approx(best["params"]["observer.time_constant"])
    assert tuned.observer.enabled  # the rest from the preset it started from
    validation = json.loads((tmp_path / "validation.json").read_text())
    assert validation["seeds"] == [100, 101]
    assert set(validation["controllers"]) == {"convex_mpc_observer", preset_name}
    assert 0 < validation["fisher_p_two_sided"] <= 1
    assert (tmp_path / "history.png").stat().st_size > 0 and "| trial |" in (tmp_path / "trials.md").read_text()

    again = run_study(_tuning(config, preset_name), [], tmp_path)  # resumes: nothing left to run
    assert [t["number"] for t in again["trials"]] == [0, 1, 2]


def test_a_study_never_replaces_a_preset_it_did_not_write(tmp_path, config):
    with pytest.raises(ConfigError, match="did not write"):
        run_study(_tuning(config, "naive"), [], tmp_path)


def test_validation_seeds_must_not_be_training_seeds(config):
    with pytest.raises(ConfigError, match="disjoint"):
        TuningConfig(train_seed=0, train_episodes=20, validation_seed=10, validation_episodes=5)


def test_the_command_refuses_a_setting_the_preset_does_not_have(tmp_path):
    run = subprocess.run([sys.executable, "-m", "quadsbs.tune", "tune.preset=convex_mpc",
                          "tune.space=[{key: observer.nothing, low: 0.1, high: 1.0}]", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "observer.nothing" in run.stdout + run.stderr
