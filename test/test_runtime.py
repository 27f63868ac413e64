"""The sim's pacing, its operating-point rate and the start gate of the publishing nodes, as
plain classes on numbers and wall times (no ROS)."""
import pytest

from kdf_sim.common.validation import InputError
from kdf_sim.runtime.control_rate import control_every, samples_with_control
from kdf_sim.runtime.pacing import Pacer
from kdf_sim.runtime.start_gate import StartGate

PERIOD = 1e-3  # s of sim time per sample (1 kHz)


def test_unpaced_is_one_sample_per_call_whatever_the_wall_time():
    pacer = Pacer(PERIOD, 0.0, now=0.0)
    assert pacer.timer_period == 0.0
    for now, steps in ((0.0, 0), (5.0, 3), (1e6, 10 ** 6)):
        assert pacer.due(now, steps) == 1


def test_paced_samples_follow_the_wall_clock_at_the_factor():
    # At factor 2, 1 ms samples come every 0.5 ms of wall time.
    pacer = Pacer(PERIOD, 2.0, now=10.0)
    assert pacer.timer_period == pytest.approx(0.5e-3)
    steps = 0
    # After 10.1, 25.2, 40.3 and 90.4 ms of wall time: all the samples whose sim time has
    # come (20.2, 50.4, 80.6 and 180.8 ms), none ahead of it.
    for now, expected in ((10.0101, 20), (10.0252, 50), (10.0403, 80), (10.0904, 180)):
        steps += pacer.due(now, steps)
        assert steps == expected
    assert pacer.due(10.0904, steps) == 0


def test_a_sim_behind_catches_up_a_bounded_number_per_call():
    pacer = Pacer(PERIOD, 1.0, now=0.0, max_due=200)
    steps = 0
    calls = 0
    while True:
        due = pacer.due(1.0005, steps)  # 1000 samples due at once
        if not due:
            break
        assert due <= 200
        steps += due
        calls += 1
    assert steps == 1000 and calls == 5


def test_a_new_factor_counts_from_where_the_sim_is():
    pacer = Pacer(PERIOD, 1.0, now=0.0)
    steps = pacer.due(0.1005, 0)  # 100 samples in the first 0.1 s
    assert steps == 100
    pacer.set_factor(4.0, now=0.2, steps=steps)  # 0.1 s of wall time not caught up: dropped
    assert pacer.real_time_factor == 4.0 and pacer.timer_period == pytest.approx(0.25e-3)
    assert pacer.due(0.2, steps) == 0
    assert pacer.due(0.2101, steps) == 40  # 10 ms of wall time: 40 ms of sim time
    # The start anchors the count again (the sim's first sample goes out then).
    pacer.restart(5.0, 140)
    assert pacer.due(5.0051, 140) == 20


@pytest.mark.parametrize('publish_rate, control_rate, every', [
    (1000.0, 0.0, 1), (1000.0, 1000.0, 1), (10000.0, 1000.0, 10), (10000.0, 2500.0, 4)])
def test_control_every_divides_the_publish_rate(publish_rate, control_rate, every):
    assert control_every(publish_rate, control_rate) == every


@pytest.mark.parametrize('control_rate', [300.0, 2000.0])
def test_a_control_rate_that_does_not_divide_is_refused(control_rate):
    with pytest.raises(InputError, match='control_rate: must divide publish_rate 1000 Hz'):
        control_every(1000.0, control_rate)


@pytest.mark.parametrize('every', [1, 3, 10])
def test_samples_with_control_counts_the_indices_on_the_control_rate(every):
    for published in range(0, 35):
        assert samples_with_control(published, every) == sum(
            1 for index in range(published) if index % every == 0)


def test_a_gate_of_no_subscribers_is_open_at_once():
    gate = StartGate(0)
    assert gate.open and gate.update(0, 0.0)


def test_the_gate_opens_after_the_grace_of_matched_subscribers_and_stays_open():
    gate = StartGate(2, grace=0.5)
    assert not gate.update(1, 0.0)
    assert not gate.update(2, 1.0)  # matched from here
    assert not gate.update(2, 1.4)
    assert not gate.update(1, 1.45)  # one went away: the grace starts again
    assert not gate.update(3, 1.5)
    assert not gate.update(3, 1.99)
    assert gate.update(2, 2.0) and gate.open
    assert gate.update(0, 2.1)  # open for good
