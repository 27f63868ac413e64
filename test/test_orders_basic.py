"""Angle-domain order tracking on synthetic signals with known orders."""
import math

import numpy as np
import pytest

from kdf_analysis.orders.tracker import OrderTracker


def signal(angle):
    return (5.0 + 2.0 * np.cos(1.5 * angle + 0.4) + 0.7 * np.cos(3.0 * angle - 2.0)
            + 0.3 * np.cos(2.0 * angle))


def test_stationary_orders_are_exact_and_neighbours_do_not_leak():
    dt, speed = 1e-4, 2000 * 2 * math.pi / 60
    t = np.arange(0.0, 2.0, dt)
    angle = speed * t + 0.123  # does not start on a window edge
    estimates = OrderTracker([1.5, 3.0, 2.5]).feed(t, angle, signal(angle))
    assert len(estimates) >= 10
    for e in estimates:
        # The loss of linear interpolation (0.02 % for the 3rd order here) is corrected.
        assert e.amplitudes == pytest.approx([2.0, 0.7, 0.0], abs=1e-12)
        assert e.phases[:2] == pytest.approx([0.4, -2.0], abs=1e-12)
        assert e.speed == pytest.approx(2000 * 2 * math.pi / 60, rel=1e-9)
        assert e.window_angle == pytest.approx(4 * math.pi)


def test_run_up_and_chunked_feeding_equal_one_batch():
    t = np.arange(0.0, 5.0, 5e-5)
    w0, w1 = 600 * 2 * math.pi / 60, 4000 * 2 * math.pi / 60
    angle = w0 * t + 0.5 * (w1 - w0) / 5.0 * t ** 2
    x = signal(angle)
    batch = OrderTracker([1.5, 3.0], hop_angle=math.pi).feed(t, angle, x)
    tracker = OrderTracker([1.5, 3.0], hop_angle=math.pi)
    chunked = []
    rng = np.random.default_rng(1)
    i = 0
    while i < t.size:
        n = int(rng.integers(1, 500))
        chunked.extend(tracker.feed(t[i:i + n], angle[i:i + n], x[i:i + n]))
        i += n
    assert len(chunked) == len(batch) > 50
    for a, b in zip(batch, chunked, strict=True):
        assert a.time == b.time and np.array_equal(a.amplitudes, b.amplitudes)
    for e in batch:
        assert e.amplitudes == pytest.approx([2.0, 0.7], abs=2e-3)
    speeds = [e.speed for e in batch]
    assert all(np.diff(speeds) > 0)


def test_time_going_back_restarts_tracking():
    t = np.arange(0.0, 1.0, 1e-4)
    angle = 300.0 * t
    tracker = OrderTracker([1.5])
    first = tracker.feed(t, angle, signal(angle))
    again = tracker.feed(t, angle, signal(angle))  # a bag loop: same times again
    assert len(again) == len(first) and again[0].time == first[0].time


def test_a_gap_longer_than_a_window_restarts_instead_of_bridging():
    t = np.arange(0.0, 1.0, 1e-4)
    angle = 300.0 * t
    tracker = OrderTracker([1.5])
    before = tracker.feed(t, angle, signal(angle))
    after = tracker.feed(t + 10.0, angle + 1000.0, signal(angle + 1000.0))
    window = 4 * math.pi
    # The grid again, not a bridge across the gap.
    first_start = math.ceil(1000.0 / window) * window
    # Every window but the first after each start (it seeds the trend) gives an estimate.
    assert len(before) == math.floor(angle[-1] / window) - 1
    assert len(after) == math.floor((angle[-1] + 1000.0 - first_start) / window) - 1
    assert all(e.time > 10.0 for e in after)


def test_a_rising_trend_does_not_leak_into_the_orders():
    # A run-up: the tracked signal (a speed) rises by 300 units over the record. Without
    # trend removal a plain window adds about 2 s / k to order k (s: rise per rad).
    t = np.arange(0.0, 2.0, 2e-5)
    angle = 150.0 * t + 20.0 * t ** 2
    rise = 150.0 * t
    value = rise + 2.0 * np.cos(1.5 * angle + 0.4) + 0.7 * np.cos(3.0 * angle - 2.0)
    estimates = OrderTracker([1.5, 3.0], hop_angle=2 * math.pi).feed(t, angle, value)
    slope = 150.0 / 190.0  # units per rad at the mid speed, for scale: 2 s / k = 1.05 for k = 1.5
    assert 2 * slope / 1.5 > 0.5
    for e in estimates:
        assert e.amplitudes == pytest.approx([2.0, 0.7], abs=0.02)


def test_angle_from_a_speed_signal_streams_and_tracks_like_the_angle():
    from kdf_analysis.orders.tracker import SpeedAngle
    t = np.arange(0.0, 3.0, 1e-4)
    w0, rise = 120.0, 40.0  # rad/s and rad/s^2: the trapezoid rule is exact for a linear speed
    speed = w0 + rise * t
    true = w0 * t + 0.5 * rise * t ** 2
    batch = SpeedAngle().feed(t, speed)
    assert batch == pytest.approx(true, abs=1e-9)
    streamed = SpeedAngle()
    chunks = [streamed.feed(t[i:i + 777], speed[i:i + 777]) for i in range(0, t.size, 777)]
    assert np.array_equal(np.concatenate(chunks), batch)
    value = signal(true)
    from_speed = OrderTracker([1.5, 3.0]).feed(t, batch, value)
    from_angle = OrderTracker([1.5, 3.0]).feed(t, true, value)
    assert len(from_speed) == len(from_angle) > 10
    for a, b in zip(from_speed, from_angle, strict=True):
        assert a.amplitudes == pytest.approx(b.amplitudes, abs=1e-6)
        assert a.phases == pytest.approx(b.phases, abs=1e-6)


def test_angle_from_speed_skips_nan_and_restarts_when_time_goes_back():
    from kdf_analysis.orders.tracker import SpeedAngle
    integrate = SpeedAngle()
    angles = integrate.feed([0.0, 1.0, 2.0, 3.0], [1.0, math.nan, 1.0, 3.0])
    assert np.isnan(angles[1])
    assert angles[2] == pytest.approx(2.0) and angles[3] == pytest.approx(4.0)
    assert integrate.feed_sample(0.5, 2.0) == 0.0
