"""Angle-domain order tracking: amplitude and phase of chosen orders of a signal over
windows that are uniform in shaft angle.

The signal is taken as piecewise linear between its samples, and each window's Fourier
coefficients are integrated exactly over shaft angle from the window's exact start to its
exact end, weighted by a window shape (rectangular, Hann or flat top:
``kdf_analysis.orders.windows``) and corrected by what a unit tone would give through the
same samples, and by what its conjugate gives there (``kdf_analysis.orders.batch``): no
interpolation loss and no image of the conjugate, whatever the stamps. The
component of order k is ``amplitude * cos(k * angle + phase)`` with ``angle`` the unwrapped
shaft angle (rad).

Any finite input gives an estimate: values are scaled by powers of two before their sums
(exact), so values up to about 1e307 neither overflow nor lose precision; only beyond that
can an estimate be NaN or infinite (the ``kdf orders`` output shows it as null)."""
import math
from array import array
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from itertools import repeat, starmap

import numpy as np
from numpy.typing import ArrayLike

from kdf_analysis.orders import batch
from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError, in_range, positive

# A sample whose angle is beyond this (rad; 1.6e11 revolutions, 30 years at 10000 rpm) is
# skipped as a NaN one is: there, a hop of 0.1 rad would be below the angle's resolution.
MAX_ANGLE = 1e12
WINDOW = 'rectangular'  # the default shape (see the README's accuracy table)
CHUNK = 16_384  # samples of one offline batch: its arrays stay in the caches (the fastest)


@dataclass(slots=True)
class OrderEstimate:
    """Orders of one window. ``time`` (s), ``angle`` (rad) and ``speed`` (rad/s) are those
    the estimate is valid for: the window centre and the speed there."""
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


def estimates(result: dict, plan: batch.Plan) -> list[OrderEstimate]:
    """OrderEstimates of the windows of a ``batch.windows`` result."""
    # The arguments of each estimate in order, zipped and applied in C (no Python loop).
    columns = [result[c].tolist() if result[c].ndim == 1 else result[c]
               for c in ('time', 'angle', 'speed', 'duration', 'amplitudes', 'phases',
                         'amplitude_uncertainties', 'phase_uncertainties', 'overall_level')]
    return list(starmap(OrderEstimate, zip(*columns[:3], repeat(plan.width), columns[3],
                                           repeat(plan.orders), *columns[4:])))


def _plan(orders, window_angle, hop_angle, window):
    orders = np.array([in_range(f'orders[{i}]', k, 0.0, 1000.0, low_open=True)
                       for i, k in enumerate(orders)], dtype=float)
    if orders.size == 0:
        raise InputError('orders', 'need at least one order')
    width = positive('window_angle', window_angle, 'rad')
    hop = width if hop_angle is None else in_range('hop_angle', hop_angle, 0.0, width, 'rad',
                                                   low_open=True)
    return batch.make_plan(orders, window, width, hop)


class OrderTracker:
    """Streaming order tracker: feed samples in chunks of any size, get one estimate per
    completed window. Windows are ``window_angle`` long (rad, 4 pi = one four-stroke
    cycle, enough to resolve half orders), of shape ``window`` (rectangular, hann, flattop),
    and start every ``hop_angle`` rad on a grid counted from angle 0 (the cycle start). The
    first window after a start (or a restart) gives no estimate: its mean is the reference for
    the next window's trend. The same estimates as ``track`` of the same samples."""

    def __init__(self, orders: Iterable[float], window_angle: float = CYCLE,
                 hop_angle: float | None = None, window: str = WINDOW):
        self.plan = _plan(orders, window_angle, hop_angle, window)
        self.orders = self.plan.orders
        self.window_angle, self.hop_angle, self.window = self.plan.width, self.plan.hop, window
        batch.compile_kernels()  # now, not at the first window of a live stream
        # Growable C arrays: numpy reads them in place. Emptied, never replaced, so that their
        # bound appends stay valid (the per-sample path looks up as little as it can).
        self._t, self._a, self._x = array('d'), array('d'), array('d')
        self._appends = (self._t.append, self._a.append, self._x.append)
        self._workspace = batch.Workspace()
        self.reset()

    def reset(self) -> None:
        """Forgets all samples (after a time jump or a gap)."""
        for buffer in (self._t, self._a, self._x):
            del buffer[:]
        # Windows start at whole multiples of the hop: counted, so that a window's neighbour
        # is found however coarse the angle's resolution (past 1e9 rad a difference of starts
        # is no longer the hop to 1e-9).
        self._index = None  # of the next window: it starts at index * hop_angle
        self._end = math.inf  # the angle that completes it
        self._last = (-math.inf, -math.inf)  # time and angle of the last sample
        # (index, (mean, its unit tones' means)) of the last window, for the trend
        self._previous = None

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
        found = []
        for ti, ai, xi in zip(t[keep].tolist(), a[keep].tolist(), x[keep].tolist(), strict=True):
            found += self.feed_sample(ti, ai, xi)
        return found

    def feed_sample(self, time: float, angle: float, value: float) -> list[OrderEstimate]:
        """One sample (finite floats, as a live message brings them): the estimates of the
        windows it completes. The same as ``feed`` of one sample, without its array
        overhead."""
        if not -MAX_ANGLE <= angle <= MAX_ANGLE:
            return []
        last_time, last_angle = self._last
        if time <= last_time or angle < last_angle or angle - last_angle > self.window_angle:
            if self._index is not None:
                self.reset()
            self._index = math.ceil(angle / self.hop_angle)
            self._end = self._index * self.hop_angle + self.window_angle
        self._last = (time, angle)
        append_t, append_a, append_x = self._appends
        append_t(time)
        append_a(angle)
        append_x(value)
        return self._complete_windows() if angle >= self._end else []

    def _complete_windows(self):
        index, hop, width = self._index, self.hop_angle, self.window_angle
        count = 1
        while self._last[1] >= (index + count) * hop + width:
            count += 1
        previous = None
        if self._previous is not None and self._previous[0] == index - 1:
            previous = self._previous[1]
        t, a, x = (np.frombuffer(v) for v in (self._t, self._a, self._x))
        try:
            rows, _, _, _, means, per_order = batch.run(t, a, x, index, count, self.plan,
                                                        previous, self._workspace)
            # Keep the samples from the last one at or before the next window's start.
            first = max(0, int(np.searchsorted(a, (index + count) * hop, side='right')) - 1)
        finally:
            del t, a, x  # the buffers may grow again only without views of them
        self._previous = (index + count - 1, (float(rows[-1, 4]), means))
        self._index = index + count
        self._end = self._index * hop + width
        for buffer in (self._t, self._a, self._x):
            del buffer[:first]
        found = []
        for w in range(0 if previous is not None else 1, count):
            time, angle, speed, duration, _, level = rows[w].tolist()
            found.append(OrderEstimate(time, angle, speed, width, duration, self.orders,
                                       *per_order[w], level))
        return found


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


def stretches(time: np.ndarray, angle: np.ndarray, value: np.ndarray,
              window_angle: float) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The runs of a record the tracker takes without a restart (as ``OrderTracker.feed``):
    the samples finite and within +-MAX_ANGLE, the stamps increasing, the angle not going back
    nor jumping by more than a window."""
    t, a, x = (np.asarray(v, dtype=float) for v in (time, angle, value))
    # Masks, not float temporaries: every new large array costs its pages' first touch.
    with np.errstate(invalid='ignore'):
        keep = np.isfinite(t) & np.isfinite(x) & (a >= -MAX_ANGLE) & (a <= MAX_ANGLE)
    if not keep.all():
        t, a, x = t[keep], a[keep], x[keep]
    with np.errstate(invalid='ignore', over='ignore'):
        breaks = np.flatnonzero((t[1:] <= t[:-1]) | (a[1:] < a[:-1])
                                | (a[1:] - a[:-1] > window_angle)) + 1
    for lo, hi in zip(np.r_[0, breaks], np.r_[breaks, t.size], strict=True):
        yield t[lo:hi], a[lo:hi], x[lo:hi]


def track_arrays(time: np.ndarray, angle: np.ndarray, value: np.ndarray,
                 orders: Iterable[float], window_angle: float = CYCLE,
                 hop_angle: float | None = None, window: str = WINDOW, chunk: int = CHUNK,
                 progress: Callable[[int, int], None] | None = None) -> dict:
    """Offline order tracking of a whole record, vectorised over windows: the same estimates
    as the live tracker, as arrays by window (and order; see ``batch.windows``);
    ``progress(done, total)`` after each batch of about ``chunk`` samples."""
    plan = _plan(orders, window_angle, hop_angle, window)
    batch.compile_kernels()
    parts, total, done = [], len(time), 0
    for t, a, x in stretches(time, angle, value, plan.width):
        if t.size and a[-1] >= math.ceil(a[0] / plan.hop) * plan.hop + plan.width:
            parts.append(_stretch(t, a, x, plan, chunk, progress, done, total))
        done += t.size
    if progress:
        progress(total, total)
    keys = ('index', 'time', 'angle', 'speed', 'duration', 'mean', 'coefficients', 'amplitudes',
            'phases', 'gain', 'image', 'amplitude_uncertainties', 'phase_uncertainties',
            'overall_level')
    if not parts:
        return {'plan': plan, **{k: np.zeros((0, plan.orders.size) if k in (
            'coefficients', 'amplitudes', 'phases', 'gain', 'image', 'amplitude_uncertainties',
            'phase_uncertainties') else 0) for k in keys}}
    if len(parts) == 1:
        return {'plan': plan, **{k: parts[0][k] for k in keys}}
    return {'plan': plan, **{k: np.concatenate([p[k] for p in parts]) for k in keys}}


def _stretch(t, a, x, plan, chunk, progress, done, total):
    """The estimates of one run without restarts, in batches of about ``chunk`` samples, into
    arrays made once (no new large arrays per batch, no copies)."""
    first = math.ceil(a[0] / plan.hop)
    last = math.floor((a[-1] - plan.width) / plan.hop)
    while (last + 1) * plan.hop + plan.width <= a[-1]:
        last += 1
    while last * plan.hop + plan.width > a[-1]:
        last -= 1
    # Windows of a batch: about ``chunk`` new samples, and at most 8 ``chunk`` of work (a
    # sample counts in every window it is in), so that a batch is prompt (Ctrl-C is answered
    # between batches) however long the windows are against the hop.
    per_hop = max(1.0, (t.size - 1) * plan.hop / max(a[-1] - a[0], 1e-300))
    step = max(1, int(chunk / per_hop / max(1.0, plan.width / plan.hop / 8)))
    out = batch.outputs(last + 1 - first, plan.orders.size)
    previous, workspace = None, batch.shared_workspace()
    for j in range(first, last + 1, step):
        count = min(step, last + 1 - j)
        lo = max(0, int(np.searchsorted(a, j * plan.hop, side='right')) - 1)
        hi = int(np.searchsorted(a, (j + count - 1) * plan.hop + plan.width, side='left')) + 1
        batch.run(t[lo:hi], a[lo:hi], x[lo:hi], j, count, plan, previous, workspace,
                  batch.part(out, j - first, count))
        previous = (float(out[0][j - first + count - 1, 4]), out[4])
        if progress:
            progress(done + min(hi, t.size), total)
    result = batch.arrays(out, first)  # the first window only gives its means
    return {k: v[1:] for k, v in result.items() if k != 'last'}


def track(time: np.ndarray, angle: np.ndarray, value: np.ndarray, orders: Iterable[float],
          window_angle: float = CYCLE, hop_angle: float | None = None, chunk: int = CHUNK,
          progress: Callable[[int, int], None] | None = None,
          window: str = WINDOW) -> list[OrderEstimate]:
    """Offline order tracking of a whole record (the same estimates as the live tracker);
    ``progress(done, total)`` after each batch."""
    result = track_arrays(time, angle, value, orders, window_angle, hop_angle, window, chunk,
                          progress)
    return estimates(result, result['plan'])
