"""Figures of an evaluation (many episodes, several controllers), read back from its episode files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from quadsbs.experiments.episode import episode_file
from quadsbs.experiments.plots import plt, save_figure
from quadsbs.sim.disturbances import ScenarioConfig, push_interval


def _series(out_dir: Path, controller: str, seeds: list[int]) -> list[dict[str, np.ndarray]]:
    series = []
    for seed in seeds:
        path = episode_file(out_dir, controller, seed, ".npz")
        if path.exists():
            with np.load(path) as data:
                series.append(dict(data))
    return series


def evaluation_figures(out_dir: Path, summary: dict[str, dict], seeds: list[int],
                       scenario: ScenarioConfig) -> list[Path]:
    """Controller-time and tracking-error box plots over all ticks of all episodes, success rates (from
    an evaluation's ``summary``), and with a scheduled push the base path and step frequency of the first
    episode."""
    data = {c: _series(out_dir, c, seeds) for c in summary}
    data = {c: s for c, s in data.items() if s}
    if not data:
        return []
    names = list(data)
    paths = []
    bound = scenario.random_wrench.bound
    label = scenario.name + (f" (random wrenches +-{bound:g} N, N m)" if bound > 0 else "")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    times = [1e3 * np.concatenate([s["mpc_time"] for s in data[c]]) for c in names]
    axes[0].boxplot(times, showfliers=False)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("controller time per call [ms]")
    errors = [np.concatenate([np.linalg.norm(s["base_velocity_yaw"][:, :2] - s["command"][:, :2], axis=1)
                              for s in data[c]]) for c in names]
    axes[1].boxplot(errors, showfliers=False)
    axes[1].set_ylabel("|v_xy - command| [m/s]")
    for ax in axes:
        ax.set_xticks(range(1, len(names) + 1), names, rotation=15)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{label}: every MPC tick of {max(len(v) for v in data.values())} episodes "
                 "(boxes: quartiles, whiskers: 1.5 IQR)")
    fig.tight_layout()
    paths.append(out_dir / "timing_tracking_boxplots.png")
    save_figure(fig, paths[-1])

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for i, c in enumerate(names):
        rate, (low, high) = summary[c]["success_rate"], summary[c]["success_rate_ci95"]
        ax.bar(i, 100 * rate, color=f"C{i}")
        ax.errorbar(i, 100 * rate, yerr=[[100 * (rate - low)], [100 * (high - rate)]], color="k", capsize=6)
        ax.text(i, 2, f"{summary[c]['successes']}/{summary[c]['episodes']}", ha="center")
    ax.set_xticks(range(len(names)), names, rotation=15)
    ax.set_ylabel("success rate [%] (95 % Wilson interval)")
    ax.set_ylim(0, 105)
    ax.set_title(label)
    fig.tight_layout()
    paths.append(out_dir / "success_rate.png")
    save_figure(fig, paths[-1])

    push = push_interval(scenario, seeds[0])
    if push is not None:
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for i, c in enumerate(names):
            s = data[c][0]
            axes[0].plot(s["time"], s["base_position"][:, 1] - s["base_position"][0, 1], color=f"C{i}", label=c)
            axes[1].plot(s["time"], s["step_frequency"], color=f"C{i}", label=c)
        for ax in axes:
            ax.axvspan(*push, color="0.85", label="push")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("base lateral displacement [m]")
        axes[0].legend(loc="upper left")
        axes[1].set_ylabel("step frequency [Hz]")
        axes[1].set_xlabel("time [s]")
        axes[0].set_title(f"{scenario.name}, seed {seeds[0]} (the paper's Fig. 4)")
        fig.tight_layout()
        paths.append(out_dir / "push_com_step_frequency.png")
        save_figure(fig, paths[-1])
    return paths


def success_against(evaluations: list[Path], path: Path, key: str = "random_wrench_bound",
                    label: str = "random wrench bound [N, N m]") -> Path:
    """Success rate (with 95 % Wilson intervals) against a difficulty, one line per controller, from the
    ``summary.json`` of several evaluations (a ``--multirun`` over the bound, or over ``terrain.angle``:
    ``key`` is the summary's dotted entry, ``random_wrench_bound`` or ``terrain.angle``, say)."""
    points: dict[str, list[tuple[float, float, float, float]]] = {}
    for folder in evaluations:
        summary = json.loads((Path(folder) / "summary.json").read_text())
        value = summary
        for part in key.split("."):
            value = value[part]
        for name, s in summary["controllers"].items():
            low, high = s["success_rate_ci95"]
            points.setdefault(name, []).append((float(value), s["success_rate"], low, high))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (name, rows) in enumerate(sorted(points.items())):
        bound, rate, low, high = np.array(sorted(rows)).T
        ax.plot(bound, 100 * rate, "o-", color=f"C{i}", label=name)
        ax.fill_between(bound, 100 * low, 100 * high, color=f"C{i}", alpha=0.15)
    ax.set_xlabel(label)
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)
    return path
