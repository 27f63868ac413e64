"""Window shapes of the order tracker against closed forms: their leakage onto neighbouring
window harmonics (a_j / 2 a_0, none from M on), their noise bandwidth, amplitude-correct
normalisation, and orders inside the mean's main lobe refused."""
import math

import numpy as np
import pytest

from kdf_analysis.orders.tracker import OrderTracker, track_arrays
from kdf_analysis.orders.windows import WINDOWS, main_lobe, noise_bandwidth, window_weight
from kdf_sim.common.validation import InputError

REVS = 10  # window harmonics 0.1 order apart
SPEED = 1500 * math.pi / 30


def stationary(value_of, seconds=8.0, rate=10_000.0, noise=0.0, seed=0):
    t = np.arange(0.0, seconds, 1.0 / rate)
    theta = SPEED * t + 0.321
    return t, theta, value_of(theta) + np.random.default_rng(seed).normal(0, noise, t.size)


def test_the_shapes_are_the_published_ones():
    assert window_weight('hann', [0.0, 0.25, 0.5]) == pytest.approx([0.0, 0.5, 1.0])
    assert window_weight('flattop', [0.5])[0] == pytest.approx(1.0, abs=1e-6)  # peak 1
    assert noise_bandwidth('rectangular') == 1.0 and noise_bandwidth('hann') == 1.5
    assert noise_bandwidth('flattop') == pytest.approx(3.77, abs=0.01)  # as published
    assert [main_lobe(w) for w in WINDOWS] == [1, 2, 5]


@pytest.mark.parametrize('window', list(WINDOWS))
def test_leakage_onto_window_harmonics_is_a_j_over_2_a_0(window):
    a = np.array(WINDOWS[window])
    h = SPEED / 10_000.0  # rad between samples

    def sinc2(k):
        return (math.sin(k * h / 2) / (k * h / 2)) ** 2
    # A tone of amplitude 1 at order 3 + j / REVS, estimated at order 3: its leak comes through
    # its own interpolation transfer, corrected by that of order 3.
    for j in range(7):
        t, theta, x = stationary(lambda th, j=j: np.cos((3.0 + j / REVS) * th))
        result = track_arrays(t, theta, x, [3.0], REVS * 2 * math.pi, 2 * math.pi, window=window)
        expected = abs(a[j]) / (2 * a[0]) if 0 < j < a.size else (1.0 if j == 0 else 0.0)
        expected *= sinc2(3.0 + j / REVS) / sinc2(3.0)
        assert result['amplitudes'][:, 0] == pytest.approx(expected, abs=1e-9), (window, j)


@pytest.mark.parametrize('window', list(WINDOWS))
def test_the_scatter_in_noise_is_the_bound_times_the_noise_bandwidth(window):
    # White noise 0.2 over N samples: sd of an amplitude sqrt(2 s^2 / N) for a rectangular
    # window, sqrt(ENBW) times that for the others; the tracker reports the same.
    errors, reported = [], []
    for seed in range(6):
        t, theta, x = stationary(lambda th: 2.0 * np.cos(3.0 * th + 0.5), 10.0, 2000.0, 0.2,
                                 seed)
        result = track_arrays(t, theta, x, [3.0], 2 * 2 * math.pi * main_lobe(window),
                              2 * 2 * math.pi * main_lobe(window), window=window)
        errors.extend(result['amplitudes'][:, 0] - 2.0)
        reported.extend(result['amplitude_uncertainties'][:, 0])
    samples = 2 * main_lobe(window) * 2000.0 / (SPEED / (2 * math.pi))
    bound = math.sqrt(2 * 0.2 ** 2 / samples * noise_bandwidth(window))
    assert np.median(reported) == pytest.approx(bound, rel=0.05)
    assert np.std(errors) == pytest.approx(bound, rel=0.2)
    assert abs(np.mean(errors)) < 3 * bound / math.sqrt(len(errors))


@pytest.mark.parametrize('window', list(WINDOWS))
@pytest.mark.parametrize('order', [1.33, 4.71])
def test_a_tone_between_window_harmonics_is_exact(window, order):
    # These orders span no whole number of periods over a window: the tone's conjugate leaks
    # through the window and the tone's mean over it is not zero (the line the tracker
    # removes takes some of the tone). Both are in what the unit tone and its conjugate give,
    # from which a real tone is solved exactly (uncorrected: 7 % and 0.9 % off with the
    # rectangular window).
    revs = 2 * main_lobe(window)
    t, theta, x = stationary(lambda th: 1.3 * np.cos(order * th - 1.1), seconds=1.0,
                             rate=5000.0)
    result = track_arrays(t, theta, x, [order], revs * 2 * math.pi, 2 * math.pi, window=window)
    assert len(result['time']) >= 5
    assert result['amplitudes'][:, 0] == pytest.approx(1.3, rel=1e-10)
    assert np.abs(np.angle(np.exp(1j * (result['phases'][:, 0] + 1.1)))).max() < 1e-10


def test_orders_in_the_mean_s_main_lobe_are_refused():
    with pytest.raises(InputError, match='main lobe'):
        OrderTracker([0.5, 1.5], 4 * math.pi, window='hann')  # Hann over 2 rev: lobe to 1
    OrderTracker([0.5, 1.5], 8 * math.pi, window='hann')  # over 4 rev: 0.5 is clear
    with pytest.raises(InputError, match='window'):
        OrderTracker([1.5], window='kaiser')
