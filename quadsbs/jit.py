"""Kernels of the torque-rate path compiled with numba (the estimator's filter step, the legs' torques and joint
targets): at 500 Hz, NumPy's cost per call on 3 x 3 and 18 x 18 blocks was most of their time.

Each kernel does the arithmetic NumPy did before, in the same order, so that simulated episodes give the floats
the report tables were made with. Compiling takes seconds, so :func:`prepare` does it where the owning object is
built, not at a torque loop's first tick; numba caches the machine code on disk (``cache=True``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from time import perf_counter
from typing import Any

log = logging.getLogger("quadsbs")


def prepare(name: str, kernel: Any, example: Callable[[], tuple]) -> None:
    """Compile ``kernel`` (a numba dispatcher) for the argument types of ``example()``, or load it from numba's
    cache, once per process, saying so. ``example`` must give the types the caller passes at run time: another
    type compiles again, seconds into a running loop (the tests count the signatures)."""
    if kernel.signatures:
        return
    log.info("%s: loading its compiled kernel (numba; the first run on a machine compiles it, 5-15 s)", name)
    start = perf_counter()
    kernel(*example())
    log.info("%s: ready in %.1f s", name, perf_counter() - start)
