"""Accuracy of the Vold-Kalman order filter (``kdf_analysis.orders.vold_kalman``) on the
records of ``kdf_analysis.orders.accuracy`` (pure; no rclpy), judged as the tracker's windows
are, against ``tolerance = SIGMAS sigma + bias budget``, at every sample of the record's
interior (the first and last ``1.25 / B``, where the record's ends still weigh more than 1e-3 of
an estimate, are left out):

- sigma: the scatter of an envelope in white noise, ``envelope_noise_sd`` of
  ``kdf_analysis.orders.vold_kalman_response`` (for the amplitude and for amplitude times
  phase), the encoder's angle errors counted as noise as for the windows;
- bias: what the ideal filter makes of the noise-free truth, to first order. The envelope is
  smoothed, ``e_k = H c_k - c_k`` with ``H(f) = 1 / (1 + (sqrt 2 - 1) (f / B)^4)`` applied to
  ``c_k(t)`` by FFT; and through the real data term the other orders' errors, and every
  order's conjugate, reach order k shifted by their order difference (sum):
  ``H [sum_{l != k} e_l exp(i (l - k) angle) + sum_l conj(e_l) exp(-i (l + k) angle)]``;
  plus the encoder's ``|c| k^2 e^2 / 2`` as for the windows.
"""
import math
from collections.abc import Callable

import numpy as np
from scipy.fft import fft, ifft, next_fast_len
from scipy.integrate import quad

from kdf_analysis.orders.accuracy import CASES, SAMPLE_RATE, Record, order_errors
from kdf_analysis.orders.vold_kalman import vold_kalman
from kdf_analysis.orders.vold_kalman_response import decay_rate, envelope_noise_sd, response

BANDWIDTH = 2.0  # Hz: 25 independent envelope values a second, a resonance pass followed
END = math.log(1e3)  # the ends left out: where they weigh more than 1e-3, in decay times


def independent_rate(bandwidth: float) -> float:
    """Independent envelope values per second, for the scatter of the errors (each
    quadrature): (int H^2 df)^2 / int H^4 df, 2.59 B."""
    power = quad(lambda f: response(f, bandwidth) ** 2, 0.0, math.inf)[0]
    fourth = quad(lambda f: response(f, bandwidth) ** 4, 0.0, math.inf)[0]
    return 2.0 * power ** 2 / fourth


def _filtered(values: np.ndarray, bandwidth: float) -> np.ndarray:
    """H applied to complex ``values`` (rows) sampled at SAMPLE_RATE, the ends continued
    flat for a settle time (they are left out of the judgement)."""
    pad = int(math.ceil(4.0 * END / decay_rate(bandwidth) * SAMPLE_RATE))
    padded = np.pad(values, ((0, 0), (pad, pad)), mode='edge')
    size = next_fast_len(padded.shape[1])
    gain = response(np.fft.fftfreq(size, 1.0 / SAMPLE_RATE), bandwidth)
    return ifft(fft(padded, size, axis=1) * gain, axis=1)[:, pad:pad + values.shape[1]]


def ideal_bias(record: Record, bandwidth: float) -> np.ndarray:
    """|estimate - truth| of the ideal filter on the noise-free truth to first order, by order
    and sample (the module's docstring)."""
    orders = np.asarray(record.orders)
    true = record.truth(record.true_angle)
    smoothing = _filtered(true, bandwidth) - true
    coupled = np.zeros_like(true)
    for j, k in enumerate(orders):
        shifted = [smoothing[i] * np.exp(1j * (order - k) * record.angle)
                   for i, order in enumerate(orders) if i != j]
        shifted += [np.conj(smoothing[i]) * np.exp(-1j * (order + k) * record.angle)
                    for i, order in enumerate(orders)]
        coupled[j] = _filtered(np.sum(shifted, axis=0)[None, :], bandwidth)[0]
    return np.abs(smoothing) + np.abs(coupled)


def evaluate_vold_kalman(record: Record, bandwidth: float = BANDWIDTH) -> dict:
    """The filter's envelopes of the record against the truth at every sample of its
    interior: errors, tolerances and the scatter against the predicted one, per order (the
    keys of ``accuracy.evaluate``; ``windows`` counts the samples judged, ``samples_per_sd``
    how many of them make one independent value)."""
    orders = np.asarray(record.orders)
    result = vold_kalman(record.time, record.angle, record.value, orders, bandwidth)
    true = record.truth(record.true_angle)
    end = END / decay_rate(bandwidth)
    inside = (record.time >= record.time[0] + end) & (record.time <= record.time[-1] - end)
    summary = {'case': record.name, 'description': record.description,
               'method': 'vold-kalman', 'bandwidth_hz': bandwidth,
               'windows': int(inside.sum()),
               'samples_per_sd': SAMPLE_RATE / independent_rate(bandwidth), 'orders': []}
    if not inside.any():  # a record shorter than its ends: nothing to judge
        return summary
    true, estimate = true[:, inside], result.envelopes[:, inside]
    noise2 = (record.noise_sd ** 2 + record.angle_error_sd ** 2
              * np.sum(orders[:, None] ** 2 * np.abs(true) ** 2, axis=0) / 2)
    sigma = envelope_noise_sd(np.sqrt(noise2), 1.0 / SAMPLE_RATE, bandwidth)
    bias = (ideal_bias(record, bandwidth)[:, inside]
            + np.abs(true) * orders[:, None] ** 2 * record.angle_error_sd ** 2 / 2)
    for j, k in enumerate(orders):
        summary['orders'].append(_order_summary(k, true[j], estimate[j], sigma, bias[j]))
    return summary


def _order_summary(order, true, estimate, sigma, bias):
    """The keys of ``accuracy.evaluate`` for one order's samples."""
    entry, _ = order_errors(order, true, estimate, sigma, bias)
    # Both quadratures of the error about the truth (amplitude, amplitude times phase).
    rotated = (estimate - true) * np.exp(-1j * np.angle(true))
    entry['scatter_over_sigma'] = float(np.sqrt(np.mean(np.abs(rotated) ** 2) / 2)
                                        / np.median(sigma))
    entry['reported_over_sigma'] = None  # the filter reports no uncertainty
    return entry


def run_vold_kalman(seed: int = 1, progress: Callable[[int, int], None] | None = None,
                    bandwidth: float = BANDWIDTH) -> list[dict]:
    """Every case of ``accuracy.CASES``, each from the generator the windows' run uses, through
    the filter of ``bandwidth`` Hz."""
    results = []
    for i, case in enumerate(CASES):
        results.append(evaluate_vold_kalman(case(np.random.default_rng(seed + i)), bandwidth))
        if progress:
            progress(i + 1, len(CASES))
    return results
