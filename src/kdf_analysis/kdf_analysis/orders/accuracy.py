"""Accuracy of the order tracker on synthetic records with known truth (pure; no rclpy).

The orders of each record are known exactly as complex amplitudes ``c_k(angle)``: the
component of order k is ``Re(c_k exp(i k angle)) = |c_k| cos(k angle + arg c_k)``. The
error of an estimate is judged against

    tolerance = 4.4 sigma + bias budget,

``sigma`` the Cramer-Rao bound of the window for an amplitude, ``sqrt(2 s^2 / N)`` for
white noise of standard deviation ``s`` over the window's ``N`` samples (``sigma / |c|``
for a phase), 4 of them with 10 % added because the tracker weights samples by their
angle spacing (the least-squares weighting only at constant speed). The bias budget is the
sum of

- window: the bias of the ideal continuous window (the same edges and trend removal) on
  the noise-free truth, by dense quadrature: the averaging over its width of an order that
  changes (a step, a resonance) and the leakage of changing neighbours;
- encoder: ``|c| k^2 e^2 / 2``, what angle errors of rms ``e`` take from an order; they
  also count as noise, ``s^2 + e^2 sum_m m^2 |c_m|^2 / 2``.

There is no term for the interpolation: the tracker corrects what a signal taken as linear
between samples loses (``(k w dt)^2 / 12`` at ``w dt`` rad apart) and the image of the tone's
conjugate through uneven steps, both exactly for a tone.
"""
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from scipy.integrate import simpson

from kdf_analysis.orders.tracker import OrderEstimate, track
from kdf_analysis.orders.windows import (
    WINDOWS,
    main_lobe,
    noise_bandwidth,
    window_terms,
    window_weight,
)
from kdf_sim.common.units import CYCLE, RPM

WINDOW = CYCLE  # one four-stroke cycle: the tracker's default, half orders resolved
HOP = 2.0 * math.pi     # the analysis node's default
SAMPLE_RATE = 10_000.0  # Hz: a rig's acquisition rate
SIGMAS = 4.4
MEAN = 5.0              # the signal's mean (a torque or speed level), in signal units


@dataclass
class Record:
    """A synthetic record: ``angle`` is what the tracker is given (with encoder errors, if
    any), ``true_angle`` the one the signal was made at."""
    name: str
    description: str
    orders: list[float]
    truth: Callable[[np.ndarray], np.ndarray]  # truth(angle) -> complex array (orders, angles)
    time: np.ndarray
    true_angle: np.ndarray
    angle: np.ndarray
    value: np.ndarray
    noise_sd: float
    angle_error_sd: float = 0.0
    steps: list[tuple[float, float]] = field(default_factory=list)  # (time, angle) of steps
    breaks: list[float] = field(default_factory=list)  # angles where the truth jumps


def _speed_profile(start_rpm, stop_rpm, duration):
    """Time, angle and speed-at-angle of a run at constant angular acceleration."""
    w0, w1 = start_rpm * RPM, stop_rpm * RPM
    acceleration = (w1 - w0) / duration
    t = np.arange(0.0, duration, 1.0 / SAMPLE_RATE)
    angle = 0.123 + w0 * t + 0.5 * acceleration * t ** 2  # 0.123: not on a window edge

    def speed(theta):
        return np.sqrt(w0 ** 2 + 2.0 * acceleration * np.maximum(theta - 0.123, 0.0))
    return t, angle, speed


def _signal(truth, orders, theta, truth_theta=None):
    c = truth(theta if truth_theta is None else truth_theta)
    return MEAN + np.real(c * np.exp(1j * np.asarray(orders)[:, None] * theta)).sum(axis=0)


def _constant(amplitudes):
    c = np.asarray(amplitudes, dtype=complex)

    def truth(theta):
        return np.repeat(c[:, None], np.size(theta), axis=1)
    return truth


def _record(name, description, orders, truth, t, angle, noise_sd, rng, **extra):
    value = _signal(truth, orders, angle) + rng.normal(0.0, noise_sd, angle.size)
    return Record(name, description, list(orders), truth, t, angle, angle.copy(), value, noise_sd,
                  **extra)


BASE = [1.5, 3.0, 4.5], [2.0 * np.exp(0.4j), 0.7 * np.exp(-2.0j), 0.2 * np.exp(1.0j)]


def stationary_noise(rng: np.random.Generator) -> Record:
    t, angle, _ = _speed_profile(2000, 2000, 6.0)
    return _record('stationary_noise',
                   '2000 rpm, orders 1.5 / 3 / 4.5 of 2 / 0.7 / 0.2, white noise 0.5',
                   BASE[0], _constant(BASE[1]), t, angle, 0.5, rng)


def run_up(rng: np.random.Generator, duration: float) -> Record:
    t, angle, _ = _speed_profile(600, 4000, duration)
    return _record(f'run_up_{duration:g}s',
                   f'600 -> 4000 rpm in {duration:g} s, orders of stationary_noise, noise 0.2',
                   BASE[0], _constant(BASE[1]), t, angle, 0.2, rng)


def amplitude_step(rng: np.random.Generator) -> Record:
    """600 rpm; order 1.5 steps between 1 and 2 every 6.85 cycles (so at every phase of a
    window)."""
    t, angle, _ = _speed_profile(600, 600, 14.0)
    spacing = 6.85 * WINDOW
    edges = 0.123 + spacing * np.arange(1, int((angle[-1] - 0.123) / spacing) + 1)
    others = np.array([0.7 * np.exp(-2.0j), 0.2 * np.exp(1.0j)])

    def truth(theta):
        theta = np.atleast_1d(theta)
        level = np.where(np.searchsorted(edges, theta, side='right') % 2 == 0, 1.0, 2.0)
        return np.vstack([level * np.exp(0.4j), np.repeat(others[:, None], theta.size, axis=1)])
    steps = [(float(np.interp(e, angle, t)), float(e))
             for e in edges if e < angle[-1] - 2 * WINDOW]
    return _record('amplitude_step',
                   '600 rpm, order 1.5 steps 1 <-> 2 every 6.85 cycles, noise 0.05',
                   BASE[0], truth, t, angle, 0.05, rng, steps=steps, breaks=edges.tolist())


def close_orders(rng: np.random.Generator) -> Record:
    orders = [1.5, 2.0, 3.0, 3.5]
    amplitudes = [2.0 * np.exp(0.4j), 0.2 * np.exp(-1.0j), 0.7 * np.exp(-2.0j),
                  0.07 * np.exp(2.5j)]
    t, angle, _ = _speed_profile(1500, 1500, 6.0)
    return _record('close_orders',
                   '1500 rpm, 2 beside 1.5 and 3.5 beside 3, each 10x weaker, noise 0.05',
                   orders, _constant(amplitudes), t, angle, 0.05, rng)


ENCODER_COUNTS = 4 * 360    # a 360-line quadrature encoder
ENCODER_PITCH_SD = math.radians(0.02)  # rms error of the line positions


def encoder(rng: np.random.Generator) -> Record:
    """600 -> 4000 rpm in 20 s, angle from a 360-line quadrature encoder: quantised to the
    count (read at its centre) and the lines off their nominal places."""
    t, true_angle, _ = _speed_profile(600, 4000, 20.0)
    record = _record('encoder',
                     '600 -> 4000 rpm in 20 s, angle of a 360-line quadrature encoder '
                     '(0.25 deg counts, 0.02 deg rms line pitch errors), noise 0.02',
                     BASE[0], _constant(BASE[1]), t, true_angle, 0.02, rng)
    count = 2 * math.pi / ENCODER_COUNTS
    counts = np.floor(true_angle / count)
    pitch = rng.normal(0.0, ENCODER_PITCH_SD, ENCODER_COUNTS)
    record.angle = (counts + 0.5) * count + pitch[(counts % ENCODER_COUNTS).astype(int)]
    record.angle_error_sd = math.sqrt(count ** 2 / 12 + ENCODER_PITCH_SD ** 2)
    return record


def resonance(rng: np.random.Generator, damping: float = 0.05, duration: float = 20.0) -> Record:
    """600 -> 4000 rpm in ``duration`` s; the 3rd order excites a mode at 55 Hz (1100 rpm) of
    ``damping`` ratio: amplitude and phase of a single-degree-of-freedom response (peak
    0.07 / (2 damping))."""
    t, angle, speed = _speed_profile(600, 4000, duration)
    natural = 2 * math.pi * 55.0
    static = 0.07 * np.exp(-2.0j)

    def truth(theta):
        theta = np.atleast_1d(theta)
        r = 3.0 * speed(theta) / natural
        return np.vstack([np.full(theta.size, 2.0 * np.exp(0.4j)),
                          static / (1 - r ** 2 + 2j * damping * r)])
    return _record('resonance',
                   f'600 -> 4000 rpm in {duration:g} s, order 3 through a 55 Hz mode (damping '
                   f'{damping:g}, peak {0.07 / (2 * damping):.2g}), order 1.5 of 2, noise 0.05',
                   [1.5, 3.0], truth, t, angle, 0.05, rng)


CASES = (stationary_noise, lambda rng: run_up(rng, 20.0), lambda rng: run_up(rng, 2.0),
         amplitude_step, close_orders, encoder, resonance)

# One window of a record: (estimate, true complex amplitudes, estimated complex amplitudes,
# sigma, bias budget per order).
Row = tuple[OrderEstimate, np.ndarray, np.ndarray, float, np.ndarray]


def ideal_window(record: Record, centre: float, width: float, hop: float,
                 shape: str = 'rectangular') -> np.ndarray:
    """Complex amplitudes of the ideal continuous window of ``shape`` on the noise-free truth,
    with the tracker's trend removal (from the means of this window and the one a hop
    before)."""
    orders = np.asarray(record.orders)
    gain = window_terms(shape)[0]

    def integral(start, weight):
        # Simpson on each piece between the truth's jumps, the truth taken from inside the
        # piece.
        edges = [start, *[b for b in record.breaks if start < b < start + width], start + width]
        total = 0.0
        for low, high in pairwise(edges):
            theta = np.linspace(low, high, 4097)
            x = _signal(record.truth, orders, theta, np.clip(theta, low + 1e-9, high - 1e-9))
            total = total + simpson(weight(theta, x), x=theta, axis=-1)
        return total
    start = centre - 0.5 * width
    trend = (integral(start, lambda theta, x: x)
             - integral(start - hop, lambda theta, x: x)) / width / hop
    mean = integral(start, lambda theta, x: x) / width
    return 2.0 / (gain * width) * integral(
        start, lambda theta, x: ((x - mean - trend * (theta - centre))
                                 * window_weight(shape, (theta - start) / width))[None, :]
        * np.exp(-1j * orders[:, None] * theta[None, :]))


def evaluate(record: Record, window: float = WINDOW, hop: float = HOP,
             shape: str = 'rectangular') -> dict:
    """Every estimate of the record against the truth: errors, tolerances, and (for steps)
    latency. Returns a summary dict per case and per order."""
    estimates = track(record.time, record.angle, record.value, record.orders, window, hop,
                      window=shape)
    orders = np.asarray(record.orders)
    rows = []
    for e in estimates:
        true = record.truth(np.array([e.angle]))[:, 0]
        first, last = np.searchsorted(record.angle,
                                      [e.angle - 0.5 * window, e.angle + 0.5 * window])
        noise2 = (record.noise_sd ** 2
                  + record.angle_error_sd ** 2 * np.sum(orders ** 2 * np.abs(true) ** 2) / 2)
        sigma = math.sqrt(2.0 * noise2 / (last - first) * noise_bandwidth(shape))
        bias = (np.abs(ideal_window(record, e.angle, window, hop, shape) - true)
                + np.abs(true) * orders ** 2 * record.angle_error_sd ** 2 / 2)
        estimate = e.amplitudes * np.exp(1j * e.phases)
        rows.append((e, true, estimate, sigma, bias))
    summary = {'case': record.name, 'description': record.description, 'windows': len(rows),
               'orders': []}
    for j, k in enumerate(orders):
        true = np.array([r[1][j] for r in rows])
        estimate = np.array([r[2][j] for r in rows])
        sigma = np.array([r[3] for r in rows])
        bias = np.array([r[4][j] for r in rows])
        reported = np.array([r[0].amplitude_uncertainties[j] for r in rows])
        entry, amplitude_error = order_errors(k, true, estimate, sigma, bias)
        # Efficiency: the scatter of the amplitude about the truth and the uncertainty the
        # tracker reports, both against the bound (meaningful where the bias is small).
        entry['scatter_over_sigma'] = float(np.std(amplitude_error) / np.median(sigma))
        entry['reported_over_sigma'] = float(np.median(reported / sigma))
        summary['orders'].append(entry)
    if record.steps:
        summary['latency'] = step_latency(record, rows, window)
    return summary


def order_errors(order: float, true: np.ndarray, estimate: np.ndarray, sigma: np.ndarray,
                 bias: np.ndarray) -> tuple[dict, np.ndarray]:
    """The judged errors of one order's estimates (complex, against the complex ``true``)
    with their bound ``sigma`` and bias budget ``bias``: the summary's keys for the order,
    and the amplitude errors. A phase is judged where the order stands clear of its
    tolerance."""
    amplitude_error = np.abs(estimate) - np.abs(true)
    clear = np.abs(true) > 3.0 * (SIGMAS * sigma + bias)
    phase_error = np.angle(estimate * np.conj(true))
    return {
        'order': float(order),
        'amplitude_error_max': float(np.max(np.abs(amplitude_error))),
        'amplitude_error_rms': float(np.sqrt(np.mean(amplitude_error ** 2))),
        'amplitude_error_max_sigmas': float(np.max(np.abs(amplitude_error) / sigma)),
        'phase_error_max_rad':
            float(np.max(np.abs(phase_error[clear]))) if clear.any() else None,
        'phase_windows': int(clear.sum()),
        'sigma_median': float(np.median(sigma)),
        'bias_budget_max': float(np.max(bias)),
        # The error beyond the bias budget, in sigmas: at most SIGMAS.
        'amplitude_excess_sigmas': float(np.max((np.abs(amplitude_error) - bias) / sigma)),
        'phase_excess_sigmas':
            float(np.max((np.abs(phase_error[clear]) * np.abs(true[clear]) - bias[clear])
                         / sigma[clear])) if clear.any() else None,
    }, amplitude_error


def step_latency(record: Record, rows: list[Row], window: float) -> dict:
    """For each amplitude step of order ``record.orders[0]``: the time from the step to the
    arrival of the first estimate that has crossed half of it (arrival: the sample that
    completes its window), and that estimate's stamp relative to the step."""
    latencies, stamps = [], []
    for t_step, angle_step in record.steps:
        before = abs(record.truth(np.array([angle_step - 1e-6]))[0, 0])
        after = abs(record.truth(np.array([angle_step + 1e-6]))[0, 0])
        middle = 0.5 * (before + after)
        for e, _, estimate, _, _ in rows:
            if e.angle + 0.5 * window <= angle_step:
                continue
            if (abs(estimate[0]) - middle) * (after - before) >= 0:
                end = e.angle + 0.5 * window
                arrival = record.time[int(np.searchsorted(record.angle, end, side='left'))]
                latencies.append(arrival - t_step)
                stamps.append(e.time - t_step)
                break
    speed = float(np.mean(np.diff(record.angle)) * SAMPLE_RATE)
    return {'steps': len(latencies), 'latency_max_s': max(latencies),
            'latency_median_s': float(np.median(latencies)),
            'stamp_offset_min_s': min(stamps), 'stamp_offset_max_s': max(stamps),
            'speed_rpm': speed / RPM, 'cycle_s': CYCLE / speed,
            'window_half_width_s': 0.5 * window / speed}


def run(seed: int = 1, progress: Callable[[int, int], None] | None = None,
        shape: str = 'rectangular') -> list[dict]:
    """Every case, each from its own seeded generator, with a window of ``shape`` over twice
    its main lobe in revolutions (rectangular 2, Hann 4, flat top 10: half orders resolved)
    every revolution."""
    if shape not in WINDOWS:
        window_terms(shape)  # the InputError naming the shapes
    width = 2 * main_lobe(shape) * 2 * math.pi
    results = []
    for i, case in enumerate(CASES):
        results.append(evaluate(case(np.random.default_rng(seed + i)), width, HOP, shape))
        if progress:
            progress(i + 1, len(CASES))
    return results


def format_results(results: list[dict]) -> str:
    """The table of the README: per case and order, the largest amplitude and phase errors,
    the bias budget, the error beyond it in sigmas (at most SIGMAS), and the scatter against
    the bound; for the step, the latency."""
    lines = [f'{"case":17} {"order":>5} {"windows":>7} {"sigma":>9} {"amp err max":>11} '
             f'{"bias max":>9} {"excess":>6} {"phase err max":>13} {"excess":>6} {"scatter":>7}',
             f'{"":17} {"":>5} {"":>7} {"(bound)":>9} {"":>11} {"":>9} {"(sig)":>6} {"":>13} '
             f'{"(sig)":>6} {"(sig)":>7}']
    for result in results:
        for o in result['orders']:
            phase, excess = '-', '-'
            if o['phase_error_max_rad'] is not None:
                phase = f'{o["phase_error_max_rad"]:.4f} rad'
                excess = f'{o["phase_excess_sigmas"]:.2f}'
            scatter = '-'
            if o['bias_budget_max'] < o['sigma_median']:
                scatter = f'{o["scatter_over_sigma"]:.2f}'
            lines.append(f'{result["case"]:17} {o["order"]:5g} {result["windows"]:7d} '
                         f'{o["sigma_median"]:9.2e} {o["amplitude_error_max"]:11.2e} '
                         f'{o["bias_budget_max"]:9.2e} {o["amplitude_excess_sigmas"]:6.2f} '
                         f'{phase:>13} {excess:>6} {scatter:>7}')
        if 'latency' in result:
            latency = result['latency']
            bound = latency['cycle_s'] + latency['window_half_width_s']
            lines.append(f'{"":17} latency of {latency["steps"]} steps at '
                         f'{latency["speed_rpm"]:.0f} rpm: max {latency["latency_max_s"]:.3f} s, '
                         f'median {latency["latency_median_s"]:.3f} s '
                         f'(bound: cycle + half window = {bound:.3f} s); stamped '
                         f'{latency["stamp_offset_min_s"]:.3f} .. '
                         f'{latency["stamp_offset_max_s"]:.3f} s after the step')
    return '\n'.join(lines)
