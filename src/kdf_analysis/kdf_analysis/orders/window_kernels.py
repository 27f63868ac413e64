"""Compiled per-window loops of the order tracker (numba), and ``track_windows``: the one call
that tracks a batch of windows (live: the windows a sample completes; offline: thousands) from
the slots' sums of ``kdf_analysis.orders.kernels``. The math is stated in
``kdf_analysis.orders.batch``. Loops over orders and over samples are innermost, on contiguous
rows, so that the compiler vectorises them."""
import math
import os

import numpy as np
from numba import njit

from kdf_analysis.orders import kernels
from kdf_analysis.orders.kernels import (
    EXACT,
    JIT,
    P_MAX,
    U_MAX,
    phasors,
    scale_of,
    series_terms,
    slot_sums,
    slots,
)


@njit(**JIT)
def _edges(theta, x, s, e, a, b, slot_lo, slot_hi, sx, scale):
    """The window's scale (the largest of its slots' and edge samples'), the signal and its
    slope at both edges and its mean over angle, all in units of the scale."""
    sw = scale_of(max(abs(x[a]), abs(x[a + 1]), abs(x[b - 1]), abs(x[b])))
    for sl in range(slot_lo, slot_hi):
        sw = max(sw, scale[sl])
    inv = 1.0 / sw
    ha, hb = theta[a + 1] - theta[a], theta[b] - theta[b - 1]
    slope_s, slope_e = (x[a + 1] * inv - x[a] * inv) / ha, (x[b] * inv - x[b - 1] * inv) / hb
    xs = x[a] * inv + slope_s * (s - theta[a])
    xe = x[b - 1] * inv + slope_e * (e - theta[b - 1])
    total = 0.0
    for sl in range(slot_lo, slot_hi):
        total += sx[sl] * (scale[sl] * inv)
    if b - 1 > a:  # the slots' trapezoids use whole segments; the edge ones are cut
        first, last = theta[a + 1] - s, e - theta[b - 1]
        total += (0.5 * (xs * first - x[a + 1] * inv * (ha - first))
                  + 0.5 * (xe * last - x[b - 1] * inv * (hb - last)))
    else:
        total = 0.5 * (xs + xe) * (e - s)
    return sw, xs, xe, slope_s, slope_e, total / (e - s)


@njit(**JIT)
def _edge_lattice(theta0, omega, chains, out):
    """out[ix] = exp(-i kappa_l theta0) over every chain's lattice."""
    rho, q0, offsets = chains
    zs = complex(math.cos(omega * theta0), -math.sin(omega * theta0))
    for c in range(rho.size):
        a = (rho[c] + q0[c] * omega) * theta0
        v = complex(math.cos(a), -math.sin(a))
        for ix in range(offsets[c], offsets[c + 1]):
            out[ix] = v
            v *= zs


@njit(**JIT)
def _tones(theta, z, start, offsets, win, edges, orders, nodes, tone):
    """tone[:, j]: the unit tone exp(i k theta) of order j, linear between samples, at both
    edges and its slope there (from exp(i kappa theta) at the edges' samples, on the
    lattice)."""
    (s, e), (ia, ib), (ks, lks) = win, edges, orders
    for j in range(4):
        n = (ia, ia + 1, ib - 1, ib)[j]
        zn = complex(z[0, n], z[1, n])
        for c in range(offsets.size - 1):
            v = complex(start[c, 0, n], start[c, 1, n])
            for ix in range(offsets[c], offsets[c + 1]):
                nodes[j, ix] = v.conjugate()
                v *= zn
    ha, hb = theta[ia + 1] - theta[ia], theta[ib] - theta[ib - 1]
    fs, fe = (s - theta[ia]) / ha, (e - theta[ib - 1]) / hb
    for j in range(ks.size):
        p0, p1, p2, p3 = nodes[0, lks[j]], nodes[1, lks[j]], nodes[2, lks[j]], nodes[3, lks[j]]
        tone[0, j], tone[1, j] = p0 + (p1 - p0) * fs, p2 + (p3 - p2) * fe
        tone[2, j], tone[3, j] = (p1 - p0) * (1.0 / ha), (p3 - p2) * (1.0 / hb)


@njit(**JIT)
def _gather(sums, slot_lo, slot_hi, sw, dsum, jsum, mu):
    """A window's sums from its slots' (each rescaled to the window's scale; complex numbers
    as pairs of floats); returns the largest sample spacing of its slots."""
    sd, sj, mom, hmax, scale, steps, terms = sums
    d, jumps = dsum.view(np.float64), jsum.view(np.float64)
    d[:] = 0.0
    jumps[:] = 0.0
    mu[:, :] = 0.0
    hm = 0.0
    for sl in range(slot_lo, slot_hi):
        ratio, row = scale[sl] / sw, sd[sl].view(np.float64)
        for ix in range(d.size):
            d[ix] += row[ix] * ratio
        if steps[sl]:
            row = sj[sl].view(np.float64)
            for ix in range(jumps.size):
                jumps[ix] += row[ix] * ratio
        for p in range(terms[sl]):
            moments = mom[sl, p]
            for m in range(mu.shape[1]):
                mu[p, m] += moments[m]
        hm = max(hm, hmax[sl])
    return hm


@njit(**JIT)
def _transfer(ks, mu, m, terms, inverse, acc_r, acc_i):
    """acc_j = sum_p (i k_j)^(p-1) mu_p / p! (window term m) for every order at once: Horner
    in i k, the orders innermost."""
    acc_r[:] = 0.0
    acc_i[:] = 0.0
    for p in range(terms, 0, -1):
        c_r = mu[p - 1, 2 * abs(m)] * inverse[p]
        c_i = (mu[p - 1, 2 * abs(m) + 1] if m >= 0 else -mu[p - 1, 2 * abs(m) + 1]) * inverse[p]
        for j in range(ks.size):
            r = c_r - ks[j] * acc_i[j]
            acc_i[j] = c_i + ks[j] * acc_r[j]
            acc_r[j] = r


@njit(**JIT)
def _combine(orders, shape, width, hm, line_edges, tone, phases, work, coef, gain):
    """The corrected complex amplitude (in units of the window's scale) and the unit tone's
    gain of every order: each window term m, weighted by phases[m + M - 1], integrated at
    kappa = k - m Omega by parts; line_edges: the signal less its line at both edges and its
    slopes there. NaN where k h > U_MAX."""
    (ks, lks), (a, omega), (y0, y1, slope0, slope1) = orders, shape, line_edges
    es, ee, dsum, jsum, mu, inverse, acc_r, acc_i, raw, g = work
    shapes, fastest = a.size, 0.0
    for j in range(ks.size):
        if abs(ks[j]) * hm <= U_MAX:
            fastest = max(fastest, abs(ks[j]) * hm)
    terms = series_terms(fastest)
    raw[:] = 0.0
    g[:] = 0.0
    for m in range(1 - shapes, shapes):
        _transfer(ks, mu, m, terms, inverse, acc_r, acc_i)
        weight = phases[m + shapes - 1]
        for j in range(ks.size):
            ix, kappa = lks[j] - m, ks[j] - m * omega
            inner = 1.0 / kappa
            square = inner * inner
            edges = y1 * ee[ix] - y0 * es[ix] - jsum[ix]  # times i / kappa below
            value = (complex(-inner * edges.imag, inner * edges.real)
                     + square * (dsum[ix] + slope1 * ee[ix] - slope0 * es[ix]))
            t = complex(ks[j] * acc_i[j], -ks[j] * acc_r[j])  # minus the series times i k
            edges = tone[1, j] * ee[ix] - tone[0, j] * es[ix]
            unit = (complex(-inner * edges.imag, inner * edges.real)
                    + square * (t + tone[3, j] * ee[ix] - tone[2, j] * es[ix]))
            raw[j] += weight * value
            g[j] += weight * unit
    for j in range(ks.size):
        if abs(ks[j]) * hm <= U_MAX:  # beyond 0.4 of the sample rate: muted, not aliased
            # Real divisors: a complex one would raise on zero, and costs more.
            gain[j] = g[j] * (1.0 / (a[0] * width))
            coef[j] = raw[j] * g[j].conjugate() * (2.0 / (g[j].real ** 2 + g[j].imag ** 2))


@njit(**JIT)
def _fit(base_r, base_i, grow_r, grow_i, coefficients, length, fit, acc_r, acc_i):
    """fit[i] += Re sum_q coefficients[q] base_i grow_i^q over the samples of the views
    (Horner)."""
    n, last = base_r.size, coefficients[length - 1]
    acc_r[:n] = last.real
    acc_i[:n] = last.imag
    for q in range(length - 2, -1, -1):
        c_r, c_i = coefficients[q].real, coefficients[q].imag
        for i in range(n):
            r = acc_r[i] * grow_r[i] - acc_i[i] * grow_i[i] + c_r
            acc_i[i] = acc_r[i] * grow_i[i] + acc_i[i] * grow_r[i] + c_i
            acc_r[i] = r
    for i in range(n):
        fit[i] += acc_r[i] * base_r[i] - acc_i[i] * base_i[i]


@njit(**JIT)
def _weights(theta, z_r, z_i, win, shape, weight):
    """weight[i] = w(theta_i) times the sample's share of angle within [s, e], over the
    samples of the views."""
    (s, e), (a, omega), n = win, shape, theta.size
    zs_r, zs_i = math.cos(omega * s), -math.sin(omega * s)
    for i in range(n):
        u_r, u_i = z_r[i] * zs_r + z_i[i] * zs_i, z_r[i] * zs_i - z_i[i] * zs_r
        v_r, v_i, total = 1.0, 0.0, a[0]
        for m in range(1, a.size):
            v_r, v_i = v_r * u_r - v_i * u_i, v_r * u_i + v_i * u_r
            total += a[m] * v_r
        weight[i] = total * 0.5 * ((e if i == n - 1 else theta[i + 1])
                                   - (s if i == 0 else theta[i - 1]))


@njit(**JIT)
def _residual(theta, x, phasor, inside, win, edge, line, horner, shape, buffers):
    """Over the window's samples inside [s, e] (``inside``): the sum of squares of the signal
    less its line and fitted orders (horner[chain, q], lengths: each chain's coefficients),
    the sums of the window weights (times each sample's share of angle) and of their squares,
    and the integral of the square of the piecewise-linear signal less its line (overall
    level)."""
    (z, base, grow), (lo, hi), (s, e), (mean, trend) = phasor, inside, win, line
    (coefficients, lengths), (fit, y, weight, acc_r, acc_i) = horner, buffers
    theta, x = theta[lo:hi], x[lo:hi]  # contiguous views (typed so: vectorised)
    n, inv, width, centre = hi - lo, 1.0 / edge[0], e - s, 0.5 * (s + e)
    for i in range(n):
        fit[i] = 0.0
        y[i] = x[i] * inv - mean - trend * (theta[i] - centre)
    for c in range(lengths.size):
        _fit(base[c, 0, lo:hi], base[c, 1, lo:hi], grow[c, 0, lo:hi], grow[c, 1, lo:hi],
             coefficients[c], lengths[c], fit, acc_r, acc_i)
    _weights(theta, z[0, lo:hi], z[1, lo:hi], win, shape, weight)
    squares, weights, weights2, level = 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        squares += (y[i] - fit[i]) ** 2
        weights += weight[i]
        weights2 += weight[i] * weight[i]
    for i in range(n - 1):
        level += (theta[i + 1] - theta[i]) * (y[i] ** 2 + y[i] * y[i + 1] + y[i + 1] ** 2)
    first = edge[1] - mean + 0.5 * trend * width
    last = edge[2] - mean - 0.5 * trend * width
    if n:
        level += (theta[0] - s) * (first ** 2 + first * y[0] + y[0] ** 2)
        level += (e - theta[n - 1]) * (y[n - 1] ** 2 + y[n - 1] * last + last ** 2)
    else:
        level = width * (first ** 2 + first * last + last ** 2)
    return squares, weights, weights2, level / 3.0


@njit(**JIT)
def _time_at(theta, t, point, i):
    """The stamp at angle ``point``, linear between samples; i: the first sample at or after
    it (it decides, so that any record holding it gives the same)."""
    if theta[i] <= point or i == 0:
        return t[i]
    return t[i - 1] + (t[i] - t[i - 1]) * ((point - theta[i - 1]) / (theta[i] - theta[i - 1]))


@njit(**JIT)
def _estimate(stats, n, sw, coef, gain, out, w, coefficients):
    """The estimates of window w in signal units: amplitude, phase, their uncertainties."""
    squares, weights, weights2, _ = stats
    spread = math.sqrt(2.0 * (squares / max(n, 1)) * weights2) / weights * sw
    for j in range(coef.size):  # |coef| is of order 1 (scaled): no need of hypot's care
        magnitude = math.sqrt(coef[j].real ** 2 + coef[j].imag ** 2)
        amplitude, sd = magnitude * sw, spread / math.sqrt(gain[j].real ** 2 + gain[j].imag ** 2)
        out[0, w, j], out[1, w, j] = amplitude, math.atan2(coef[j].imag, coef[j].real)
        # A phase is no better known than the whole circle: an absent order's is pi.
        ratio = sd / (1e-300 if amplitude < 1e-300 else amplitude)
        out[2, w, j], out[3, w, j] = sd, math.pi if ratio > math.pi else ratio
        coefficients[w, j] = coef[j] * sw



@njit(**JIT)
def _window(data, phasor, sums, geometry, edge, trend, plan, work, out, w):
    """The estimates of window w of the batch, whose scale, edges and mean are ``edge`` and
    whose trend (per rad, in units of the scale) is ``trend``."""
    (theta, x), (z, start, base, grow) = data, phasor
    ks, lks, chains, (chain_of, position, lengths), a, omega, width = plan
    s, e, ia, ib, lo, hi, slot_lo, slot_hi = geometry
    rows, coefficients, gains, per_order = out
    combine_work, nodes, tone, phases, coef, horner, buffers = work
    es, ee, dsum, jsum, mu = combine_work[:5]
    _edge_lattice(s, omega, chains, es)
    _edge_lattice(e, omega, chains, ee)
    hm = max(theta[ia + 1] - theta[ia], theta[ib] - theta[ib - 1],
             _gather(sums, slot_lo, slot_hi, edge[0], dsum, jsum, mu))
    _tones(theta, z, start, chains[2], (s, e), (ia, ib), (ks, lks), nodes, tone)
    mean = edge[5]
    line = (edge[1] - mean + 0.5 * trend * width, edge[2] - mean - 0.5 * trend * width,
            edge[3] - trend, edge[4] - trend)
    zs, v = complex(math.cos(omega * s), -math.sin(omega * s)), 1.0 + 0.0j
    for m in range(a.size):  # the window's terms at its start: b_m exp(-i m Omega s)
        b = a[m] if m == 0 else 0.5 * a[m]
        phases[a.size - 1 + m], phases[a.size - 1 - m] = b * v, b * v.conjugate()
        v *= zs
    coef[:] = np.nan
    _combine((ks, lks), (a, omega), width, hm, line, tone, phases, combine_work, coef, gains[w])
    horner[:, :] = 0.0  # the fit leaves out what is not finite (muted orders)
    for j in range(ks.size):
        if math.isfinite(coef[j].real) and math.isfinite(coef[j].imag):
            horner[chain_of[j], position[j]] = coef[j]
    stats = _residual(theta, x, (z, base, grow), (lo, hi), (s, e), edge, (mean, trend),
                      (horner, lengths), (a, omega), buffers)
    _estimate(stats, hi - lo, edge[0], coef, gains[w], per_order, w, coefficients)
    level = stats[3] / width
    rows[5, w] = math.sqrt(0.0 if level < 0.0 else level) * edge[0]


@njit(**JIT)
def _work(plan, buffers):
    """Scratch arrays of ``_window`` (``buffers``: five rows of at least a window's samples)."""
    ks, _, chains, (_, _, lengths), a, _, _ = plan
    lattice, k = chains[2][-1], ks.size
    inverse = np.ones(P_MAX + 1)
    for p in range(1, P_MAX + 1):
        inverse[p] = inverse[p - 1] / p
    combine_work = (np.empty(lattice, np.complex128), np.empty(lattice, np.complex128),
                    np.empty(lattice, np.complex128), np.empty(lattice, np.complex128),
                    np.empty((P_MAX, 2 * a.size)), inverse, np.empty(k),
                    np.empty(k), np.empty(k, np.complex128), np.empty(k, np.complex128))
    return (combine_work, np.empty((4, lattice), np.complex128), np.empty((4, k), np.complex128),
            np.empty(2 * a.size - 1, np.complex128), np.empty(k, np.complex128),
            np.zeros((lengths.size, max(lengths.max(), 1)), np.complex128),
            (buffers[0], buffers[1], buffers[2], buffers[3], buffers[4]))


@njit(cache=True, **EXACT)
def track_windows(t: np.ndarray, theta: np.ndarray, x: np.ndarray, first: int, count: int,
                  previous: float, has_previous: bool, plan: tuple, space: tuple,
                  out: tuple) -> None:
    """Estimates of the windows ``first`` .. ``first + count - 1`` of the hop grid (window j
    spans [j hop, j hop + width]) from samples that cover them, the trend of the first from
    the mean ``previous`` of the window before (if ``has_previous``; else the first only gives
    its mean). ``plan``: ``batch.Plan.kernel``; ``space``: ``batch.Workspace`` arrays. Fills
    ``out`` (NaN where there is no estimate): rows (time, angle, speed, duration, mean,
    overall level) by window; complex amplitudes and gains, and (amplitude, phase, their
    uncertainties) by window and order."""
    ks, _, chains, fit, a, omega, width, hop = plan
    edges, left, right, lo, hi = slots(theta, first, count, hop, width)
    phasor, sums, scratch, buffers = space
    phasors(theta, omega, chains, fit[:2], phasor)
    slot_sums(theta, x, lo, hi, phasor[0], phasor[1], chains[2], np.max(np.abs(ks)), sums,
              scratch)
    sd, sj, mom, per_slot, flags = sums
    window_sums = (sd, sj, mom, per_slot[1], per_slot[2], flags[0], flags[1])
    rows = out[0]
    window_plan = (ks, plan[1], chains, fit[2:], a, omega, width)
    work = _work(window_plan, buffers)
    before, known, p, q = previous, has_previous, 0, 0
    for w in range(count):
        s = (first + w) * hop
        e = s + width
        while edges[p] < s:  # s and e are edges (the same expressions)
            p += 1
        while edges[q] < e:
            q += 1
        ia, ib = right[p] - 1, left[q]
        edge = _edges(theta, x, s, e, ia, ib, 2 * p + 1, 2 * q, per_slot[0], per_slot[2])
        mean = edge[5] * edge[0]
        middle = 0.5 * (s + e)
        i = left[p] + np.searchsorted(theta[left[p]:left[q] + 1], middle, side='left')
        start, end = _time_at(theta, t, s, left[p]), _time_at(theta, t, e, left[q])
        mid = _time_at(theta, t, middle, i)
        duration, a, b = end - start, mid - start, end - mid
        rows[0, w], rows[1, w] = mid, middle
        # The speed at the window's middle, where the estimate stands: the slope there of the
        # parabola through the angle at the start, middle and end (exact at a constant
        # acceleration; the mean speed, width / duration, lags it: by 0.6 % over 12 revolutions
        # of a 600 rpm/s run-up).
        rows[2, w] = (0.5 * width * (a * a + b * b) / (a * b * duration) if a > 0.0 and b > 0.0
                      else np.nan)
        rows[3, w], rows[4, w] = duration, mean
        if known:
            geometry = (s, e, ia, ib, left[p], right[q], 2 * p + 1, 2 * q)
            _window((theta, x), phasor, window_sums, geometry, edge,
                    (mean - before) / hop / edge[0], window_plan, work, out, w)
        before, known = mean, True


def _forget_stale_cache() -> None:
    """numba keys ``track_windows``'s cache on this file alone, but it compiles in the kernels
    of ``kernels.py``: a cache older than that file holds its old code, so it is dropped."""
    try:
        index = track_windows._cache._cache_file._index_path  # numba's own: no public name
        if os.path.getmtime(index) < os.path.getmtime(kernels.__file__):
            track_windows._cache.flush()
    except (AttributeError, OSError):
        pass  # no cache yet, or a numba that keeps it elsewhere: nothing stale to drop


_forget_stale_cache()
