"""Accuracy of the order tracker on synthetic records with known truth, against the
Cramer-Rao bound of each window plus the stated bias budget (kdf_analysis.accuracy)."""
import math

import numpy as np
import pytest

from kdf_analysis.orders import accuracy

STEADY = ('stationary_noise', 'run_up_20s', 'run_up_2s', 'close_orders', 'encoder')


@pytest.fixture(scope='module')
def results():
    return {r['case']: r for r in accuracy.run()}


def test_every_case_is_within_4_sigma_plus_its_bias_budget(results):
    assert set(results) == set(STEADY) | {'amplitude_step', 'resonance'}
    for name, result in results.items():
        assert result['windows'] > 50, name
        for order in result['orders']:
            assert order['amplitude_excess_sigmas'] <= accuracy.SIGMAS, (name, order)
            if order['phase_excess_sigmas'] is not None:
                assert order['phase_excess_sigmas'] <= accuracy.SIGMAS, (name, order)


def test_constant_orders_are_limited_by_noise_alone_and_reach_the_bound(results):
    # The bias budget is a small part of the tolerance where the truth does not change,
    # so these cases test the bound itself: the scatter is sigma and so is what is reported.
    for name in STEADY:
        for order in results[name]['orders']:
            assert order['bias_budget_max'] < 0.8 * order['sigma_median'], (name, order)
            assert 0.85 < order['scatter_over_sigma'] < 1.15, (name, order)
            assert 0.9 < order['reported_over_sigma'] < 1.1, (name, order)
        assert results[name]['orders'][0]['phase_windows'] == results[name]['windows']


def test_close_orders_are_resolved(results):
    weak = [o for o in results['close_orders']['orders'] if o['order'] in (2.0, 3.5)]
    # 0.2 and 0.07 beside 2.0 and 0.7: no leakage beyond the noise.
    for order in weak:
        assert order['amplitude_error_max'] < 4.4 * order['sigma_median'] + 1e-4
        assert order['phase_windows'] == results['close_orders']['windows']


def test_a_resonance_is_followed_in_amplitude_and_phase(results):
    third = results['resonance']['orders'][1]
    # The phase is judged over the windows where the 3rd order stands clear (round the mode).
    assert third['phase_windows'] > 100


def test_latency_of_an_amplitude_step_at_600_rpm(results):
    latency = results['amplitude_step']['latency']
    assert latency['steps'] >= 8
    assert latency['speed_rpm'] == pytest.approx(600.0)
    assert latency['latency_max_s'] <= latency['cycle_s'] + latency['window_half_width_s']
    # The estimate that shows half the step is stamped at most one hop after it.
    hop_s = accuracy.HOP / (600 * 2 * math.pi / 60)
    assert 0.0 <= latency['stamp_offset_min_s'] and latency['stamp_offset_max_s'] <= hop_s + 1e-4


def test_the_cases_are_what_they_say():
    rng = np.random.default_rng(0)
    record = accuracy.encoder(rng)
    count = 2 * math.pi / accuracy.ENCODER_COUNTS
    error = record.angle - record.true_angle
    assert np.all(np.diff(record.angle) >= 0)  # an encoder never runs back
    assert np.std(error) == pytest.approx(record.angle_error_sd, rel=0.05)
    assert np.max(np.abs(error)) < count / 2 + 5 * accuracy.ENCODER_PITCH_SD
    ramp = accuracy.run_up(rng, 2.0)
    speed = np.diff(ramp.angle) * accuracy.SAMPLE_RATE * 60 / (2 * math.pi)
    assert speed[0] == pytest.approx(600, rel=1e-3) and speed[-1] == pytest.approx(4000, rel=1e-3)
    peak = accuracy.resonance(rng)
    theta = np.linspace(peak.angle[0], peak.angle[-1], 20000)
    third = np.abs(peak.truth(theta)[1])
    peak_speed = np.gradient(peak.angle, peak.time) * 60 / (2 * math.pi)
    at = np.interp(theta[np.argmax(third)], peak.angle, peak_speed)
    assert at == pytest.approx(1100, rel=0.01) and third.max() == pytest.approx(0.7, rel=0.01)


@pytest.fixture(scope='module')
def vold_kalman_results():
    from kdf_analysis.orders import accuracy_vk
    return {r['case']: r for r in accuracy_vk.run_vold_kalman()}


def test_vold_kalman_is_within_4_sigma_plus_its_bias_budget(vold_kalman_results):
    # sigma: envelope_noise_sd of the bandwidth; the budget: the ideal filter's response to
    # the truth (by FFT of its closed form), not the filter's own output.
    assert set(vold_kalman_results) == set(STEADY) | {'amplitude_step', 'resonance'}
    for name, result in vold_kalman_results.items():
        assert result['windows'] > 5000, name
        for order in result['orders']:
            assert order['amplitude_excess_sigmas'] <= accuracy.SIGMAS, (name, order)
            assert order['phase_excess_sigmas'] <= accuracy.SIGMAS, (name, order)


def test_vold_kalman_budget_is_what_the_step_and_the_resonance_do(vold_kalman_results):
    # Where the truth changes the error is the filter's smoothing: the budget is not vacuous.
    for name, j in (('amplitude_step', 0), ('resonance', 1)):
        order = vold_kalman_results[name]['orders'][j]
        assert order['bias_budget_max'] > 5 * order['sigma_median'], name
        assert 0.7 < order['amplitude_error_max'] / order['bias_budget_max'] < 1.2, (name, order)


def test_vold_kalman_steady_scatter_is_the_predicted_one(vold_kalman_results):
    # The scatter of each quadrature of the envelope error against envelope_noise_sd: each
    # within 4 standard errors of its estimate (from the independent values the bandwidth
    # leaves), and all of them pooled within 4 of theirs.
    pooled, count = 0.0, 0.0
    for name in STEADY:
        result = vold_kalman_results[name]
        independent = 2 * result['windows'] / result['samples_per_sd']  # both quadratures
        for order in result['orders']:
            assert order['bias_budget_max'] < 0.8 * order['sigma_median'], (name, order)
            ratio = order['scatter_over_sigma']
            assert abs(ratio - 1) < 4 / math.sqrt(2 * independent), (name, order)
            pooled += independent * ratio ** 2
            count += independent
    assert math.sqrt(pooled / count) == pytest.approx(1.0, abs=4 / math.sqrt(2 * count))
