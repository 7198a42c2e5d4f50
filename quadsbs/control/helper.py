"""The predictive controller in a helper process of its own, so that its solves and the torque loop do not
share Python's interpreter lock (``LocomotionController.solve_in_background(process=True)``).

One pipe and one request at a time, answered in order; the caller polls the pipe, so no thread of ours runs
in the torque loop's process (a ProcessPoolExecutor's feeder and manager threads woke there at every
solve and took the loop's CPU and its interpreter lock: docs/results_ros.md, "ROS 2 nodes").
"""

from __future__ import annotations

import multiprocessing
import pickle
import select
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np

from quadsbs.mpc.config import PredictiveConfig
from quadsbs.mpc.problem import MPCProblem, MPCSolution
from quadsbs.mpc.registry import make_predictive_controller
from quadsbs.threads import ThreadPolicy


@dataclass(frozen=True)
class MPCRecipe:
    """What make_predictive_controller was given: the helper builds its own MPC from it."""

    cfg: PredictiveConfig
    mass: float
    inertia: np.ndarray
    device: str
    dtype: str
    seed: int
    threads: int


def _send(connection: Connection, message) -> None:
    # Plain pickle, not Connection.send's ForkingPickler, which copies its dispatch table (with torch's 78
    # reducers) for every message: 27 against 42 us for a solve request. Nothing sent needs its reducers.
    connection.send_bytes(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))


def _receive(connection: Connection):
    return pickle.loads(connection.recv_bytes())


class Reply:
    """The answer to one request, read from the pipe once it has come (``done`` does not block)."""

    def __init__(self, connection: Connection, ready: select.poll):
        self._connection, self._ready, self._answer = connection, ready, None  # (ok, value) once read

    def done(self) -> bool:
        # A poll object registered once: Connection.poll builds a selector at each call, 7x the CPU time.
        return self._answer is not None or bool(self._ready.poll(0))

    def result(self):
        if self._answer is None:
            self._answer = _receive(self._connection)
        ok, value = self._answer
        if not ok:  # every time it is asked, not only the first
            raise RuntimeError(f"the MPC helper process failed: {value}")
        return value


class HelperProcess:
    """A spawned process holding the MPC of ``recipe``; :meth:`submit` sends it one request (``solve``,
    ``start_episode``, ``wait_until_compiled``) and returns its :class:`Reply`. The previous reply must have
    been read first."""

    def __init__(self, recipe: MPCRecipe):
        context = multiprocessing.get_context("spawn")
        self._connection, theirs = context.Pipe()
        self._process = context.Process(target=_serve, args=(theirs, recipe), name="quadsbs-mpc", daemon=True)
        self._process.start()
        theirs.close()
        self._ready = select.poll()
        self._ready.register(self._connection.fileno(), select.POLLIN)

    def submit(self, request: str, *args) -> Reply:
        _send(self._connection, (request, args))
        return Reply(self._connection, self._ready)

    def shutdown(self) -> None:
        try:
            _send(self._connection, None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.kill()
        self._connection.close()


def _serve(connection: Connection, recipe: MPCRecipe) -> None:
    """The helper's loop: build the MPC, then answer each request with (ok, value) until told to stop."""
    mpc = make_predictive_controller(recipe.cfg, recipe.mass, recipe.inertia, device=recipe.device,
                                     dtype=recipe.dtype, seed=recipe.seed)
    threads = ThreadPolicy(recipe.threads)

    def solve(problem: MPCProblem) -> MPCSolution:
        threads.update()
        return mpc.solve(problem)

    handlers = {"solve": solve, "start_episode": mpc.start_episode, "wait_until_compiled": mpc.wait_until_compiled}
    while True:
        try:
            message = _receive(connection)
        except EOFError:  # the controller's process is gone
            return
        if message is None:
            return
        request, args = message
        try:
            _send(connection, (True, handlers[request](*args)))
        except Exception as error:  # noqa: BLE001 - reported to the caller, which raises it
            _send(connection, (False, repr(error)))
