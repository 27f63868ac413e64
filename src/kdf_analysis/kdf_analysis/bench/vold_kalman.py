"""The benchmark of the Vold-Kalman order filter: accuracy and speed on the run-up of issue 19
(600 -> 4000 rpm in 20 s at 2 kHz, orders 1.5, 2 and 3, noise sd 2), beside the figures of
rota-order's filter measured there (0.06 % for order 1.5 and 0.25 % for order 3 at 1 Hz, 0.9 M
samples/s), and the streaming variant's cost and latency."""
import time

import numpy as np

from kdf_analysis.bench.compute import best_time
from kdf_analysis.orders.vold_kalman import StreamingVoldKalman, vold_kalman
from kdf_sim.common.units import RPM

ORDERS = (1.5, 2.0, 3.0)
# Complex amplitudes (peak, kdf's phase) and the mean, as the research note's run-up.
AMPLITUDES = (100.0 * np.exp(0.4j), 20.0 * np.exp(-1.0j), 40.0 * np.exp(-2.0j))
MEAN = 50.0
NOISE_SD = 2.0
PEER = {1.5: 0.06, 3.0: 0.25}  # % median amplitude error, rota-order's filter at 1 Hz
PEER_SPEED = 0.9  # M samples / s


def run_up(rate=2000.0, duration=20.0, seed=7):
    """Time, angle (constant acceleration from 600 to 4000 rpm) and the noisy signal."""
    t = np.arange(0.0, duration, 1.0 / rate)
    w0, w1 = 600 * RPM, 4000 * RPM
    angle = 0.123 + w0 * t + 0.5 * (w1 - w0) / duration * t ** 2
    c = np.array(AMPLITUDES)[:, None]
    value = (MEAN + np.real(c * np.exp(1j * np.outer(ORDERS, angle))).sum(axis=0)
             + np.random.default_rng(seed).normal(0.0, NOISE_SD, t.size))
    return t, angle, value


def errors(envelopes):
    """Median amplitude error (%) and phase error (rad) of each order over the run."""
    c = np.array(AMPLITUDES)[:, None]
    amplitude = np.median(np.abs(np.abs(envelopes) / np.abs(c) - 1.0), axis=1) * 100.0
    phase = np.median(np.abs(np.angle(envelopes / c)), axis=1)
    return amplitude, phase


def _accuracy_rows(t, angle, value, bandwidths):
    rows = []
    for bandwidth in bandwidths:
        amplitude, phase = errors(vold_kalman(t, angle, value, ORDERS, bandwidth).envelopes)
        for k, a, p in zip(ORDERS, amplitude, phase, strict=True):
            target = f'<= {PEER[k]} (rota-order 1 Hz)' if k in PEER and bandwidth == 1 else '-'
            rows.append({'name': f'Vold-Kalman {bandwidth:g} Hz, order {k:g}, median amplitude '
                                 'error', 'figure': a, 'unit': '%', 'target': target})
            rows.append({'name': f'Vold-Kalman {bandwidth:g} Hz, order {k:g}, median phase error',
                         'figure': p * 1e3, 'unit': 'mrad', 'target': '-'})
    return rows


def _streaming_rows(t, angle, value, quick):
    """One sample at a time, as the analysis node would feed it: the cost per sample, and the
    largest difference to the offline filter past the start, per look-ahead."""
    bandwidth, hop = 1.0, 0.05
    offline = vold_kalman(t, angle, value, ORDERS, bandwidth).envelopes
    scale = np.abs(np.array(AMPLITUDES))[:, None]
    rows = []
    for look_ahead in ((0.25,) if quick else (0.0, 0.1, 0.25, 0.5, 1.0)):
        stream = StreamingVoldKalman(ORDERS, bandwidth, look_ahead=look_ahead, hop=hop)
        out = []
        started = time.perf_counter()
        for sample in zip(t.tolist(), angle.tolist(), value.tolist(), strict=True):
            out.extend(stream.feed(*sample))
        per_sample = (time.perf_counter() - started) / t.size
        out.extend(stream.flush())
        streamed = np.array([o[2] for o in out]).T
        settled = t > t[0] + 1.0 / bandwidth
        difference = np.max(np.abs(streamed - offline)[:, settled] / scale)
        amplitude, _ = errors(streamed)
        name = f'Vold-Kalman streaming 1 Hz, look-ahead {look_ahead:g} s, hop {hop:g} s'
        rows += [{'name': f'{name}: cost', 'figure': per_sample * 1e6, 'unit': 'us / sample',
                  'target': '-'},
                 {'name': f'{name}: max difference to offline', 'figure': difference * 100,
                  'unit': '% of amplitude', 'target': '-'},
                 {'name': f'{name}: order 3 median amplitude error', 'figure': amplitude[2],
                  'unit': '%', 'target': '-'}]
    return rows


def bench_vold_kalman(quick: bool) -> list[dict]:
    """Accuracy at 0.5, 1 and 2 Hz (1 Hz only if ``quick``), throughput on the 2 kHz run-up
    and on 20 s at 10 kHz (200 k samples, 3 orders), and the streaming variant."""
    t, angle, value = run_up()
    rows = _accuracy_rows(t, angle, value, (1.0,) if quick else (0.5, 1.0, 2.0))
    repeats = 2 if quick else 5
    seconds = best_time(lambda: vold_kalman(t, angle, value, ORDERS, 1.0), repeats)
    rows.append({'name': 'Vold-Kalman 1 Hz, 3 orders, 2 kHz run-up (40 k samples)',
                 'figure': t.size / seconds / 1e6, 'unit': 'M samples / s',
                 'target': f'>= {PEER_SPEED} (rota-order)'})
    fast = run_up(rate=10_000.0)
    seconds = best_time(lambda: vold_kalman(*fast, ORDERS, 1.0), repeats)
    rows.append({'name': 'Vold-Kalman 1 Hz, 3 orders, 20 s at 10 kHz (200 k samples)',
                 'figure': seconds, 'unit': 's', 'target': '< 3'})
    many = [0.5 * i for i in range(1, 25)]
    seconds = best_time(lambda: vold_kalman(t, angle, value, many, 1.0), 1)
    rows.append({'name': 'Vold-Kalman 1 Hz, 24 orders, 2 kHz run-up (40 k samples)',
                 'figure': t.size / seconds / 1e6, 'unit': 'M samples / s', 'target': '-'})
    return rows + _streaming_rows(t, angle, value, quick)
