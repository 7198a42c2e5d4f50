"""The sampler starts eager and switches to the ahead-of-time compiled functions when a helper process has
built them (one by one: the rollout as a loop over the horizon first, unrolled last); each switch changes the
solutions by float rounding only, one package serves every sample count, and the compiled strata cost what
the eager ones do. The sampler adapts its gait (three strata of step frequencies): the most of the kernel."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from quadsbs.mpc.sampling.compiled import DONE
from tests.test_sampling import make, problem

pytestmark = pytest.mark.slow  # each test loads or compiles the packages the module's first one builds

# A short horizon and two knots: small graphs, so that the helper's compile takes about two minutes.
_SMALL = ("controller=naive_adaptive", "controller.horizon=3", "controller.spline.num_knots=2")


@pytest.fixture(scope="module")
def kernel_cache(tmp_path_factory):
    """An empty kernel cache for this module: its first test must compile, the next ones load."""
    folder = tmp_path_factory.mktemp("kernels")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("QUADSBS_KERNEL_CACHE", str(folder))
        yield folder


def _run(folder, *overrides: str) -> subprocess.Popen:
    """``python -m quadsbs.run`` of the small configuration, 1 s, seed 3, into ``folder`` (it waits for the
    kernels: the default)."""
    return subprocess.Popen([sys.executable, "-m", "quadsbs.run", *_SMALL, "controller.num_samples=200",
                             "controller.solve.compile=true", "duration=1", "seed=3", "plots=false",
                             f"hydra.run.dir={folder}", *overrides],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.fixture(scope="module")
def cold_run(kernel_cache, tmp_path_factory):
    """A seeded run started on this module's empty cache, before its first test compiles: it waits for the
    same helper's packages."""
    folder = tmp_path_factory.mktemp("cold")
    return folder, _run(folder)


def _pair(config, robot, count: int, seed: int):
    """A compiling controller and its eager twin, of ``count`` samples."""
    overrides = (*_SMALL, f"controller.num_samples={count}")
    return make(config(*overrides, "controller.solve.compile=true"), robot, seed=seed), make(config(*overrides), robot,
                                                                                         seed=seed)


def test_ticks_run_eager_until_the_helper_is_done_then_compiled_with_the_same_solutions(config, robot_named,
                                                                                      kernel_cache, cold_run):
    robot = robot_named("aliengo")
    fast, reference = _pair(config, robot, 200, seed=2)
    p = problem(robot, config(*_SMALL))
    start, ticks = time.perf_counter(), 0
    while fast.kernels.functions is fast.kernels.eager:
        forces = fast.solve(p).forces
        ticks += 1
        if fast.kernels.functions is fast.kernels.eager:
            np.testing.assert_array_equal(forces, reference.solve(p).forces)  # both eager: the same floats
        else:  # this tick switched between two ticks, and ran compiled
            np.testing.assert_allclose(forces, reference.solve(p).forces, rtol=1e-4, atol=1e-3)
        assert time.perf_counter() - start < 600, "the helper did not finish in 10 minutes"
        time.sleep(0.2)  # leave the cores to the helper's compile
    assert ticks >= 2 and fast.kernels.eager_ticks == ticks - 1
    assert 0 < fast.kernels.compiled_after < time.perf_counter() - start
    first = fast.kernels.functions
    while not fast.kernels.background.finished:  # the loop over the horizon serves while the unrolled rollout compiles
        np.testing.assert_allclose(fast.solve(p).forces, reference.solve(p).forces, rtol=1e-4, atol=1e-3)
        assert time.perf_counter() - start < 600, "the helper did not finish in 10 minutes"
        time.sleep(0.2)
    background = fast.kernels.background
    assert not background.failed and set(background.functions) == set(background.spec.examples)
    assert fast.kernels.functions.score is background.functions["score_unrolled"] is not first.score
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
    assert compiled.kernels.functions is not compiled.kernels.eager
    assert len(list(kernel_cache.glob(f"*/{DONE}"))) == 1  # no new compile for a new count
    compiled.solve(p)
    eager.solve(p)
    key = compiled.noise.next_key()
    torch.testing.assert_close(eager.noise.next_key(), key)  # both counters on, as one draw moves them
    samples, frequencies = compiled.sample(key)
    strata = len(compiled.strata.frequency_set)
    assert samples.shape == (compiled.optimizer.dim, strata, count // strata)
    torch.testing.assert_close(samples, eager.sample(key)[0])
    batch = compiled.batch(p)
    # Called with the specs read once, a package gives what torch's own call of it gives, bit for bit.
    functions, means = compiled.kernels.functions, compiled.strata.means
    for function, args in ((functions.draw, (key, compiled._count, means, None, compiled.strata.step_frequency)),
                           (functions.score, (samples[:, 1], frequencies[:count // strata], *batch))):
        ours, torchs = function(*args), function.package(*(a.contiguous() if a is not None else a for a in args))
        for mine, theirs in zip(*((r,) if isinstance(r, torch.Tensor) else r for r in (ours, torchs)), strict=True):
            assert (mine is None and theirs is None) or torch.equal(mine, theirs)
    torch.testing.assert_close(compiled.score(samples, frequencies, batch), eager.score(samples, frequencies, batch),
                               rtol=1e-4, atol=1e-3)
    for _ in range(3):
        np.testing.assert_allclose(compiled.solve(p).forces, eager.solve(p).forces, rtol=1e-3, atol=1e-2)


def test_the_compiled_strata_scored_in_one_call_cost_what_each_costs_as_a_fixed_gait(config, robot_named, kernel_cache):
    from tests.test_gait_adaptation import check_strata_scores

    robot = robot_named("aliengo")
    mpc = make(config(*_SMALL, "controller.num_samples=300", "controller.solve.compile=true"), robot, seed=3)
    check_strata_scores(mpc, robot, config(*_SMALL))  # loads the package the first test compiled
    assert len(list(kernel_cache.glob(f"*/{DONE}"))) == 1


def test_helpers_compile_one_at_a_time_at_low_priority_and_the_kernels_command_lists_and_cancels_them(
        config, robot_named, tmp_path, monkeypatch, capsys):
    import fcntl
    import os

    from quadsbs.kernels import main as kernels
    from quadsbs.mpc.sampling.compiled import QUEUE, BackgroundCompile, helpers

    monkeypatch.setenv("QUADSBS_KERNEL_CACHE", str(tmp_path))
    robot = robot_named("aliengo")
    specs = []
    for horizon in (3, 4, 5):  # three configurations: three keys
        cfg = config(*_SMALL, f"controller.horizon={horizon}", "controller.solve.compile=true")
        mpc = make(cfg, robot, seed=1)
        specs.append(mpc.kernel_spec(mpc.batch(problem(robot, cfg))))
    with open(tmp_path / QUEUE, "w") as queue:
        fcntl.flock(queue, fcntl.LOCK_EX)  # another compile holds the queue
        compiles = [BackgroundCompile(spec) for spec in specs]
        deadline = time.monotonic() + 120
        while len(helpers()) < 3 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert [h["state"] for h in helpers()] == ["queued"] * 3
        kernels(["status"])
        assert capsys.readouterr().out.count("queued") == 3
    # The queue is free: one helper takes it, the others wait their turn.
    while not any(h["state"] == "compiling" for h in helpers()) and time.monotonic() < deadline:
        time.sleep(0.2)
    for _ in range(10):
        states = [h["state"] for h in helpers()]
        assert sorted(states) == ["compiling", "queued", "queued"], states
        time.sleep(0.3)
    compiling = next(h for h in helpers() if h["state"] == "compiling")
    assert os.getpriority(os.PRIO_PROCESS, compiling["pid"]) >= 10
    kernels(["cancel"])
    assert "stopped 3 helper(s)" in capsys.readouterr().out
    for compile_ in compiles:
        assert compile_.helper.wait(timeout=30) != 0
    assert helpers() == []


def test_a_seeded_run_ends_the_same_on_a_cold_and_on_a_warm_kernel_cache(kernel_cache, cold_run, tmp_path):
    cold_folder, cold = cold_run
    output = cold.communicate(timeout=600)[0]
    assert cold.returncode == 0, output[-3000:]
    warm = _run(tmp_path)
    output = warm.communicate(timeout=300)[0]
    assert warm.returncode == 0, output[-3000:]
    assert len(list(kernel_cache.glob(f"*/{DONE}"))) == 1  # the run's kernels are the tests' ones
    runs = [(json.loads((folder / "metrics.json").read_text()), np.load(folder / "timeseries.npz"))
            for folder in (cold_folder, tmp_path)]
    for metrics, _ in runs:
        assert metrics["eager_ticks"] == 0  # every tick compiled, cold or warm
    for name in runs[0][1].files:
        if name != "mpc_time":  # wall time
            np.testing.assert_array_equal(runs[0][1][name], runs[1][1][name], err_msg=name)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_the_cuda_packages_give_the_eager_cuda_solutions(config, robot_named, tmp_path, monkeypatch):
    monkeypatch.setenv("QUADSBS_KERNEL_CACHE", str(tmp_path))
    robot = robot_named("aliengo")
    overrides = (*_SMALL, "controller.num_samples=4000")
    compiled = make(config(*overrides, "controller.solve.compile=true"), robot, device="cuda", seed=4)
    eager = make(config(*overrides), robot, device="cuda", seed=4)
    p = problem(robot, config(*_SMALL))
    compiled.compile_now(p)
    assert compiled.kernels.functions is not compiled.kernels.eager and not compiled.kernels.background.failed
    for _ in range(3):
        np.testing.assert_allclose(compiled.solve(p).forces, eager.solve(p).forces, rtol=1e-3, atol=1e-2)
