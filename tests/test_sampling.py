import numpy as np
import pytest
import torch

from quadsbs.config import ConfigError
from quadsbs.controller import make_predictive_controller
from quadsbs.gait import GaitSchedule
from quadsbs.mpc.base import MPCProblem, Reference, RigidBodyState, reference_states
from quadsbs.mpc.forces import clip_to_friction_box, project_to_friction_cone, spline_matrix
from quadsbs.mpc.noise import NoiseStream
from quadsbs.mpc.optimizers import MPPIOptimizer, NaiveOptimizer

MU, F_MIN, F_MAX = 0.5, 5.0, 240.0


def test_spline_passes_through_its_knots_and_is_smooth():
    times = np.linspace(0, 0.22, 8)
    w = spline_matrix(8, times, (0.0, 0.22))
    np.testing.assert_allclose(w, np.eye(8), atol=1e-12)
    dense = spline_matrix(8, np.linspace(0, 0.22, 200), (0.0, 0.22))
    np.testing.assert_allclose(dense.sum(axis=1), 1.0, atol=1e-12)  # reproduces constants
    values = dense @ np.sin(np.linspace(0, 3, 8))
    assert np.abs(np.diff(values, 2)).max() < 1e-2  # no kinks


def random_forces(n=4000, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 3, generator=g, dtype=torch.float64) * torch.tensor([80.0, 80.0, 150.0])


def feasible(f, tol=1e-9):
    radius = torch.linalg.vector_norm(f[:, :2], dim=1)
    return (radius <= MU * f[:, 2] + tol) & (f[:, 2] >= F_MIN - tol) & (f[:, 2] <= F_MAX + tol)


def test_cone_projection_lands_inside_and_keeps_feasible_forces():
    forces = random_forces()
    projected = project_to_friction_cone(forces, MU, F_MIN, F_MAX)
    assert feasible(projected).all()
    inside = feasible(forces)
    assert inside.any()
    torch.testing.assert_close(projected[inside], forces[inside])
    assert feasible(clip_to_friction_box(forces, MU / np.sqrt(2), F_MIN, F_MAX)).all()


def test_cone_projection_is_never_farther_than_a_brute_force_search():
    forces = random_forces(300, seed=1)
    projected = project_to_friction_cone(forces, MU, F_MIN, F_MAX)
    # Dense samples of the feasible set: heights, radii (boundary included) and angles.
    z = torch.linspace(F_MIN, F_MAX, 120, dtype=torch.float64)
    r = torch.linspace(0, 1, 30, dtype=torch.float64)
    angle = torch.linspace(0, 2 * torch.pi, 72, dtype=torch.float64)
    zz, rr, aa = torch.meshgrid(z, r, angle, indexing="ij")
    radius = rr * MU * zz
    grid = torch.stack([radius * torch.cos(aa), radius * torch.sin(aa), zz], dim=-1).reshape(-1, 3)
    brute = torch.cdist(forces, grid).min(dim=1).values
    ours = torch.linalg.vector_norm(projected - forces, dim=1)
    assert torch.all(ours <= brute + 1e-9)


def problem(robot, cfg):
    gait = GaitSchedule(cfg.gait)
    gait.advance(0.2)
    feet = robot.nominal_foot_positions.copy()
    feet[:, 2] = 0.0
    com = np.array([0.0, 0.0, robot.nominal_height + robot.com_offset[2]])
    state = RigidBodyState(com, np.array([0.2, 0.1, 0.0]), np.array([0.03, -0.02, 0.0]), np.zeros(3))
    return MPCProblem(state, feet, gait.contact_sequence(12, 0.02),
                      Reference(com[:2].copy(), np.array([0.5, 0.0, 0.0]), 0.0, 0.0, com[2]))


def tensors(mpc, p):
    return (mpc._tensor(p.state.as_vector()), mpc._tensor(p.foot_positions),
            torch.as_tensor(p.contact_sequence), mpc._tensor(reference_states(p.reference, 12, 0.02)))


@pytest.mark.parametrize("name", ["naive", "mppi", "cem"])
def test_sampling_controllers_improve_on_a_static_problem(config, robot_named, name):
    cfg = config(f"controller={name}", "controller.num_samples=500", "controller.iterations=1")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot, seed=3)
    p = problem(robot, cfg)
    x0, feet, contact, reference = tensors(mpc, p)
    zero = mpc.rollout(torch.zeros(1, mpc.optimizer.dim), x0, feet, contact, reference)[0].item()
    for _ in range(30):
        samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
        costs, _ = mpc.rollout(samples, x0, feet, contact, reference)
        mpc.optimizer.update(samples, costs)
    best = mpc.rollout(mpc.optimizer.mean[None], x0, feet, contact, reference)[0].item()
    assert best < 0.5 * zero


def test_naive_never_gets_worse_on_a_static_problem(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=200")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot)
    x0, feet, contact, reference = tensors(mpc, problem(robot, cfg))
    previous = np.inf
    for _ in range(20):
        samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
        assert torch.equal(samples[0], mpc.optimizer.mean)  # the previous mean is always a sample
        costs, _ = mpc.rollout(samples, x0, feet, contact, reference)
        mpc.optimizer.update(samples, costs)
        assert costs.min().item() <= previous + 1e-6
        previous = costs.min().item()


def test_batched_rollout_equals_single_sample_rollouts(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=16", "dtype=float64")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot, dtype="float64")
    x0, feet, contact, reference = tensors(mpc, problem(robot, cfg))
    samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
    costs, forces = mpc.rollout(samples, x0, feet, contact, reference)
    for i in range(16):
        cost, force = mpc.rollout(samples[i:i + 1], x0, feet, contact, reference)
        torch.testing.assert_close(cost[0], costs[i], rtol=1e-12, atol=1e-9)
        torch.testing.assert_close(force[0], forces[i])


def test_mppi_with_a_tiny_temperature_picks_the_best_sample(config):
    cfg = config("controller=mppi", "controller.num_samples=64", "controller.temperature=1e-6").controller
    mppi = MPPIOptimizer(cfg, 5, torch.device("cpu"), torch.float64)
    naive = NaiveOptimizer(cfg, 5, torch.device("cpu"), torch.float64)
    samples = torch.randn(64, 5, dtype=torch.float64)
    costs = torch.rand(64, dtype=torch.float64) * 10
    torch.testing.assert_close(mppi.update(samples, costs), naive.update(samples, costs))


def test_forces_are_zero_in_swing_and_carry_the_weight_in_stance(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=8")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot)
    p = problem(robot, cfg)
    contact = torch.as_tensor(p.contact_sequence)
    forces = mpc.forces(torch.zeros(1, mpc.optimizer.dim), contact)[0]
    assert torch.all(forces[~contact] == 0)
    totals = forces.sum(dim=1)[:, 2]
    torch.testing.assert_close(totals, torch.full_like(totals, robot.weight), rtol=1e-5, atol=1e-3)


def test_nan_state_falls_back(config, robot_named):
    cfg = config("controller=mppi", "controller.num_samples=64")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot)
    p = problem(robot, cfg)
    p.state.position[2] = np.nan
    solution = mpc.solve(p)
    assert solution.fallback and mpc.fallbacks == 1 and np.all(np.isfinite(solution.forces))


@pytest.mark.parametrize(("override", "field"), [
    ("controller.num_samples=0", "controller.num_samples"),
    ("controller.temperature=-1", "controller.temperature"),
    ("controller.name=genetic", "controller.name"),
    ("controller.friction_model=pyramid", "controller.friction_model"),
])
def test_bad_sampling_settings_are_refused(config, override, field):
    with pytest.raises(ConfigError, match=field):
        config("controller=mppi", override)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu_under_the_same_seed(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=2000", "dtype=float64")
    robot = robot_named("aliengo")
    cpu = make_predictive_controller(cfg.controller, robot, device="cpu", dtype="float64", seed=5)
    gpu = make_predictive_controller(cfg.controller, robot, device="cuda", dtype="float64", seed=5)
    p = problem(robot, cfg)
    # The generators differ between devices, so feed the CPU samples to both rollouts.
    samples = cpu.optimizer.sample(NoiseStream(cpu.noise.next_key()))
    cost_cpu, _ = cpu.rollout(samples, *tensors(cpu, p))
    cost_gpu, _ = gpu.rollout(samples.cuda(), *tensors(gpu, p))
    torch.testing.assert_close(cost_gpu.cpu(), cost_cpu, rtol=1e-9, atol=1e-6)
    assert np.all(np.isfinite(gpu.solve(p).forces))


def test_compiled_tick_gives_the_eager_samples_costs_and_forces(config, robot_named):
    """torch.compile of sampling + rollout + cost: same samples, costs and solution as eager for the same seed."""
    overrides = ("controller=naive", "controller.num_samples=256")
    robot = robot_named("aliengo")
    compiled = make_predictive_controller(config(*overrides, "controller.compile=true").controller, robot, seed=7)
    eager = make_predictive_controller(config(*overrides).controller, robot, seed=7)
    p = problem(robot, config(*overrides))
    key = compiled.noise.next_key()
    inputs = (*tensors(compiled, p), None, None)
    samples, costs, _ = compiled.evaluate(key, *inputs)
    eager_samples, eager_costs, _ = eager.evaluate(key, *inputs)
    torch.testing.assert_close(samples, eager_samples)
    torch.testing.assert_close(costs, eager_costs, rtol=1e-4, atol=1e-3)
    compiled.reset()
    for _ in range(3):
        np.testing.assert_allclose(compiled.solve(p).forces, eager.solve(p).forces, rtol=1e-3, atol=1e-2)


def test_chunked_evaluation_gives_the_costs_of_one_piece(config, robot_named):
    """Samples scored chunk by chunk (last chunk padded) cost the same as all at once."""
    robot = robot_named("aliengo")
    whole = make_predictive_controller(config("controller=naive", "controller.num_samples=50",
                                              "controller.rollout_chunk=64", "dtype=float64").controller,
                                       robot, dtype="float64", seed=2)
    chunked = make_predictive_controller(config("controller=naive", "controller.num_samples=50",
                                                "controller.rollout_chunk=16", "dtype=float64").controller,
                                         robot, dtype="float64", seed=2)
    assert chunked._chunk == 13  # 4 equal chunks; the last has 11 samples plus 2 of padding
    p = problem(robot, config("controller=naive"))
    inputs = (*tensors(whole, p), None, None)
    key = whole.noise.next_key()
    samples, costs, _ = whole.evaluate(key, *inputs)
    chunk_samples, chunk_costs, _ = chunked.evaluate(key, *inputs)
    torch.testing.assert_close(chunk_samples, samples, rtol=0, atol=0)
    torch.testing.assert_close(chunk_costs, costs, rtol=1e-12, atol=1e-9)


def test_gauss_newton_direction_matches_the_linear_least_squares_step_and_beats_sampling(config, robot_named):
    """On a pushed state, one Gauss-Newton step (37 rollouts) does better than 10 naive iterations of 500."""
    cfg = config("controller=naive", "controller.num_samples=500", "dtype=float64",
                 "controller.gauss_newton_steps=[1.0]")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot, dtype="float64", seed=1)
    p = problem(robot, cfg)
    p.state.velocity[:] = [0.0, 0.6, 0.0]  # drifting sideways and rolling, as under the lateral push
    p.state.angular_velocity[:] = [-0.7, 0.0, 0.0]
    x0, feet, contact, reference = tensors(mpc, p)
    mean = mpc.optimizer.mean.clone()
    direction = mpc.gauss_newton_directions(mean[None], x0, feet, contact, reference)[0]

    def cost(params):
        return mpc.rollout(params[None], x0, feet, contact, reference)[0].item()

    start, stepped = cost(mean), cost(mean + direction)
    # The step minimises the linearised cost: half or twice the step is worse on the real one.
    assert stepped < 0.5 * start
    assert stepped < cost(mean + 0.5 * direction) and stepped < cost(mean + 2.0 * direction)
    for _ in range(10):
        samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
        costs, _ = mpc.rollout(samples, x0, feet, contact, reference)
        mpc.optimizer.update(samples, costs)
    assert stepped < cost(mpc.optimizer.mean)


def test_gauss_newton_candidates_sit_in_every_stratum_and_sample_zero_stays_the_mean(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=300", "controller.gait_adaptation=true",
                 "controller.gauss_newton_steps=[0.5,1.0]")
    robot = robot_named("aliengo")
    mpc = make_predictive_controller(cfg.controller, robot)
    p = problem(robot, cfg)
    x0, feet, contact, reference = tensors(mpc, p)
    phases = mpc._tensor(GaitSchedule(cfg.gait).phases)
    candidates = mpc._candidates(x0, feet, contact, reference, phases, cfg.gait.duty_factor)
    assert candidates.shape == (3, 2, mpc.optimizer.dim)
    samples, costs, frequencies = mpc.evaluate(mpc.noise.next_key(), x0, feet, contact, reference, phases,
                                               cfg.gait.duty_factor, candidates)
    per_stratum = samples.view(3, 100, -1)
    torch.testing.assert_close(per_stratum[:, 1:3], candidates)
    for stratum, optimizer in enumerate(mpc.optimizers):
        torch.testing.assert_close(per_stratum[stratum, 0], optimizer.mean)
        assert torch.all(frequencies.view(3, 100)[stratum] == mpc.frequency_set[stratum])
