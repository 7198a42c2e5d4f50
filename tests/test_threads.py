"""The thread policy: fixed counts, the arithmetic of free cores, and the automatic policy under a real
competing process."""

import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from quadsbs.threads import ThreadPolicy, allowed_cores, busy_seconds, free_cores

SPIN = "while True: pass"


def _another_programs_spinner() -> int:
    """The pid of a busy process that is not this one's descendant (started through a shell that exits): the
    policy counts this process's children as its own."""
    shell = subprocess.run(["sh", "-c", f"{sys.executable} -c '{SPIN}' >/dev/null 2>&1 & echo $!"],
                           capture_output=True, text=True, check=True)
    return int(shell.stdout)


@pytest.fixture(autouse=True)
def _keep_torch_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def test_free_cores_leave_at_least_one_and_ignore_a_trickle():
    assert free_cores(2, 0.0) == 2 and free_cores(2, 0.15) == 2  # background noise takes no core
    assert free_cores(2, 0.5) == 1 and free_cores(2, 1.0) == 1 and free_cores(2, 3.0) == 1
    assert free_cores(8, 2.1) == 6 and free_cores(8, 2.3) == 5


def test_a_fixed_count_is_set_and_kept():
    policy = ThreadPolicy(1)
    assert not policy.automatic and policy.update() == 1 and torch.get_num_threads() == 1
    with pytest.raises(ValueError, match="threads"):
        ThreadPolicy(-1)


def test_busy_time_grows_with_work_and_is_none_without_proc_stat(tmp_path):
    first = busy_seconds(allowed_cores())
    if first is None:
        pytest.skip("no /proc/stat")
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:
        pass
    assert busy_seconds(allowed_cores()) >= first + 0.2
    assert busy_seconds([0], stat=tmp_path / "missing") is None
    assert not ThreadPolicy(0, stat=tmp_path / "missing").automatic


@pytest.mark.serial  # another worker's test would be more load
@pytest.mark.skipif(min(len(allowed_cores()), torch.get_num_threads()) < 2 or busy_seconds(allowed_cores()) is None,
                    reason="needs two cores for torch and /proc/stat")
def test_automatic_policy_gives_a_core_to_a_busy_process_and_takes_it_back():
    policy = ThreadPolicy(0, interval=0.4)
    assert policy.automatic and policy.threads == policy.most

    def run(seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            policy.update()
            torch.ones(64).sum()  # a light tick
            time.sleep(0.01)

    spinner = _another_programs_spinner()
    try:
        run(1.3)
        expected = min(policy.most, len(allowed_cores()) - 1)
        assert policy.threads == expected and torch.get_num_threads() == expected
        loaded = policy.other_cores
        assert loaded > 0.7  # the spinning process, about one core
    finally:
        os.kill(spinner, signal.SIGKILL)
    run(1.3)
    assert policy.other_cores < loaded - 0.5


def test_the_warm_up_runs_one_tick_at_the_current_level():
    policy = ThreadPolicy(0)
    if not policy.automatic:
        pytest.skip("no /proc/stat")
    assert policy.levels[0] == policy.most and policy.levels[-1] == 1
    assert list(policy.levels) == sorted(set(policy.levels), reverse=True) and len(policy.levels) <= 3
    seen = []
    tick = lambda: seen.append((torch.get_num_threads(), policy.update()))  # noqa: E731
    policy.warm_up(tick)
    assert len(seen) == 1 and seen[0][0] == seen[0][1] in policy.levels  # held, whatever update would say
    assert torch.get_num_threads() == policy.threads


@pytest.mark.serial
def test_this_processs_own_children_are_not_another_programs_load():
    """A compile helper (a child process) busy while this process waits for it (``wait_until_compiled``):
    its CPU time is this process's own, so the first ticks after the wait get every core (the benchmark's
    100 ticks, 0.15 s, all ran in that first window and, when the child counted as load, on 1 thread)."""
    torch.set_num_threads(len(allowed_cores()))  # an earlier test may have left torch at one thread
    policy = ThreadPolicy(0, interval=0.25)
    if not policy.automatic or policy.most < 2:
        pytest.skip("needs /proc and two cores")
    policy.update()
    busy = "import time\nend = time.time() + 0.8\nwhile time.time() < end: pass"
    subprocess.run([sys.executable, "-c", busy], check=True)  # this process idle meanwhile, its child busy
    assert policy.update() == policy.most, (policy.other_cores, _busiest())
    assert policy.other_cores < 0.2, _busiest()


def _busiest() -> str:
    """The processes using the CPU now, for a failure's message: which other program was busy."""
    return subprocess.run(["ps", "-eo", "pid,ppid,ni,pcpu,etime,args", "--sort=-pcpu"], capture_output=True,
                          text=True).stdout[:1500]
