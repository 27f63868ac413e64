"""The order tracker's amplitudes and phases carry no interpolation loss and no image of the
tone's conjugate: against the closed form of linear interpolation's transfer (sinc^2), an
independent quadrature of the tone and of its conjugate through the same samples, and pure
tones up to 0.2 of the sample rate, stamps uniform, jittered or of a run-up."""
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


def _pieces(theta, start, width):
    """10-point Gauss-Legendre nodes and weights on each piece between samples of
    [start, start + width]."""
    knots = np.concatenate([[start], theta[(theta > start) & (theta < start + width)],
                            [start + width]])
    nodes, weights = np.polynomial.legendre.leggauss(10)
    middle, half = 0.5 * (knots[1:] + knots[:-1]), 0.5 * np.diff(knots)
    return (middle[:, None] + half[:, None] * nodes).ravel(), (half[:, None] * weights).ravel()


def quadrature_gain(theta, k, start, width, window, sign=1, hop=2 * math.pi):
    """What a unit tone exp(i sign k theta), sampled at ``theta`` and taken as linear between
    its samples, gives at order k through the window, less the line the tracker removes (the
    tone's mean over the window and the trend from the mean of the window a hop before), by
    quadrature (independent of the tracker)."""
    def tone(at):
        return (np.interp(at, theta, np.cos(k * theta))
                + 1j * sign * np.interp(at, theta, np.sin(k * theta)))
    dense, weight = _pieces(theta, start, width)
    before, weight_before = _pieces(theta, start - hop, width)
    mean = np.sum(weight * tone(dense)) / width
    trend = (mean - np.sum(weight_before * tone(before)) / width) / hop
    line = mean + trend * (dense - start - 0.5 * width)
    w = window_weight(window, (dense - start) / width)
    return (np.sum(weight * w * (tone(dense) - line) * np.exp(-1j * k * dense))
            / np.sum(weight * w))


@pytest.mark.parametrize('window', list(WINDOWS))
def test_the_gains_of_uneven_stamps_are_those_of_the_same_segments(window):
    # G (the tone) and H (its conjugate, the image an uneven sampling and a window over no
    # whole number of its periods pass to order k): order 1.3 spans no whole number of
    # periods of a window.
    t, theta = record(2000.0, 1.0, jitter=0.4)
    revs = {'rectangular': 2, 'hann': 4, 'flattop': 10}[window]
    width = revs * 2 * math.pi
    orders = (3.0, 12.0, 1.3)
    result = track_arrays(t, theta, np.cos(3 * theta), orders, width, 2 * math.pi,
                          window=window)
    for w in (0, len(result['time']) // 2):
        start = result['angle'][w] - width / 2
        for j, k in enumerate(orders):
            assert result['gain'][w, j] == pytest.approx(
                quadrature_gain(theta, k, start, width, window), abs=1e-11)
            image = quadrature_gain(theta, k, start, width, window, sign=-1)
            assert result['image'][w, j] == pytest.approx(image, abs=1e-11)
            assert abs(image) > 1e-5  # there is an image to correct


# Stamps: uniform, jittered by 0.1 % and 2 % of a period, and run-ups 2000 -> 3000 rpm in 4 s
# (250 rpm/s) and 2000 -> 4000 rpm in 1 s (2000 rpm/s) with the exact angle; (jitter, rise of
# the speed per second as a fraction of 2000 rpm, seconds).
STAMPS = {'uniform': (0.0, 0.0, 4.0), 'jitter 0.1 %': (1e-3, 0.0, 4.0),
          'jitter 2 %': (2e-2, 0.0, 4.0), '250 rpm/s': (0.0, 0.125, 4.0),
          '2000 rpm/s': (0.0, 1.0, 1.0)}


@pytest.mark.parametrize('window', list(WINDOWS))
@pytest.mark.parametrize('stamps', list(STAMPS))
@pytest.mark.parametrize('fraction', [0.05, 0.1, 0.2])
def test_a_tone_up_to_a_fifth_of_the_sample_rate_has_no_bias(window, stamps, fraction):
    # Order 3, at ``fraction`` of the sample rate at the fastest (uncorrected, linear
    # interpolation loses (pi f / fs)^2 / 3: 13 % at 0.2; the tone's image through uneven
    # steps, about 3 d (pi f / fs)^2 / 3 for a relative change d of the steps over a window,
    # was 2.6e-3 at 0.2 with a 2 % jitter): against the tone's own amplitude and phase, every
    # window. The issue asks 5e-4; both are corrected exactly, to rounding.
    jitter, rise, seconds = STAMPS[stamps]
    fastest = 3.0 * SPEED * (1.0 + rise * seconds) / (2 * math.pi)  # Hz
    t, theta = record(fastest / fraction, seconds, jitter, rise=rise)
    value = 5.0 + 1.3 * np.cos(3.0 * theta - 1.1)
    revs = {'rectangular': 2, 'hann': 4, 'flattop': 10}[window]
    result = track_arrays(t, theta, value, [3.0], revs * 2 * math.pi, 2 * math.pi, window=window)
    assert len(result['time']) > 10
    assert np.max(np.abs(result['amplitudes'][:, 0] / 1.3 - 1)) < 1e-9
    assert np.max(np.abs(np.angle(np.exp(1j * (result['phases'][:, 0] + 1.1))))) < 1e-9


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
