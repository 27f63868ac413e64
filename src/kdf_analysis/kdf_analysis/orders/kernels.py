"""Compiled per-sample and per-slot loops of the order tracker (numba), and the phasors at a
window's edges; the per-window loops are in ``kdf_analysis.orders.window_kernels``, the math
in ``kdf_analysis.orders.batch``.

The signal is piecewise linear between samples. Integrated twice by parts over a window
[s, e], its Fourier integral at order kappa is

    I(kappa) = (i / kappa) [x E]_s^e + (1 / kappa^2) (sum_n d_n E_n + [slope E]_s^e)
               - (i / kappa) sum_n J_n E_n,          E = exp(-i kappa theta),

``d_n`` the change of slope at sample n and ``J_n`` a step (two samples at one angle). The
sums over samples do not depend on the window: they are summed once per *slot* (the stretch
between two window edges of the hop grid) on a lattice of orders ``rho + q Omega`` (one
sine and cosine per sample, the rest by multiplication) and each window adds up its slots.
So do the sums that give what a unit tone exp(i k theta) and its conjugate exp(-i k theta),
sampled at the same angles, give through the same segments: summed by parts over segments,
their slope changes are ``sum g dU dE`` (g = 1 / the segment's length, dU and dE the changes
of the tone and of exp(-i kappa theta) along it, both the lattice's phasors or their
conjugates), exact whatever the stamps and with no cancellation however short a segment; and
the trapezoid sums of the tone, for the line the window removes.
Values are divided by a power of two per slot (exact) so that squares and sums stay finite.
Loops run over samples on contiguous rows (real and imaginary parts apart) so that the
compiler vectorises them. numba keys the cache of ``window_kernels.track_windows``, which holds
these functions compiled in, on that file alone: that module drops its cache when this file is
newer.
"""
import math

import numpy as np
from numba import njit

# Sums may be reassociated (vectorised) but NaN and infinity keep their meaning: a signal near
# the largest float gives NaN estimates, not garbage. No contraction into fused multiply-adds:
# numba's in-process compiler and the object code it caches contract differently, so a
# process that loads the cache would round unlike one that compiled afresh (4e-16 apart: a
# live node's estimates then differ from the offline ones). Costs no measurable speed.
# Not cached themselves: only ``window_kernels.track_windows`` is. A caller compiled beside a
# callee loaded from the cache links that callee's object code instead of optimising it with
# its own, and rounds differently from a caller compiled with fresh callees.
JIT = {'error_model': 'numpy', 'fastmath': {'reassoc', 'nsz', 'arcp'}}
# Window edges are compared with samples and with each other: no contraction into fused
# multiply-adds, so that ``j * hop + width`` is the same number wherever it is computed.
EXACT = {'error_model': 'numpy'}
U_MAX = 0.8 * math.pi  # k h beyond it (0.4 of the sample rate): muted


@njit(**JIT)
def scale_of(peak: float) -> float:
    """A power of two near ``peak`` where it is beyond 1e-100 .. 1e100, else 1."""
    if peak == 0.0 or (1e-100 <= peak <= 1e100) or not math.isfinite(peak):
        return 1.0
    return math.ldexp(1.0, math.frexp(peak)[1] - 1)


@njit(**EXACT)
def slots(theta: np.ndarray, first: int, count: int, hop: float, width: float) -> tuple:
    """The window edges of the hop grid over windows ``first`` .. ``first + count - 1``
    (sorted, distinct), the first sample at or after each and the first after it, and the
    sample ranges of the slots between them: slot 2p the samples at edge p, 2p + 1 those
    between edges p and p + 1 (exclusive)."""
    reach = int(math.ceil(width / hop))
    n = count + 2 * reach
    grid = np.empty(2 * n)
    for i in range(n):
        grid[2 * i] = (first - reach + i) * hop
        grid[2 * i + 1] = grid[2 * i] + width
    grid.sort()
    low, high = first * hop, (first + count - 1) * hop + width
    edges = np.empty(2 * n)
    m = 0
    for value in grid:
        if low <= value <= high and (m == 0 or value != edges[m - 1]):
            edges[m] = value
            m += 1
    edges = edges[:m]
    left = np.searchsorted(theta, edges, side='left')
    right = np.searchsorted(theta, edges, side='right')
    lo, hi = np.empty(2 * m - 1, np.int64), np.empty(2 * m - 1, np.int64)
    for p in range(m):
        lo[2 * p], hi[2 * p] = left[p], right[p]
        if p + 1 < m:
            lo[2 * p + 1], hi[2 * p + 1] = right[p], left[p + 1]
    return edges, left, right, lo, hi


@njit(**JIT)
def phasors(theta: np.ndarray, omega: float, chains: tuple, fit_chains: tuple,
            out: tuple) -> None:
    """Fills ``out`` = (z, start, base, grow) per sample: z = exp(-i Omega theta); per chain
    the lattice's first phasor exp(-i kappa_0 theta), and for the fit exp(i k_first theta) and
    exp(i g Omega theta); real and imaginary parts apart (rows 0 and 1)."""
    (rho, q0, _), (first, step), (z, start, base, grow) = chains, fit_chains, out
    n, c = theta.size, rho.size
    for i in range(n):
        a = omega * theta[i]
        z[0, i], z[1, i] = math.cos(a), -math.sin(a)
    for j in range(c):
        power = rho[j] == 0.0 and abs(q0[j]) <= 16
        for i in range(n):
            zi = complex(z[0, i], z[1, i])
            if power:
                e = 1.0 + 0.0j
                for _ in range(abs(q0[j])):
                    e *= zi
                e = e if q0[j] >= 0 else e.conjugate()
            else:
                a = (rho[j] + q0[j] * omega) * theta[i]
                e = complex(math.cos(a), -math.sin(a))
            b, g = e.conjugate(), 1.0 + 0.0j
            for _ in range(first[j]):
                b *= zi.conjugate()
            for _ in range(step[j]):
                g *= zi.conjugate()
            start[j, 0, i], start[j, 1, i] = e.real, e.imag
            base[j, 0, i], base[j, 1, i] = b.real, b.imag
            grow[j, 0, i], grow[j, 1, i] = g.real, g.imag


@njit(**JIT)
def edge_phasors(theta0: float, omega: float, chains: tuple, out: np.ndarray) -> None:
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
def edge_tones(theta: np.ndarray, z: np.ndarray, start: np.ndarray, offsets: np.ndarray,
               win: tuple, edges: tuple, orders: tuple, nodes: np.ndarray,
               tone: np.ndarray) -> None:
    """A window's phasors at its edge samples (ia, ia + 1, ib - 1, ib): nodes[:, ix] =
    exp(i kappa theta) there over the lattice, and tone[:, j] the unit tone exp(i k theta) of
    order j, linear between samples, at both edges, its slope there and its values at the
    samples inside next to them (ia + 1, ib - 1)."""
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
        tone[4, j], tone[5, j] = p1, p2


@njit(**JIT)
def _weights(theta, x, inv, d, jump):
    """Slope changes and steps of samples 1 .. n-2 of ``theta``, ``x`` (values times inv);
    returns the trapezoid sum of the values and whether there is a step. (Loops index views
    from 0: no negative-index checks, so they vectorise.)"""
    steps, total = False, 0.0
    for i in range(theta.size - 2):
        left, right = theta[i + 1] - theta[i], theta[i + 2] - theta[i + 1]
        value = x[i + 1] * inv
        slope_left = (value - x[i] * inv) / left if left > 0.0 else 0.0
        slope_right = (x[i + 2] * inv - value) / right if right > 0.0 else 0.0
        d[i] = slope_left - slope_right
        jump[i] = (0.0 if left > 0.0 else value) - (0.0 if right > 0.0 else value)
        steps = steps or jump[i] != 0.0
        total += 0.5 * (left + right) * value
    return total, steps


@njit(**JIT)
def _lattice(z_r, z_i, start_r, start_i, weight, out, cr, ci, tones):
    """out[ix] = sum_i weight_i start_i z_i^ix over the samples of the views. With ``tones``
    (not None; the views lead by the sample before the slot's), per order at its lattice
    point (kind 2) and per window term m != 0 at the later of that point and the one m before
    it (kind >= 1 keeps its segments' dE in ``ring`` for the next M - 1 points), the tones'
    segment sums (``batch.Plan.tone_pairs``) and the trapezoid sum of exp(-i k theta)."""
    m = z_r.size
    cr[:m] = start_r
    ci[:m] = start_i
    if tones is not None:  # unpacked once: no arrays passed or made per lattice point
        g, trapezoid, ring, base, (kinds, starts, slot, back, mean_of), sums = tones
        n, rows, images = g.size, ring.shape[0] // 2, mean_of.size  # a pair per image sum
    for ix in range(out.size):
        kind, total_r, total_i = 0 if tones is None else kinds[base + ix], 0.0, 0.0
        xx, yy, xy, mean_r, mean_i = 0.0, 0.0, 0.0, 0.0, 0.0
        if kind > 0 and rows > 1:  # window terms m != 0 pair this point with others
            row = 2 * (ix % rows)
            for i in range(n):
                ring[row, i], ring[row + 1, i] = cr[i + 1] - cr[i], ci[i + 1] - ci[i]
        if kind == 2:  # an order's point: |dE|^2, dE^2 and the trapezoid sum, on the way
            for i in range(n):
                r, q, w, r1, q1 = cr[i], ci[i], weight[i], cr[i + 1], ci[i + 1]
                total_r += w * r
                total_i += w * q
                gr, di = g[i] * (r1 - r), q1 - q
                xx += gr * (r1 - r)
                yy += g[i] * di * di
                xy += gr * di
                mean_r += trapezoid[i] * r1
                mean_i += trapezoid[i] * q1
                cr[i] = r * z_r[i] - q * z_i[i]
                ci[i] = r * z_i[i] + q * z_r[i]
            r, q, w = cr[n], ci[n], weight[n]
            total_r += w * r
            total_i += w * q
            cr[n] = r * z_r[n] - q * z_i[n]
            ci[n] = r * z_i[n] + q * z_r[n]
        else:
            for i in range(m):
                r, q, w = cr[i], ci[i], weight[i]
                total_r += w * r
                total_i += w * q
                cr[i] = r * z_r[i] - q * z_i[i]
                ci[i] = r * z_i[i] + q * z_r[i]
        out[ix] = complex(total_r, total_i)
        if tones is None or kind == 0:
            continue
        for p in range(starts[base + ix], starts[base + ix + 1]):
            if back[p] == 0:
                sums[slot[p]] += xx + yy
                sums[slot[p] + images] += complex(xx - yy, 2.0 * xy)
                sums[mean_of[p]] += complex(mean_r, mean_i)
                continue
            row, other = 2 * (ix % rows), 2 * ((ix - abs(back[p])) % rows)
            rr, qq, rq, qr = 0.0, 0.0, 0.0, 0.0
            for i in range(n):  # the rows by index: no views made per pair
                a_r, a_i = g[i] * ring[row, i], g[i] * ring[row + 1, i]
                rr += a_r * ring[other, i]
                qq += a_i * ring[other + 1, i]
                rq += a_r * ring[other + 1, i]
                qr += a_i * ring[other, i]
            # conj(order's dE) partner's dE for the unit tone, their product for its image
            sums[slot[p]] += complex(rr + qq, rq - qr if back[p] > 0 else qr - rq)
            sums[slot[p] + images] += complex(rr - qq, rq + qr)


@njit(**JIT)
def slot_sums(theta: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, z: np.ndarray,
              start: np.ndarray, offsets: np.ndarray, pairs: tuple, out: tuple,
              scratch: np.ndarray) -> None:
    """Fills ``out`` with the window-free sums of each slot (samples lo[s] .. hi[s]-1): slope
    changes and steps on the lattice (sd, sj), per slot (rows of per_slot) the trapezoid sum
    of the values, the largest sample spacing and the slot's scale (a power of two), whether
    it has samples a window takes and a step (state: 0 none, and its other sums are left as
    they were; 1; 2 with a step), and the tones' sums over the segments that end at its
    samples (tones; ``pairs``: the plan's ``tone_pairs``). ``scratch``: rows of at least the
    largest slot's samples and one."""
    sd, sj, per_slot, state, tones = out
    d, jump, cr, ci, g, trapezoid, ring = (scratch[0], scratch[1], scratch[2], scratch[3],
                                           scratch[4], scratch[5], scratch[6:])
    for s in range(lo.size):
        a, m = lo[s], hi[s] - lo[s]
        per_slot[0, s], per_slot[1, s], per_slot[2, s] = 0.0, 0.0, 1.0
        state[s] = 0
        if m <= 0 or a == 0 or a + m >= theta.size:
            continue  # empty, or at the batch's first or last edge: no window has it
        sd[s, :] = 0.0
        tones[s, :] = 0.0
        near, values = theta[a - 1:a + m + 1], x[a - 1:a + m + 1]  # with their neighbours
        peak, spacing = 0.0, 0.0
        for i in range(m + 2):
            peak = max(peak, abs(values[i]))
        for i in range(m + 1):
            spacing = max(spacing, near[i + 1] - near[i])
        for i in range(m):  # segments ending at the slot's samples: 1 / length (0 if none)
            g[i] = 1.0 / (near[i + 1] - near[i]) if near[i + 1] > near[i] else 0.0
            trapezoid[i] = 0.5 * (near[i + 2] - near[i])
        scale = scale_of(peak)
        # Sample a - 1 (weight 0) leads the lattice's rows: the segments' differences.
        d[0], jump[0] = 0.0, 0.0
        total, steps = _weights(near, values, 1.0 / scale, d[1:], jump[1:])
        per_slot[0, s], per_slot[1, s], per_slot[2, s], state[s] = total, spacing, scale, 1 + steps
        z_r, z_i = z[0, a - 1:a + m], z[1, a - 1:a + m]
        for c in range(offsets.size - 1):
            lattice = slice(offsets[c], offsets[c + 1])
            start_r, start_i = start[c, 0, a - 1:a + m], start[c, 1, a - 1:a + m]
            _lattice(z_r, z_i, start_r, start_i, d, sd[s, lattice], cr, ci,
                     (g[:m], trapezoid[:m], ring, offsets[c], pairs, tones[s]))
            if steps:
                _lattice(z_r, z_i, start_r, start_i, jump, sj[s, lattice], cr, ci, None)
