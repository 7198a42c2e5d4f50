"""How many threads torch computes with: a fixed number, or the cores other processes leave free.

A robot's computer also runs estimation, drivers and logging. When one of those takes a core, a tick
split over every core waits at each of its parallel loops for the thread that lost its core, and the
slowest ticks grow many times over; one thread fewer does not (docs/architecture.md). The automatic
policy (``threads=0``) reads, every ``interval`` seconds, how much CPU time the cores this process may
run on spent busy and subtracts this process's own; a core counts as taken once other processes used
more than ``TAKEN`` of one. Linux only (``/proc/stat``); elsewhere torch keeps its own default.
"""

from __future__ import annotations

import logging
import math
import os
import time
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


def free_cores(cores: int, other: float) -> int:
    """Cores left to the tick when other processes use ``other`` cores' worth of CPU time: at least one."""
    return max(1, cores - max(0, math.ceil(other - TAKEN)))


class ThreadPolicy:
    """Sets torch's intra-op threads: ``threads`` of them, or with 0 the cores other processes leave free,
    re-read at most every ``interval`` seconds by :meth:`update` (call it before each tick)."""

    def __init__(self, threads: int = 0, interval: float = 0.5, stat: Path = _PROC_STAT):
        if threads < 0:
            raise ValueError(f"threads must be non-negative (0: automatic), got {threads}")
        self.fixed, self.interval, self.stat = threads, interval, stat
        self.cores = allowed_cores()
        self.automatic = threads == 0 and busy_seconds(self.cores, stat) is not None
        if threads == 0 and not self.automatic:
            log.info("no %s: torch keeps its %d threads", stat, torch.get_num_threads())
        # Automatic never goes above torch's own count (its default leaves hyperthreads out).
        self.most = min(len(self.cores), torch.get_num_threads())
        self.threads = threads or self.most
        self.other_cores = 0.0  # other processes' load over the last interval, in cores
        self._last: tuple[float, float, float] | None = None  # (wall, busy, own CPU) seconds
        torch.set_num_threads(self.threads)

    def update(self) -> int:
        """The thread count for the next tick (set in torch when it changes)."""
        if not self.automatic:
            return self.threads
        now = time.monotonic()
        if self._last is not None and now - self._last[0] < self.interval:
            return self.threads
        sample = (now, busy_seconds(self.cores, self.stat), time.process_time())
        if self._last is not None and sample[1] is not None:
            wall, busy, own = (new - old for new, old in zip(sample, self._last, strict=True))
            self.other_cores = max(0.0, busy - own) / wall
            threads = min(self.most, free_cores(len(self.cores), self.other_cores))
            if threads != self.threads:
                torch.set_num_threads(threads)
                self.threads = threads
        self._last = sample
        return self.threads
