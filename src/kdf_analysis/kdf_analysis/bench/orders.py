"""``kdf bench`` rows of the offline order analysis: samples per second of ``track`` for each
window shape and of the Vold-Kalman filter, with 2 orders and with the 24 of ``kdf orders``'s
map, on the run-up of issue 19 (600 -> 4000 rpm in 20 s at 2 kHz, orders 1.5, 2 and 3, white
noise). The live path (one sample at a time) is ``bench.compute.bench_orders``."""
import math

import numpy as np

from kdf_analysis.bench.compute import best_time

# (shape, window revolutions): each over twice its main lobe, half orders resolved.
SHAPES = (('hann', 12), ('rectangular', 2), ('hann', 4), ('flattop', 10))
ORDERS = {2: [1.5, 3.0], 24: np.arange(0.5, 12.25, 0.5).tolist()}
# issue 19, measured before the tracker was vectorised (a per-window Python loop)
BEFORE = {2: 0.39, 24: 0.16}


def run_up(repeat=1, rate=2000.0, seconds=20.0, seed=1):
    """(time, angle, value) of the run-up, ``repeat`` times end to end (time and angle go on)."""
    t = np.arange(0.0, seconds * repeat, 1.0 / rate)
    local = np.mod(t, seconds)
    w0, w1 = 600 * math.pi / 30, 4000 * math.pi / 30
    lap = w0 * seconds + 0.5 * (w1 - w0) * seconds
    angle = w0 * local + 0.5 * (w1 - w0) / seconds * local ** 2 + lap * np.floor(t / seconds)
    value = (10 * np.cos(1.5 * angle + 0.3) + 4 * np.cos(2 * angle - 1) + 3 * np.cos(3 * angle)
             + np.random.default_rng(seed).normal(0.0, 2.0, t.size))
    return t, angle, value


def bench_order_methods(quick: bool) -> list[dict]:
    """Samples per second of ``track`` (every shape, hop 1 revolution; the issue's target is
    for the default window) and of the Vold-Kalman filter (1 Hz), with 2 and 24 orders; the
    best of a few runs."""
    from kdf_analysis.orders.tracker import track
    t, angle, value = run_up(1 if quick else 3)
    repeats = 2 if quick else 3
    rows = []
    for shape, revs in SHAPES:
        for count, orders in ORDERS.items():
            track(t[:4000], angle[:4000], value[:4000], orders, revs * 2 * math.pi,
                  2 * math.pi, window=shape)  # compiled
            seconds = best_time(lambda o=orders, s=shape, r=revs: track(
                t, angle, value, o, r * 2 * math.pi, 2 * math.pi, window=s), repeats)
            row = {'name': f'track(), {shape} {revs} rev, {count} orders, 2 kHz run-up',
                   'figure': t.size / seconds / 1e6, 'unit': 'M samples / s',
                   'target': '>= 3' if count == 24 and shape == 'rectangular' else '-'}
            if shape == 'rectangular':
                row.update(baseline=BEFORE[count], ratio=row['figure'] / BEFORE[count],
                           baseline_name='kdf before issue 19 (2 rev rectangular)')
            rows.append(row)
    rows.extend(_vold_kalman_rows(t, angle, value, repeats))
    return rows


def _vold_kalman_rows(t, angle, value, repeats):
    """The filter on the first 20 s (2 orders) or 4 s (24: their cost grows with the square of
    the orders)."""
    from kdf_analysis.orders.vold_kalman import vold_kalman
    rows = []
    for count, orders in ORDERS.items():
        n = 40_000 if count == 2 else 8000
        vold_kalman(t[:4000], angle[:4000], value[:4000], orders)
        seconds = best_time(lambda o=orders, n=n: vold_kalman(t[:n], angle[:n], value[:n], o,
                                                              1.0), repeats)
        rows.append({'name': f'vold_kalman(), 1 Hz, {count} orders, 2 kHz run-up',
                     'figure': n / seconds / 1e6, 'unit': 'M samples / s', 'target': '-'})
    return rows


# The live path before issue 19's rewrite (numpy per window), measured by this benchmark's loops
# on this machine (best of three runs): (us per sample without a window, ms per window).
LIVE_BEFORE = {(1000.0, 2000.0): (0.90, 0.45), (10000.0, 600.0): (0.87, 1.29)}


def bench_live_orders(quick: bool) -> list[dict]:
    """``OrderTracker.feed_sample`` as the analysis node calls it (orders 1.5 and 3, a cycle
    every revolution), at 1 kHz and 2000 rpm and at 10 kHz and 600 rpm (speeds rising by 5 %
    a second): the median cost of a sample that completes a window, and the mean cost of one
    that does not (the same samples into a window longer than the record); the best of a few
    passes."""
    import time

    from kdf_analysis.orders.tracker import OrderTracker
    rows = []
    for (rate, rpm), before in LIVE_BEFORE.items():
        t = np.arange(0.0, 2.0 if quick else 6.0, 1.0 / rate)
        angle = rpm * math.pi / 30 * t * (1.0 + 0.05 * t) + 0.123
        samples = list(zip(t.tolist(), angle.tolist(), np.cos(1.5 * angle).tolist(), strict=True))
        plain, window = math.inf, math.inf
        for _ in range(2 if quick else 3):
            tracker, costs = OrderTracker([1.5, 3.0], hop_angle=2 * math.pi), []
            for sample in samples:
                started = time.perf_counter()
                if tracker.feed_sample(*sample):
                    costs.append(time.perf_counter() - started)
            window = min(window, float(np.median(costs)))
            feed = OrderTracker([1.5, 3.0], 2.0 * angle[-1]).feed_sample  # never completed
            started = time.perf_counter()
            for sample in samples:
                feed(*sample)
            plain = min(plain, (time.perf_counter() - started) / len(samples))
        for what, figure, unit, old in (('sample', plain * 1e6, 'us', before[0]),
                                         ('window', window * 1e3, 'ms', before[1])):
            rows.append({'name': f'live feed_sample, {rate / 1000:g} kHz {rpm:g} rpm, per {what}',
                         'figure': figure, 'unit': unit, 'target': '<= before',
                         'baseline': old, 'ratio': figure / old,
                         'baseline_name': 'kdf before issue 19 (numpy per window)'})
    return rows


TRUTH = {1.5: 10 * np.exp(0.3j), 2.0: 4 * np.exp(-1j), 3.0: 3 + 0j}  # run_up's orders
CHOICES = (('hann', 12), ('rectangular', 2), ('rectangular', 4), ('rectangular', 8), ('hann', 4),
           ('hann', 8), ('flattop', 10))


def bench_order_accuracy(quick: bool) -> list[dict]:
    """What the default window of ``kdf orders`` is chosen from, per shape and length: the
    median amplitude error of orders 1.5, 2 and 3 over the windows of the run-up (noise), and
    the largest error of the 3rd order through the resonance of ``orders.accuracy`` (a 55 Hz
    mode on a 20 s run-up, damping 0.05 and 0.02), as % of its peak."""
    from kdf_analysis.orders.accuracy import resonance
    from kdf_analysis.orders.tracker import track_arrays
    t, angle, value = run_up()
    rows = []
    for shape, revs in CHOICES[:2] if quick else CHOICES:
        width = revs * 2 * math.pi
        found = track_arrays(t, angle, value, list(TRUTH), width, 2 * math.pi, window=shape)
        errors = [np.median(np.abs(np.abs(found['coefficients'][:, j]) / abs(c) - 1)) * 100
                  for j, c in enumerate(TRUTH.values())]
        rows.append({'name': f'{shape} {revs} rev, run-up: median amplitude error',
                     'figure': float(np.mean(errors)), 'unit': '% (orders 1.5/2/3)',
                     'target': '-'})
        for damping in (0.05, 0.02):
            passing = resonance(np.random.default_rng(1), damping)
            found = track_arrays(passing.time, passing.angle, passing.value, passing.orders,
                                 width, 2 * math.pi, window=shape)
            true = passing.truth(found['angle'])[1]
            error = np.max(np.abs(found['coefficients'][:, 1] - true)) / np.max(np.abs(true))
            rows.append({'name': f'{shape} {revs} rev, resonance (damping {damping:g}): '
                                 'largest error', 'figure': float(error * 100),
                         'unit': '% of the peak', 'target': '-'})
    return rows
