"""The sampler starts eager and switches to the ahead-of-time compiled functions when a helper process has
built them (one by one: the rollout as a loop over the horizon first, unrolled last); each switch changes the
solutions by float rounding only, one package serves every sample count, and the compiled strata cost what
the eager ones do. The sampler adapts its gait (three strata of step frequencies): the most of the kernel."""

import time

import numpy as np
import pytest
import torch

from quadsbs.mpc.sampling.compiled import DONE
from tests.test_sampling import make, problem

# A short horizon and two knots: small graphs, so that the helper's compile takes about two minutes.
_SMALL = ("controller=naive_adaptive", "controller.horizon=3", "controller.spline.num_knots=2")


@pytest.fixture(scope="module")
def kernel_cache(tmp_path_factory):
    """An empty kernel cache for this module: its first test must compile, the next ones load."""
    folder = tmp_path_factory.mktemp("kernels")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("QUADSBS_KERNEL_CACHE", str(folder))
        yield folder


def _pair(config, robot, count: int, seed: int):
    """A compiling controller and its eager twin, of ``count`` samples."""
    overrides = (*_SMALL, f"controller.num_samples={count}")
    return make(config(*overrides, "controller.solve.compile=true"), robot, seed=seed), make(config(*overrides), robot,
                                                                                         seed=seed)


def test_ticks_run_eager_until_the_helper_is_done_then_compiled_with_the_same_solutions(config, robot_named,
                                                                                      kernel_cache):
    robot = robot_named("aliengo")
    fast, reference = _pair(config, robot, 200, seed=2)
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
        time.sleep(0.2)  # leave the cores to the helper's compile
    assert ticks >= 2 and fast.eager_ticks == ticks - 1
    assert 0 < fast.compiled_after < time.perf_counter() - start
    first = fast.functions
    while not fast._background.finished:  # the loop over the horizon serves while the unrolled rollout compiles
        np.testing.assert_allclose(fast.solve(p).forces, reference.solve(p).forces, rtol=1e-4, atol=1e-3)
        assert time.perf_counter() - start < 600, "the helper did not finish in 10 minutes"
        time.sleep(0.2)
    assert not fast._background.failed and set(fast._background.functions) == set(fast._background.spec.examples)
    assert fast.functions.score is fast._background.functions["score_unrolled"] is not first.score
    for _ in range(5):
        np.testing.assert_allclose(fast.solve(p).forces, reference.solve(p).forces, rtol=1e-4, atol=1e-3)
    assert len(list(kernel_cache.glob(f"*/{DONE}"))) == 1


@pytest.mark.parametrize("count", [97, 600])
def test_one_package_gives_the_eager_samples_costs_and_forces_for_every_sample_count(config, robot_named,
                                                                                    kernel_cache, count):
    robot = robot_named("aliengo")
    compiled, eager = _pair(config, robot, count, seed=7)
    p = problem(robot, config(*_SMALL))
    compiled.compile_now(p)  # finds the package and loads it
    assert compiled.functions is not compiled.eager
    assert len(list(kernel_cache.glob(f"*/{DONE}"))) == 1  # no new compile for a new count
    compiled.solve(p)
    eager.solve(p)
    key = compiled.noise.next_key()
    torch.testing.assert_close(eager.noise.next_key(), key)  # both counters on, as one draw moves them
    samples, _ = compiled.sample(key)
    frequencies = len(compiled.strata.frequency_set)
    assert samples.shape == (frequencies, compiled.optimizer.dim, count // frequencies)
    torch.testing.assert_close(samples, eager.sample(key)[0])
    batch = compiled.batch(p)
    strata = compiled.strata.stratum_batches(batch)
    torch.testing.assert_close(compiled.score(samples, None, batch, strata), eager.score(samples, None, batch, strata),
                               rtol=1e-4, atol=1e-3)
    for _ in range(3):
        np.testing.assert_allclose(compiled.solve(p).forces, eager.solve(p).forces, rtol=1e-3, atol=1e-2)


def test_the_compiled_strata_cost_what_per_sample_contact_sequences_cost(config, robot_named, kernel_cache):
    from tests.test_gait_adaptation import check_strata_scores

    robot = robot_named("aliengo")
    mpc = make(config(*_SMALL, "controller.num_samples=300", "controller.solve.compile=true"), robot, seed=3)
    check_strata_scores(mpc, robot, config(*_SMALL))  # loads the package the first test compiled
    assert len(list(kernel_cache.glob(f"*/{DONE}"))) == 1
