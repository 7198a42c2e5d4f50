"""The headline results, regenerated from their data: ``python -m quadsbs.report [run | tables | check | verify]``.

The manifest (``docs/results/manifest.yaml``) names each headline experiment (its overrides, controllers and
seeds, and the seeds' role) and each table built from them. ``run [NAME ...] [--workers N]`` runs what is
missing through ``quadsbs.evaluate`` (resuming: an interrupted run goes on where it stopped) under
``outputs/report/<name>/``, copies its ``episodes.csv`` and summaries to ``docs/results/report/<name>/``,
and writes the tables; ``run --at COMMIT`` does so in a clean worktree of that commit (a table's data then
comes from one code version even while this checkout has changes, and a half-run table goes on at its
commit). ``tables`` writes the tables from the data alone; ``check`` (``--check``) writes
nothing and fails on a table in the docs that differs from what its data gives, or on data that mixes code
versions or settings, so a number in the docs is always one that the committed data says (CI runs it).
``verify [NAME ...] [--episodes N]`` reruns the first N seeds of each experiment on today's code, as ``run``
ran them, and fails on an episode that ends otherwise than its committed row says, to the last digit, or has
no row: whether the data still says what today's code does.

A table lives in each of its files between ``<!-- report:NAME -->`` and ``<!-- /report:NAME -->``; a cell is
successes / episodes with the 95 % Wilson interval, episodes that repeat another's outcome exactly counted
once (and flagged), since a seed that did not change the episode is no independent trial.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from quadsbs.evaluate import threads_per_worker
from quadsbs.experiments.metrics import wilson_interval
from quadsbs.files import write_text

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = Path("docs/results/manifest.yaml")
DATA = Path("docs/results/report")
WORK = Path("outputs/report")
_SUMMARIES = ("episodes.csv", "summary.json", "summary.md")


class ReportError(ValueError):
    pass


@dataclass(frozen=True)
class Experiment:
    name: str
    overrides: list[str]
    controllers: list[str]
    seeds: list[int]
    role: str  # of the seeds: "report" (nothing chosen on them) or "development"


@dataclass(frozen=True)
class Table:
    """Cells of (experiment, controller): experiments as columns and controllers as rows, or the other way."""

    name: str
    files: list[str]
    experiments: dict[str, str]  # label (column header or row name) -> experiment
    controllers: list[str]
    experiments_as_rows: bool = False


def load_manifest(root: Path = ROOT) -> tuple[dict[str, Experiment], dict[str, Table]]:
    path = root / MANIFEST
    if not path.exists():
        raise ReportError(f"no manifest at {path}: run the report from a checkout of quadsbs")
    raw = yaml.safe_load(path.read_text())
    seeds = {name: (s["start"], s["count"], s["role"]) for name, s in raw["seeds"].items()}
    experiments = {}
    for name, e in raw["experiments"].items():
        if e["seeds"] not in seeds:
            raise ReportError(f"experiment {name}: unknown seeds {e['seeds']!r}; the manifest names {sorted(seeds)}")
        start, count, role = seeds[e["seeds"]]
        experiments[name] = Experiment(name, list(e["overrides"]), list(e["controllers"]),
                                       list(range(start, start + count)), role)
    tables = {}
    for name, t in raw["tables"].items():
        by_row = isinstance(t["rows"], dict)  # rows: experiments by label; columns: controllers
        tables[name] = Table(name, list(t["files"]), dict(t["rows"] if by_row else t["columns"]),
                             list(t["columns"] if by_row else t["rows"]), by_row)
    for table in tables.values():
        unknown = sorted(set(table.experiments.values()) - set(experiments))
        if unknown:
            raise ReportError(f"table {table.name}: unknown experiments {unknown}")
    return experiments, tables


def read_rows(experiment: Experiment, root: Path = ROOT) -> list[dict[str, str]]:
    """The experiment's episodes from its committed data (empty without data)."""
    path = root / DATA / experiment.name / "episodes.csv"
    return _read_episodes(path) if path.exists() else []


def _read_episodes(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def missing(experiment: Experiment, rows: list[dict[str, str]]) -> list[tuple[str, int]]:
    """(controller, seed) pairs the experiment's ``rows`` (``read_rows``) lack."""
    have = {(r["controller"], int(r["seed"])) for r in rows}
    return [(c, s) for s in experiment.seeds for c in experiment.controllers if (c, s) not in have]


_OUTCOME = ("success", "fall_time", "mean_cost", "mean_abs_vx_error", "mean_abs_vy_error")


def _outcome(row: dict[str, str]) -> tuple:
    return tuple(row[k] for k in _OUTCOME)


def cell(rows: list[dict[str, str]], controller: str, seeds: list[int]) -> tuple[str, set[str]]:
    """The table's cell for ``controller`` on ``seeds`` and the code versions behind it."""
    mine = [r for r in rows if r["controller"] == controller and int(r["seed"]) in seeds]
    if not mine:
        return "-", set()
    settings = {r["settings"] for r in mine}
    if len(settings) > 1:
        raise ReportError(f"{controller}: episodes under {len(settings)} settings digests {sorted(settings)}: "
                          "a table never mixes settings")
    distinct = {_outcome(r): r for r in mine}.values()  # a repeated outcome counted once
    successes = sum(r["success"] == "True" for r in distinct)
    low, high = wilson_interval(successes, len(distinct))
    text = f"{successes}/{len(distinct)} ({100 * low:.0f}-{100 * high:.0f} %)"
    if len(distinct) < len(mine):
        text += f" [{len(mine)} episodes, {len(mine) - len(distinct)} repeating another]"
    return text, {r["code_version"] for r in mine}


def render(table: Table, experiments: dict[str, Experiment], root: Path = ROOT) -> str:
    """The table's markdown, with the seeds, the code version and the command that reproduces it."""
    used = [experiments[name] for name in table.experiments.values()]
    versions: set[str] = set()
    cells: dict[tuple[str, str], str] = {}
    lacking = 0
    for label, name in table.experiments.items():
        experiment, rows = experiments[name], read_rows(experiments[name], root)
        lacking += len(missing(experiment, rows))
        for controller in table.controllers:
            text, found = cell(rows, controller, experiment.seeds)
            cells[label, controller] = text if controller in experiment.controllers else "-"
            versions |= found
    if table.experiments_as_rows:
        header, lines = ["", *table.controllers], [[label, *(cells[label, c] for c in table.controllers)]
                                                   for label in table.experiments]
    else:
        header, lines = ["controller", *table.experiments], [[c, *(cells[label, c] for label in table.experiments)]
                                                             for c in table.controllers]
    text = ["| " + " | ".join(header) + " |", "|---|" + "---|" * (len(header) - 1)]
    text += ["| " + " | ".join(line) + " |" for line in lines]
    if len(versions) > 1:
        raise ReportError(f"table {table.name}: its data comes from {len(versions)} code versions "
                          f"{sorted(versions)}: rerun it (python -m quadsbs.report run ...)")
    dirty = [v for v in versions if v.endswith(".dirty") or not v]
    if dirty:
        raise ReportError(f"table {table.name}: data from uncommitted code ({dirty}): rerun on a commit")
    seeds = sorted({(e.seeds[0], e.seeds[-1], e.role) for e in used})
    seed_text = "; ".join(f"seeds {a}-{b} ({role})" for a, b, role in seeds)
    text += ["", f"Data: {seed_text}, code {', '.join(sorted(versions)) or 'none yet'}"
             + (f", {lacking} episodes still to run" if lacking else "")
             + f"; `python -m quadsbs.report run {' '.join(table.experiments.values())}`."]
    return "\n".join(text)


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- report:{name} -->", f"<!-- /report:{name} -->"


def replaced(text: str, name: str, body: str, path: Path) -> str:
    begin, end = _markers(name)
    if text.count(begin) != 1 or text.count(end) != 1:
        raise ReportError(f"{path}: needs one {begin} and one {end} around table {name}")
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    return f"{head}{begin}\n{body}\n{end}{tail}"


def write_tables(root: Path = ROOT, check: bool = False) -> list[str]:
    """Write every table into its files, or with ``check`` list the files whose table differs from its data."""
    experiments, tables = load_manifest(root)
    differ = []
    for table in tables.values():
        body = render(table, experiments, root)
        for name in table.files:
            path = root / name
            text = path.read_text()
            new = replaced(text, table.name, body, path)
            if new != text:
                differ.append(f"{name}: table {table.name}")
                if not check:
                    write_text(path, new)
    return differ


def chosen(names: list[str], root: Path = ROOT) -> list[Experiment]:
    """The named experiments of the manifest (all of them for none), an unknown name refused listing them."""
    experiments, _ = load_manifest(root)
    unknown = sorted(set(names) - set(experiments))
    if unknown:
        raise ReportError(f"unknown experiments {unknown}; the manifest names {sorted(experiments)}")
    return [experiments[n] for n in names] or list(experiments.values())


def _evaluate(experiment: Experiment, seeds: list[int], workers: int, work: Path, *extra: str) -> None:
    """``quadsbs.evaluate`` of the experiment's controllers on ``seeds`` (consecutive) into ``work``."""
    command = [sys.executable, "-m", "quadsbs.evaluate", *experiment.overrides,
               f"controllers=[{','.join(experiment.controllers)}]", f"seed={seeds[0]}", f"episodes={len(seeds)}",
               f"workers={workers}", *extra, f"hydra.run.dir={work}"]
    print(" ".join(command), flush=True)
    subprocess.run(command, check=True)


def run(names: list[str], workers: int, root: Path = ROOT) -> None:
    """Run the missing episodes of the named experiments (all by default) and copy their data."""
    for experiment in chosen(names, root):
        lacking = missing(experiment, read_rows(experiment, root))
        print(f"{experiment.name}: {len(lacking)} of {len(experiment.seeds) * len(experiment.controllers)} "
              "episodes to run", flush=True)
        if not lacking:
            continue
        work = root / WORK / experiment.name
        _evaluate(experiment, experiment.seeds, workers, work)
        (root / DATA / experiment.name).mkdir(parents=True, exist_ok=True)
        for name in _SUMMARIES:
            shutil.copy2(work / name, root / DATA / experiment.name / name)


def verify(names: list[str], episodes: int, workers: int, root: Path = ROOT) -> list[str]:
    """Rerun the first ``episodes`` seeds of the named experiments (by default every one with data), every
    controller, on today's code under ``outputs/report/verify/``, with the torch threads ``run``'s parallel
    episodes had on this machine, and compare each episode's outcome with its committed row to the last digit:
    the episodes that end otherwise or have no committed row, each with what differs."""
    if episodes < 1:
        raise ReportError(f"--episodes must be positive (got {episodes})")
    # as evaluate shares the cores out between run's parallel episodes (one episode alone would take them all)
    threads = [f"threads={threads_per_worker(workers)}"] if workers > 1 else []
    differ = []
    experiments = chosen(names, root)
    for experiment in experiments if names else [e for e in experiments if read_rows(e, root)]:
        recorded = {(r["controller"], int(r["seed"])): r for r in read_rows(experiment, root)}
        work = root / WORK / "verify" / experiment.name
        shutil.rmtree(work, ignore_errors=True)  # today's episodes, not a resumed earlier verify's
        _evaluate(experiment, experiment.seeds[:episodes], workers, work, *threads, "plots=false")
        for row in _read_episodes(work / "episodes.csv"):
            old = recorded.get((row["controller"], int(row["seed"])))
            found = "no committed row" if old is None else ", ".join(
                f"{k} {old[k] or '-'} in the data, {row[k] or '-'} today" for k in _OUTCOME if old[k] != row[k])
            line = f"{experiment.name} {row['controller']} seed {row['seed']}: {found or 'the same'}"
            if old is not None:  # a settings digest hashes the configs' text: a renamed key changes it too
                line += (f" (data: code {old['code_version']}, settings {old['settings']}; today: code "
                         f"{row['code_version']}, settings {row['settings']})")
            print(line, flush=True)
            if found:
                differ.append(line)
    return differ


def run_at(commit: str, names: list[str], workers: int, root: Path = ROOT) -> None:
    """``run`` in a clean worktree of ``commit``, so that every episode records that commit whatever the
    state of this checkout: the worktree (``outputs/report/at-<commit>``, kept, so that an interrupted run
    resumes there) starts from this checkout's data of the named experiments and hands their data back."""
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=10", "--verify", f"{commit}^{{commit}}"],
                             capture_output=True, text=True, check=True).stdout.strip()
    except subprocess.CalledProcessError:
        raise ReportError(f"--at {commit}: not a commit of {root}") from None
    experiments = [e.name for e in chosen(names, root)]
    tree = root / WORK / f"at-{sha}"
    if not tree.exists():
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", str(tree), sha], check=True)
    link = tree / "quadsbs" / "conf"  # commits before the package found its own conf/ read it through this
    if not link.exists():
        link.symlink_to("../conf")
    for name in experiments:
        if (root / DATA / name).is_dir():
            shutil.copytree(root / DATA / name, tree / DATA / name, dirs_exist_ok=True)
    print(f"running at {sha} in {tree}", flush=True)
    done = subprocess.run([sys.executable, "-m", "quadsbs.report", "run", *names, "--workers", str(workers)],
                          cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)})
    for name in experiments:  # what finished, also when a later experiment failed
        if (tree / DATA / name).is_dir():
            shutil.copytree(tree / DATA / name, root / DATA / name, dirs_exist_ok=True)
    if done.returncode != 0:
        raise ReportError(f"the run at {sha} failed (exit {done.returncode}); what finished is copied back")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", nargs="?", default="tables", choices=("run", "tables", "check", "verify"))
    parser.add_argument("names", nargs="*", help="experiments to run or verify (default: run, every one with "
                        "episodes missing; verify, every one with data)")
    parser.add_argument("--episodes", type=int, default=2, help="verify: the first this many seeds of each")
    parser.add_argument("--check", action="store_true", help="the same as the action check")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--at", default="", help="run: in a clean worktree of this commit (HEAD: the last commit, "
                        "whatever this checkout's changes), its data copied back here")
    args = parser.parse_intermixed_args(argv)  # run --at HEAD NAME ...: options before the names too
    try:
        if args.action == "verify":
            ended_otherwise = verify(args.names, args.episodes, args.workers)
        elif args.action == "run" and args.at:
            run_at(args.at, args.names, args.workers)
        elif args.action == "run":
            run(args.names, args.workers)
        differ = [] if args.action == "verify" else write_tables(check=args.check or args.action == "check")
    except (ReportError, subprocess.CalledProcessError) as error:
        sys.exit(f"quadsbs.report: {error}")
    if args.action == "verify":
        if ended_otherwise:
            sys.exit("quadsbs.report verify: episodes that today's code ends otherwise than the data says:\n  "
                     + "\n  ".join(ended_otherwise))
        print("every episode verified ended as its committed row says")
    elif args.check or args.action == "check":
        if differ:
            sys.exit("quadsbs.report --check: tables differ from their data (python -m quadsbs.report tables "
                     "rewrites them):\n  " + "\n  ".join(differ))
        print("every table matches its data")
    else:
        print("\n".join(f"wrote {d}" for d in differ) or "every table already matched its data")

if __name__ == "__main__":
    main()
