"""Tacho processing against closed forms: edges of pulse trains, the teeth of a 60-2 wheel
numbered at constant and rising speed with the gap found, missing and spurious pulses
repaired, the interpolated angle within the bound of its interpolation, and the speed of a
run-up from the signal alone (accuracy's record, no tacho)."""
import math

import numpy as np
import pytest

from kdf_analysis.orders import accuracy
from kdf_analysis.orders.tacho import angle_at, pulse_angles, pulse_times, speed_from_signal
from kdf_sim.common.units import REVOLUTION, RPM
from kdf_sim.common.validation import InputError

PLACES, MISSING = 60, 2


def rotation(start_rpm, stop_rpm, duration, start_angle=1.0):
    """Angle and its inverse of a run at constant acceleration."""
    w0 = start_rpm * RPM
    acceleration = (stop_rpm - start_rpm) * RPM / duration

    def angle(t):
        return start_angle + w0 * t + 0.5 * acceleration * t ** 2

    def time_at(theta):
        if acceleration == 0:
            return (theta - start_angle) / w0
        return (-w0 + np.sqrt(w0 ** 2 + 2 * acceleration * (theta - start_angle))) / acceleration
    return angle, time_at, acceleration


def wheel_pulses(start_rpm, stop_rpm, duration, start_angle=1.0):
    """The exact times of the teeth of a 60-2 wheel (tooth places 58 and 59 missing) and
    their places; place 0 is at angle 0 of the shaft."""
    angle, time_at, _ = rotation(start_rpm, stop_rpm, duration, start_angle)
    places = np.arange(math.ceil(start_angle / (REVOLUTION / PLACES)),
                       math.floor(angle(duration) / (REVOLUTION / PLACES)) + 1)
    places = places[places % PLACES < PLACES - MISSING]
    return time_at(places * REVOLUTION / PLACES), places


@pytest.mark.parametrize('start_rpm, stop_rpm', [(1500, 1500), (600, 4000)])
def test_a_60_2_wheel_is_numbered_and_its_gap_found(start_rpm, stop_rpm):
    times, places = wheel_pulses(start_rpm, stop_rpm, 5.0)
    times = times + np.random.default_rng(1).normal(0.0, 2e-6, times.size)  # 2 us jitter
    kept, angles, report = pulse_angles(times, PLACES, MISSING)
    assert np.array_equal(kept, times)
    # Angle 0 at the first tooth after the first gap: place 60 (the record starts at 1 rad).
    first_reference = places[np.flatnonzero(places % PLACES == 0)[0]]
    assert angles == pytest.approx((places - first_reference) * REVOLUTION / PLACES, abs=1e-12)
    assert report.references == pytest.approx(times[places % PLACES == 0].tolist())
    assert report.spurious == [] and report.missing == [] and report.irregular == []


def test_a_missing_and_a_spurious_pulse_are_repaired():
    times, places = wheel_pulses(600, 4000, 5.0)
    dropped = 200  # a tooth in the middle of the wheel
    extra = 0.3 * times[501] + 0.7 * times[500]  # a spike between two teeth
    damaged = np.sort(np.append(np.delete(times, dropped), extra))
    kept, angles, report = pulse_angles(damaged, PLACES, MISSING)
    assert report.spurious == [pytest.approx(extra)]
    assert report.missing == [(pytest.approx(times[dropped - 1]), 1)] and report.missing_count == 1
    assert np.array_equal(kept, np.delete(times, dropped))
    reference = places[np.flatnonzero(places % PLACES == 0)[0]]
    assert angles == pytest.approx((np.delete(places, dropped) - reference) * REVOLUTION / PLACES)
    # A tooth lost beside the gap: an interval of 4 pitches, still the reference.
    beside = int(np.flatnonzero(places % PLACES == 0)[2])
    kept, angles, report = pulse_angles(np.delete(times, beside), PLACES, MISSING)
    assert report.missing == [(pytest.approx(times[beside - 1]), 1)]
    assert len(report.references) == len(np.flatnonzero(places % PLACES == 0)) - 1


def test_pulse_edges_are_found_at_the_threshold_crossings():
    rate = 50_000.0
    t = np.arange(0.0, 0.2, 1.0 / rate)
    angle, time_at, _ = rotation(3000, 3600, 0.2, start_angle=0.0)
    # A smooth tooth signal, rising through 0 at each tooth (the one at t = 0 has no low
    # before it). Between samples -x and d - x rad of the sine around a zero, the chord
    # misses it by x (d - x)(d - 2 x) / 6 rad to third order in d, at most d^3 / 62: 1/300
    # of a sample here (d = 0.45 rad; a tenth more for the higher orders).
    found = pulse_times(t, np.sin(PLACES * angle(t)), threshold=0.0)
    expected = time_at(np.arange(1, found.size + 1) * REVOLUTION / PLACES)
    assert found.size >= math.floor(PLACES * angle(t[-1]) / REVOLUTION) - 1
    fastest = PLACES * 3600 * RPM  # rad/s of the tooth signal
    assert np.abs(found - expected).max() <= 1.1 * (fastest / rate) ** 3 / 62 / fastest
    # A square train ringing after each rise (4 kHz, dipping to 0.45 after 125 us): without
    # hysteresis a ring is an edge too; with 0.6 (levels 0.2 and 0.8) one edge per tooth,
    # each within a sample of the true one.
    phase = (PLACES * angle(t) / REVOLUTION) % 1.0
    since = phase * REVOLUTION / PLACES / (3300 * RPM)  # s since the last rise, about
    square = (phase < 0.5) * (1.0 + 0.7 * np.exp(-since / 5e-4) * np.cos(8e3 * math.pi * since))
    edges = pulse_times(t, square, threshold=0.5, hysteresis=0.6)
    assert edges.size == expected.size
    assert np.abs(edges - expected).max() <= 1.0 / rate
    assert pulse_times(t, square, threshold=0.5, hysteresis=0.0).size > 1.5 * expected.size
    with pytest.raises(InputError) as error:
        pulse_times(t, square[:-1])
    assert error.value.field == 'signal'
    with pytest.raises(InputError) as error:
        pulse_times(t, square, threshold=2.0)
    assert error.value.field == 'threshold'


@pytest.mark.parametrize('start_rpm, stop_rpm', [(1500, 1500), (600, 4000)])
def test_the_interpolated_angle_is_within_its_bound(start_rpm, stop_rpm):
    # Exact at constant speed; at a constant acceleration a within a * h^2 / 8 (linear
    # interpolation's error over the longest interval h, the gap's 3 pitches).
    times, places = wheel_pulses(start_rpm, stop_rpm, 5.0)
    kept, angles, _ = pulse_angles(times, PLACES, MISSING)
    samples = np.arange(times[0], times[-1], 1e-4)
    angle, _, acceleration = rotation(start_rpm, stop_rpm, 5.0)
    offset = angle(times[0]) - angles[0]
    error = angle_at(kept, angles, samples) + offset - angle(samples)
    bound = abs(acceleration) * np.diff(kept).max() ** 2 / 8
    assert np.abs(error).max() <= max(bound, 1e-11)
    if acceleration:
        assert np.abs(error).max() > 1e-3 * bound  # the bound is not loose by orders
    assert np.all(np.diff(angle_at(kept, angles, samples)) > 0)
    outside = angle_at(kept, angles, [times[0] - 1e-3, times[-1] + 1e-3])
    assert np.isnan(outside).all()


def test_speed_from_the_signal_of_a_run_up():
    # accuracy's run-up at 10 kHz: orders 1.5, 3 and 4.5 of 2, 0.7, 0.2, a mean, noise 0.2;
    # no tacho. Order 1.5 is the strongest.
    record = accuracy.run_up(np.random.default_rng(1), 20.0)
    angle, speed = speed_from_signal(record.time, record.value, 1.5, (500, 4500))
    truth = np.gradient(record.angle, record.time)
    assert np.abs(speed / truth - 1.0).max() < 5e-3
    assert np.median(np.abs(speed / truth - 1.0)) < 2e-4
    # The angle counts from the first sample: an offset (the phase there), nearly constant.
    error = angle - (record.angle - record.angle[0])
    assert angle[0] == 0.0 and np.ptp(error[(record.time > 1) & (record.time < 19)]) < 0.02


@pytest.mark.parametrize('call, field', [
    (lambda: pulse_angles([0.0, 1.0, 0.5, 2.0], 60, 2), 'times'),
    (lambda: pulse_angles(np.arange(100) * 1e-3, 0, 0), 'pulses_per_rev'),
    (lambda: pulse_angles(np.arange(100) * 1e-3, 60, 40), 'missing_teeth'),
    (lambda: pulse_angles(np.arange(100) * 1e-3, 60, 2), 'missing_teeth'),
    (lambda: angle_at([0.0, 1.0], [0.0, -1.0], [0.5]), 'angles_pulse'),
    (lambda: speed_from_signal(np.arange(1000) / 1e3, np.ones(1000), 1.5, (100, 50)),
     'speed_range_rpm'),
    (lambda: speed_from_signal(np.arange(1000) / 1e3, np.ones(1000), 1.5, (100, 30000)),
     'speed_range_rpm'),
    (lambda: speed_from_signal(np.arange(1000) / 1e3, np.ones(1000), 0.0, (100, 500)), 'order'),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(InputError) as error:
        call()
    assert error.value.field == field
