"""Angle-domain order tracking: amplitude and phase of chosen orders of a signal over
windows that are uniform in shaft angle.

The signal is taken as piecewise linear between its samples, and each window's Fourier
coefficients are integrated exactly over shaft angle from the window's exact start to
its exact end (edges interpolated), so orders that are multiples of 2 pi / window are
orthogonal and strong neighbours do not leak in. The component of order k is
``amplitude * cos(k * angle + phase)`` with ``angle`` the unwrapped shaft angle (rad).

Any finite input gives an estimate: a window's values are scaled by a power of two before
its sums (exact), so values up to about 1e307 neither overflow nor lose precision; only
beyond that can an estimate be NaN or infinite (the ``kdf orders`` output shows it as null).
A window's sums run in blocks of about a million terms, so memory stays bounded however many
samples a window holds."""
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError, in_range, positive

# A sample whose angle is beyond this (rad; 1.6e11 revolutions, 30 years at 10000 rpm) is
# skipped as a NaN one is: there, a hop of 0.1 rad would be below the angle's resolution.
MAX_ANGLE = 1e12
BLOCK = 1 << 20  # terms (orders x segments) of a window's sums at a time


@dataclass
class OrderEstimate:
    """Orders of one window. ``time`` (s), ``angle`` (rad) and ``speed`` (rad/s) are those
    the estimate is valid for: the window centre and the mean speed over the window."""
    time: float
    angle: float
    speed: float
    window_angle: float
    window_duration: float
    orders: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    amplitude_uncertainties: np.ndarray
    phase_uncertainties: np.ndarray
    overall_level: float


class OrderTracker:
    """Streaming order tracker: feed samples in chunks of any size, get one estimate per
    completed window. Windows are ``window_angle`` long (rad, 4 pi = one four-stroke
    cycle, enough to resolve half orders) and start every ``hop_angle`` rad on a grid
    counted from angle 0 (the cycle start). The first window after a start (or a restart)
    gives no estimate: its mean is the reference for the next window's trend."""

    def __init__(self, orders: Iterable[float], window_angle: float = CYCLE,
                 hop_angle: float | None = None):
        self.orders = np.array([in_range(f'orders[{i}]', k, 0.0, 1000.0, low_open=True)
                                for i, k in enumerate(orders)], dtype=float)
        if self.orders.size == 0:
            raise InputError('orders', 'need at least one order')
        self.window_angle = positive('window_angle', window_angle, 'rad')
        self.hop_angle = self.window_angle if hop_angle is None else in_range(
            'hop_angle', hop_angle, 0.0, self.window_angle, 'rad', low_open=True)
        self.reset()

    def reset(self) -> None:
        """Forgets all samples (after a time jump or a gap)."""
        self._t, self._a, self._x = [], [], []
        # Windows start at whole multiples of the hop: counted, so that a window's neighbour
        # is found however coarse the angle's resolution (past 1e9 rad a difference of starts
        # is no longer the hop to 1e-9).
        self._index = None  # of the next window: it starts at index * hop_angle
        self._previous = None  # (index, mean) of the last window, for the trend

    def feed(self, time: ArrayLike, angle: ArrayLike, value: ArrayLike) -> list[OrderEstimate]:
        """Adds samples (scalars or arrays of equal length); returns the estimates of the
        windows they complete. Samples whose value or angle is not finite (or the angle
        beyond +-MAX_ANGLE) are skipped;
        a sample going back in time or in angle, or one more than a window of angle
        after the previous one (a gap), restarts the tracking."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        a = np.atleast_1d(np.asarray(angle, dtype=float))
        x = np.atleast_1d(np.asarray(value, dtype=float))
        keep = np.isfinite(t) & np.isfinite(a) & np.isfinite(x)
        estimates = []
        for ti, ai, xi in zip(t[keep].tolist(), a[keep].tolist(), x[keep].tolist(), strict=True):
            if self._push(ti, ai, xi):
                estimates.extend(self._complete_windows())
        return estimates

    def feed_sample(self, time: float, angle: float, value: float) -> list[OrderEstimate]:
        """One sample (finite floats, as a live message brings them): the estimates of the
        windows it completes. The same as ``feed`` of one sample, without its array
        overhead."""
        return self._complete_windows() if self._push(time, angle, value) else []

    def _push(self, ti, ai, xi):
        """Stores one sample; True if it completes a window."""
        if not -MAX_ANGLE <= ai <= MAX_ANGLE:
            return False
        if self._t and (ti <= self._t[-1] or ai < self._a[-1]
                        or ai - self._a[-1] > self.window_angle):
            self.reset()
        if self._index is None:
            self._index = math.ceil(ai / self.hop_angle)
        self._t.append(ti)
        self._a.append(ai)
        self._x.append(xi)
        return ai >= self._index * self.hop_angle + self.window_angle

    def _complete_windows(self):
        estimates = []
        t, a, x = (np.array(v) for v in (self._t, self._a, self._x))
        while a[-1] >= self._index * self.hop_angle + self.window_angle:
            start = self._index * self.hop_angle
            end = start + self.window_angle
            mean = window_mean(t, a, x, start, end)
            # The signal's trend (a speed rising in a run-up) from the means of this window and
            # the last: means are blind to every order, so the estimate is too.
            # The first window after a start has no such pair: it only seeds the next one's
            # trend.
            if self._previous is not None and self._previous[0] == self._index - 1:
                trend = (mean - self._previous[1]) / self.hop_angle
                estimates.append(window_orders(t, a, x, start, end, self.orders, trend))
            self._previous = (self._index, mean)
            self._index += 1
        # Keep the samples from the last one at or before the next window's start.
        first = max(0, int(np.searchsorted(a, self._index * self.hop_angle, side='right')) - 1)
        self._t, self._a, self._x = self._t[first:], self._a[first:], self._x[first:]
        return estimates


class SpeedAngle:
    """Shaft angle from a speed signal, for records without an angle: the speed (rad/s)
    integrated over time by the trapezoid rule, fed in chunks of any size or one sample at a
    time (the same angles as one batch). The angle starts at ``start`` (rad) at the first
    sample, so phases refer to that instant, not to a cycle start. Samples with a time or
    speed that is not finite get a NaN angle and are left out of the integral; a time going
    back restarts it."""

    def __init__(self, start: float = 0.0):
        self.start = start
        self._last = None  # (time, speed, angle) of the last sample integrated

    def feed_sample(self, time: float, speed: float) -> float:
        """The angle (rad) at one sample of time (s) and speed (rad/s)."""
        if not (math.isfinite(time) and math.isfinite(speed)):
            return math.nan
        if self._last is None or time <= self._last[0]:
            angle = self.start
        else:
            t0, w0, a0 = self._last
            angle = a0 + (time - t0) * 0.5 * (w0 + speed)
        self._last = (time, speed, angle)
        return angle

    def feed(self, time: ArrayLike, speed: ArrayLike) -> np.ndarray:
        """The angles (rad) at samples of time (s) and speed (rad/s), scalars or arrays of
        equal length."""
        t = np.atleast_1d(np.asarray(time, dtype=float))
        w = np.atleast_1d(np.asarray(speed, dtype=float))
        return np.array([self.feed_sample(ti, wi)
                         for ti, wi in zip(t.tolist(), w.tolist(), strict=True)])


def _clip(t, a, x, start, end):
    """The samples over [start, end] with exact edges: signal and time interpolated there;
    the signal divided by its ``_scale``, which is returned too."""
    i0 = int(np.searchsorted(a, start, side='right')) - 1
    i1 = int(np.searchsorted(a, end, side='left'))
    angles = a[i0:i1 + 1].copy()
    values = x[i0:i1 + 1].copy()
    times = t[i0:i1 + 1].copy()
    scale = _scale(values)
    if scale != 1.0:
        values /= scale
    values[0], values[-1] = np.interp([start, end], angles, values)
    times[0], times[-1] = np.interp([start, end], angles, times)
    angles[0], angles[-1] = start, end
    return angles, values, times, scale


def _scale(values):
    """A power of two near the largest magnitude of ``values`` where that is far from 1
    (beyond 1e-100 .. 1e100), else 1: dividing by it is exact and keeps every square and
    sum of the window finite."""
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    if peak == 0.0 or 1e-100 <= peak <= 1e100 or not math.isfinite(peak):
        return 1.0
    return math.ldexp(1.0, math.frexp(peak)[1] - 1)  # values / scale in [-2, 2)


def window_mean(t: np.ndarray, a: np.ndarray, x: np.ndarray, start: float, end: float) -> float:
    """Mean over shaft angle of the piecewise-linear signal over [start, end]."""
    angles, values, _, scale = _clip(t, a, x, start, end)
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(angles)) / (end - start)
                 ) * scale


def _blocks(size, orders):
    """Slices of ``size`` segments, each with at most about BLOCK terms for ``orders``."""
    step = max(1, BLOCK // max(orders.size, 1))
    return [slice(i, i + step) for i in range(0, max(size, 1), step)]


def _coefficients(a0, h, x0, slope, orders):
    """The integral of each segment's line times exp(-i k theta), summed per order."""
    k = orders[:, None]
    total = None
    for part in _blocks(a0.size, orders):
        e0 = np.exp(-1j * k * a0[part])
        e1 = np.exp(-1j * k * (a0[part] + h[part]))
        # Integral of (x0 + slope (theta - a0)) exp(-i k theta) over each segment, exact.
        segment = (x0[part] * (e1 - e0) * 1j / k
                   + slope[part] * (h[part] * e1 * 1j / k + (e1 - e0) / k ** 2))
        total = segment.sum(axis=1) if total is None else total + segment.sum(axis=1)
    return total


def _residual_power(a, x, mean, coefficients, orders):
    """The sum of squares of the samples (``a``, ``x``) less the fitted orders and mean."""
    total = 0.0
    for part in _blocks(a.size, orders):
        fitted = mean + np.real(coefficients[:, None]
                                * np.exp(1j * orders[:, None] * a[part])).sum(axis=0)
        total += float(np.sum((x[part] - fitted) ** 2))
    return total


def window_orders(t: np.ndarray, a: np.ndarray, x: np.ndarray, start: float, end: float,
                  orders: np.ndarray, trend: float = 0.0) -> OrderEstimate:
    """Order estimate of the samples (``t``, ``a``, ``x``) over the angle window
    [``start``, ``end``]; the samples must cover the window. ``trend`` (signal unit per
    rad) is removed first, as a line through the window centre: a linear rise adds about
    ``2 trend / k`` to order ``k`` of a plain window."""
    angles, values, times, scale = _clip(t, a, x, start, end)
    width = end - start
    centre = 0.5 * (start + end)
    trend = trend / scale
    with np.errstate(over='ignore', invalid='ignore'):
        values = values - trend * (angles - centre)
        h = np.diff(angles)
        used = h > 0
        a0, h = angles[:-1][used], h[used]
        x0 = values[:-1][used]
        slope = np.diff(values)[used] / h
        coefficients = 2.0 / width * _coefficients(a0, h, x0, slope, orders)
        mean = np.sum((x0 + 0.5 * slope * h) * h) / width
        inside = (a >= start) & (a <= end)
        signal = x[inside] / scale if scale != 1.0 else x[inside]
        residual = signal - trend * (a[inside] - centre)
        n = max(int(inside.sum()), 1)
        power = _residual_power(a[inside], residual, mean, coefficients, orders)
        sigma2 = power / n if inside.any() else math.nan
        amplitude_sd = math.sqrt(2.0 * sigma2 / n) * scale
        fluctuation = np.sum(((x0 - mean) ** 2 + (x0 - mean) * slope * h
                              + (slope * h) ** 2 / 3.0) * h) / width
        amplitudes = np.abs(coefficients) * scale
    duration = times[-1] - times[0]
    return OrderEstimate(
        time=float(np.interp(centre, angles, times)), angle=centre,
        speed=width / duration if duration > 0 else math.nan,
        window_angle=width, window_duration=duration, orders=orders.copy(), amplitudes=amplitudes,
        phases=np.angle(coefficients),
        amplitude_uncertainties=np.full(orders.shape, amplitude_sd),
        # A phase is no better known than the whole circle: an absent order's is pi.
        phase_uncertainties=np.minimum(amplitude_sd / np.maximum(amplitudes, 1e-300), math.pi),
        overall_level=math.sqrt(max(fluctuation, 0.0)) * scale)


def track(time: np.ndarray, angle: np.ndarray, value: np.ndarray, orders: Iterable[float],
          window_angle: float = CYCLE, hop_angle: float | None = None, chunk: int = 100_000,
          progress: Callable[[int, int], None] | None = None) -> list[OrderEstimate]:
    """Offline order tracking of a whole record, fed in chunks (the same estimates as the
    live tracker); ``progress(done, total)`` after each chunk."""
    tracker = OrderTracker(orders, window_angle, hop_angle)
    estimates = []
    n = len(time)
    for start in range(0, n, chunk):
        estimates.extend(tracker.feed(time[start:start + chunk], angle[start:start + chunk],
                                      value[start:start + chunk]))
        if progress:
            progress(min(start + chunk, n), n)
    return estimates
