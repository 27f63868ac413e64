"""Compiled per-sample and per-slot loops of the order tracker (numba); the per-window ones are
in ``kdf_analysis.orders.window_kernels``, the math in ``kdf_analysis.orders.batch``.

The signal is piecewise linear between samples. Integrated twice by parts over a window
[s, e], its Fourier integral at order kappa is

    I(kappa) = (i / kappa) [x E]_s^e + (1 / kappa^2) (sum_n d_n E_n + [slope E]_s^e)
               - (i / kappa) sum_n J_n E_n,          E = exp(-i kappa theta),

``d_n`` the change of slope at sample n and ``J_n`` a step (two samples at one angle). The
sums over samples do not depend on the window: they are summed once per *slot* (the stretch
between two window edges of the hop grid) on a lattice of orders ``rho + q Omega`` (one
sine and cosine per sample, the rest by multiplication) and each window adds up its slots.
So do the moments ``sum_n r_pn exp(i m Omega theta_n)`` that give, for every order at once,
what a unit tone would give through the same segments (the interpolation's transfer).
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
P_MAX = 28  # terms of the transfer's series: |k h| up to U_MAX to 1e-17
U_MAX = 0.8 * math.pi  # k h beyond it (0.4 of the sample rate): muted


@njit(**JIT)
def scale_of(peak: float) -> float:
    """A power of two near ``peak`` where it is beyond 1e-100 .. 1e100, else 1."""
    if peak == 0.0 or (1e-100 <= peak <= 1e100) or not math.isfinite(peak):
        return 1.0
    return math.ldexp(1.0, math.frexp(peak)[1] - 1)


@njit(**JIT)
def series_terms(u: float) -> int:
    """Terms of the transfer's series needed at |k h| = u: its tail below 1e-17 of its first
    term."""
    term = 1.0
    for p in range(1, P_MAX + 1):
        term *= u / p
        if p >= 3 and term <= 0.5e-17 * u * u:
            return p
    return P_MAX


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
def _lattice(z_r, z_i, start_r, start_i, weight, out, cr, ci):
    """out[ix] = sum_i weight_i start_i z_i^ix over the samples of the views."""
    m = z_r.size
    cr[:m] = start_r
    ci[:m] = start_i
    for ix in range(out.size):
        total_r, total_i = 0.0, 0.0
        for i in range(m):
            r, q, w = cr[i], ci[i], weight[i]
            total_r += w * r
            total_i += w * q
            cr[i] = r * z_r[i] - q * z_i[i]
            ci[i] = r * z_i[i] + q * z_r[i]
        out[ix] = complex(total_r, total_i)


@njit(**JIT)
def _moments(theta, z_r, z_i, terms, mom, fm, pl, pr, r):
    """mom[p-1, 2j], mom[p-1, 2j+1] = the real and imaginary parts of sum_i r_pi conj(z_i)^j
    over samples 1 .. n-2 of ``theta`` (z: theirs), r_pi = [h_i > 0] h_i^(p-1)
    - [h_(i-1) > 0] (-h_(i-1))^(p-1) (h_i the spacing after sample i): the tone's slope
    changes as a series in the order, to ``terms`` terms."""
    shapes, m = mom.shape[1] // 2, z_r.size
    for i in range(m):
        left, right = theta[i + 1] - theta[i], theta[i + 2] - theta[i + 1]
        pl[i], pr[i] = (1.0 if left > 0.0 else 0.0), (1.0 if right > 0.0 else 0.0)
    for j in range(1, shapes):  # conj(z)^j, real and imaginary rows
        pre_r, pre_i = fm[2 * j - 4], fm[2 * j - 3]
        out_r, out_i = fm[2 * j - 2], fm[2 * j - 1]
        for i in range(m):
            a, b = (1.0, 0.0) if j == 1 else (pre_r[i], pre_i[i])
            out_r[i] = a * z_r[i] + b * z_i[i]
            out_i[i] = b * z_r[i] - a * z_i[i]
    for p in range(terms):
        total = 0.0
        for i in range(m):
            r[i] = pr[i] - pl[i]
            total += r[i]
            pl[i] *= theta[i] - theta[i + 1]
            pr[i] *= theta[i + 2] - theta[i + 1]
        mom[p, 0], mom[p, 1] = total, 0.0  # the j = 0 moment is real
        for j in range(1, shapes):
            f_r, f_i = fm[2 * j - 2], fm[2 * j - 1]
            total_r, total_i = 0.0, 0.0
            for i in range(m):
                total_r += r[i] * f_r[i]
                total_i += r[i] * f_i[i]
            mom[p, 2 * j], mom[p, 2 * j + 1] = total_r, total_i


@njit(**JIT)
def slot_sums(theta: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, z: np.ndarray,
              start: np.ndarray, offsets: np.ndarray, kmax: float, out: tuple,
              scratch: np.ndarray) -> None:
    """Fills ``out`` with the window-free sums of each slot (samples lo[s] .. hi[s]-1): slope
    changes and steps on the lattice (sd, sj), the tone's moments (mom), per slot (rows of
    per_slot) the trapezoid sum of the values, the largest sample spacing and the slot's scale
    (a power of two), and (rows of flags) whether it holds a step and the terms of its
    moments. ``scratch``: rows of at least the largest slot's samples."""
    sd, sj, mom, per_slot, flags = out
    d, jump, cr, ci, pl, pr, r, fm = (scratch[0], scratch[1], scratch[2], scratch[3], scratch[4],
                                      scratch[5], scratch[6], scratch[7:])
    for s in range(lo.size):
        a, m = lo[s], hi[s] - lo[s]
        per_slot[0, s], per_slot[1, s], per_slot[2, s] = 0.0, 0.0, 1.0
        flags[0, s], flags[1, s] = 0, 0
        sd[s, :] = 0.0
        if m <= 0 or a == 0 or a + m >= theta.size:
            continue  # empty, or at the batch's first or last edge: no window has it
        near, values = theta[a - 1:a + m + 1], x[a - 1:a + m + 1]  # with their neighbours
        peak, spacing = 0.0, 0.0
        for i in range(m + 2):
            peak = max(peak, abs(values[i]))
        for i in range(m + 1):
            spacing = max(spacing, near[i + 1] - near[i])
        scale = scale_of(peak)
        total, steps = _weights(near, values, 1.0 / scale, d, jump)
        per_slot[0, s], per_slot[1, s], per_slot[2, s] = total, spacing, scale
        z_r, z_i = z[0, a:a + m], z[1, a:a + m]
        for c in range(offsets.size - 1):
            rows = slice(offsets[c], offsets[c + 1])
            start_r, start_i = start[c, 0, a:a + m], start[c, 1, a:a + m]
            _lattice(z_r, z_i, start_r, start_i, d, sd[s, rows], cr, ci)
            if steps:
                _lattice(z_r, z_i, start_r, start_i, jump, sj[s, rows], cr, ci)
        flags[0, s], flags[1, s] = steps, series_terms(kmax * spacing)
        _moments(near, z_r, z_i, flags[1, s], mom[s], fm, pl, pr, r)
