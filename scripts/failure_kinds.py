"""Why the episodes of evaluations fell: ``python scripts/failure_kinds.py FOLDER [FOLDER ...] [--out kinds.json]``.

For each evaluation folder (``quadsbs.evaluate``'s output: ``episodes/<controller>/seed_N.json|npz``), each
controller: the falls counted by kind, from the episode's ``fall_reason`` and, where its time series has
them, the last 0.3 s of the plan before the fall:

- ``trip: <part>``: a body other than a foot touched the ground (a thigh, a calf, a hip, the trunk);
- ``tip-over, feet planted`` / ``tip-over in a swing``: roll or pitch beyond 60 degrees, with all four
  feet in the plan's stance over the last 0.3 s or not;
- ``collapse``: the trunk under 40 % of its height; ``diverged``: the simulation did;
- beside each: whether the plan's forces rode the friction cone (a stance force's tangential part at 95 %
  or more of ``controller.model.friction_coefficient`` times its normal part) on most ticks of that last
  0.3 s; and, for comparison, on what share of all ticks the surviving episodes' plans rode it.

Prints a table per folder and writes JSON; ``--plot`` also draws, per folder, when the falls happened
against the wrench's magnitude at that moment (``falls.png`` beside the JSON).
"""

from __future__ import annotations

import argparse
import collections
import json
import re
from pathlib import Path

import numpy as np
import yaml

_WINDOW = 0.3  # [s] before the fall: the plan that led to it
_RIDING = 0.95  # of the friction cone's bound
_MOSTLY = 0.5  # of the window's ticks: a fall "on the cone" (survivors ride it on some ticks too: their share is given)


def kind(reason: str) -> str:
    if match := re.search(r"body '(\w+)' touched the ground", reason):
        part = match.group(1).lower()
        return "trip: " + next((p for p in ("thigh", "calf", "hip", "trunk", "base") if p in part), part)
    if "beyond 60 deg" in reason:
        return "tip-over"
    if "base height" in reason:
        return "collapse"
    if "unstable" in reason:
        return "diverged"
    return reason


def episode_kind(metrics: dict, series: dict | None, mu: float) -> tuple[str, bool | None]:
    """The fall's kind and whether the plan rode the friction cone before it (None: no forces logged)."""
    what = kind(metrics["fall_reason"])
    if series is None or "forces" not in series:
        return what, None
    t = series["time"]
    last = t >= t[-1] - _WINDOW
    contact, forces = series["contact"][last], series["forces"][last]
    if what == "tip-over":
        what += ", feet planted" if contact.all() else " in a swing"
    return what, bool(cone_share(forces, contact, mu) >= _MOSTLY)


def cone_share(forces: np.ndarray, contact: np.ndarray, mu: float) -> float:
    """The share of ticks on which some stance force of the plan rides the friction cone."""
    tangential = np.linalg.norm(forces[..., :2], axis=-1)
    riding = (tangential >= _RIDING * mu * forces[..., 2]) & contact & (forces[..., 2] > 1.0)
    return float(riding.any(axis=-1).mean()) if len(riding) else 0.0


def folder_kinds(folder: Path) -> dict:
    result = {}
    for directory in sorted((folder / "episodes").iterdir()):
        controller = directory.name
        config = folder / "configs" / f"{controller}.yaml"
        model = yaml.safe_load(config.read_text())["controller"]["model"] if config.exists() else {}
        mu = model.get("friction_coefficient", 0.5)
        counts, riding, logged = collections.Counter(), collections.Counter(), collections.Counter()
        falls, episodes = [], 0
        survivors_on_cone = []
        for path in sorted(directory.glob("seed_*.json")):
            metrics = json.loads(path.read_text())
            episodes += 1
            npz = path.with_suffix(".npz")
            series = dict(np.load(npz)) if npz.exists() else None
            if not metrics.get("fell"):
                if series is not None and "forces" in series:
                    survivors_on_cone.append(cone_share(series["forces"], series["contact"], mu))
                continue
            what, rode = episode_kind(metrics, series, mu)
            counts[what] += 1
            riding[what] += bool(rode)
            logged[what] += rode is not None
            wrench = None if series is None else series["disturbance"][-1]
            falls.append({"seed": int(path.stem.split("_")[1]), "kind": what, "time": metrics["sim_time"],
                          "rode_cone": rode,
                          "force": None if wrench is None else float(np.linalg.norm(wrench[:3])),
                          "torque": None if wrench is None else float(np.linalg.norm(wrench[3:]))})
        result[controller] = {"episodes": episodes, "falls": len(falls), "kinds": dict(counts.most_common()),
                              "rode_cone": dict(riding), "with_forces": dict(logged),
                              "survivors_on_cone": float(np.mean(survivors_on_cone)) if survivors_on_cone else None,
                              "each": falls}
    return result


def plot(folder: Path, kinds: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for controller, found in kinds.items():
        falls = [f for f in found["each"] if f["force"] is not None]
        for ax, key in zip(axes, ("force", "torque"), strict=True):
            ax.scatter([f["time"] for f in falls], [f[key] for f in falls], label=controller, s=18)
    for ax, unit in zip(axes, ("|force| N", "|torque| N m"), strict=True):
        ax.set_xlabel("fall time s")
        ax.set_ylabel(f"wrench at the fall, {unit}")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"where the falls happen: {folder.name}")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path("failure_kinds.json"))
    parser.add_argument("--plot", action="store_true")
    args = parser.parse_args()
    everything = {}
    for folder in args.folders:
        kinds = everything[str(folder)] = folder_kinds(folder)
        print(f"{folder}:")
        for controller, found in kinds.items():
            parts = ", ".join(f"{k} {n}" + (f" ({found['rode_cone'][k]} of {found['with_forces'][k]} on the cone)"
                                                 if found["with_forces"][k] else "")
                              for k, n in found["kinds"].items())
            base = found["survivors_on_cone"]
            print(f"  {controller}: {found['falls']} of {found['episodes']} fell: {parts or '-'}"
                  + ("" if base is None else f"; survivors' plans on the cone {100 * base:.0f} % of ticks"))
        if args.plot:
            plot(folder, kinds, args.out.with_name(f"falls_{folder.name}.png"))
    args.out.write_text(json.dumps(everything, indent=1))


if __name__ == "__main__":
    main()
