"""Tune a preset for success: ``python -m quadsbs.tune tune=recommended scenario=random_wrench_20 workers=2``.

An Optuna study (TPE; its storage SQLite in the output folder unless ``tune.storage`` names another, so a
study resumes and several machines can share one) over the settings ``tune.space`` of the controller
config ``tune.preset``. A trial is an evaluation (:func:`quadsbs.evaluate.run_evaluation`, on the same
executor: local workers or Ray) of the preset with the trial's settings on the training seeds; its value is
the success rate, the mean tracking cost breaking ties. Trial 0 is the preset as it is. A trial below the
median after ``tune.prune_after`` episodes stops there. Each trial's episodes live in
``trials/<digest of its settings>/``: an interrupted study resumes, its unfinished trial included.

At the end: the best trial written as a new preset ``conf/controller/<tune.name>.yaml`` (never over a
preset that quadsbs.tune did not write), ``study.json`` / ``trials.md``, the optimisation history and
parameter importances (``history.png``, ``importance.png``), and the validation: the new preset against
the one it started from on ``tune.validation_episodes`` seeds disjoint from the training seeds, success
rates with 95 % Wilson intervals and a two-sided Fisher exact test (``validation.md``, ``validation.json``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib
import json
import logging
import sys
from operator import attrgetter
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from quadsbs.config import (
    EvaluationConfig,
    TuneConfig,
    TuningConfig,
    has_setting,
    load_config,
    register_configs,
    to_config,
)
from quadsbs.evaluate import run_evaluation
from quadsbs.experiments.executors import ray_session
from quadsbs.experiments.metrics import wilson_interval
from quadsbs.files import write_json, write_text
from quadsbs.validation import ConfigError

log = logging.getLogger("quadsbs")
register_configs()

# The first line of every preset this module writes: only such a file may be replaced by a later study.
TUNED_MARK = "# Tuned by python -m quadsbs.tune"
# A mean tracking cost of this or more counts as this much; scaled so that ties break but a success never
# weighs less than any cost (1e-4 * 100 < 1 / episodes for up to 100 episodes).
COST_CAP, COST_WEIGHT = 100.0, 1e-4


def trial_value(summary: dict) -> float:
    """A trial's objective: its success rate, less a small share of its mean cost."""
    cost = summary["mean_cost"] if summary["mean_cost"] is not None else COST_CAP
    return summary["success_rate"] - COST_WEIGHT * min(cost, COST_CAP)


def preset_values(tuning: TuningConfig, overrides: list[str]) -> dict[str, Any]:
    """The settings ``tuning.space`` as the preset has them (with the command line's ``controller.*``)."""
    controller = load_config([f"controller={tuning.preset}",
                              *(o for o in overrides if o.startswith("controller."))]).controller
    for parameter in tuning.space:
        if not has_setting(type(controller), parameter.key):
            raise ConfigError(f"tune.space: {tuning.preset} has no setting '{parameter.key}'")
    return {p.key: attrgetter(p.key)(controller) for p in tuning.space}


def settings_overrides(values: dict[str, Any]) -> list[str]:
    """A trial's settings as the evaluation's ``controller.*`` overrides (repr: every digit kept)."""
    return [f"controller.{key}={value!r}" for key, value in values.items()]


def trial_digest(values: dict[str, Any]) -> str:
    """A short name of a trial's settings: its folder, which a rerun of the same settings finds again."""
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:12]


def evaluation_of(cfg: TuneConfig, controllers: list[str], seed: int, episodes: int) -> EvaluationConfig:
    """The study's evaluation settings (robot, scenario, executor, ...) for ``episodes`` seeds from ``seed``."""
    shared = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(EvaluationConfig)}
    return EvaluationConfig(**{**shared, "controllers": controllers, "seed": seed, "episodes": episodes})


def run_study(cfg: TuneConfig, overrides: list[str], out_dir: Path) -> dict:
    """Run the study's missing trials, write the best preset and validate it; returns what study.json holds."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)  # our log says what each trial did
    tuning = cfg.tune
    name = tuning.name or f"{tuning.preset}_tuned"
    preset_file = _preset_path(name)
    base = preset_values(tuning, overrides)  # checks the keys before any episode runs
    out_dir.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(
        study_name=name, storage=tuning.storage or f"sqlite:///{out_dir / 'study.db'}", direction="maximize",
        load_if_exists=True,
        sampler=optuna.samplers.TPESampler(seed=tuning.sampler_seed, n_startup_trials=max(1, tuning.trials // 2)),
        pruner=(optuna.pruners.MedianPruner(n_startup_trials=2) if 0 < tuning.prune_after < tuning.train_episodes
                else optuna.pruners.NopPruner()))
    for stale in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        # A trial of an interrupted run: run its settings again (its episodes so far are kept in its folder).
        study.tell(stale.number, state=optuna.trial.TrialState.FAIL)
        study.enqueue_trial(stale.params)
    if not study.trials:
        study.enqueue_trial(base)  # trial 0: the preset as it is
    user = [o for o in overrides if o.startswith("controller.")]

    def objective(trial: optuna.Trial) -> float:
        values = {p.key: _suggest(trial, p) for p in tuning.space}
        folder = out_dir / "trials" / trial_digest(values)
        trial.set_user_attr("folder", str(folder.relative_to(out_dir)))
        log.info("trial %d: %s", trial.number, ", ".join(f"{k}={v:.4g}" for k, v in values.items()))
        steps = [tuning.prune_after, tuning.train_episodes] if 0 < tuning.prune_after < tuning.train_episodes \
            else [tuning.train_episodes]
        for episodes in steps:
            summary = run_evaluation(evaluation_of(cfg, [tuning.preset], tuning.train_seed, episodes),
                                     [*user, *settings_overrides(values)], folder)[tuning.preset]
            trial.set_user_attr("successes", summary["successes"])
            trial.set_user_attr("episodes", summary["episodes"])
            trial.set_user_attr("mean_cost", summary["mean_cost"])
            if episodes < tuning.train_episodes:
                trial.report(trial_value(summary), episodes)
                if trial.should_prune():
                    log.info("trial %d pruned after %d episodes (%d ok)", trial.number, episodes,
                             summary["successes"])
                    raise optuna.TrialPruned()
        return trial_value(summary)

    def progress(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        log.info("trial %d %s: %s/%s ok (value %s); best so far trial %s", trial.number, trial.state.name.lower(),
                 trial.user_attrs.get("successes"), trial.user_attrs.get("episodes"),
                 "-" if trial.value is None else f"{trial.value:.4f}", _best_number(study))

    finished = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    todo = tuning.trials - len(study.get_trials(deepcopy=False, states=finished))
    if todo > 0:
        log.info("study '%s': %d trials to run, %d training seeds %d-%d each", name, todo, tuning.train_episodes,
                 tuning.train_seed, tuning.train_seed + tuning.train_episodes - 1)
        with ray_session(cfg.ray) if cfg.executor == "ray" else contextlib.nullcontext():
            study.optimize(objective, n_trials=todo, callbacks=[progress], catch=())
    record = _study_record(study, tuning, base)
    best = study.best_trial
    record["preset_file"] = str(_write_preset(preset_file, out_dir, tuning, study, best))
    _study_figures(study, out_dir)
    if tuning.validation_episodes:
        record["validation"] = validate(cfg, user, name, out_dir / "validation" / trial_digest(best.params))
        write_text(out_dir / "validation.md", validation_markdown(record["validation"]))
        write_json(out_dir / "validation.json", record["validation"])
    write_json(out_dir / "study.json", record)
    write_text(out_dir / "trials.md", trials_markdown(record))
    return record


def _suggest(trial: Any, parameter) -> float | int:
    if parameter.integer:
        return trial.suggest_int(parameter.key, int(parameter.low), int(parameter.high), log=parameter.log)
    return trial.suggest_float(parameter.key, parameter.low, parameter.high, log=parameter.log)


def _best_number(study: Any) -> int | None:
    try:
        return study.best_trial.number
    except ValueError:  # no complete trial yet
        return None


def _study_record(study: Any, tuning: TuningConfig, base: dict[str, Any]) -> dict:
    trials = [{"number": t.number, "state": t.state.name, "value": t.value, "params": t.params, **t.user_attrs}
              for t in study.trials]
    return {"study": study.study_name, "preset": tuning.preset, "base_settings": base,
            "train_seeds": [tuning.train_seed, tuning.train_seed + tuning.train_episodes - 1],
            "best_trial": study.best_trial.number, "best_settings": study.best_trial.params, "trials": trials}


def _preset_path(name: str) -> Path:
    """conf/controller/<name>.yaml of the installed configs; refused if a preset not written here has it."""
    folder = Path(importlib.import_module("quadsbs.conf").__file__).parent / "controller"
    path = folder / f"{name}.yaml"
    if path.exists() and not path.read_text().startswith(TUNED_MARK):
        raise ConfigError(f"tune.name: conf/controller/{name}.yaml is a preset quadsbs.tune did not write; "
                          "choose another name")
    return path


def _write_preset(path: Path, out_dir: Path, tuning: TuningConfig, study: Any, best: Any) -> Path:
    settings = OmegaConf.create()
    for key, value in best.params.items():
        OmegaConf.update(settings, key, value, force_add=True)
    first, last = tuning.train_seed, tuning.train_seed + tuning.train_episodes - 1
    text = (f"{TUNED_MARK} (study '{study.study_name}', trial {best.number} of {len(study.trials)}) from\n"
            f"# {tuning.preset}: {best.user_attrs['successes']}/{best.user_attrs['episodes']} successes on the "
            f"training seeds {first}-{last}.\n# Validated on other seeds: see validation.md beside the study.\n"
            f"defaults:\n  - {tuning.preset}\n  - _self_\n\n{OmegaConf.to_yaml(settings)}")
    write_text(out_dir / path.name, text)
    write_text(path, text)
    log.info("best: trial %d, written as %s", best.number, path)
    return path


def _study_figures(study: Any, out_dir: Path) -> None:
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.exceptions import ExperimentalWarning
    from optuna.visualization.matplotlib import plot_optimization_history, plot_param_importances

    for filename, plot in (("history.png", plot_optimization_history), ("importance.png", plot_param_importances)):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ExperimentalWarning)
                axes = plot(study)
        except (ValueError, RuntimeError) as error:  # importances need two complete trials
            log.warning("%s not drawn: %s", filename, error)
            continue
        axes.figure.tight_layout()
        axes.figure.savefig(out_dir / filename, dpi=120)
        plt.close(axes.figure)


def validate(cfg: TuneConfig, overrides: list[str], name: str, folder: Path) -> dict:
    """The tuned preset against the one it came from on the validation seeds, with Fisher's exact test."""
    from scipy.stats import fisher_exact

    tuning = cfg.tune
    controllers = [tuning.preset, name]
    summary = run_evaluation(evaluation_of(cfg, controllers, tuning.validation_seed, tuning.validation_episodes),
                             overrides, folder)
    rows = {}
    for controller in controllers:
        s = summary[controller]
        rows[controller] = {"successes": s["successes"], "episodes": s["episodes"],
                            "success_rate": s["success_rate"],
                            "success_rate_ci95": list(wilson_interval(s["successes"], s["episodes"])),
                            "mean_cost": s["mean_cost"], "mean_survived_s": s["mean_survived_s"]}
    a, b = (rows[c] for c in controllers)
    table = [[a["successes"], a["episodes"] - a["successes"]], [b["successes"], b["episodes"] - b["successes"]]]
    return {"seeds": [tuning.validation_seed, tuning.validation_seed + tuning.validation_episodes - 1],
            "folder": str(folder), "controllers": rows,
            "fisher_p_two_sided": float(fisher_exact(table, alternative="two-sided").pvalue)}


def validation_markdown(validation: dict) -> str:
    first, last = validation["seeds"]
    lines = [f"Validation on seeds {first}-{last} (none of them a training seed):", "",
             "| controller | successes | success % | 95 % CI | mean time up s | mean cost |",
             "|---|---|---|---|---|---|"]
    for name, r in validation["controllers"].items():
        low, high = r["success_rate_ci95"]
        cost = "-" if r["mean_cost"] is None else f"{r['mean_cost']:.3f}"
        lines.append(f"| {name} | {r['successes']}/{r['episodes']} | {100 * r['success_rate']:.0f} | "
                     f"{100 * low:.0f}-{100 * high:.0f} | {r['mean_survived_s']:.2f} | {cost} |")
    lines += ["", f"Two-sided Fisher exact test: p = {validation['fisher_p_two_sided']:.3g}"]
    return "\n".join(lines) + "\n"


def trials_markdown(record: dict) -> str:
    keys = list(record["base_settings"])
    first, last = record["train_seeds"]
    lines = [f"Study '{record['study']}' of {record['preset']}, training seeds {first}-{last}; best: trial "
             f"{record['best_trial']}.", "",
             "| trial | state | successes | mean cost | value | " + " | ".join(keys) + " |",
             "|---|---|---|---|---|" + "---|" * len(keys)]
    for t in record["trials"]:
        cost = "-" if t.get("mean_cost") is None else f"{t['mean_cost']:.2f}"
        value = "-" if t["value"] is None else f"{t['value']:.4f}"
        cells = [f"{t['params'][k]:.4g}" if k in t["params"] else "-" for k in keys]
        lines.append(f"| {t['number']} | {t['state'].lower()} | {t.get('successes', '-')}/{t.get('episodes', '-')} | "
                     f"{cost} | {value} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@hydra.main(config_path="pkg://quadsbs.conf", config_name="tune", version_base=None)
def hydra_main(dict_cfg: DictConfig) -> None:
    try:
        cfg = to_config(dict_cfg)
        assert isinstance(cfg, TuneConfig)
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        record = run_study(cfg, list(HydraConfig.get().overrides.task), out_dir)
    except ConfigError as error:
        log.error("invalid configuration: %s", error)
        sys.exit(2)
    log.info("\n%s", trials_markdown(record))
    if "validation" in record:
        log.info("\n%s", validation_markdown(record["validation"]))
    log.info("outputs in %s", out_dir)


def main() -> None:
    hydra_main()


if __name__ == "__main__":
    main()
