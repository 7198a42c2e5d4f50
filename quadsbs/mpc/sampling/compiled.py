"""The sampler's heavy functions compiled ahead of time, by a helper process while the eager ones serve.

``torch.export`` traces each function (the draw, the rollout kernel, the solution's forces, the
Gauss-Newton normal equations) once, with the sample count as a dynamic dimension, and AOTInductor
compiles it into a package (``.pt2``, a shared library) that later processes load in seconds. Inductor's dynamic
threads keep one library for every thread count. The packages are cached on disk under a key of what
shapes the code (the controller's config less the sample count and the loop settings, mass, inertia,
device, dtype, torch's version and the source the graphs are traced from), so a new sample count, a second run, a
sweep's next job and an evaluation worker all load the same files.

Each package serves as soon as it is compiled: first the rollout as a loop over the horizon (a small
graph, the eager tick's largest part), then the draw and the solution's forces, then the rollout with the
horizon unrolled (minutes, and the fastest tick), which replaces the loop when it is there.

This module keeps the cache (keys, folders, the queue, the helpers' state files) and loads packages; the
helper's own program, which builds the planner and exports its functions, is ``export.py``. A helper
process, not a thread, compiles: tracing and code generation are Python that would hold the
interpreter lock and stall every eager tick meanwhile (docs/architecture.md). Helpers compile one at a
time per kernel cache (a queue: the cache's ``compile.lock``), at low priority (``nice`` 10), each
saying what it does in a state file beside its packages; ``python -m quadsbs.kernels`` lists, cancels
and prefills them.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import logging
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import torch
from torch.utils import _pytree as pytree

log = logging.getLogger(__name__)

_LOOP_SETTINGS = ("num_samples", "solve")  # not in the graphs
_SOURCES = ("mpc/sampling", "dynamics", "geometry.py", "constants.py")  # the code the graphs are traced from
_UNTRACED = ("mpc/sampling/compiled.py", "mpc/sampling/provider.py")  # caching, loading and choosing: no graph
_HELPER = "from quadsbs.mpc.sampling.export import main; main()"  # the helper process's program (export.py)
DONE = "done.json"  # written last: the folder holds every package
QUEUE = "compile.lock"  # held by the one helper of a cache that compiles; the others wait for it
NICENESS = 10  # a helper's: the ticks and benchmarks that run beside it come first


def cache_root() -> Path:
    """Where packages are kept: ``$QUADSBS_KERNEL_CACHE``, else ``~/.cache/quadsbs/kernels``."""
    return Path(os.environ.get("QUADSBS_KERNEL_CACHE", Path.home() / ".cache" / "quadsbs" / "kernels"))


def _source_digest() -> str:
    root = Path(__file__).resolve().parents[2]
    untraced = {root / name for name in _UNTRACED}
    digest = hashlib.sha256()
    for name in _SOURCES:
        path = root / name
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            if file not in untraced:
                digest.update(file.read_bytes())
    return digest.hexdigest()


class KernelSpec(NamedTuple):
    """What a helper process needs to rebuild the planner and export its functions."""

    cfg: Any  # the SamplingConfig subclass instance
    mass: float
    body_inertia: Any  # (3, 3) numpy
    optimizer: type  # the SamplingOptimizer subclass
    device: str
    dtype: str
    count: int  # the sample count of the examples: every dimension of that size is exported dynamic
    examples: dict[str, tuple]  # function name -> example arguments (CPU tensors), in the order of compiling

    def key(self) -> str:
        settings = {k: v for k, v in dataclasses.asdict(self.cfg).items() if k not in _LOOP_SETTINGS}
        text = json.dumps([type(self.cfg).__name__, settings, self.mass, self.body_inertia.tolist(), self.device,
                           self.dtype, torch.__version__, _source_digest(), sorted(self.examples)], sort_keys=True,
                          default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def package_paths(key: str) -> tuple[Path, Path, Path]:
    """The package folder of ``key``, the folder each package is built in, and the lock of whoever builds
    them."""
    root = cache_root()
    root.mkdir(parents=True, exist_ok=True)
    return root / key, root / f"{key}.partial", root / f"{key}.lock"


def describe(spec: KernelSpec) -> str:
    """What a spec's kernels are for, in a line: controller, horizon, device (one package: every sample count)."""
    return f"{spec.cfg.name}, horizon {spec.cfg.horizon}, {spec.device} {spec.dtype}"


class HelperState:
    """The state file of the helper that compiles one key (``<key>.helper.json``): its pid, what it is for,
    and whether it waits in the queue or compiles (which package, since when); removed when it ends."""

    def __init__(self, key: str, spec: KernelSpec):
        self.path = cache_root() / f"{key}.helper.json"
        self.fields = {"pid": os.getpid(), "key": key, "kernels": describe(spec), "started": time.time()}

    def write(self, state: str, package: str | None = None) -> None:
        partial = self.path.with_suffix(".partial")
        partial.write_text(json.dumps({**self.fields, "state": state, "package": package, "since": time.time()}))
        partial.replace(self.path)

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


def load_packages(folder: Path, names: list[str] | None = None) -> dict[str, Callable]:
    """The compiled functions in ``folder`` (those of ``names``; default: every one), by name."""
    from torch._inductor import aoti_load_package

    paths = sorted(folder.glob("*.pt2")) if names is None else [folder / f"{name}.pt2" for name in names]
    return {path.stem: CompiledFunction(aoti_load_package(str(path))) for path in paths}


class CompiledFunction:
    """A loaded package, called with the planner's flat arguments (tensors, and None for what a layout leaves
    out). torch's own call parses the package's argument and result specs from text and flattens the
    arguments on every call (docs/bench.md: as much as a 1,000-sample kernel's work); here the specs are read
    once and the tensors go to the library as they are.

    A compiled function reads its tensors with the strides of the examples it was exported with
    (contiguous); views (a sample row) are copied first."""

    def __init__(self, package: Any):
        self.package = package  # torch's AOTICompiledModel
        arguments, self._results = (pytree.treespec_loads(spec) for spec in package.loader.get_call_spec())
        positional, keywords = arguments.children()
        if keywords.num_leaves or not all(spec.is_leaf() or spec.type is type(None) for spec in positional.children()):
            raise TypeError(f"a sampler package takes flat arguments (tensors or None), not {arguments}")
        self._run, self._one = package.loader.boxed_run, self._results.is_leaf()

    def __call__(self, *args):
        results = self._run([a.contiguous() for a in args if isinstance(a, torch.Tensor)])
        return results[0] if self._one else pytree.tree_unflatten(results, self._results)


class BackgroundCompile:
    """The packages of one spec, for a caller that keeps its eager functions until :meth:`poll` returns
    compiled ones (more as each is compiled): compiled by a helper process unless the cache has them (or
    another process is compiling them: its lock is held), then loaded by a thread, since a first load in a
    process can spend seconds compiling inductor's instruction-set probes (a C++ compiler in a subprocess:
    the interpreter lock stays free for the ticks).

    The helper outlives this process if it has to (a short run's successor finds the packages).
    """

    def __init__(self, spec: KernelSpec):
        self.spec, self.key = spec, spec.key()
        self.folder, self.partial, self.lock_path = package_paths(self.key)
        self.log_path = self.folder.with_name(f"{self.key}.log")
        self._waiting_for_other = False  # told the log that another process compiles
        self.started = time.perf_counter()
        self.helper: subprocess.Popen | None = None
        self.failed = False
        self.functions: dict[str, Callable] = {}  # loaded so far, by name
        self._loader: threading.Thread | None = None
        if not (self.folder / DONE).is_file() and not self._compiling_elsewhere():
            self._start_helper()

    @property
    def finished(self) -> bool:
        """Whether nothing more will come: every package loaded and handed out by :meth:`poll`, or a failure."""
        return self.failed or (self._loader is None and len(self.functions) == len(self.spec.examples))

    def _compiling_elsewhere(self) -> bool:
        """Whether another process holds the lock of this key (it compiles the same packages)."""
        with open(self.lock_path, "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if not self._waiting_for_other:
                    log.info("another process is compiling these sampling kernels (%s); eager ticks meanwhile",
                             self.log_path)
                    self._waiting_for_other = True
                return True
            fcntl.flock(lock, fcntl.LOCK_UN)
        return False

    def _start_helper(self) -> None:
        request = self.folder.with_name(f"{self.key}.request.pkl")
        with open(request, "wb") as file:
            pickle.dump(self.spec, file)
        environment = {**os.environ, "OMP_NUM_THREADS": "1"}  # leave the other core to the eager ticks
        with open(self.log_path, "a") as output:
            self.helper = subprocess.Popen([sys.executable, "-c", _HELPER, str(request)],
                                           stdout=output, stderr=subprocess.STDOUT, env=environment)
        others = [fields for fields in helpers() if fields["key"] != self.key]
        log.info("compiling the sampling kernels ahead of time in a helper process (pid %d, log %s)%s",
                 self.helper.pid, self.log_path,
                 f", queued behind {len(others)} other compile(s) (python -m quadsbs.kernels status)" if others else "")

    def _load(self, names: list[str]) -> None:
        try:
            self.functions = {**self.functions, **load_packages(self.folder, names)}
        except Exception:
            log.exception("loading the compiled sampling kernels from %s failed", self.folder)
            self.failed = True

    def poll(self) -> dict[str, Callable] | None:
        """Every compiled function loaded so far, by name, when more have been loaded since the last call;
        else None."""
        if self._loader is not None:
            if self._loader.is_alive():
                return None
            self._loader = None
            return None if self.failed else self.functions
        if self.finished:
            return None
        new = [name for name in self.spec.examples
               if name not in self.functions and (self.folder / f"{name}.pt2").is_file()]
        if new:
            self._loader = threading.Thread(target=self._load, args=(new,), name="kernel-loader", daemon=True)
            self._loader.start()
        elif self.helper is not None and self.helper.poll() not in (None, 0):
            self.failed = True
            log.warning("the kernel compile failed (exit %s; see %s): the sampler keeps what it has (%s)",
                        self.helper.returncode, self.log_path, ", ".join(self.functions) or "eager")
        elif (self.helper is None or self.helper.poll() is not None) and not self._compiling_elsewhere():
            self._start_helper()  # whoever compiled stopped short of every package: compile the rest here
        return None

    def wait(self, serve: Callable[[dict[str, Callable]], object], report_every: float = 10.0) -> None:
        """Block until every package is loaded (or a failure), handing what :meth:`poll` returns to
        ``serve`` as it comes and saying how far the helper is."""
        last = time.perf_counter()
        while not self.finished:
            if (functions := self.poll()) is not None:
                serve(functions)
            time.sleep(0.1)
            if time.perf_counter() - last >= report_every:
                last = time.perf_counter()
                mine = [fields for fields in helpers() if fields["key"] == self.key]
                doing = (f"compiling {mine[0]['package']}" if mine and mine[0]["state"] == "compiling"
                         else "queued behind another compile" if mine else "waiting")
                log.info("  sampling kernels: %.0f s, %s, done: %s", last - self.started, doing,
                         ", ".join(sorted(path.stem for path in self.folder.glob("*.pt2"))) or "none yet")


def helpers() -> list[dict]:
    """The helpers of this kernel cache that are alive, oldest first: each state file's fields (pid, key,
    kernels, state ``queued`` or ``compiling``, package, since); a dead helper's file is removed."""
    found = []
    for path in cache_root().glob("*.helper.json"):
        try:
            fields = json.loads(path.read_text())
            os.kill(fields["pid"], 0)
        except ProcessLookupError:
            path.unlink(missing_ok=True)
            continue
        except (OSError, ValueError, KeyError):
            continue  # being replaced, or not ours to signal
        found.append(fields)
    return sorted(found, key=lambda fields: fields["started"])


def cancel_helpers() -> list[int]:
    """Stop every helper of this cache (SIGTERM); the pids stopped. What they finished stays cached."""
    stopped = []
    for fields in helpers():
        try:
            os.kill(fields["pid"], signal.SIGTERM)
            stopped.append(fields["pid"])
        except ProcessLookupError:
            pass
    return stopped


def cached() -> list[dict]:
    """The cache's entries: key, packages there, complete or not, bytes, and the compile timings."""
    entries = []
    for folder in sorted(path for path in cache_root().glob("*") if path.is_dir() and "." not in path.name):
        done = folder / DONE
        entries.append({"key": folder.name, "packages": sorted(path.stem for path in folder.glob("*.pt2")),
                        "complete": done.is_file(), "bytes": sum(f.stat().st_size for f in folder.rglob("*")),
                        "timings": json.loads(done.read_text())["timings"] if done.is_file() else {}})
    return entries
