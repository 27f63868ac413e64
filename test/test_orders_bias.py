"""The order tracker's amplitudes and phases carry no interpolation loss: against the closed
form of linear interpolation's transfer (sinc^2), an independent quadrature of the tone
through the same samples, and pure tones up to 0.2 of the sample rate, stamps uniform or not."""
import math

import numpy as np
import pytest

from kdf_analysis.orders.tracker import OrderTracker, track_arrays
from kdf_analysis.orders.windows import WINDOWS, window_weight

SPEED = 2000 * math.pi / 30  # rad/s


def record(rate, seconds, jitter=0.0, seed=1, rise=0.0):
    """Stamps at ``rate`` (Hz), each moved by up to ``jitter`` of a period; angles of a shaft
    at 2000 rpm from 0.123 rad (no window edge on a sample), rising by ``rise`` of that speed
    per second."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    t = t + np.random.default_rng(seed).uniform(-jitter, jitter, t.size) / rate
    return t, SPEED * (t + 0.5 * rise * t ** 2) + 0.123


@pytest.mark.parametrize('window', list(WINDOWS))
def test_the_gain_is_sinc_squared_for_uniform_samples(window):
    # 60 samples per revolution, the window edges on samples: linear interpolation's transfer
    # sinc^2(k h / 2) for every order, whatever the window.
    h = 2 * math.pi / 60
    theta = np.arange(0, 40 * 60) * h
    t = theta / SPEED
    revs = {'rectangular': 2, 'hann': 4, 'flattop': 10}[window]
    orders = [1.5, 3.0, 6.0, 12.0]
    result = track_arrays(t, theta, np.cos(1.5 * theta), orders, revs * 2 * math.pi, 2 * math.pi,
                          window=window)
    u = np.array(orders) * h / 2
    assert result['gain'] == pytest.approx(np.broadcast_to((np.sin(u) / u) ** 2,
                                                           result['gain'].shape), abs=1e-12)


def quadrature_gain(theta, k, start, width, window):
    """What a unit tone exp(i k theta), sampled at ``theta`` and taken as linear between its
    samples, gives through the window: 10-point Gauss-Legendre on each piece between samples
    (independent of the tracker)."""
    knots = np.concatenate([[start], theta[(theta > start) & (theta < start + width)],
                            [start + width]])
    nodes, weights = np.polynomial.legendre.leggauss(10)
    middle, half = 0.5 * (knots[1:] + knots[:-1]), 0.5 * np.diff(knots)
    dense = (middle[:, None] + half[:, None] * nodes).ravel()
    weight = (half[:, None] * weights).ravel()
    tone = (np.interp(dense, theta, np.cos(k * theta))
            + 1j * np.interp(dense, theta, np.sin(k * theta)))
    w = window_weight(window, (dense - start) / width)
    return np.sum(weight * w * tone * np.exp(-1j * k * dense)) / np.sum(weight * w)


@pytest.mark.parametrize('window', list(WINDOWS))
def test_the_gain_of_uneven_stamps_is_that_of_the_same_segments(window):
    t, theta = record(2000.0, 1.0, jitter=0.4)
    revs = {'rectangular': 2, 'hann': 4, 'flattop': 10}[window]
    width = revs * 2 * math.pi
    result = track_arrays(t, theta, np.cos(3 * theta), [3.0, 12.0], width, 2 * math.pi,
                          window=window)
    for w in (0, len(result['time']) // 2):
        start = result['angle'][w] - width / 2
        for j, k in enumerate((3.0, 12.0)):
            assert result['gain'][w, j] == pytest.approx(
                quadrature_gain(theta, k, start, width, window), abs=1e-11)


CASES = [(0.05, 0.0, 0.0), (0.1, 0.0, 0.0), (0.2, 0.0, 0.0), (0.05, 1e-3, 0.0), (0.1, 1e-3, 0.0),
         (0.2, 1e-3, 0.0), (0.05, 0.0, 0.125), (0.1, 0.0, 0.125)]


@pytest.mark.parametrize('window', list(WINDOWS))
@pytest.mark.parametrize('fraction, jitter, rise', CASES)
def test_a_tone_up_to_a_fifth_of_the_sample_rate_has_no_bias(window, fraction, jitter, rise):
    # Order 3 at 2000 rpm is 100 Hz: the sample rate sets the tone's fraction of it. Uncorrected,
    # linear interpolation loses (pi f / fs)^2 / 3: 13 % at 0.2. Stamps jittered by 0.1 % of a
    # period, or a run-up 2000 -> 3000 rpm in 4 s (uneven angle steps): the tone's image (its
    # conjugate through the uneven segments) is left uncorrected, about 3 d (pi f / fs)^2 / 3
    # for a relative change d of the steps over a window (9e-4 at 0.2 for this run-up, which
    # is why it stops at 0.1).
    t, theta = record(100.0 / fraction, 4.0, jitter, rise=rise)
    value = 5.0 + 1.3 * np.cos(3.0 * theta - 1.1)
    revs = {'rectangular': 2, 'hann': 4, 'flattop': 10}[window]
    result = track_arrays(t, theta, value, [3.0], revs * 2 * math.pi, 2 * math.pi, window=window)
    assert len(result['time']) > 10
    assert np.max(np.abs(result['amplitudes'][:, 0] / 1.3 - 1)) < 5e-4
    assert np.max(np.abs(np.angle(np.exp(1j * (result['phases'][:, 0] + 1.1))))) < 5e-4


def test_orders_beyond_0_4_of_the_sample_rate_are_muted_not_aliased():
    t, theta = record(1000.0, 1.0)  # order 12 at 2000 rpm: 400 Hz, 0.4 of 1 kHz
    result = track_arrays(t, theta, np.cos(3 * theta), [3.0, 11.5, 12.5], 4 * math.pi)
    assert np.isfinite(result['amplitudes'][:, :2]).all()
    assert np.isnan(result['amplitudes'][:, 2]).all()


@pytest.mark.parametrize('window', list(WINDOWS))
def test_live_and_offline_are_the_same_to_the_last_bit(window):
    t, theta = record(3000.0, 3.0, jitter=0.3)
    theta = theta + 0.002 * theta ** 1.5  # a run-up
    value = theta * 0.1 + np.cos(1.5 * theta) + 0.3 * np.cos(4.5 * theta + 1)
    revs = {'rectangular': 2, 'hann': 4, 'flattop': 10}[window]
    offline = track_arrays(t, theta, value, [1.5, 3.0, 4.5], revs * 2 * math.pi, 2 * math.pi,
                           window=window, chunk=5000)
    tracker = OrderTracker([1.5, 3.0, 4.5], revs * 2 * math.pi, 2 * math.pi, window)
    live = []
    for sample in zip(t.tolist(), theta.tolist(), value.tolist(), strict=True):
        live += tracker.feed_sample(*sample)
    assert len(live) == len(offline['time']) > 20
    assert np.array_equal([e.amplitudes for e in live], offline['amplitudes'])
    assert np.array_equal([e.phases for e in live], offline['phases'])
    assert np.array_equal([e.amplitude_uncertainties for e in live],
                          offline['amplitude_uncertainties'])
