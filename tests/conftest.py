import fcntl
import os
from functools import cache
from pathlib import Path

import pytest

from quadsbs.config import Config, load_config
from quadsbs.mpc.sampling import SamplingConfig
from quadsbs.robots.description import RobotModel, load_robot


@cache
def _robot(name: str) -> RobotModel:
    return load_robot(load_config([f"robot={name}"]).robot)


@pytest.fixture
def robot_named():
    return _robot


@pytest.fixture
def config():
    def make(*overrides: str) -> Config:
        # Tests run the eager path (the reference) unless they ask for torch.compile: compiling a new
        # shape costs about 30 s.
        cfg = load_config(list(overrides))
        if isinstance(cfg.controller, SamplingConfig) and not any(o.startswith("controller.solve.compile=")
                                                                  for o in overrides):
            cfg = load_config([*overrides, "controller.solve.compile=false"])
        return cfg

    return make


@pytest.fixture(autouse=True)
def _exclusive_when_serial(request, tmp_path_factory):
    """Under pytest-xdist (the suite's default, ``-n auto``), a test marked ``serial`` (real-time loops,
    load measurements) runs while no other worker runs a test: every test holds a shared lock on a file all
    workers see, a serial test the exclusive one. A turnstile before it keeps the other worker from taking
    the shared lock again and again while a serial test waits."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        yield
        return
    folder = Path(tmp_path_factory.getbasetemp()).parent  # the run's, shared by its workers
    serial = request.node.get_closest_marker("serial") is not None
    with open(folder / "serial.lock", "a") as lock, open(folder / "serial.turnstile", "a") as turnstile:
        fcntl.flock(turnstile, fcntl.LOCK_EX)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX if serial else fcntl.LOCK_SH)
        finally:
            fcntl.flock(turnstile, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


# The modules of a minute or more (closed loops in subprocesses), handed out first after test_compiled so that
# the last modules are short ones and neither worker waits long for the other at the end.
_LONG_MODULES = ("test_ros.py", "test_unitree.py", "test_closed_loop.py", "test_evaluation.py", "test_packaging.py")


def pytest_collection_modifyitems(items):
    """test_compiled first: its cold compile (minutes, mostly in a helper at low priority) is the suite's
    longest test, and under pytest-xdist the other worker runs the rest beside it. Then the long modules,
    then the rest by name. Modules with serial tests last, their serial tests at their ends: a serial test
    waits for the other worker's test in progress, and at the suite's end that worker has less and less to do
    (and no compile helper of test_compiled's is left to load the machine)."""
    serial_modules = {item.path for item in items if item.get_closest_marker("serial")}

    def order(item) -> tuple[int, int, str, bool]:
        name = item.path.name
        group = 0 if name == "test_compiled.py" else 2 if item.path in serial_modules else 1
        rank = _LONG_MODULES.index(name) if name in _LONG_MODULES else len(_LONG_MODULES)
        return group, rank, name, item.get_closest_marker("serial") is not None

    items.sort(key=order)  # stable: a module's tests otherwise in their order
