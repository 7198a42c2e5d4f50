import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException

from quadsbs import LocomotionController, VelocityCommand
from quadsbs.gait import GaitSchedule
from quadsbs.mpc.config import PredictiveConfig
from quadsbs.mpc.problem import MPCSolution, PredictiveController, safe_forces
from quadsbs.mpc.sampling import SamplingMPC
from quadsbs.mpc.sampling.kernel import contact_sequences
from quadsbs.mpc.sampling.optimizers import NaiveOptimizer
from quadsbs.schedule import ContactSchedule, contact_sequence
from quadsbs.sim.world import World
from quadsbs.validation import ConfigError


def test_per_sample_sequences_equal_the_single_frequency_generator():
    phases = np.array([0.57, 0.07, 0.07, 0.57])
    frequencies = torch.tensor([1.3, 2.0, 2.4, 1.3, 2.4], dtype=torch.float64)
    batched = contact_sequences(torch.tensor(phases), frequencies, 0.65, 12, 0.02)
    for k, f in enumerate(frequencies.tolist()):
        np.testing.assert_array_equal(batched[..., k].numpy(), contact_sequence(phases, f, 0.65, 12, 0.02))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_phase_modulo_one_is_torch_s_remainder_bit_for_bit(dtype):
    """``contact_sequences`` takes x - floor(x) for the phase modulo 1 (faster compiled): remainder's floats."""
    generator = torch.Generator().manual_seed(0)
    x = torch.cat([50.0 * torch.rand(100_000, generator=generator, dtype=torch.float64),
                   torch.arange(0, 20, 0.125, dtype=torch.float64)]).to(dtype)
    x = torch.cat([x, torch.nextafter(x, torch.full_like(x, -1.0)), torch.nextafter(x, torch.full_like(x, 99.0))])
    assert torch.equal(x - torch.floor(x), torch.remainder(x, 1.0))


def test_the_strata_s_update_and_shift_in_one_go_equal_each_stratum_s_alone(config, robot_named):
    from tests.test_sampling import make

    cfg = config("controller=naive_adaptive", "controller.num_samples=300")
    robot = robot_named("aliengo")
    one_go, alone = make(cfg, robot, seed=2), make(cfg, robot, seed=2)
    samples, _ = one_go.sample(one_go.noise.next_key())
    costs = torch.randint(0, 5, (300,), generator=torch.Generator().manual_seed(1)).float()  # ties
    one_go.strata.update(samples, costs, None)
    for i, (optimizer, stratum_costs) in enumerate(zip(alone.strata.optimizers, costs.chunk(3), strict=True)):
        optimizer.update(samples[:, i].T, stratum_costs)
    for mine, theirs in zip(one_go.strata.optimizers, alone.strata.optimizers, strict=True):
        assert torch.equal(mine.mean, theirs.mean) and mine._best == theirs._best
    one_go.strata.shift(one_go.spline.shift)
    for mine, theirs in zip(one_go.strata.optimizers, alone.strata.optimizers, strict=True):
        assert torch.equal(mine.mean, alone.spline.shift(theirs.mean))


class FixedFrequencyMPC(PredictiveController):
    """Our own interface: weight-sharing forces; from its ``first``-th solve on it asks for 2.4 Hz."""

    def __init__(self, mass, first=1, cfg=None):
        super().__init__(cfg or PredictiveConfig(name="fixed_frequency"), mass)
        self.first, self.calls = first, 0

    def _solve(self, problem):
        self.calls += 1
        return MPCSolution(safe_forces(problem.schedule.contact(), self.mass * 9.81), 0.0, "ok",
                           step_frequency=2.4 if self.calls >= self.first else None)

    def reset(self):
        pass


def test_frequency_changes_only_in_full_stance_without_phase_jumps(config, robot_named):
    cfg = config("gait=trot")
    robot = robot_named("aliengo")
    state = World(robot).state()
    controller = LocomotionController(robot, cfg.gait, FixedFrequencyMPC(robot.mass))
    controller.compute_torques(state, VelocityCommand(), 0.0)  # t = 0: all legs in stance
    assert controller.gait.step_frequency == 2.4
    # Asked from t = 0.15 s on, with FL and RR mid-swing: the switch waits for the next full stance.
    controller = LocomotionController(robot, cfg.gait, FixedFrequencyMPC(robot.mass, first=16))
    switched, t = None, 0.0
    for step in range(500):
        t = 0.002 * step
        previous_phases, previous_frequency = controller.gait.phases.copy(), controller.gait.step_frequency
        controller.compute_torques(state, VelocityCommand(), t)
        advanced = np.mod(controller.gait.phases - previous_phases, 1.0)
        np.testing.assert_allclose(advanced, (0.002 if step else 0.0) * previous_frequency, atol=1e-12)
        if step == 75:
            assert not controller.gait.contact().all()  # the request meets a swing in progress
        if controller.gait.step_frequency != previous_frequency:
            assert controller.gait.contact().all()  # switched in full stance: no swing was cut short
            switched = t
            break
    assert controller.gait.step_frequency == 2.4 and switched is not None and switched > 0.15


class IndifferentMPC(SamplingMPC):
    """Every force plan costs the same, so only the frequency regulariser tells the strata apart."""

    def __init__(self, *args):
        super().__init__(*args)
        self.kernel.costs = lambda params, batch, contact, *arrangement: torch.zeros(params.shape[0])


def indifferent_problem(robot, cfg):
    from tests.test_sampling import problem

    p = problem(robot, cfg)
    p.schedule = ContactSchedule(np.array([0.5, 0.0, 0.0, 0.5]), 1.4, 0.65)
    return p


def test_regulariser_makes_the_nominal_frequency_win_when_all_else_is_equal(config, robot_named):
    # Nominal last in the set: with the regulariser off, the tie would go to the first stratum (2.4 Hz).
    cfg = config("controller=naive", "controller.gait_adaptation.enabled=true", "controller.num_samples=64",
                 "controller.gait_adaptation.frequencies=[2.4,2.0,1.3]")
    robot = robot_named("aliengo")

    mpc = IndifferentMPC(cfg.controller, robot.mass, robot.composite_inertia, NaiveOptimizer)
    mpc.strata.step_frequency = torch.tensor(2.4)
    assert mpc.solve(indifferent_problem(robot, cfg)).step_frequency == pytest.approx(1.3)


@pytest.mark.parametrize("value", ["[]", "[0.0,1.3]", "[2.0,2.4]", "[-1.0,1.3]"])
def test_bad_frequency_sets_are_refused(config, value):
    with pytest.raises(ConfigError, match="controller.gait_adaptation.frequencies"):
        config("controller=naive", "controller.gait_adaptation.enabled=true",
               f"controller.gait_adaptation.frequencies={value}")


def test_gait_adaptation_needs_a_sampling_controller(config):
    with pytest.raises(ConfigCompositionException, match="controller.gait_adaptation"):
        config("controller=convex_mpc", "controller.gait_adaptation.enabled=true")


def test_schedule_stance_and_swing_times_follow_the_frequency(config):
    gait = GaitSchedule(config("gait=trot").gait)
    for f in (1.3, 2.0, 2.4):
        gait.set_step_frequency(f)
        assert gait.stance_duration == pytest.approx(0.65 / f)
        assert gait.swing_duration == pytest.approx(0.35 / f)


def test_regulariser_off_lets_the_tie_go_elsewhere(config, robot_named):
    """The control case of the test above: without rho the nominal frequency does not win by itself."""
    cfg = config("controller=naive", "controller.gait_adaptation.enabled=true", "controller.num_samples=64",
                 "controller.gait_adaptation.frequencies=[2.4,2.0,1.3]", "controller.gait_adaptation.weight=0")
    robot = robot_named("aliengo")

    mpc = IndifferentMPC(cfg.controller, robot.mass, robot.composite_inertia, NaiveOptimizer)
    assert mpc.solve(indifferent_problem(robot, cfg)).step_frequency != 1.3


def test_step_frequency_summary_times_the_return_to_nominal():
    from quadsbs.experiments.metrics import step_frequency_summary

    time = np.arange(0, 10, 0.01)
    frequency = np.where((time >= 2.1) & (time < 6.0), 2.4, 1.3)
    summary = step_frequency_summary(time, frequency, 1.3, push=(2.0, 5.0))
    assert summary["max_during_push"] == 2.4
    assert summary["back_to_nominal_after_push_s"] == pytest.approx(1.0)
    assert summary["share_at_nominal"] == pytest.approx(1 - 3.9 / 10, abs=0.01)
    stuck = step_frequency_summary(time, np.where(time >= 2.1, 2.4, 1.3), 1.3, push=(2.0, 5.0))
    assert stuck["back_to_nominal_after_push_s"] is None


def test_an_immediate_switch_retimes_the_swing_in_progress_without_a_phase_jump(config, robot_named):
    cfg = config("controller=naive_adaptive", "controller.gait_adaptation.switch=immediate")
    robot = robot_named("aliengo")
    controller = LocomotionController(robot, cfg.gait, FixedFrequencyMPC(robot.mass, first=16, cfg=cfg.controller))
    state = World(robot).state()
    for step in range(80):
        previous_phases, previous_frequency = controller.gait.phases.copy(), controller.gait.step_frequency
        controller.compute_torques(state, VelocityCommand(), 0.002 * step)
        np.testing.assert_allclose(np.mod(controller.gait.phases - previous_phases, 1.0),
                                   (0.002 if step else 0.0) * previous_frequency, atol=1e-12)
        if step == 75:  # the 16th solve, mid-swing
            assert controller.gait.step_frequency == 2.4 and not controller.gait.contact().all()
        elif step < 75:
            assert controller.gait.step_frequency == cfg.gait.step_frequency


def test_a_switch_on_level_waits_for_full_stance_while_a_swing_steps_down(config, robot_named):
    """``immediate_on_level`` re-times swings in progress as ``immediate`` does, except while a swinging leg
    lands more than 3 cm above or below where it lifted off (a stair down)."""
    cfg = config("controller=naive_adaptive", "controller.gait_adaptation.switch=immediate_on_level")
    robot = robot_named("aliengo")
    controller = LocomotionController(robot, cfg.gait, FixedFrequencyMPC(robot.mass, first=16, cfg=cfg.controller))
    controller.legs.lift_off[:] = robot.nominal_foot_positions
    contact = np.array([False, True, True, False])  # FL and RR swing
    targets = robot.nominal_foot_positions.copy()

    def retime(contact, targets):
        switch = controller.step_frequency_switch
        return switch.may_retime_swings(contact, targets[:, 2], controller.legs.lift_off[:, 2])

    assert retime(contact, targets)  # level: at once
    targets[0, 2] -= 0.12  # FL steps down a stair
    assert not retime(contact, targets)
    assert retime(~contact, targets)  # the leg stepping down is in stance: at once
    targets[0, 2] += 0.10  # 2 cm down: level
    assert retime(contact, targets)


def test_bad_switch_and_budget_settings_are_refused(config):
    with pytest.raises(ConfigCompositionException, match="controller.gait_adaptation.switch") as error:
        config("controller=naive", "controller.gait_adaptation.switch=sometimes")
    assert "expected one of [full_stance, immediate, immediate_on_level]" in str(error.value.__cause__)
    with pytest.raises(ConfigError, match="controller.solve.time_budget_ms"):
        config("controller=naive", "controller.solve.time_budget_ms=-1")


def check_strata_scores(mpc, robot, cfg) -> None:
    """All strata are scored in one call, each sample under its stratum's frequency: the same costs as each
    stratum scored as a fixed gait on its frequency's contact sequence, plus its frequency's cost. ``mpc``: a
    sampler of ``cfg`` with gait adaptation and 300 samples, eager or compiling (tests/test_compiled.py runs
    it on the compiled functions)."""
    from tests.test_sampling import problem

    p = problem(robot, cfg)
    p.schedule = ContactSchedule(np.array([0.62, 0.12, 0.12, 0.62]), 1.3, 0.65)  # legs switch at different steps per f
    mpc.compile_now(p)
    assert (mpc.kernels.functions is mpc.kernels.eager) == (not mpc.cfg.solve.compile)
    batch = mpc.batch(p)
    samples, frequencies = mpc.sample(mpc.noise.next_key())
    strata = mpc.strata.frequency_set
    assert torch.equal(frequencies, strata.repeat_interleave(100))
    contacts = mpc.kernel.contact(batch, strata).unbind(-1)  # each stratum's (N, 4)
    assert not all(torch.equal(contacts[0], c) for c in contacts[1:])
    fixed_gaits = torch.cat([mpc.kernel.costs(samples[:, i].T, batch, contact) for i, contact in enumerate(contacts)])
    fixed_gaits = fixed_gaits + mpc.kernel.cost.frequency_cost(frequencies)
    torch.testing.assert_close(mpc.score(samples, frequencies, batch), fixed_gaits, rtol=1e-5, atol=1e-3)


def test_strata_scored_in_one_call_cost_what_each_costs_as_a_fixed_gait(config, robot_named):
    from tests.test_sampling import make

    cfg = config("controller=naive_adaptive", "controller.num_samples=300", "controller.horizon=6")
    robot = robot_named("aliengo")
    check_strata_scores(make(cfg, robot, seed=3), robot, cfg)
