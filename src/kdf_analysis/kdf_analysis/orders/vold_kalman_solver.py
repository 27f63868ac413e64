"""The solver of the Vold-Kalman order filter (second generation, all orders joint), offline
and streaming: ``kdf_analysis.orders.vold_kalman`` is its interface.

The filter finds the complex envelope ``c_k(t)`` of each order ``k`` (and a slowly varying
mean ``m(t)``) that minimises

    sum_n w_n (y_n - m(t_n) - sum_k Re(c_k(t_n) exp(1j k angle_n)))^2
        + lam sum_k integral |c_k^(p)(t)|^2 dt + 2 lam integral (m^(p)(t))^2 dt

with ``p`` the order of the structural equation (the p-th derivative of an envelope is white
noise; 2 by default, 1 to 3) and ``w_n`` the time the sample stands for (its step from the one
before, at most twice the median of the 31 steps before: a sample after a dropout stands for no
more than its neighbours). Weighing samples by time makes the cost an integral over time, so the
bandwidth is in Hz whatever the stamps: ``lam`` and ``H`` in ``vold_kalman_response``.

The minimiser over all functions is a spline of degree 2p - 1 with a knot at every sample,
whose normal equations have a condition number near 1e13 at 10 kHz and 1 Hz (a Cholesky solve
of them is 0.3 % off a noise-free constant envelope). The envelopes are taken instead as splines
of that degree on uniform knots ``1 / (32 B)`` apart: the same cost, exactly, over a space that
holds all the filter passes (on a noisy run-up the envelopes are within 2e-6 of those with knots
four times as dense), and a system of condition about 1e4 at any sample rate (cubic at least:
lines would follow the first-order filter only to 1e-3). Each sample touches the ``s = max(4,
2p)`` B-splines of its knot interval, each with the ``2 K + 1`` unknowns of every order and the
mean, so the normal equations are block-banded of half bandwidth ``s (2K + 1) - 1``.

Streaming: the samples are solved every ``hop`` seconds; those at least ``look_ahead`` older
than the newest are given out. The knots no output needs any more are eliminated exactly
(their Schur complement, read off the Cholesky factor, stays on the knots kept), so the past
is never cut off: an output differs from the offline solution only through the data after
``t + look_ahead`` it has not seen, an influence that decays as ``exp(-decay_rate * look_ahead)``.
"""
import functools
import math
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
from numpy.polynomial import Polynomial
from scipy.linalg import cho_solve_banded, cholesky_banded

from kdf_analysis.orders.vold_kalman_response import settle_time, weight
from kdf_sim.common.validation import InputError, in_range, integer

KNOTS_PER_PERIOD = 32  # knots per 1 / bandwidth
MAX_ORDERS = 32
ORDER_RANGE = (0.0, 1000.0)  # open below
BANDWIDTH_RANGE = (0.01, 1000.0)  # Hz
WEIGHT_CAP = 2.0  # a sample stands for at most this many times the median of the steps
LOCAL_STEPS = 31  # before it
RIDGE = 1e-12  # of a knot's time, on the diagonal: a segment too short to fix every unknown
CHUNK = 8192  # samples assembled at a time (memory)


def check_orders(orders: Iterable[float]) -> np.ndarray:
    """The orders as an array: 1 to MAX_ORDERS distinct values in (0, 1000]."""
    try:
        values = list(orders)
    except TypeError:
        raise InputError('orders', 'must be a list of numbers') from None
    if not 1 <= len(values) <= MAX_ORDERS:
        raise InputError('orders', f'need 1 to {MAX_ORDERS} orders, got {len(values)}')
    checked = np.array([in_range(f'orders[{i}]', k, *ORDER_RANGE, low_open=True)
                        for i, k in enumerate(values)])
    if np.unique(checked).size != checked.size:
        raise InputError('orders', 'must be distinct (two equal carriers cannot be told apart)')
    return checked


@functools.cache
def _splines(filter_order):
    """The uniform B-splines of a filter order (degree 2p - 1, cubic at least) on one knot
    interval, s in [0, 1): column i of the first array holds the coefficients (highest power
    first) of B-spline ``m + i`` on interval ``m``; the second is the Gram matrix of their p-th
    derivatives over the interval."""
    degree = max(3, 2 * filter_order - 1)
    pieces = []
    for i in range(degree + 1):
        q = degree - i  # the piece [q, q + 1] of the cardinal B-spline on [0, degree + 1]
        piece = sum((-1) ** j * math.comb(degree + 1, j) * Polynomial([q - j, 1.0]) ** degree
                    for j in range(q + 1))
        pieces.append(piece / math.factorial(degree))
    derivatives = [piece.deriv(filter_order) for piece in pieces]
    gram = np.array([[(a * b).integ()(1.0) - (a * b).integ()(0.0) for b in derivatives]
                     for a in derivatives])
    return np.array([piece.coef for piece in pieces]).T[::-1].copy(), gram


class Envelopes(NamedTuple):
    """Samples given out: time (s), angle (rad), the complex envelopes (orders, samples) and
    the mean of the signal (samples)."""

    time: np.ndarray
    angle: np.ndarray
    envelopes: np.ndarray
    mean: np.ndarray

    @staticmethod
    def join(parts: 'list[Envelopes]', orders: int) -> 'Envelopes':
        """One of the parts in order (an empty one if there are none)."""
        if not parts:
            return Envelopes(np.empty(0), np.empty(0), np.empty((orders, 0), complex),
                             np.empty(0))
        return Envelopes(*(np.concatenate([getattr(p, f) for p in parts], axis=-1)
                           for f in Envelopes._fields))


class StreamingVoldKalman:
    """The Vold-Kalman filter of ``orders`` (of the shaft angle) sample by sample, with a
    bounded latency: samples fed (in chunks of any size) are solved every ``hop`` s (default
    a quarter of 1 / bandwidth) and given out once ``look_ahead`` s (default ``settle_time``,
    where the output is the offline one to 1e-9) of newer samples are in; at most
    ``latency = look_ahead + hop`` after them. ``flush`` gives out the rest (the end of a
    record). Samples with a time, angle or value that is not finite are skipped; a time
    going back, or a gap of more than ``settle_time``, starts the filter again (after
    giving out what it holds)."""

    def __init__(self, orders: Iterable[float], bandwidth_hz: float = 1.0,
                 look_ahead: float | None = None, hop: float | None = None,
                 filter_order: int = 2):
        self.orders = check_orders(orders)
        self.bandwidth_hz = in_range('bandwidth_hz', bandwidth_hz, *BANDWIDTH_RANGE, 'Hz')
        self.filter_order = integer('filter_order', filter_order, 1, 3)
        self.settle = settle_time(self.bandwidth_hz, self.filter_order)
        self.look_ahead = self.settle if look_ahead is None else in_range(
            'look_ahead', look_ahead, 0.0, 1e9, 's')
        self.hop = 0.25 / self.bandwidth_hz if hop is None else in_range(
            'hop', hop, 1e-6, 1e9, 's')
        self.spacing = 1.0 / (KNOTS_PER_PERIOD * self.bandwidth_hz)
        p, k = self.filter_order, self.orders.size
        self._coefficients, gram = _splines(p)
        self._splines = gram.shape[0]  # B-splines not zero on a knot interval
        self._units = 2 * k + 1  # per knot: Re and Im of each envelope, and the mean
        self._span = self._splines * self._units  # unknowns one knot interval touches
        # The penalty of one knot interval: the Gram matrix of the B-splines' p-th derivatives
        # times lam, twice that for the mean (its data term lacks the envelopes' factor 1/2).
        scale = np.full(self._units, weight(self.bandwidth_hz, p) * self.spacing ** (1 - 2 * p))
        scale[-1] *= 2.0
        self._rows, self._cols = np.tril_indices(self._span)
        # Component pairs of a block of two B-splines: all of them, or (the same B-spline)
        # the lower triangle.
        self._pairs = {False: np.indices((self._units,) * 2).reshape(2, -1),
                       True: np.tril_indices(self._units)}
        self._penalty = np.kron(gram, np.diag(scale))[self._rows, self._cols]
        self.reset()

    @property
    def latency(self) -> float:
        """The longest time (s of the record) from a sample to its output."""
        return self.look_ahead + self.hop

    def reset(self) -> None:
        """Forgets everything: the next sample starts the filter anew."""
        self._t0 = None  # time of the knot grid's origin (the segment's first sample)
        self._first = 0  # index of the first B-spline held
        self._band = np.zeros((self._span, 0))  # lower band of the normal equations
        self._rhs = np.zeros(0)
        self._opened = 0  # knot intervals whose penalty is in
        self._chunks = []  # samples not given out yet: (time, angle, value) arrays
        self._singles = []  # and after them, those fed one at a time: (time, angle, value)
        self._assembled = 0  # of those, how many are in the normal equations
        self._last = None  # time of the newest sample taken
        self._previous = None  # time of the last sample assembled
        self._steps = None  # the steps before the next sample assembled (LOCAL_STEPS)
        self._due = math.inf  # time of the next solve

    def feed(self, time: float | np.ndarray, angle: float | np.ndarray,
             value: float | np.ndarray) -> list[tuple[float, float, np.ndarray]]:
        """Takes samples (floats or equal-length arrays: s, rad, signal unit); returns
        ``(time, angle, envelopes)`` of each sample given out, ``envelopes`` complex, one per
        order (``Re(envelope * exp(1j * order * angle))`` is the order's waveform)."""
        if isinstance(time, float) and isinstance(angle, float) and isinstance(value, float):
            # One live sample that neither starts nor solves anything: only kept.
            if (self._last is not None and 0.0 < time - self._last <= self.settle
                    and time < self._due and math.isfinite(angle) and math.isfinite(value)):
                self._singles.append((time, angle, value))
                self._last = time
                return []
        out = self.advance(time, angle, value)
        return [(t, a, out.envelopes[:, i]) for i, (t, a)
                in enumerate(zip(out.time.tolist(), out.angle.tolist(), strict=True))]

    def flush(self) -> list[tuple[float, float, np.ndarray]]:
        """Gives out every sample held (the end of a record) and starts anew."""
        out = self.finish()
        return [(t, a, out.envelopes[:, i]) for i, (t, a)
                in enumerate(zip(out.time.tolist(), out.angle.tolist(), strict=True))]

    def advance(self, time: np.ndarray, angle: np.ndarray, value: np.ndarray) -> Envelopes:
        """``feed`` with the output as arrays."""
        t, a, x = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (time, angle, value))
        if not t.shape == a.shape == x.shape or t.ndim != 1:
            raise InputError('value', f'time, angle and value must be equal-length 1-D arrays, '
                                      f'got shapes {t.shape}, {a.shape}, {x.shape}')
        keep = np.isfinite(t) & np.isfinite(a) & np.isfinite(x)
        t, a, x = t[keep], a[keep], x[keep]
        parts = []
        while t.size:
            if self._t0 is None:
                self._t0 = float(t[0])
                self._due = self._t0 + self.hop
            steps = np.diff(t, prepend=self._last if self._last is not None else np.nan)
            restart = np.flatnonzero((steps <= 0.0) | (steps > self.settle))
            if restart.size and restart[0] == 0:
                parts.append(self.finish())
                continue
            end = restart[0] if restart.size else t.size
            # Up to and with the first sample at or past the next solve.
            cut = min(end, int(np.searchsorted(t[:end], self._due, side='left')) + 1)
            self._take(t[:cut], a[:cut], x[:cut])
            if self._last >= self._due:
                parts.append(self._solve(final=False))
            t, a, x = t[cut:], a[cut:], x[cut:]
        return Envelopes.join(parts, self.orders.size)

    def finish(self) -> Envelopes:
        """``flush`` with the output as arrays."""
        held = self._pending()[0].size
        out = self._solve(final=True) if held else Envelopes.join([], self.orders.size)
        self.reset()
        return out

    def _take(self, t, a, x):
        self._pending()
        self._chunks.append((t, a, x))
        self._last = float(t[-1])

    def _pending(self):
        if self._singles:
            self._chunks.append(tuple(np.array(c) for c in zip(*self._singles, strict=True)))
            self._singles = []
        if len(self._chunks) != 1:
            self._chunks = [tuple(np.concatenate([np.empty(0), *c])
                                  for c in zip(*self._chunks, strict=True))
                            if self._chunks else (np.empty(0),) * 3]
        return self._chunks[0]

    def _solve(self, final):
        t, a, x = self._pending()
        self._grow(int((t[-1] - self._t0) // self.spacing))
        for start in range(self._assembled, t.size, CHUNK):
            self._assemble(t[start:start + CHUNK], a[start:start + CHUNK],
                           x[start:start + CHUNK])
        self._assembled = t.size
        factor = cholesky_banded(self._band, lower=True, check_finite=False)
        solution = cho_solve_banded((factor, True), self._rhs, check_finite=False)
        if final:
            done = t.size
        elif t[-1] - self._t0 < 1.0 / self.bandwidth_hz:
            # A start: the envelopes of a fraction of 1 / B of data are poorly fixed (172 times
            # the amplitude after 0.05 s of a run-up with no look-ahead), so none are given yet.
            done = 0
        else:
            done = int(np.searchsorted(t, t[-1] - self.look_ahead, 'right'))
        out = self._evaluate(t[:done], a[:done], solution)
        self._chunks = [(t[done:], a[done:], x[done:])]
        self._assembled -= done
        if not final:
            rest = t[done] if done < t.size else t[-1]
            self._eliminate(int((rest - self._t0) // self.spacing), factor, solution)
            self._due = self._last + self.hop
        return out

    def _grow(self, last):
        """Holds the B-splines up to those of knot interval ``last``, and the penalty of every
        interval up to it."""
        size = (last + self._splines - self._first) * self._units
        extra = size - self._rhs.size
        if extra > 0:
            self._band = np.concatenate([self._band, np.zeros((self._span, extra))], axis=1)
            self._band[0, -extra:] = RIDGE * self.spacing
            self._rhs = np.concatenate([self._rhs, np.zeros(extra)])
        if last >= self._opened:
            base = (np.arange(self._opened, last + 1) - self._first) * self._units
            np.add.at(self._band, ((self._rows - self._cols)[None, :],
                                   base[:, None] + self._cols[None, :]), self._penalty)
            self._opened = last + 1

    def _basis(self, t):
        """Knot interval of each sample and the values of its B-splines there."""
        position = (t - self._t0) / self.spacing
        interval = np.floor(position).astype(np.int64)
        basis = np.vander(position - interval, self._coefficients.shape[0]) @ self._coefficients
        return interval, basis

    def _carriers(self, a):
        """The regressors of each sample: ``cos(k angle)`` and ``-sin(k angle)`` of each order,
        and 1 (the mean)."""
        carriers = np.empty((a.size, self._units))
        rotation = np.exp(-1j * np.outer(a, self.orders))
        k = self.orders.size
        carriers[:, :k], carriers[:, k:2 * k], carriers[:, -1] = rotation.real, rotation.imag, 1.0
        return carriers

    def _assemble(self, t, a, x):
        """Adds samples to the normal equations: per knot interval, the weighted sums of the
        outer products of its samples' regressors (B-spline value times carrier), summed in
        pieces of about one interval's samples by one matrix product for all of them."""
        weights = self._weights(t)
        interval, basis = self._basis(t)
        carriers = self._carriers(a)
        root = np.sqrt(weights)
        starts = np.flatnonzero(np.diff(interval, prepend=interval[0] - 1))
        counts = np.diff(np.append(starts, t.size))
        # Pieces of at most `size` samples, none across two intervals, padded with zero rows:
        # one piece an interval where the samples are about evenly spaced.
        size = max(1, min(int(counts.max()), 2 * int(np.median(counts))))
        pieces = (counts + size - 1) // size
        first_piece = np.cumsum(pieces) - pieces
        owner = np.repeat(np.arange(starts.size), counts)
        place = (first_piece[owner] * size + np.arange(t.size) - starts[owner])
        padded = np.zeros((int(pieces.sum()) * size, self._span))
        padded[place] = ((basis * root[:, None])[:, :, None]
                         * carriers[:, None, :]).reshape(t.size, self._span)
        values = np.zeros(padded.shape[0])
        values[place] = root * x
        padded = padded.reshape(-1, size, self._span)
        sums = padded.transpose(0, 2, 1) @ padded
        data = (values.reshape(-1, 1, size) @ padded)[:, 0, :]
        if pieces.size != padded.shape[0]:
            sums = np.add.reduceat(sums, first_piece, axis=0)
            data = np.add.reduceat(data, first_piece, axis=0)
        base = (interval[starts] - self._first) * self._units
        u = self._units
        for i in range(self._splines):
            self._rhs[base[:, None] + i * u + np.arange(u)] += data[:, i * u:(i + 1) * u]
            for j in range(i + 1):
                # The block of B-splines (m + i, m + j): a different place for every interval.
                r, c = self._pairs[i == j]
                self._band[(i - j) * u + r - c, base[:, None] + j * u + c] += \
                    sums[:, i * u + r, j * u + c]

    def _weights(self, t):
        """The time each sample stands for: its step from the one before (the first sample's
        its step to the next), at most WEIGHT_CAP times the median of the LOCAL_STEPS steps
        before it: one after a dropout, or at a rate falling, stands for no more than its
        neighbours; the same weights however the samples come in chunks."""
        steps = np.diff(t, prepend=self._previous if self._previous is not None else np.nan)
        if self._previous is None:
            steps[0] = steps[1] if t.size > 1 else self.spacing
        if self._steps is None:
            self._steps = np.full(LOCAL_STEPS, steps[0])
        every = np.concatenate([self._steps, steps])
        self._previous, self._steps = float(t[-1]), every[-LOCAL_STEPS:]
        weights = steps.copy()
        # Only a step above WEIGHT_CAP times the shortest can be above its local cap.
        suspects = np.flatnonzero(steps > WEIGHT_CAP * every.min())
        if suspects.size:
            before = np.lib.stride_tricks.sliding_window_view(every[:-1], LOCAL_STEPS)
            local = np.median(before[suspects], axis=1)
            weights[suspects] = np.minimum(steps[suspects], WEIGHT_CAP * local)
        return weights

    def _evaluate(self, t, a, solution):
        """The envelopes and the mean at the samples, from the B-spline coefficients."""
        if not t.size:
            return Envelopes.join([], self.orders.size)
        interval, basis = self._basis(t)
        coefficients = solution.reshape(-1, self._units)
        # Row n of `windows`: the coefficients of the B-splines n .. n + 2p - 1.
        windows = np.lib.stride_tricks.sliding_window_view(coefficients, basis.shape[1], axis=0)
        values = np.einsum('ni,nui->nu', basis, windows[interval - self._first])
        k = self.orders.size
        return Envelopes(t, a, (values[:, :k] + 1j * values[:, k:2 * k]).T, values[:, -1])

    def _eliminate(self, keep, factor, solution):
        """Drops the B-splines before those of knot interval ``keep``, leaving their exact
        Schur complement on the rest: with the Cholesky factor ``L`` of the system
        [[A, B], [B', C]], it is ``C - B' A^-1 B = L_C L_C'`` and the right-hand side becomes
        ``L_C z_C`` (``z = L' x``); only the first band-width unknowns of C change."""
        dropped = (keep - self._first) * self._units
        if dropped <= 0:
            return
        n, width = self._rhs.size, self._span - 1
        q = min(width, n - dropped)
        i, k = np.tril_indices(q)
        corner = np.zeros((q, q))
        corner[i, k] = factor[i - k, dropped + k]
        # z[i] = sum over r of L[dropped + i + r, dropped + i] x[dropped + i + r]
        following = np.lib.stride_tricks.sliding_window_view(
            np.concatenate([solution, np.zeros(self._span)]), self._span)[dropped:dropped + q]
        z = np.einsum('ri,ir->i', factor[:, dropped:dropped + q], following)
        self._band = self._band[:, dropped:].copy()
        self._rhs = self._rhs[dropped:].copy()
        self._band[i - k, k] = (corner @ corner.T)[i, k]
        self._rhs[:q] = corner @ z
        self._first = keep
