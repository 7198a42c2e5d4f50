"""The compile helper's program: rebuild the planner of a ``KernelSpec``, export each of its heavy functions
with ``torch.export`` (the sample count dynamic) and compile it with AOTInductor into the spec's package
folder, one package at a time, in the cache's queue (``compiled.py`` keeps the cache and loads the packages;
the planner starts this program as a process of its own, so neither module imports the other's).
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import logging
import os
import pickle
import shutil
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

from quadsbs.mpc.sampling.compiled import DONE, NICENESS, QUEUE, HelperState, KernelSpec, cache_root, package_paths
from quadsbs.mpc.sampling.planner import SamplingMPC

log = logging.getLogger(__name__)

# Inductor fuses at most this many nodes into one kernel (its default, 64, cut the rollout into several
# loops that passed every intermediate through memory).
_MAX_FUSION_SIZE = 4096


def compile_options() -> dict[str, object]:
    """Inductor's options: fusion without the default size limit, and OpenMP's thread count read at run
    time, so that one library serves every thread count the thread policy picks."""
    return {"max_fusion_size": _MAX_FUSION_SIZE, "cpp.dynamic_threads": True}


def _plan_loop_buffers_in_their_graph() -> None:
    """Mend torch 2.13's C++ wrapper for the loop over the horizon: it plans the buffers of a loop body
    against the outer graph's list of fused-away buffers, so the body allocated some thirty unused (K,)
    buffers each step (docs/architecture.md). The same planning, with each line planned in its own graph."""
    from torch._inductor import config
    from torch._inductor.codegen import wrapper
    from torch._inductor.virtualized import V

    def memory_plan_reuse(self) -> None:
        out_names = V.graph._get_output_names(self.get_graph_outputs())
        while (self.lines and isinstance(self.lines[-1], wrapper.MemoryPlanningLine)
               and self.lines[-1].node.name not in out_names):
            self.lines.pop()  # pointless, as in torch's own
        states, graphs, peaks = [wrapper.MemoryPlanningState()], [V.graph], []
        for i, line in enumerate(self.lines):
            if isinstance(line, wrapper.MemoryPlanningLine):
                with V.set_graph_handler(graphs[-1]):
                    self.lines[i] = line.plan(states[-1])
            elif isinstance(line, wrapper.EnterSubgraphLine):
                states.append(wrapper.MemoryPlanningState())
                graphs.append(line.graph)
                if config.allow_buffer_reuse:
                    peaks.append(self.estimate_peak)
                    with V.set_graph_handler(line.graph):
                        self.estimate_peak = wrapper.EfficientPeakEstimate()
            elif isinstance(line, wrapper.ExitSubgraphLine):
                states.pop()
                graphs.pop()
                if config.allow_buffer_reuse:
                    self.estimate_peak = peaks.pop()

    if torch.__version__.startswith("2.13."):  # the version this mends (a later one may differ)
        wrapper.PythonWrapperCodegen.memory_plan_reuse = memory_plan_reuse


class _Exported(torch.nn.Module):
    """A function as the module ``torch.export`` takes."""

    def __init__(self, function: Callable):
        super().__init__()
        self.function = function

    def forward(self, *args):
        return self.function(*args)


def _dynamic_shapes(examples: tuple, count: int):
    """The sample count as one dynamic dimension of every argument that has it (None where none has)."""

    def shapes(value):
        if isinstance(value, torch.Tensor):
            # Dim.AUTO: export works out what the code assumes about the count and checks it at run time.
            return {dim: torch.export.Dim.AUTO for dim, size in enumerate(value.shape) if size == count} or None
        return None

    found = tuple(shapes(value) for value in examples)
    return {"args": found} if any(found) else None


def ensure_packages(spec: KernelSpec, state: HelperState | None = None) -> Path:
    """The cached package folder of ``spec``, each missing package compiled here first, in order (waiting
    for another process that is compiling the same key, then for the cache's queue: one compile at a time);
    each appears in the folder by one rename. ``state``: where a helper says what it does."""
    final, partial, lock_path = package_paths(spec.key())
    with open(lock_path, "w") as lock, open(cache_root() / QUEUE, "w") as queue:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (final / DONE).is_file():
            return final
        if state is not None:
            state.write("queued")
        fcntl.flock(queue, fcntl.LOCK_EX)  # released with the file, however this ends
        final.mkdir(exist_ok=True)
        partial.mkdir(exist_ok=True)
        cfg = dataclasses.replace(spec.cfg, solve=dataclasses.replace(spec.cfg.solve, compile=False))
        mpc = SamplingMPC(cfg, spec.mass, spec.body_inertia, spec.optimizer, device=spec.device, dtype=spec.dtype)
        functions, device, timings = mpc.compiled_functions(), torch.device(spec.device), {}
        _plan_loop_buffers_in_their_graph()
        for name, examples in spec.examples.items():
            if (final / f"{name}.pt2").is_file():
                continue
            if state is not None:
                state.write("compiling", name)
            start = time.perf_counter()
            args = tuple(v.to(device) if isinstance(v, torch.Tensor) else v for v in examples)
            program = torch.export.export(_Exported(functions[name]), args,
                                          dynamic_shapes=_dynamic_shapes(args, spec.count), strict=False)
            traced = time.perf_counter()
            torch._inductor.aoti_compile_and_package(program, package_path=str(partial / f"{name}.pt2"),
                                                     inductor_configs=compile_options())
            (partial / f"{name}.pt2").rename(final / f"{name}.pt2")  # atomic: a reader sees all of it or none
            timings[name] = {"export_s": traced - start, "compile_s": time.perf_counter() - traced,
                             "nodes": len(program.graph.nodes)}
            log.info("compiled %s: export %.1f s, AOTInductor %.1f s, %d nodes", name, traced - start,
                     timings[name]["compile_s"], timings[name]["nodes"])
        (final / DONE).write_text(json.dumps({"timings": timings, "torch": torch.__version__}, indent=1))
        shutil.rmtree(partial, ignore_errors=True)
    return final


def main() -> None:
    """The helper process: ``python -c "$_HELPER" REQUEST.pkl`` (``compiled._HELPER``)."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    os.nice(NICENESS)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # cancelled: the state file goes, the lock frees
    with open(sys.argv[1], "rb") as file:
        spec = pickle.load(file)
    state = HelperState(spec.key(), spec)
    start = time.perf_counter()
    try:
        folder = ensure_packages(spec, state)
    finally:
        state.remove()
    log.info("packages ready in %s after %.1f s", folder, time.perf_counter() - start)

