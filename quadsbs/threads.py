"""How many threads torch computes with: a fixed number, or the cores other processes leave free.

A robot's computer also runs estimation, drivers and logging. When one of those takes a core, a tick
split over every core waits at each of its parallel loops for the thread that lost its core, and the
slowest ticks grow many times over; one thread fewer does not (docs/architecture.md). The automatic
policy (``threads=0``) reads, every ``interval`` seconds, how much CPU time the cores this process may
run on spent busy and subtracts this process's own and its descendants' (its kernel compile helper, the
compiler that helper runs: they are not another program's load); a core counts as taken once other
processes used more than ``TAKEN`` of one. Linux only (``/proc``); elsewhere torch keeps its own default.

The automatic policy chooses among a few ``levels`` (every core, one fewer, one). The sampler's
compiled kernels read OpenMP's thread count when they run (inductor's dynamic threads), so every level
uses the same compiled code.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

log = logging.getLogger(__name__)

TAKEN = 0.2  # cores' worth of other processes' CPU time that takes one core away from the tick
_PROC_STAT = Path("/proc/stat")
_BUSY_FIELDS = (0, 1, 2, 5, 6, 7)  # user, nice, system, irq, softirq, steal (idle and iowait are free)


def allowed_cores() -> list[int]:
    """The CPUs this process may run on (its affinity mask; all of them where there is none)."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def busy_seconds(cores: list[int], stat: Path = _PROC_STAT) -> float | None:
    """CPU seconds the given cores have spent busy since boot, from ``/proc/stat``; None without it."""
    try:
        lines = stat.read_text().splitlines()
    except OSError:
        return None
    wanted = {f"cpu{core}" for core in cores}
    ticks = sum(sum(int(fields[1 + i]) for i in _BUSY_FIELDS)
                for fields in (line.split() for line in lines) if fields and fields[0] in wanted)
    return ticks / os.sysconf("SC_CLK_TCK")


def _stat_seconds(pid: int | str) -> tuple[float, float]:
    """(own, reaped children's) CPU seconds of a process, all its threads, from ``/proc/<pid>/stat``; zeros
    when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
    except OSError:
        return 0.0, 0.0
    ticks = os.sysconf("SC_CLK_TCK")  # utime, stime, cutime, cstime: fields 14-17 of stat
    return (int(fields[11]) + int(fields[12])) / ticks, (int(fields[13]) + int(fields[14])) / ticks


def _children(pid: int | str) -> list[str]:
    """A process's living child processes, from ``/proc/<pid>/task/*/children``."""
    pids = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return pids
    for task in tasks:
        try:
            with open(f"/proc/{pid}/task/{task}/children") as f:
                pids += f.read().split()
        except OSError:
            continue
    return pids


def process_seconds(pid: int | str = "self") -> float:
    """CPU seconds a process has spent, all its threads, not its children (0 where there is no ``/proc``)."""
    return _stat_seconds(pid)[0]


def tree_seconds(pid: int | str = "self") -> float:
    """CPU seconds a process and all its descendants have spent, living and reaped: continuous while a child
    exits (its time moves into its parent's reaped children's)."""
    total, pending = 0.0, [pid]
    while pending:
        current = pending.pop()
        own, reaped = _stat_seconds(current)
        total += own + reaped
        pending += _children(current)
    return total


def free_cores(cores: int, other: float) -> int:
    """Cores left to the tick when other processes use ``other`` cores' worth of CPU time: at least one."""
    return max(1, cores - max(0, math.ceil(other - TAKEN)))


class ThreadPolicy:
    """Sets torch's intra-op threads: ``threads`` of them, or with 0 the cores other processes leave free,
    re-read at most every ``interval`` seconds by :meth:`update` (call it before each tick)."""

    def __init__(self, threads: int = 0, interval: float = 0.25, stat: Path = _PROC_STAT):
        if threads < 0:
            raise ValueError(f"threads must be non-negative (0: automatic), got {threads}")
        self.interval, self.stat = interval, stat
        self.cores = allowed_cores()
        self.automatic = threads == 0 and busy_seconds(self.cores, stat) is not None
        if threads == 0 and not self.automatic:
            log.info("no %s: torch keeps its %d threads", stat, torch.get_num_threads())
        # Automatic never goes above torch's own count (its default leaves hyperthreads out).
        self.most = min(len(self.cores), torch.get_num_threads())
        self.levels = (tuple(sorted({self.most, max(1, self.most - 1), 1}, reverse=True)) if self.automatic
                       else (threads or torch.get_num_threads(),))
        self.threads = self.levels[0]
        self._held: int | None = None  # a count :meth:`_holding` runs with
        self.other_cores = 0.0  # other processes' load over the last interval, in cores
        self._last: tuple[float, float, float] | None = None  # (wall, busy, own CPU) seconds
        torch.set_num_threads(self.threads)

    def update(self) -> int:
        """The thread count for the next tick (set in torch when it changes)."""
        if self._held is not None:
            return self._held
        if self.automatic:
            now = time.monotonic()
            if self._last is None or now - self._last[0] >= self.interval:
                self._measure(now)
        return self.threads

    def restart(self, settle: float = 0.2) -> int:
        """Decide afresh from ``settle`` seconds of this process idle (after a warm-up, whose compile
        workers count as other processes), so that the first ticks already run with the right count."""
        if self.automatic:
            self._last = None
            self._measure(time.monotonic())
            time.sleep(settle)
            self._measure(time.monotonic())
        return self.threads

    def _measure(self, now: float) -> None:
        """Close the window that began at the last measurement: other processes' load, and the count."""
        sample = (now, busy_seconds(self.cores, self.stat), tree_seconds())
        if self._last is not None and sample[1] is not None and self._last[1] is not None:
            wall, busy, own = (new - old for new, old in zip(sample, self._last, strict=True))
            self.other_cores = max(0.0, busy - own) / wall
            free = free_cores(len(self.cores), self.other_cores)
            threads = max((level for level in self.levels if level <= free), default=self.levels[-1])
            if threads != self.threads:
                torch.set_num_threads(threads)
                self.threads = threads
        self._last = sample

    def warm_up(self, tick: Callable[[], object]) -> None:
        """Run ``tick`` once at the current count, whatever :meth:`update` would say, then :meth:`restart`."""
        with self._holding(self.threads):
            tick()
        self.restart()

    @contextmanager
    def _holding(self, threads: int) -> Iterator[None]:
        """Run the block with ``threads`` threads, whatever :meth:`update` would choose, then set back."""
        torch.set_num_threads(threads)
        self._held = threads
        try:
            yield
        finally:
            self._held = None
            torch.set_num_threads(self.threads)
