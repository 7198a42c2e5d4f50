"""Figures of one episode (PNG), each written atomically."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadsbs.constants import LEG_NAMES  # noqa: E402
from quadsbs.experiments.episode import EpisodeLog  # noqa: E402
from quadsbs.files import atomic_write  # noqa: E402


def save_figure(fig: plt.Figure, path: Path) -> None:
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110), suffix=".png")  # .png: savefig goes by it
    finally:
        plt.close(fig)


def plot_episode(log: EpisodeLog, out_dir: Path, title: str, nominal_height: float,
                 push: tuple[float, float] | None = None, nominal_frequency: float | None = None) -> list[Path]:
    """Velocity, height and orientation, forces and contacts; with ``nominal_frequency`` (gait
    adaptation) also the step frequency, and with the observer its estimate. ``push`` (start, end)
    shades when the disturbance acts. Returns the files written."""
    a = log.arrays()
    if len(a["time"]) == 0:
        return []
    figures = {"velocity.png": lambda: velocity_figure(a, title),
               "height_orientation.png": lambda: height_orientation_figure(a, title, nominal_height),
               "forces_contacts.png": lambda: forces_contacts_figure(a, title)}
    if nominal_frequency is not None:
        figures["step_frequency.png"] = lambda: step_frequency_figure(a, title, nominal_frequency, push)
    if np.isfinite(a["wrench_estimate"]).any():
        figures["disturbance_estimate.png"] = lambda: disturbance_estimate_figure(a, title)
    for name, figure in figures.items():  # one open figure at a time
        save_figure(figure(), out_dir / name)
    return [out_dir / name for name in figures]


def velocity_figure(a: dict[str, np.ndarray], title: str) -> plt.Figure:
    t = a["time"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, i, label in zip(axes, range(3), ("vx [m/s]", "vy [m/s]", "yaw rate [rad/s]"), strict=True):
        ax.plot(t, a["base_velocity_yaw"][:, i], label="measured")
        ax.plot(t, a["command"][:, i], "--", label="command")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title(f"{title}: base velocity (yaw frame) vs command")
    axes[-1].set_xlabel("time [s]")
    return fig


def height_orientation_figure(a: dict[str, np.ndarray], title: str, nominal_height: float) -> plt.Figure:
    t = a["time"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    axes[0].plot(t, a["base_position"][:, 2], label="base height")
    axes[0].axhline(nominal_height, color="k", ls="--", lw=1, label="nominal")
    axes[0].set_ylabel("height [m]")
    axes[0].legend(loc="lower right")
    for i, name in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(t, np.rad2deg(a["euler"][:, i]), label=name)
    axes[1].set_ylabel("angle [deg]")
    axes[1].legend(loc="upper right")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{title}: height and orientation")
    return fig


def forces_contacts_figure(a: dict[str, np.ndarray], title: str) -> plt.Figure:
    t = a["time"]
    fig, axes = plt.subplots(5, 1, figsize=(9, 9), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1, 1, 1, 0.8]})
    for leg, name in enumerate(LEG_NAMES):
        for i, comp in enumerate("xyz"):
            axes[leg].plot(t, a["forces"][:, leg, i], label=f"f{comp}")
        axes[leg].set_ylabel(f"{name} [N]")
        axes[leg].grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncol=3)
    axes[0].set_title(f"{title}: ground reaction forces (world) and contact schedule")
    contact = a["contact"].astype(float)
    axes[4].imshow(contact.T, aspect="auto", interpolation="nearest", cmap="Greys",
                   extent=(t[0], t[-1], 3.5, -0.5))
    axes[4].set_yticks(range(4), LEG_NAMES)
    axes[4].set_xlabel("time [s] (black: stance)")
    return fig


def step_frequency_figure(a: dict[str, np.ndarray], title: str, nominal_frequency: float,
                          push: tuple[float, float] | None) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.step(a["time"], a["step_frequency"], where="post", label="step frequency")
    ax.axhline(nominal_frequency, color="k", ls="--", lw=1, label="nominal")
    if push is not None:
        ax.axvspan(*push, color="tab:red", alpha=0.15, label="push")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("step frequency [Hz]")
    ax.set_title(f"{title}: step-frequency adaptation")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return fig


def disturbance_estimate_figure(a: dict[str, np.ndarray], title: str) -> plt.Figure:
    t = a["time"]
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    labels = ("fx [N]", "fy [N]", "fz [N]", "tx [N m]", "ty [N m]", "tz [N m]")
    for i, label in enumerate(labels):
        ax = axes[i % 3, i // 3]
        ax.plot(t, a["disturbance"][:, i], color="k", lw=1.5, label="applied")
        ax.plot(t, a["wrench_estimate"][:, i], color="C3", lw=1, label="observer estimate")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{title}: external wrench on the base (world) and its estimate")
    fig.tight_layout()
    return fig
