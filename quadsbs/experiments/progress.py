"""Progress bars for long work (evaluations, benchmarks) on a terminal; plain log lines everywhere else.

On a terminal the bar sits below the log lines (they are written through tqdm, so they do not break
it); when stderr is not a terminal (a file, CI, a Hydra sweep's job log) there is no bar and the log
lines are what they were.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
from collections.abc import Iterator

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm


@contextlib.contextmanager
def progress_bar(total: int, done: int = 0, description: str = "", unit: str = "it") -> Iterator[tqdm]:
    """A bar of ``total`` items, ``done`` of them finished before it starts (the ETA counts only the rest)."""
    terminal = sys.stderr.isatty()
    with tqdm(total=total, initial=done, desc=description, unit=unit, disable=not terminal, dynamic_ncols=True,
              file=sys.stderr) as bar:
        if not terminal:
            yield bar
            return
        with logging_redirect_tqdm(loggers=[logging.getLogger()]):
            yield bar


def process_age() -> float | None:
    """Seconds since this process started (Linux: ``/proc/self/stat``), so that a log can say how long a
    user waited, imports included; None elsewhere."""
    try:
        started = int(open("/proc/self/stat").read().rsplit(")", 1)[1].split()[19])  # field 22, in clock ticks
    except (OSError, IndexError, ValueError):
        return None
    return time.clock_gettime(time.CLOCK_BOOTTIME) - started / os.sysconf("SC_CLK_TCK")
