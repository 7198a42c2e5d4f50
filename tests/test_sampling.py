import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException

from quadsbs.dynamics.srbd import rollout
from quadsbs.gait import GaitSchedule
from quadsbs.mpc.problem import MPCProblem, Reference, RigidBodyState
from quadsbs.mpc.registry import make_predictive_controller
from quadsbs.mpc.sampling.noise import NoiseStream
from quadsbs.mpc.sampling.optimizers import MPPIOptimizer, NaiveOptimizer
from quadsbs.mpc.sampling.spline import (
    clip_to_friction_box,
    project_to_friction_cone,
    project_to_tilted_friction_cone,
    spline_matrix,
)
from quadsbs.validation import ConfigError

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


def stacked(feasibility, forces, *settings):
    """A feasibility map of force components, on (n, 3) forces."""
    return torch.stack(feasibility(*forces.unbind(-1), *settings), dim=-1)


def feasible(f, tol=1e-9):
    radius = torch.linalg.vector_norm(f[:, :2], dim=1)
    return (radius <= MU * f[:, 2] + tol) & (f[:, 2] >= F_MIN - tol) & (f[:, 2] <= F_MAX + tol)


def test_cone_projection_lands_inside_and_keeps_feasible_forces():
    forces = random_forces()
    projected = stacked(project_to_friction_cone, forces, MU, F_MIN, F_MAX)
    assert feasible(projected).all()
    inside = feasible(forces)
    assert inside.any()
    torch.testing.assert_close(projected[inside], forces[inside])
    assert feasible(stacked(clip_to_friction_box, forces, MU / np.sqrt(2), F_MIN, F_MAX)).all()


def test_cone_projection_is_never_farther_than_a_brute_force_search():
    forces = random_forces(300, seed=1)
    projected = stacked(project_to_friction_cone, forces, MU, F_MIN, F_MAX)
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


def test_the_cone_about_a_tilted_normal_is_the_world_cone_rotated():
    """Projecting about a normal n is rotating into n's frame, projecting about z and rotating back; about
    world z it is the world projection exactly."""
    forces = random_forces(2000, seed=2)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    assert torch.equal(stacked(lambda *f: project_to_tilted_friction_cone(*f[:3], up, *f[3:]), forces, MU, F_MIN,
                               F_MAX), stacked(project_to_friction_cone, forces, MU, F_MIN, F_MAX))
    tilt, turn = 0.35, 0.8  # a 20 deg slope, its fall line 46 deg off x
    rotation = torch.tensor([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]],
                            dtype=torch.float64) @ torch.tensor(
        [[np.cos(tilt), 0.0, np.sin(tilt)], [0.0, 1.0, 0.0], [-np.sin(tilt), 0.0, np.cos(tilt)]], dtype=torch.float64)
    normal = rotation[:, 2]
    tilted = stacked(lambda *f: project_to_tilted_friction_cone(*f[:3], normal, *f[3:]), forces, MU, F_MIN, F_MAX)
    rotated = stacked(project_to_friction_cone, forces @ rotation, MU, F_MIN, F_MAX) @ rotation.T
    torch.testing.assert_close(tilted, rotated)
    assert feasible(tilted @ rotation).all()


def test_a_planner_with_the_ground_cone_keeps_its_forces_in_it(config, robot_named):
    robot = robot_named("aliengo")
    cfg = config("controller=naive", "controller.num_samples=256", "controller.model.friction_normal=ground")
    mpc = make_predictive_controller(cfg.controller, robot.mass, robot.lumped_inertia, seed=0)
    normal = np.array([-np.sin(0.35), 0.0, np.cos(0.35)])
    p = problem(robot, cfg)
    p.ground_normal = normal
    plan = mpc.solve(p).force_plan.reshape(-1, 3)
    normal_part = plan @ normal
    tangential = np.linalg.norm(plan - normal_part[:, None] * normal, axis=1)
    assert np.all(tangential <= cfg.controller.model.friction_coefficient * normal_part + 1e-3)
    with pytest.raises(ConfigError, match="controller.model.friction_normal"):
        config("controller=naive", "controller.model.friction_model=box", "controller.model.friction_normal=ground")


def problem(robot, cfg):
    gait = GaitSchedule(cfg.gait)
    gait.advance(0.2)
    feet = robot.nominal_foot_positions.copy()
    feet[:, 2] = 0.0
    com = np.array([0.0, 0.0, robot.nominal_height + robot.com_offset[2]])
    state = RigidBodyState(com, np.array([0.2, 0.1, 0.0]), np.array([0.03, -0.02, 0.0]), np.zeros(3))
    return MPCProblem(state, feet, gait.schedule(), Reference(com[:2].copy(), np.array([0.5, 0.0, 0.0]), 0.0, 0.0,
                                                              com[2]))


def make(cfg, robot, **settings):
    c = cfg.controller
    return make_predictive_controller(c, robot.mass, robot.inertia(c.model.inertia), **settings)


def costs(mpc, params, batch):
    return mpc.kernel.costs(params, batch, batch.contact)


def flat(samples: torch.Tensor) -> torch.Tensor:
    """(K, D) samples, stratum after stratum, of the planner's (D, S, K_s)."""
    return samples.reshape(samples.shape[0], -1).T


def test_a_choice_outside_its_set_lists_the_valid_ones(config):
    with pytest.raises(ConfigCompositionException, match="controller.model.friction_model") as error:
        config("controller=mppi", "controller.model.friction_model=pyramid")
    assert "expected one of [cone, box]" in str(error.value.__cause__)


def scored_in_one_iteration(mpc, batch, monkeypatch):
    """The samples (K, D) (and step frequencies) that one ``iterate`` scores; the scores are all zero."""
    scored = {}

    def score(samples, frequencies, batch):
        scored.update(samples=flat(samples), frequencies=None if frequencies is None else frequencies.clone())
        return torch.zeros(samples.shape[1] * samples.shape[2], dtype=samples.dtype)

    monkeypatch.setattr(mpc, "score", score)
    mpc.iterate(batch)
    monkeypatch.undo()
    return scored["samples"], scored["frequencies"]


@pytest.mark.parametrize("name", ["naive", "mppi", "cem"])
def test_sampling_controllers_improve_on_a_static_problem(config, robot_named, name):
    cfg = config(f"controller={name}", "controller.num_samples=500", "controller.solve.iterations=1")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot, seed=3)
    batch = mpc.batch(problem(robot, cfg))
    zero = costs(mpc, torch.zeros(1, mpc.optimizer.dim), batch).item()
    for _ in range(30):
        samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
        mpc.optimizer.update(samples, costs(mpc, samples, batch))
    best = costs(mpc, mpc.optimizer.mean[None], batch).item()
    assert best < 0.5 * zero


def test_naive_never_gets_worse_on_a_static_problem(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=200")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot)
    batch = mpc.batch(problem(robot, cfg))
    previous = np.inf
    for _ in range(20):
        samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
        assert torch.equal(samples[0], mpc.optimizer.mean)  # the previous mean is always a sample
        sample_costs = costs(mpc, samples, batch)
        mpc.optimizer.update(samples, sample_costs)
        assert sample_costs.min().item() <= previous + 1e-6
        previous = sample_costs.min().item()


def test_batched_rollout_equals_single_sample_rollouts(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=16", "dtype=float64")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot, dtype="float64")
    batch = mpc.batch(problem(robot, cfg))
    samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
    batched_costs, forces = costs(mpc, samples, batch), mpc.spline.forces(samples, batch.contact)
    for i in range(16):
        torch.testing.assert_close(costs(mpc, samples[i:i + 1], batch)[0], batched_costs[i], rtol=1e-12, atol=1e-9)
        torch.testing.assert_close(mpc.spline.forces(samples[i:i + 1], batch.contact)[..., 0], forces[..., i])


def test_mppi_with_a_tiny_temperature_picks_the_best_sample(config):
    cfg = config("controller=mppi", "controller.num_samples=64", "controller.optimizer.temperature=1e-6").controller
    naive_cfg = config("controller=naive").controller
    scale = torch.ones(5, dtype=torch.float64)
    mppi, naive = MPPIOptimizer(cfg, 64, scale), NaiveOptimizer(naive_cfg, 64, scale)
    samples = torch.randn(64, 5, dtype=torch.float64)
    costs = torch.rand(64, dtype=torch.float64) * 10
    torch.testing.assert_close(mppi.update(samples, costs), naive.update(samples, costs))


def test_forces_are_zero_in_swing_and_carry_the_weight_in_stance(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=8")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot)
    contact = mpc.batch(problem(robot, cfg)).contact
    forces = mpc.spline.forces(torch.zeros(1, mpc.optimizer.dim), contact)[..., 0]  # (N, 4, 3)
    assert torch.all(forces[~contact] == 0)
    totals = forces.sum(dim=1)[:, 2]
    torch.testing.assert_close(totals, torch.full_like(totals, robot.weight), rtol=1e-5, atol=1e-3)


def test_nan_state_falls_back(config, robot_named):
    cfg = config("controller=mppi", "controller.num_samples=64")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot)
    p = problem(robot, cfg)
    p.state.position[2] = np.nan
    solution = mpc.solve(p)
    assert solution.fallback and mpc.fallbacks == 1 and np.all(np.isfinite(solution.forces))


@pytest.mark.parametrize(("override", "field"), [
    ("controller.num_samples=0", "controller.num_samples"),
    ("controller.optimizer.temperature=-1", "controller.optimizer.temperature"),
    ("controller.name=genetic", "controller.name"),
    ("controller.gauss_newton.steps=[1.0,-0.5]", "controller.gauss_newton.steps"),
    ("controller.gauss_newton.damping=0", "controller.gauss_newton.damping"),
])
def test_bad_sampling_settings_are_refused(config, override, field):
    with pytest.raises(ConfigError, match=field):
        config("controller=mppi", override)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu_under_the_same_seed(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=2000", "dtype=float64")
    robot = robot_named("aliengo")
    cpu = make(cfg, robot, device="cpu", dtype="float64", seed=5)
    gpu = make(cfg, robot, device="cuda", dtype="float64", seed=5)
    p = problem(robot, cfg)
    samples = cpu.optimizer.sample(NoiseStream(cpu.noise.next_key()))
    gpu_samples = gpu.optimizer.sample(NoiseStream(gpu.noise.next_key()))
    torch.testing.assert_close(gpu_samples.cpu(), samples)  # the counter-hash noise is the same on every device
    cost_cpu = costs(cpu, samples, cpu.batch(p))
    cost_gpu = costs(gpu, samples.cuda(), gpu.batch(p))
    torch.testing.assert_close(cost_gpu.cpu(), cost_cpu, rtol=1e-9, atol=1e-6)
    assert np.all(np.isfinite(gpu.solve(p).forces))


def test_gauss_newton_direction_matches_the_linear_least_squares_step_and_beats_sampling(config, robot_named):
    """On a pushed state, one Gauss-Newton step (37 rollouts) does better than 10 naive iterations of 500."""
    cfg = config("controller=naive", "controller.num_samples=500", "dtype=float64",
                 "controller.gauss_newton.steps=[1.0]")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot, dtype="float64", seed=1)
    p = problem(robot, cfg)
    p.state.velocity[:] = [0.0, 0.6, 0.0]  # drifting sideways and rolling, as under the lateral push
    p.state.angular_velocity[:] = [-0.7, 0.0, 0.0]
    batch = mpc.batch(p)
    mean = mpc.optimizer.mean.clone()
    hessian, gradient = mpc.gauss_newton.normal_equations(mean[None], batch, batch.contact)
    direction = mpc.gauss_newton.candidates(mean[None], hessian, gradient)[0, 0] - mean  # step size 1

    def cost(params):
        return costs(mpc, params[None], batch).item()

    start, stepped = cost(mean), cost(mean + direction)
    # The step minimises the linearised cost: half or twice the step is worse on the real one.
    assert stepped < 0.5 * start
    assert stepped < cost(mean + 0.5 * direction) and stepped < cost(mean + 2.0 * direction)
    for _ in range(10):
        samples = mpc.optimizer.sample(NoiseStream(mpc.noise.next_key()))
        mpc.optimizer.update(samples, costs(mpc, samples, batch))
    assert stepped < cost(mpc.optimizer.mean)


def test_a_singular_or_non_finite_gauss_newton_system_gives_no_step_and_no_error(config, robot_named):
    cfg = config("controller=naive", "controller.num_samples=300", "controller.gait_adaptation.enabled=true",
                 "controller.gauss_newton.steps=[0.5,1.0]")
    mpc = make(cfg, robot_named("aliengo"))
    d = mpc.optimizer.dim
    means = torch.randn(3, d, dtype=torch.float32)
    hessian = torch.eye(d).repeat(3, 1, 1)
    hessian[1] = 0.0  # singular
    gradient = torch.ones(3, d)
    gradient[2, 0] = float("nan")
    candidates = mpc.gauss_newton.candidates(means, hessian, gradient)
    torch.testing.assert_close(candidates[1:], means[1:, None].expand(2, 2, d))
    torch.testing.assert_close(candidates[0, 1], means[0] - 1.0)  # step size 1: -(I)^-1 1


def test_gauss_newton_candidates_sit_in_every_stratum_and_sample_zero_stays_the_mean(config, robot_named,
                                                                                     monkeypatch):
    cfg = config("controller=naive", "controller.num_samples=300", "controller.gait_adaptation.enabled=true",
                 "controller.gauss_newton.steps=[0.5,1.0]")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot)
    batch = mpc.batch(problem(robot, cfg))
    means = [optimizer.mean.clone() for optimizer in mpc.strata.optimizers]
    candidates = mpc.candidates(batch)
    assert candidates.shape == (3, 2, mpc.optimizer.dim)
    samples, frequencies = scored_in_one_iteration(mpc, batch, monkeypatch)
    assert torch.equal(frequencies, mpc.strata.frequency_set.repeat_interleave(100))  # each its stratum's
    per_stratum = samples.view(3, 100, -1)
    torch.testing.assert_close(per_stratum[:, 1:3], candidates)
    for stratum in range(3):
        torch.testing.assert_close(per_stratum[stratum, 0], means[stratum])


def test_a_time_budget_buys_more_iterations_and_none_runs_the_set_number(config, robot_named):
    robot = robot_named("aliengo")
    fixed = make(config("controller=naive", "controller.num_samples=64", "controller.solve.iterations=2"), robot)
    p = problem(robot, config("controller=naive"))
    assert fixed.solve(p).iterations == 2
    anytime = make(config("controller=naive", "controller.num_samples=64", "controller.solve.time_budget_ms=200"),
                   robot)
    solution = anytime.solve(p)
    assert solution.iterations > 2 and solution.solve_time < 0.4


def test_the_kernel_cost_and_its_residuals_are_the_cost_written_out_from_stored_states(config, robot_named):
    """The kernel's costs (no stored states) and the residuals the Gauss-Newton step linearises are the
    cost of the rolled-out (N, 12, K) states and (N, 4, 3, K) forces, written out by hand."""
    cfg = config("controller=naive", "controller.num_samples=64", "dtype=float64",
                 "controller.weights.force=[0.01,0.01,0.001]")  # the optional force term on too
    robot = robot_named("aliengo")
    mpc = make(cfg, robot, dtype="float64", seed=4)
    batch = mpc.batch(problem(robot, cfg))
    samples = flat(mpc.sample(mpc.noise.next_key())[0])
    kernel = mpc.kernel
    assert kernel.cost.force_cost
    residuals = kernel.residuals(samples, batch, batch.contact)
    assert all(r.shape == (64,) for r in residuals)
    torch.testing.assert_close(kernel.costs(samples, batch, batch.contact), kernel.cost.total(residuals),
                               rtol=1e-12, atol=1e-9)
    # The same cost from stored (N, 12, K) states and (N, 4, 3, K) forces, written out by hand.
    forces = mpc.spline.forces(samples, batch.contact)
    states = rollout(kernel.body, batch.x0, forces, batch.feet, kernel.dt, batch.wrench)
    error = states - batch.reference[:, :, None]
    error[:, 8] = torch.remainder(error[:, 8] + torch.pi, 2 * torch.pi) - torch.pi
    w = cfg.controller.weights
    expected = ((torch.tensor(w.state(), dtype=torch.float64)[None, :, None] * error ** 2).sum(dim=(0, 1))
                + cfg.controller.spline.knot_weight * (samples ** 2).sum(dim=1)
                + (torch.tensor(w.force, dtype=torch.float64)[None, None, :, None] * forces ** 2).sum(dim=(0, 1, 2)))
    torch.testing.assert_close(kernel.costs(samples, batch, batch.contact), expected, rtol=1e-10, atol=1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["naive", "naive_adaptive", "naive_adaptive_gn_observer"])
def test_the_rollout_as_a_loop_over_the_horizon_gives_the_unrolled_and_the_eager_costs(config, robot_named, name):
    """The kernel's three arrangements (the compiled first set's loop, the unrolled, the eager whole tensors)
    are the same arithmetic: per-sample contacts (step frequencies), a tilted cone and an external wrench."""
    cfg = config(f"controller={name}", "controller.num_samples=64", "dtype=float64",
                 "controller.model.friction_normal=ground", "controller.weights.force=[0.01,0.01,0.001]")
    robot = robot_named("aliengo")
    mpc = make(cfg, robot, dtype="float64", seed=5)
    p = problem(robot, cfg)
    p.ground_normal = np.array([0.1, -0.05, 1.0]) / np.linalg.norm([0.1, -0.05, 1.0])
    p.external_wrench = np.array([5.0, -3.0, 1.0, 0.5, -0.4, 0.2])
    batch = mpc.batch(p)
    samples, frequencies = mpc.sample(mpc.noise.next_key())
    params = flat(samples)
    assert (frequencies is None) == (name == "naive")  # discrete strata: each sample its stratum's frequency
    unrolled = mpc.kernel.score(params, frequencies, batch)
    assert unrolled.shape == (params.shape[0],) and torch.isfinite(unrolled).all()
    torch.testing.assert_close(mpc.kernel.score(params, frequencies, batch, loop=True), unrolled, rtol=1e-12, atol=1e-9)
    torch.testing.assert_close(mpc.kernel.score(params, frequencies, batch, fused=False), unrolled, rtol=1e-12,
                               atol=1e-9)
