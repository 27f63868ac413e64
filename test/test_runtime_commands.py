"""The sim's check of actuator commands and the status it reports, and its loop-latency ring,
as plain classes (no ROS)."""
import math

import numpy as np
import pytest

from kdf_sim.dynamics.simulation import actuators
from kdf_sim.runtime.command_check import ActuatorStatus, CommandCheck, command_problem
from kdf_sim.runtime.latency import LatencyRing

E_MAX = 0.003  # m


@pytest.fixture
def check():
    eccentricity, phase = actuators(E_MAX, 0.02, 3.0, 0.02)
    return CommandCheck(eccentricity, phase)


@pytest.mark.parametrize('e, phase, reason', [
    (math.nan, 0.0, 'must be finite'), (0.001, math.inf, 'must be finite'),
    (-0.001, 0.0, 'eccentricity -0.001 m outside [0, 0.003] m'),
    (3.0, 0.0, 'eccentricity 3 m outside [0, 0.003] m'),  # mm given as m
    (0.001, 10.0, 'phase 10 rad outside [-pi, pi]'), (0.001, -3.2, 'outside [-pi, pi]')])
def test_invalid_commands_are_named(e, phase, reason):
    problem = command_problem(e, phase, E_MAX)
    assert problem.startswith('actuator_command rejected: ') and reason in problem


@pytest.mark.parametrize('e, phase', [(0.0, 0.0), (E_MAX, math.pi), (0.001, -math.pi),
                                      (E_MAX + 1e-10, 0.0), (-1e-10, math.pi + 1e-10)])
def test_valid_commands_include_the_ends_and_rounding_beyond(e, phase):
    assert command_problem(e, phase, E_MAX) is None


def test_a_valid_command_moves_the_actuators(check):
    assert check.receive(0.002, 0.5) is None
    assert (check.eccentricity.command, check.phase.command) == (0.002, 0.5)
    assert check.status() is ActuatorStatus.TRACKING
    check.eccentricity.step(1e-3)  # 2 mm at 20 mm/s takes 0.1 s: rate limited on the way
    assert check.status() is ActuatorStatus.RATE_LIMITED


def test_a_rejected_command_leaves_the_last_valid_one(check):
    check.receive(0.002, 0.5)
    problem = check.receive(math.nan, 0.5)
    assert 'must be finite' in problem and check.last_rejection == problem
    assert (check.eccentricity.command, check.phase.command) == (0.002, 0.5)
    assert check.rejected_commands == 1 and check.status() is ActuatorStatus.REJECTED
    check.receive(0.0025, 0.5)  # the next valid command clears the rejection
    assert check.status() is ActuatorStatus.TRACKING and check.rejected_commands == 1


def test_a_command_rounded_beyond_the_travel_is_held_at_its_end(check):
    assert check.receive(E_MAX + 1e-10, 0.0) is None
    assert check.eccentricity.command == E_MAX
    assert check.status() is ActuatorStatus.AT_LIMIT
    check.receive(math.nan, 0.0)
    assert check.status() is ActuatorStatus.REJECTED  # a rejection is reported first
    check.receive(0.001, 0.0)
    assert check.status() is ActuatorStatus.TRACKING


def test_latency_is_from_the_sample_leaving_to_its_answer():
    ring = LatencyRing(interval_ns=1_000_000)
    ring.sent(0, 10.0)
    ring.sent(1_000_000, 10.001)
    assert ring.answer(1_000_000, 10.0015) and ring.answer(0, 10.002)
    assert not ring.answer(0, 10.003)  # answered twice: counted once
    assert not ring.answer(5_000_000, 10.004)  # never sent
    assert ring.answered == 2
    assert ring.latencies(skip_s=0.0) == pytest.approx([0.0005, 0.002])


def test_samples_awaiting_an_answer_are_bounded():
    ring = LatencyRing(interval_ns=1_000_000, window=3)
    for k in range(5):
        ring.sent(k, float(k))
    assert not ring.answer(0, 10.0) and not ring.answer(1, 10.0)  # dropped, the oldest first
    assert ring.answer(2, 10.0) and ring.answer(4, 10.0)


def test_the_ring_keeps_the_last_latencies_oldest_first():
    ring = LatencyRing(interval_ns=1_000_000, size=4)
    for k in range(6):
        ring.sent(k, 0.0)
        ring.answer(k, 0.001 * (k + 1))
    assert ring.answered == 6
    assert ring.latencies() == pytest.approx([0.003, 0.004, 0.005, 0.006])


def test_the_first_half_second_is_left_out_while_kept():
    # Operating-point samples every 1 ms: the first 500 answers are the start-up's.
    ring = LatencyRing(interval_ns=1_000_000)
    for k in range(800):
        ring.sent(k * 1_000_000, k * 1e-3)
        ring.answer(k * 1_000_000, k * 1e-3 + (0.01 if k < 500 else 0.001))
    tail = ring.latencies(skip_s=0.5)
    assert tail.size == 300 and np.allclose(tail, 0.001)
    assert ring.latencies(skip_s=0.0).size == 800
    assert LatencyRing(1_000_000).latencies().size == 0
