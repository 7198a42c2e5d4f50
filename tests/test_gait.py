import numpy as np
import pytest

from quadsbs.gait import GaitSchedule, paired_legs


@pytest.mark.parametrize("gait", ["trot", "pace", "bound", "crawl"])
def test_duty_factor_is_respected(config, gait):
    schedule = GaitSchedule(config(f"gait={gait}").gait)
    dt = 0.001
    steps = int(round(1.0 / (schedule.step_frequency * dt)))  # one cycle
    stance = np.zeros(4)
    for _ in range(steps):
        stance += schedule.contact()
        schedule.advance(dt)
    np.testing.assert_allclose(stance / steps, schedule.duty_factor, atol=2.0 / steps)


def test_trot_pairs_diagonal_legs(config):
    schedule = GaitSchedule(config("gait=trot").gait)
    for _ in range(500):
        schedule.advance(0.002)
        fl, fr, rl, rr = schedule.contact()
        assert fl == rr and fr == rl


@pytest.mark.parametrize("gait, pairs", [("trot", ((1, 2), (0, 3))), ("pace", ((1, 3), (0, 2))),
                                         ("bound", ((2, 3), (0, 1))), ("crawl", ()), ("stand", ())])
def test_the_legs_that_step_together_are_paired(config, gait, pairs):
    assert paired_legs(config(f"gait={gait}").gait.phase_offsets) == pairs


def test_contact_sequence_matches_stepping_the_schedule(config):
    schedule = GaitSchedule(config("gait=trot").gait)
    schedule.advance(0.123)
    sequence = schedule.schedule().contact_sequence(horizon=12, dt=0.02)
    stepped = GaitSchedule(config("gait=trot").gait)
    stepped.phases = schedule.phases.copy()
    for k in range(12):
        np.testing.assert_array_equal(sequence[k], stepped.contact())
        stepped.advance(0.02)


def test_frequency_change_keeps_phases_continuous(config):
    schedule = GaitSchedule(config("gait=trot").gait)
    schedule.advance(0.3)
    before = schedule.phases.copy()
    schedule.set_step_frequency(2.4)
    np.testing.assert_array_equal(schedule.phases, before)
    schedule.advance(0.002)
    np.testing.assert_allclose(np.mod(schedule.phases - before, 1.0), 0.002 * 2.4, atol=1e-12)
    # Stance and swing durations follow T_st = D_f / f and T_sw = (1 - D_f) / f.
    assert schedule.stance_duration == pytest.approx(0.65 / 2.4)
    assert schedule.swing_duration == pytest.approx(0.35 / 2.4)


def test_stand_keeps_all_legs_in_stance(config):
    schedule = GaitSchedule(config("gait=stand").gait)
    for _ in range(1000):
        schedule.advance(0.002)
        assert schedule.contact().all()
    assert schedule.schedule().contact_sequence(12, 0.02).all()


def test_asking_for_the_rate_of_now_withdraws_a_waiting_request(config):
    schedule = GaitSchedule(config("gait=trot").gait)
    schedule.advance(0.3)
    assert not schedule.contact().all()  # mid-swing: a request waits for full stance
    nominal = schedule.step_frequency
    schedule.request_step_frequency(2.4)
    schedule.apply_requested_step_frequency()
    assert schedule.requested_step_frequency == 2.4 and schedule.step_frequency == nominal
    schedule.request_step_frequency(nominal)
    assert schedule.requested_step_frequency is None
    while not schedule.contact().all():
        schedule.advance(0.002)
    schedule.apply_requested_step_frequency()
    assert schedule.step_frequency == nominal
