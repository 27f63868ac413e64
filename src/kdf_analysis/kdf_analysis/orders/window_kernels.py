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
    U_MAX,
    edge_phasors,
    edge_tones,
    phasors,
    scale_of,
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
def _gather(sums, slot_lo, slot_hi, sw, dsum, jsum, tsum):
    """A window's sums from its slots' (the signal's rescaled to the window's scale; complex
    numbers as pairs of floats); returns the largest sample spacing of its slots."""
    sd, sj, hmax, scale, state, tones = sums
    d, jumps, unit = dsum.view(np.float64), jsum.view(np.float64), tsum.view(np.float64)
    d[:] = 0.0
    jumps[:] = 0.0
    unit[:] = 0.0
    hm = 0.0
    for sl in range(slot_lo, slot_hi):
        if state[sl] == 0:
            continue
        ratio, row = scale[sl] / sw, sd[sl].view(np.float64)
        for ix in range(d.size):
            d[ix] += row[ix] * ratio
        if state[sl] == 2:
            row = sj[sl].view(np.float64)
            for ix in range(jumps.size):
                jumps[ix] += row[ix] * ratio
        row = tones[sl].view(np.float64)
        for ix in range(unit.size):
            unit[ix] += row[ix]
        hm = max(hm, hmax[sl])
    return hm


@njit(**JIT)
def _tone_line(theta, win, edges, lks, tones, tsum, hop, means):
    """The line the window removes from each unit tone exp(i k theta) (its mean over the
    window, as the signal's: the slots' trapezoid sums with the cut segments' at the edges;
    the trend from the last window's mean, ``means`` on entry): ``lined`` = the tone less its
    line at both edges and its slopes there (rows as ``tone``'s); ``means`` becomes this
    window's."""
    (s, e), (ia, ib), k, (tone, lined, _) = win, edges, lks.size, tones
    ha, hb, width = theta[ia + 1] - theta[ia], theta[ib] - theta[ib - 1], e - s
    half = 0.5 * width
    if ib - 1 > ia:  # weights of the edge values and of the samples inside next to them
        ca, da = 0.5 * (theta[ia + 1] - s), 0.5 * (ha - (theta[ia + 1] - s))
        cb, db = 0.5 * (e - theta[ib - 1]), 0.5 * (hb - (e - theta[ib - 1]))
    else:  # no sample inside: one segment's trapezoid
        ca, da, cb, db = half, 0.0, half, 0.0
    iw, ih, sums = 1.0 / width, 1.0 / hop, tsum[tsum.size - k:]
    for j in range(k):
        us, ue, u1, u2 = tone[0, j], tone[1, j], tone[4, j], tone[5, j]
        mr = (sums[j].real + ca * us.real - da * u1.real + cb * ue.real - db * u2.real) * iw
        mi = (-sums[j].imag + ca * us.imag - da * u1.imag + cb * ue.imag - db * u2.imag) * iw
        tr, ti = (mr - means[j].real) * ih, (mi - means[j].imag) * ih
        lined[0, j] = complex(us.real - mr + half * tr, us.imag - mi + half * ti)
        lined[1, j] = complex(ue.real - mr - half * tr, ue.imag - mi - half * ti)
        lined[2, j] = complex(tone[2, j].real - tr, tone[2, j].imag - ti)
        lined[3, j] = complex(tone[3, j].real - tr, tone[3, j].imag - ti)
        means[j] = complex(mr, mi)


@njit(**JIT)
def _products(x, e, p1, p2, p3, p4):
    """The real products of x and e added up, from which x e = (p1 - p2, p3 + p4) and
    conj(x) e = (p1 + p2, p3 - p4)."""
    return (p1 + x.real * e.real, p2 + x.imag * e.imag, p3 + x.real * e.imag,
            p4 + x.imag * e.real)


@njit(**JIT)
def _combine(orders, shape, hm, line_edges, tones, phases, work, coef, gains):
    """The corrected complex amplitude (in units of the window's scale) and the gains of a
    unit tone and of its conjugate (G, H) of every order: each window term m, weighted by
    phases[m + M - 1], integrated at kappa = k - m Omega by parts; line_edges: the signal less
    its line at both edges and its slopes there; tones: the tone at the edges
    (``kernels.edge_tones``), the same less its line (``_tone_line``) and the phasors at the
    edge samples. The tones' slope changes are their slots' segment sums and the cut
    segments'. A tone Re(c exp(i k theta)) gives (G c + H conj(c)) / 2: solved for c. NaN
    where k h > U_MAX."""
    (ks, lks), (a, omega, width), (y0, y1, slope0, slope1) = orders, shape, line_edges
    es, ee, dsum, jsum, tsum, raw, g, h = work
    (tone, lined, nodes), (gain, image), shapes = tones, gains, a.size
    terms, k = 2 * shapes - 1, ks.size
    raw[:] = 0.0
    g[:] = 0.0
    h[:] = 0.0
    for m in range(1 - shapes, shapes):
        weight = phases[m + shapes - 1]
        for j in range(k):
            ix, kappa = lks[j] - m, ks[j] - m * omega
            inner = 1.0 / kappa
            square = inner * inner
            edges = y1 * ee[ix] - y0 * es[ix] - jsum[ix]  # times i / kappa below
            value = (complex(-inner * edges.imag, inner * edges.real)
                     + square * (dsum[ix] + slope1 * ee[ix] - slope0 * es[ix]))
            raw[j] += weight * value
            # The unit tone's (X E) and its conjugate's (conj(X) E) from the same products:
            # (X, E) over its edges (times i / kappa), the cut segments' and edges' slopes.
            ie = complex(0.0, inner)
            p1, p2, p3, p4 = _products(lined[1, j], ie * ee[ix], 0.0, 0.0, 0.0, 0.0)
            p1, p2, p3, p4 = _products(lined[0, j], -ie * es[ix], p1, p2, p3, p4)
            p1, p2, p3, p4 = _products(tone[2, j], square * nodes[0, ix].conjugate(), p1, p2, p3,
                                       p4)  # at ia
            p1, p2, p3, p4 = _products(tone[3, j], -square * nodes[2, ix].conjugate(), p1, p2,
                                       p3, p4)  # at ib - 1
            p1, p2, p3, p4 = _products(lined[3, j], square * ee[ix], p1, p2, p3, p4)
            p1, p2, p3, p4 = _products(lined[2, j], -square * es[ix], p1, p2, p3, p4)
            at = j * terms + m + shapes - 1
            g[j] += weight * (complex(p1 - p2, p3 + p4) + square * tsum[at])
            h[j] += weight * (complex(p1 + p2, p3 - p4) + square * tsum[at + k * terms])
    for j in range(k):
        if abs(ks[j]) * hm <= U_MAX:  # beyond 0.4 of the sample rate: muted, not aliased
            # Real divisors: a complex one would raise on zero, and costs more.
            gain[j], image[j] = g[j] * (1.0 / (a[0] * width)), h[j] * (1.0 / (a[0] * width))
            det = g[j].real ** 2 + g[j].imag ** 2 - h[j].real ** 2 - h[j].imag ** 2
            if det > 0.0:
                coef[j] = (raw[j] * g[j].conjugate() - h[j] * raw[j].conjugate()) * (2.0 / det)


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
def _estimate(stats, n, sw, coef, gains, out, w, coefficients):
    """The estimates of window w in signal units: amplitude, phase, their uncertainties (of
    the solved amplitude, for noise that is circular at the order)."""
    (gain, image), (squares, weights, weights2, _) = gains, stats
    spread = math.sqrt(2.0 * (squares / max(n, 1)) * weights2) / weights * sw
    for j in range(coef.size):  # |coef| is of order 1 (scaled): no need of hypot's care
        magnitude = math.sqrt(coef[j].real ** 2 + coef[j].imag ** 2)
        g2, h2 = gain[j].real ** 2 + gain[j].imag ** 2, image[j].real ** 2 + image[j].imag ** 2
        amplitude, sd = magnitude * sw, spread * math.sqrt(g2 + h2) / (g2 - h2)
        out[w, 0, j], out[w, 1, j] = amplitude, math.atan2(coef[j].imag, coef[j].real)
        # A phase is no better known than the whole circle: an absent order's is pi.
        ratio = sd / (1e-300 if amplitude < 1e-300 else amplitude)
        out[w, 2, j], out[w, 3, j] = sd, math.pi if ratio > math.pi else ratio
        coefficients[w, j] = coef[j] * sw



@njit(**JIT)
def _window(data, phasor, sums, geometry, edge, trend, plan, work, out, w, means):
    """The estimates of window w of the batch, whose scale, edges and mean are ``edge``;
    ``trend``: its trend (per rad, in units of the scale) and whether it is known (without a
    window before, only the window's tones' means are wanted); ``means``: the last window's
    tones' means, then this one's."""
    (theta, x), (z, start, base, grow) = data, phasor
    ks, lks, chains, (chain_of, position, lengths), a, omega, width, hop = plan
    s, e, ia, ib, lo, hi, slot_lo, slot_hi = geometry
    rows, coefficients, gains, images, per_order = out
    combine_work, tones, phases, coef, horner, buffers = work
    es, ee, dsum, jsum, tsum = combine_work[:5]
    hm = max(theta[ia + 1] - theta[ia], theta[ib] - theta[ib - 1],
             _gather(sums, slot_lo, slot_hi, edge[0], dsum, jsum, tsum))
    edge_tones(theta, z, start, chains[2], (s, e), (ia, ib), (ks, lks), tones[2], tones[0])
    _tone_line(theta, (s, e), (ia, ib), lks, tones, tsum, hop, means)
    trend, known = trend
    if not known:
        return
    edge_phasors(s, omega, chains, es)
    edge_phasors(e, omega, chains, ee)
    mean = edge[5]
    line = (edge[1] - mean + 0.5 * trend * width, edge[2] - mean - 0.5 * trend * width,
            edge[3] - trend, edge[4] - trend)
    zs, v = complex(math.cos(omega * s), -math.sin(omega * s)), 1.0 + 0.0j
    for m in range(a.size):  # the window's terms at its start: b_m exp(-i m Omega s)
        b = a[m] if m == 0 else 0.5 * a[m]
        phases[a.size - 1 + m], phases[a.size - 1 - m] = b * v, b * v.conjugate()
        v *= zs
    coef[:] = np.nan
    gain = (gains[w], images[w])
    _combine((ks, lks), (a, omega, width), hm, line, tones, phases, combine_work, coef, gain)
    horner[:, :] = 0.0  # the fit leaves out what is not finite (muted orders)
    for j in range(ks.size):
        if math.isfinite(coef[j].real) and math.isfinite(coef[j].imag):
            horner[chain_of[j], position[j]] = coef[j]
    stats = _residual(theta, x, (z, base, grow), (lo, hi), (s, e), edge, (mean, trend),
                      (horner, lengths), (a, omega), buffers)
    _estimate(stats, hi - lo, edge[0], coef, gain, per_order, w, coefficients)
    level = stats[3] / width
    rows[w, 5] = math.sqrt(0.0 if level < 0.0 else level) * edge[0]


@njit(**JIT)
def _work(plan, buffers):
    """Scratch arrays of ``_window`` (``buffers``: five rows of at least a window's samples)."""
    ks, _, chains, (_, _, lengths), a, _, _, _ = plan
    lattice, k = chains[2][-1], ks.size
    combine_work = (np.empty(lattice, np.complex128), np.empty(lattice, np.complex128),
                    np.empty(lattice, np.complex128), np.empty(lattice, np.complex128),
                    np.empty(k * (4 * a.size - 1), np.complex128), np.empty(k, np.complex128),
                    np.empty(k, np.complex128), np.empty(k, np.complex128))
    tones = (np.empty((6, k), np.complex128), np.empty((4, k), np.complex128),
             np.empty((4, lattice), np.complex128))
    return (combine_work, tones, np.empty(2 * a.size - 1, np.complex128),
            np.empty(k, np.complex128),
            np.zeros((lengths.size, max(lengths.max(), 1)), np.complex128),
            (buffers[0], buffers[1], buffers[2], buffers[3], buffers[4]))


@njit(cache=True, **EXACT)
def track_windows(t: np.ndarray, theta: np.ndarray, x: np.ndarray, first: int, count: int,
                  previous: float, previous_tones: np.ndarray, has_previous: bool, plan: tuple,
                  space: tuple, out: tuple) -> None:
    """Estimates of the windows ``first`` .. ``first + count - 1`` of the hop grid (window j
    spans [j hop, j hop + width]) from samples that cover them, the trend of the first from
    the mean ``previous`` of the window before and its unit tones' means ``previous_tones``
    (if ``has_previous``; else the first only gives its means). ``plan``:
    ``batch.Plan.kernel``; ``space``: ``batch.Workspace`` arrays; ``out``: ``batch.outputs``
    (the tones' means: ``previous_tones`` may be the same array)."""
    ks, _, chains, fit, a, omega, width, hop, pairs = plan
    edges, left, right, lo, hi = slots(theta, first, count, hop, width)
    phasor, sums, scratch, buffers = space
    phasors(theta, omega, chains, fit[:2], phasor)
    slot_sums(theta, x, lo, hi, phasor[0], phasor[1], chains[2], pairs, sums, scratch)
    sd, sj, per_slot, state, tones = sums
    window_sums = (sd, sj, per_slot[1], per_slot[2], state, tones)
    rows, means = out[0], out[4]
    means[:] = previous_tones
    window_plan = (ks, plan[1], chains, fit[2:], a, omega, width, hop)
    work = _work(window_plan, buffers)
    window_out = (rows, out[1], out[2], out[3], out[5])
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
        rows[w, 0], rows[w, 1] = mid, middle
        # The speed at the window's middle, where the estimate stands: the slope there of the
        # parabola through the angle at the start, middle and end (exact at a constant
        # acceleration; the mean speed, width / duration, lags it: by 0.6 % over 12 revolutions
        # of a 600 rpm/s run-up).
        rows[w, 2] = (0.5 * width * (a * a + b * b) / (a * b * duration) if a > 0.0 and b > 0.0
                      else np.nan)
        rows[w, 3], rows[w, 4] = duration, mean
        geometry = (s, e, ia, ib, left[p], right[q], 2 * p + 1, 2 * q)
        trend = (mean - before) / hop / edge[0]
        _window((theta, x), phasor, window_sums, geometry, edge, (trend, known), window_plan,
                work, window_out, w, means)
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
