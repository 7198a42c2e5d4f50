"""The sampler starts eager and switches to the ahead-of-time compiled functions when a helper process has
built them; the switch changes the solutions by float rounding only."""

import time

import numpy as np

from quadsbs.mpc.sampling import compiled as compiled_module
from tests.test_sampling import make, problem

# A short horizon and two knots: small graphs, so that the helper's compile takes about a minute.
_SMALL = ("controller=naive", "controller.num_samples=200", "controller.horizon=3", "controller.num_knots=2")


def test_ticks_run_eager_until_the_helper_is_done_then_compiled_with_the_same_solutions(config, robot_named,
                                                                                      tmp_path, monkeypatch):
    monkeypatch.setenv("QUADSBS_KERNEL_CACHE", str(tmp_path))  # an empty cache: the helper must compile
    robot = robot_named("aliengo")
    fast = make(config(*_SMALL, "controller.compile=true"), robot, seed=2)
    reference = make(config(*_SMALL), robot, seed=2)
    p = problem(robot, config(*_SMALL))
    start, ticks = time.perf_counter(), 0
    while fast.functions is fast.eager:
        forces = fast.solve(p).forces
        ticks += 1
        if fast.functions is fast.eager:
            np.testing.assert_array_equal(forces, reference.solve(p).forces)  # both eager: the same floats
        else:  # this tick switched between two ticks, and ran compiled
            np.testing.assert_allclose(forces, reference.solve(p).forces, rtol=1e-4, atol=1e-3)
        assert time.perf_counter() - start < 600, "the helper did not finish in 10 minutes"
    assert ticks >= 2 and fast.eager_ticks == ticks - 1
    assert 0 < fast.compiled_after < time.perf_counter() - start
    for _ in range(5):
        np.testing.assert_allclose(fast.solve(p).forces, reference.solve(p).forces, rtol=1e-4, atol=1e-3)
    # A second controller of another sample count loads the same package at its first tick.
    other = make(config(*_SMALL[:1], "controller.num_samples=500", *_SMALL[2:], "controller.compile=true"), robot)
    other.solve(p)
    assert other.functions is not other.eager and other.eager_ticks == 0
    assert len(list(tmp_path.glob(f"*/{compiled_module.DONE}"))) == 1
