"""quadsbs installs and runs without the checkout: the wheel carries the configs, the console commands work."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def test_the_package_list_names_every_package():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "quadsbs").rglob("*.py")}
    assert listed == found | {"quadsbs.conf"}


@pytest.mark.slow
@pytest.mark.parametrize("command", ["quadsbs-run", "quadsbs-evaluate", "quadsbs-tune"])
def test_the_console_commands_find_the_configs_outside_the_checkout(tmp_path, command):
    run = subprocess.run([str(BIN / command), "robot=go2", "--cfg", "job"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "name: go2" in run.stdout


@pytest.mark.slow
def test_another_checkout_on_the_python_path_composes_its_own_configs(tmp_path):
    """A worktree run with PYTHONPATH (the report's way of running a commit) reads its conf/, not the one
    the editable install maps quadsbs.conf to: the code version its episodes record is its configs' too."""
    copy = tmp_path / "checkout"
    for name in ("quadsbs", "conf"):
        shutil.copytree(ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", copy)
    stairs = copy / "conf" / "terrain" / "stairs.yaml"
    stairs.write_text(stairs.read_text().replace("name: stairs", "name: stairs_of_the_copy"))
    run = subprocess.run([str(BIN / "python"), "-m", "quadsbs.run", "terrain=stairs", "--cfg", "job"], cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(copy)}, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "name: stairs_of_the_copy" in run.stdout


def test_the_bench_command_runs():
    run = subprocess.run([str(BIN / "quadsbs-bench"), "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and "--controllers" in run.stdout


@pytest.mark.slow
def test_a_wheel_installs_into_a_fresh_venv_and_runs_an_episode_outside_the_checkout(tmp_path):
    """Build the wheel, install it into a fresh venv and run 1 s from elsewhere. The venv sees this one's
    dependencies (its site added by a .pth file) instead of installing them again: CI's own install is the
    README's from scratch, and ``pip check`` holds the wheel's requirements to them."""
    if shutil.which("git") is None:
        pytest.skip("git is needed to copy the tracked files")

    def check(*args: str, cwd: Path = tmp_path) -> str:
        run = subprocess.run(list(args), cwd=cwd, capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, f"{' '.join(args)}:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
        return run.stdout

    # From a copy of the files git would commit: nothing built or cached in the checkout gets in, and the
    # build leaves nothing there.
    source = tmp_path / "source"
    source.mkdir()
    files = check("git", "ls-files", "-z", "--cached", "--others", "--exclude-standard", cwd=ROOT).split("\0")
    for name in filter(None, files):
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    check(sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(tmp_path / "dist"),
          str(source))
    wheel = next((tmp_path / "dist").glob("quadsbs-*.whl"))
    venv = tmp_path / "venv"
    check(sys.executable, "-m", "venv", "--without-pip", str(venv))  # pip and setuptools: ours, as the rest
    python = str(venv / "bin" / "python")
    theirs = Path(check(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip())
    ours = Path(sysconfig.get_paths()["purelib"])
    # Our site with its .pth files (pinocchio's path is one); the editable quadsbs's finder comes after the
    # venv's own site-packages, where the wheel goes: the import below checks that the wheel is what runs.
    (theirs / "dependencies.pth").write_text(f"import site; site.addsitedir({str(ours)!r})\n")
    check(python, "-m", "pip", "install", "--quiet", "--no-deps", str(wheel))
    check(python, "-m", "pip", "check")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    location = check(python, "-c", "import quadsbs; print(quadsbs.__file__)", cwd=elsewhere)
    assert Path(location.strip()).is_relative_to(venv)
    check(str(venv / "bin" / "quadsbs-run"), "robot=go2", "duration=1", "plots=false", "hydra.run.dir=out",
          cwd=elsewhere)
    metrics = json.loads((elsewhere / "out" / "metrics.json").read_text())
    assert metrics["fell"] is False and metrics["sim_time"] > 0.99


def test_the_docs_stay_small_and_hold_no_time_series():
    """docs/ in git under 8 MB, no per-episode .npz (evaluations write them beside their JSON, out of git),
    results.md a page one reads."""
    root = Path(__file__).resolve().parents[1]
    listed = subprocess.run(["git", "ls-files", "-z", "docs"], cwd=root, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    files = [root / name for name in listed.stdout.split("\0") if name]
    assert not [f for f in files if f.suffix == ".npz"]
    assert sum(f.stat().st_size for f in files if f.exists()) <= 8e6
    assert len((root / "docs" / "results.md").read_text().splitlines()) <= 600  # the topics have pages of their own
