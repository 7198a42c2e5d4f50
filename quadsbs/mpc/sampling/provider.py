"""Eager or compiled: which of the sampler's heavy functions serve a tick.

With ``solve.compile=true`` the first tick starts a helper's ahead-of-time compile (``compiled.py``) and
the ticks run the eager functions until compiled ones are loaded; each switch happens between two ticks,
function by function (the rollout as a loop over the horizon first, unrolled last). A compiled function that
fails sends the sampler back to the eager ones for good. The planner asks only for ``functions``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar

from quadsbs.mpc.sampling.compiled import BackgroundCompile, KernelSpec

log = logging.getLogger(__name__)
T = TypeVar("T")


class SamplerFunctions(NamedTuple):
    """The tick's heavy functions, eager or compiled ahead of time (``compiled.py``); same arguments."""

    draw: Callable  # (key, like (K_s,), means (S, D), stds (S, D) | None, step frequency ()) -> samples, frequencies
    score: Callable  # (params (D, K), frequencies (K,) | None, *batch tensors) -> (K,) costs
    solution_forces: Callable  # (mean (D,), step frequency (), *batch tensors) -> (N, 4, 3)
    normal_equations: Callable | None  # (means (S, D), contact, *batch tensors) -> (S, D, D), (S, D)


class KernelProvider:
    """The functions a tick runs: ``eager`` ones, or with ``compile`` the helper's as they are loaded."""

    def __init__(self, eager: SamplerFunctions, compile: bool):
        self.eager = eager
        self.functions = eager
        self.compile = compile
        self.background: BackgroundCompile | None = None
        self.compiled_after: float | None = None  # [s] from the first tick until compiled functions served
        self.eager_ticks = 0  # ticks run eagerly while the compiled functions were being built
        self._served: set[str] = set()  # the package names of the compiled functions in use
        self._last_tick = 0.0  # [s] for the switch's log line

    @property
    def pending(self) -> bool:
        """Whether compiled functions may still come."""
        return self.compile and (self.background is None or not self.background.finished)

    def _adopt(self, functions: dict[str, Callable] | None) -> list[str]:
        """Serve the next ticks with the compiled ``functions`` (by name) when there are new ones: the
        unrolled rollout where it is there, else the loop; the eager function where none is compiled yet.
        The package names this switch added (none: no switch)."""
        if functions is None:
            return []
        added = sorted(set(functions) - self._served)
        self._served = set(functions)
        compiled = {**functions, "score": functions.get("score_unrolled", functions.get("score"))}
        self.functions = SamplerFunctions(*(compiled.get(name) or eager
                                            for name, eager in self.eager._asdict().items()))
        if self.compiled_after is None:
            self.compiled_after = time.perf_counter() - self.background.started
        return added

    def poll(self, spec: Callable[[Any], KernelSpec], batch: Any) -> list[str]:
        """Start the compile of ``spec(batch)`` (the first time) and take what has been loaded since; the
        package names this switched to."""
        if self.background is None:
            self.background = BackgroundCompile(spec(batch))
        return self._adopt(self.background.poll())

    def wait(self) -> None:
        """Block until every compiled function serves (after a first tick has started their compile)."""
        if self.background is not None and not self.background.finished:
            self.background.wait(self._adopt)
            if self.functions is not self.eager:
                log.info("compiled sampling kernels ready %.1f s after the first tick",
                         time.perf_counter() - self.background.started)

    def tick(self, run: Callable[[Any], T], spec: Callable[[Any], KernelSpec], batch: Any) -> T:
        """``run(batch)``, one tick by the functions in use, after taking any newly compiled ones
        (``spec(batch)``: the compile's recipe, built at the first tick); a compiled function's failure runs
        it again eagerly."""
        last_tick = self._last_tick
        switched = self.poll(spec, batch) if self.pending else []
        start = time.perf_counter()
        try:
            result = run(batch)
        except Exception:
            if self.functions is self.eager:
                raise
            log.exception("a compiled sampling function failed: back to the eager ones")
            self.functions, self.background.failed = self.eager, True
            start = time.perf_counter()
            result = run(batch)
        self._last_tick = time.perf_counter() - start
        if self.compile and self.functions is self.eager:
            self.eager_ticks += 1
        elif switched:
            change = (f"tick {1e3 * last_tick:.1f} -> {1e3 * self._last_tick:.1f} ms" if self.eager_ticks
                      else f"loaded from the cache, first tick {1e3 * self._last_tick:.1f} ms")
            log.info("compiled sampling kernels in use %.1f s after the first tick (%s%s); %s",
                     time.perf_counter() - self.background.started, ", ".join(switched),
                     "" if self.background.finished else "; more to come", change)
        return result
