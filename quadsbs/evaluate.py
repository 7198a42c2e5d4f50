"""Evaluate controllers over seeded episodes: ``python -m quadsbs.evaluate scenario=random_wrench_20
controllers=[convex_mpc,naive,naive_adaptive] episodes=50``.

Episode ``i`` runs with seed ``seed + i`` for every controller, so all controllers meet the same
disturbances. Each finished episode is written at once (``episodes/<controller>/seed_<n>.json`` and
``.npz``), and ``episodes.csv``, ``summary.json`` and ``summary.md`` are rewritten after it: an
interrupted evaluation keeps what it finished, and the same command (same ``hydra.run.dir``) resumes
it, running only the missing episodes. Figures at the end: controller-time and tracking-error box plots
(the paper's Fig. 3), success rates with their 95 % Wilson intervals and, for a scheduled push, the base's
lateral path and step frequency (Fig. 4).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import MissingConfigException
from omegaconf import DictConfig, OmegaConf

from quadsbs.config import (
    Config,
    EvaluationConfig,
    has_setting,
    load_config,
    register_configs,
    run_with_upgraded_keys,
    to_config,
)
from quadsbs.experiments.episode import episode_file
from quadsbs.experiments.executors import EpisodeOutput, local_episodes, ray_episodes, settings_yaml
from quadsbs.experiments.metrics import wilson_interval
from quadsbs.experiments.progress import progress_bar
from quadsbs.files import write_json, write_npz, write_text
from quadsbs.validation import ConfigError

log = logging.getLogger("quadsbs")
register_configs()


@dataclasses.dataclass(frozen=True)
class EpisodeRow:
    """One episode's line of ``episodes.csv``: the fields are its columns, in order."""

    controller: str
    seed: int
    success: bool
    fall_time: float | None
    fall_reason: str | None
    duration: float
    mean_cost: float | None
    mean_abs_vx_error: float
    mean_abs_vy_error: float
    mpc_median_ms: float | None
    mpc_p90_ms: float | None
    fallbacks: int
    friction_cone_violations: float
    mpc_overruns: int
    wall_time: float
    # Gait adaptation only (empty otherwise).
    share_at_nominal_step_frequency: float | None = None
    max_step_frequency_during_push: float | None = None
    # What ran: the digest of configs/<controller>.yaml (executors.settings_digest) and the code's version
    # (empty in episodes written before they were recorded).
    settings: str = ""
    code_version: str = ""

    @classmethod
    def from_metrics(cls, controller: str, seed: int, metrics: dict) -> EpisodeRow:
        """The row of an episode's metrics (``episode_metrics``, or its JSON read back): each column the
        metric of its name, or of its place in a nested metric (``_NESTED``)."""
        values = {}
        for field in dataclasses.fields(cls)[2:]:
            group, key = _NESTED.get(field.name, (None, field.name))
            found = metrics.get(group, {}) if group else metrics
            values[field.name] = found[key] if field.default is dataclasses.MISSING else found.get(key, field.default)
        for column in ("mean_abs_vx_error", "mean_abs_vy_error"):
            values[column] = _nan_if_none(values[column])
        return cls(controller=controller, seed=seed, **values)


# Columns read from a nested metric: (its key, the entry).
_NESTED = {"mpc_median_ms": ("mpc_time_ms", "median"), "mpc_p90_ms": ("mpc_time_ms", "p90"),
           "share_at_nominal_step_frequency": ("step_frequency", "share_at_nominal"),
           "max_step_frequency_during_push": ("step_frequency", "max_during_push")}


def _nan_if_none(value: float | None) -> float:
    # Without an MPC tick the errors are NaN, which the episode's JSON holds as null.
    return float("nan") if value is None else value


def controller_configs(evaluation: EvaluationConfig, overrides: list[str]) -> dict[str, Config]:
    """One full config per entry of ``evaluation.controllers``. A ``controller.*`` override applies to each
    controller that has the setting (``controller.num_samples`` to the sampling ones, say); one that no
    listed controller has is refused."""
    parsed = OverridesParser.create().parse_overrides(overrides)
    if any(o.key_or_group == "controller" for o in parsed):
        raise ConfigError("controller: an evaluation takes its controllers from controllers=[a,b,...]")
    controller_overrides = [o for o in parsed if o.key_or_group.startswith("controller.")]
    shared = {f.name: getattr(evaluation, f.name) for f in dataclasses.fields(Config)}
    configs, used = {}, set()
    for name in evaluation.controllers:
        try:
            schema = type(load_config([f"controller={name}"]).controller)
        except MissingConfigException as error:  # its message lists the controller configs there are
            raise ConfigError(f"controllers: {error}") from None
        mine = [o.input_line for o in controller_overrides
                if has_setting(schema, o.key_or_group.removeprefix("controller."))]
        used.update(mine)
        configs[name] = Config(**{**shared, "controller": load_config([f"controller={name}", *mine]).controller})
    unused = [o.input_line for o in controller_overrides if o.input_line not in used]
    if unused:
        raise ConfigError(f"{unused[0].split('=')[0]}: none of the controllers {evaluation.controllers} has "
                          "this setting")
    return configs


def check_folder(out_dir: Path, configs: dict[str, Config]) -> None:
    """Record each controller's config; refuse to resume into a folder made with another one."""
    folder = out_dir / "configs"
    folder.mkdir(parents=True, exist_ok=True)
    for name, cfg in configs.items():
        path = folder / f"{name}.yaml"
        text = settings_yaml(cfg)
        if path.exists() and path.read_text() != text:
            raise ConfigError(
                f"{out_dir} holds episodes of '{name}' under another configuration ({path}); "
                "choose another hydra.run.dir or delete the folder")
        if not path.exists():
            write_text(path, text)


def pending_episodes(out_dir: Path, controllers: list[str], seeds: list[int],
                     rows: dict[tuple[str, int], EpisodeRow] | None = None) -> list[tuple[str, int]]:
    """(controller, seed) pairs without a finished episode file, seed by seed (controllers interleaved);
    ``rows``: what :func:`load_rows` read from the folder, if it was read already."""
    finished = load_rows(out_dir, controllers, seeds) if rows is None else rows
    return [(c, s) for s in seeds for c in controllers if (c, s) not in finished]


def store_episode(out_dir: Path, output: EpisodeOutput) -> EpisodeRow:
    """Write an episode's ``.npz``, then its ``.json`` (whose presence marks it finished); its row."""
    path = episode_file(out_dir, output.controller, output.seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_npz(path.with_suffix(".npz"), **output.series)
    write_json(path, output.metrics)
    return EpisodeRow.from_metrics(output.controller, output.seed, output.metrics)


def load_rows(out_dir: Path, controllers: list[str], seeds: list[int]) -> dict[tuple[str, int], EpisodeRow]:
    """Rows of the finished episodes, by (controller, seed). An episode file that cannot be read as one
    (truncated, say) is named in a warning and left out: its episode runs again and replaces it."""
    rows = {}
    for s in seeds:
        for c in controllers:
            path = episode_file(out_dir, c, s)
            if not path.exists():
                continue
            try:
                rows[(c, s)] = EpisodeRow.from_metrics(c, s, json.loads(path.read_text()))
            except (ValueError, KeyError, TypeError) as error:  # JSONDecodeError and UnicodeDecodeError included
                log.warning("%s is not a finished episode (%s: %s); it will run again", path,
                            type(error).__name__, error)
    return rows


def summarize(rows: list[EpisodeRow], controllers: list[str]) -> dict[str, dict]:
    """Per controller: episodes, successes, success rate with its 95 % Wilson interval, mean cost, errors."""
    summary = {}
    for name in controllers:
        mine = [r for r in rows if r.controller == name]
        if not mine:
            continue
        successes = sum(bool(r.success) for r in mine)
        low, high = wilson_interval(successes, len(mine))
        costs = np.array([r.mean_cost for r in mine if r.mean_cost is not None], dtype=float)
        summary[name] = {
            "episodes": len(mine), "successes": successes, "success_rate": successes / len(mine),
            "success_rate_ci95": [low, high],
            # How long episodes lasted: tells controllers apart when few succeed.
            "mean_survived_s": float(np.mean([r.fall_time if r.fall_time is not None else r.duration
                                              for r in mine])),
            "mean_cost": float(costs.mean()) if len(costs) else None,
            "mean_cost_std": float(costs.std(ddof=1)) if len(costs) > 1 else None,
            "mean_abs_vx_error": float(np.mean([r.mean_abs_vx_error for r in mine])),
            "mean_abs_vy_error": float(np.mean([r.mean_abs_vy_error for r in mine])),
            "share_at_nominal_step_frequency": _mean_or_none(r.share_at_nominal_step_frequency for r in mine),
            "mpc_median_ms": float(np.median([r.mpc_median_ms for r in mine if r.mpc_median_ms is not None])),
            "fallbacks": int(sum(r.fallbacks for r in mine)),
            "friction_cone_violations": float(np.mean([r.friction_cone_violations for r in mine])),
            "wall_time_s": float(sum(r.wall_time for r in mine)),
            "settings": sorted({r.settings for r in mine if r.settings}),
            "code_versions": sorted({r.code_version for r in mine if r.code_version}),
            "identical_episodes": identical_episodes(mine),
        }
    return summary


def identical_episodes(rows: list[EpisodeRow]) -> int:
    """How many of ``rows`` repeat another's outcome to the digit (success, fall time, cost, errors): the
    seed then did not change the episode, and the rows are one result counted several times."""
    outcomes = {(r.success, r.fall_time, r.mean_cost, r.mean_abs_vx_error, r.mean_abs_vy_error) for r in rows}
    return len(rows) - len(outcomes)


def _mean_or_none(values: Iterable[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(np.asarray(present, dtype=float))) if present else None


def _or_dash(value: float | None, spec: str, scale: float = 1.0) -> str:
    return "-" if value is None else format(scale * value, spec)


# The columns of summary.md after the first (the controller): header, cell from the controller's summary.
MARKDOWN_COLUMNS: tuple[tuple[str, Callable[[dict], str]], ...] = (
    ("episodes", lambda s: str(s["episodes"])),
    ("success %", lambda s: f"{100 * s['success_rate']:.0f}"),
    ("95 % CI", lambda s: "-".join(f"{100 * bound:.0f}" for bound in s["success_rate_ci95"])),
    ("mean time up s", lambda s: f"{s['mean_survived_s']:.2f}"),
    ("mean cost", lambda s: _or_dash(s["mean_cost"], ".3f")),
    ("mean abs vx error m/s", lambda s: f"{s['mean_abs_vx_error']:.3f}"),
    ("mean abs vy error m/s", lambda s: f"{s['mean_abs_vy_error']:.3f}"),
    ("MPC median ms", lambda s: f"{s['mpc_median_ms']:.2f}"),
    ("fallbacks", lambda s: str(s["fallbacks"])),
    ("time at nominal step frequency %", lambda s: _or_dash(s["share_at_nominal_step_frequency"], ".1f", 100)),
)


def summary_markdown(summary: dict[str, dict]) -> str:
    def line(cells: list[str]) -> str:
        return "| " + " | ".join(cells) + " |"

    lines = [line(["controller", *(header for header, _ in MARKDOWN_COLUMNS)]),
             "|" + "---|" * (1 + len(MARKDOWN_COLUMNS))]
    lines += [line([name, *(cell(s) for _, cell in MARKDOWN_COLUMNS)]) for name, s in summary.items()]
    repeats = [f"{name}: {s['identical_episodes']} of {s['episodes']}" for name, s in summary.items()
               if s.get("identical_episodes")]
    if repeats:
        lines += ["", f"Episodes that repeat another's outcome exactly ({'; '.join(repeats)}): the scenario does not "
                  "vary with the seed for them, so they are not independent trials."]
    return "\n".join(lines) + "\n"


def write_tables(out_dir: Path, rows: list[EpisodeRow], controllers: list[str], extra: dict) -> dict[str, dict]:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=[f.name for f in dataclasses.fields(EpisodeRow)])
    writer.writeheader()
    writer.writerows(dataclasses.asdict(r) for r in rows)
    write_text(out_dir / "episodes.csv", buffer.getvalue())
    summary = summarize(rows, controllers)
    write_json(out_dir / "summary.json", {**extra, "controllers": summary})
    write_text(out_dir / "summary.md", summary_markdown(summary))
    return summary


def run_evaluation(evaluation: EvaluationConfig, overrides: list[str], out_dir: Path,
                   accepted: Callable[[], None] | None = None) -> dict[str, dict]:
    """Run the episodes ``out_dir`` lacks, rewriting its tables after each; returns the summary.

    ``accepted`` is called once the folder is known to fit this evaluation, before any episode runs.
    """
    configs = controller_configs(evaluation, overrides)
    check_folder(out_dir, configs)
    if accepted is not None:
        accepted()
    seeds = [evaluation.seed + i for i in range(evaluation.episodes)]
    rows = load_rows(out_dir, evaluation.controllers, seeds)
    todo = pending_episodes(out_dir, evaluation.controllers, seeds, rows)
    total = len(seeds) * len(configs)
    done = total - len(todo)
    if done:
        log.info("resuming: %d of %d episodes already in %s", done, total, out_dir)
    extra = {"scenario": evaluation.scenario.name, "random_wrench_bound": evaluation.scenario.random_wrench.bound,
             "terrain": {"kind": evaluation.terrain.kind, **dataclasses.asdict(evaluation.terrain)},
             "seeds": [seeds[0], seeds[-1]], "duration": evaluation.duration,
             "command": dataclasses.asdict(evaluation.command), "perception": dataclasses.asdict(evaluation.perception)}

    def write() -> dict[str, dict]:
        ordered = [rows[(c, s)] for s in seeds for c in evaluation.controllers if (c, s) in rows]
        return write_tables(out_dir, ordered, evaluation.controllers, extra)

    start = time.perf_counter()
    if evaluation.executor == "ray":
        # One CPU per task: torch runs one thread in each.
        configs = {name: dataclasses.replace(cfg, threads=1) for name, cfg in configs.items()}
        outputs = ray_episodes(configs, todo, evaluation.ray)
    else:
        workers = min(evaluation.workers, max(len(todo), 1))
        if workers > 1 and evaluation.threads == 0:
            threads = threads_per_worker(workers)
            configs = {name: dataclasses.replace(cfg, threads=threads) for name, cfg in configs.items()}
        outputs = local_episodes(configs, todo, workers)
    _consume((store_episode(out_dir, output) for output in outputs), rows, write, done, total, start)
    summary = write()
    if evaluation.plots:
        from quadsbs.experiments.figures import evaluation_figures

        evaluation_figures(out_dir, summary, seeds, evaluation.scenario)
    return summary


def threads_per_worker(workers: int) -> int:
    """Torch threads of each of ``workers`` parallel local episodes: they are each other's load by design,
    so the cores are shared out between them."""
    return max(1, (os.cpu_count() or 1) // workers)


def _consume(results: Iterable[EpisodeRow], rows: dict[tuple[str, int], EpisodeRow], write: Callable[[], object],
             done: int, total: int, start: float) -> None:
    """Log each finished episode and rewrite the tables with it; on a terminal, a progress bar with the
    successes so far of each controller and the time left."""
    with progress_bar(total, done, "episodes", unit="episode") as bar:
        bar.set_postfix_str(_successes(rows))
        for row in results:
            done += 1
            rows[(row.controller, row.seed)] = row
            status = "ok" if row.success else f"FELL at {row.fall_time:.2f} s"
            log.info("[%d/%d] %s seed %d: %s, mean cost %.3f, |vx err| %.3f (%.0f s elapsed)", done, total,
                     row.controller, row.seed, status, row.mean_cost or float("nan"), row.mean_abs_vx_error,
                     time.perf_counter() - start)
            write()
            bar.set_postfix_str(_successes(rows), refresh=False)
            bar.update()


def _save_hydra_files(out_dir: Path, dict_cfg: DictConfig) -> None:
    """What Hydra writes at a job's start (conf/evaluate.yaml turns that off), written only once the folder
    accepted this evaluation, so a refused one leaves the folder's record as it was."""
    hydra_cfg = HydraConfig.get()
    folder = out_dir / ".hydra"
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / "config.yaml", OmegaConf.to_yaml(dict_cfg))
    write_text(folder / "hydra.yaml", OmegaConf.to_yaml(OmegaConf.create({"hydra": hydra_cfg})))
    write_text(folder / "overrides.yaml", OmegaConf.to_yaml(list(hydra_cfg.overrides.task)))


def _successes(rows: dict[tuple[str, int], EpisodeRow]) -> str:
    """'convex_mpc 3/4 ok, naive 1/4 ok': successes of the finished episodes, by controller."""
    counts: dict[str, list[int]] = {}
    for row in rows.values():
        count = counts.setdefault(row.controller, [0, 0])
        count[0] += bool(row.success)
        count[1] += 1
    return ", ".join(f"{name} {ok}/{n} ok" for name, (ok, n) in counts.items())


@hydra.main(config_path="pkg://quadsbs.conf", config_name="evaluate", version_base=None)
def hydra_main(dict_cfg: DictConfig) -> None:
    try:
        evaluation = to_config(dict_cfg)
        assert isinstance(evaluation, EvaluationConfig)
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        summary = run_evaluation(evaluation, list(HydraConfig.get().overrides.task), out_dir,
                                 accepted=lambda: _save_hydra_files(out_dir, dict_cfg))
    except ConfigError as error:
        log.error("invalid configuration: %s", error)
        sys.exit(2)
    log.info("\n%s", summary_markdown(summary))
    log.info("outputs in %s", out_dir)


def main() -> None:
    """The command (``python -m``, the console script)."""
    run_with_upgraded_keys(hydra_main)


if __name__ == "__main__":
    main()
