"""Where the predictive controller's solves run: inline in the tick that starts them (the default, and what
a simulation that must reproduce uses), in a thread beside the torque loop, or in a helper process with its
own MPC (``LocomotionController.solve_in_background``). One solve at a time; the locomotion controller starts
one when it is due and none is running, and takes its answer on the first tick that finds it done."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Protocol

from quadsbs.control.helper import HelperProcess
from quadsbs.mpc.problem import MPCProblem, MPCSolution, PredictiveController


class Answer(Protocol):
    def done(self) -> bool: ...

    def result(self) -> MPCSolution: ...


class _Answered:
    """An inline solve's answer: there at once."""

    def __init__(self, solution: MPCSolution):
        self._solution = solution

    def done(self) -> bool:
        return True

    def result(self) -> MPCSolution:
        return self._solution


class SolveRunner:
    """One solve in flight at a time: :meth:`start` it, take it from :meth:`finished` once done. Where it runs
    is the subclass's :meth:`_submit`."""

    # Whether a solve's forces act when it has finished (its wall time, as on a robot) rather than after
    # the latency model's delay: so for the runners beside the torque loop.
    in_background = False

    def __init__(self):
        self._in_flight: tuple[float, Answer] | None = None  # (started, its answer)

    @property
    def busy(self) -> bool:
        return self._in_flight is not None

    def start(self, time: float, problem: MPCProblem) -> None:
        self._in_flight = (time, self._submit(problem))

    def finished(self) -> tuple[float, MPCSolution] | None:
        """(start time, solution) of the solve in flight once it is done; None while it runs or without one."""
        if self._in_flight is None or not self._in_flight[1].done():
            return None
        started, answer = self._in_flight
        self._in_flight = None
        return started, self._collect(answer)

    def wait(self) -> None:
        """Block until the solve in flight, if any, is done (its answer is kept for :meth:`finished`)."""
        if self._in_flight is not None:
            self._in_flight[1].result()

    def drain(self) -> None:
        """Wait for a solve in flight and drop its answer (an episode's end, a change of runner)."""
        self.wait()
        self._in_flight = None

    def start_episode(self, seed: int | None) -> None:
        """The runner's own MPC, if it has one, starts an episode (the caller's MPC is started by the caller)."""

    def shutdown(self) -> None:
        self.drain()

    def _submit(self, problem: MPCProblem) -> Answer:
        raise NotImplementedError

    def _collect(self, answer: Answer) -> MPCSolution:
        return answer.result()


class InlineSolves(SolveRunner):
    """Each solve runs within the call that starts it."""

    def __init__(self, solve: Callable[[MPCProblem], MPCSolution]):
        super().__init__()
        self._solve = solve

    def _submit(self, problem: MPCProblem) -> Answer:
        return _Answered(self._solve(problem))


class ThreadSolves(SolveRunner):
    """Solves in a thread beside the torque loop (they share Python's interpreter lock with it)."""

    in_background = True

    def __init__(self, solve: Callable[[MPCProblem], MPCSolution]):
        super().__init__()
        self._solve = solve
        self._executor = ThreadPoolExecutor(1, thread_name_prefix="quadsbs-mpc")

    def _submit(self, problem: MPCProblem) -> Future[MPCSolution]:
        return self._executor.submit(self._solve, problem)

    def shutdown(self) -> None:
        self.drain()
        self._executor.shutdown()


class ProcessSolves(SolveRunner):
    """Solves in a helper process holding its own copy of the MPC (``quadsbs.control.helper``)."""

    in_background = True

    def __init__(self, helper: HelperProcess, mpc: PredictiveController):
        super().__init__()
        self._helper, self._mpc = helper, mpc

    def _submit(self, problem: MPCProblem) -> Answer:
        return self._helper.submit("solve", problem)

    def _collect(self, answer: Answer) -> MPCSolution:
        solution = answer.result()
        self._mpc.fallbacks += solution.fallback  # the helper's MPC counted it; the counts read this one
        return solution

    def start_episode(self, seed: int | None) -> None:
        self._helper.submit("start_episode", seed).result()

    def wait_until_compiled(self) -> None:
        self._helper.submit("wait_until_compiled").result()

    def shutdown(self) -> None:
        self.drain()
        self._helper.shutdown()
