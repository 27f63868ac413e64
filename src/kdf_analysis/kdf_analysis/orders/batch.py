"""One implementation of a window's math, vectorised over any number of windows: the live
tracker calls it for the window a sample completes, the offline ``track`` for thousands.

Each window's estimate of order k is ``2 / (a_0 W) int w(theta) y(theta) exp(-i k theta)``
over the window's exact angle span, ``y`` the piecewise-linear signal less its line (the
window's mean and the trend between this window's mean and the last one's), divided by what a
unit tone ``exp(i k theta)`` sampled at the same angles gives through the same segments and
window: exact for a tone whatever the stamps (the interpolation's loss, about
``(k h)^2 / 12`` at a sample spacing of h rad, is gone). Orders whose ``k h`` exceeds
0.8 pi somewhere in the window (beyond 0.4 of the sample rate) are NaN: muted, not aliased.
A window's sums are made of slots that do not depend on which other windows are computed, so
the live and the offline estimates are the same to the last bit."""
import math
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np

from kdf_analysis.orders import kernels, window_kernels
from kdf_analysis.orders.windows import window_terms
from kdf_sim.common.validation import InputError

GAP = 8  # lattice points a chain spans rather than start a new one (a sine and cosine each)


@dataclass(frozen=True)
class Plan:
    """What the kernels need of a tracker's orders, window shape and span: the orders' lattice
    ``rho + q Omega`` as chains, each order's place on it and in its chain's fit."""
    orders: np.ndarray
    window: str
    terms: np.ndarray
    width: float
    hop: float
    omega: float
    chains: tuple  # (rho, q0, offsets) of the lattice chains
    fit_chains: tuple  # (first power, step) of each chain's fitted orders
    lattice_index: np.ndarray  # of each order's kappa = k
    fit_index: tuple  # (chain, position) of each order, (positions) of each chain

    @cached_property
    def kernel(self) -> tuple:
        """The plan as ``window_kernels.track_windows`` takes it."""
        return (self.orders, self.lattice_index, self.chains, self.fit_chains + self.fit_index,
                self.terms, self.omega, self.width, self.hop)


def make_plan(orders: np.ndarray, window: str, width: float, hop: float) -> Plan:
    """The plan for ``orders`` (1/rev) with a ``window`` of ``width`` rad every ``hop`` rad."""
    terms = window_terms(window)
    omega = 2.0 * math.pi / width
    m = terms.size - 1
    q = np.round(orders / omega).astype(np.int64)
    rho = orders - q * omega
    if m:
        low = float(np.min(orders - m * omega))
        if low < 0.01:
            raise InputError('orders', f'order {float(np.min(orders)):g} lies in the main lobe of '
                                       f'the mean for a {window} window of '
                                       f'{width / (2 * math.pi):.4g} revolutions: its orders '
                                       f'must be at least {m * omega + 0.01:.4g}')
    rhos, starts, offsets, firsts, steps = [], [], [0], [], []
    lattice_index = np.empty(orders.size, np.int64)
    chain_of, position = np.empty(orders.size, np.int64), np.empty(orders.size, np.int64)
    for group in _groups(rho, q, m):
        q0 = int(q[group].min()) - m
        qs = q[group] - q[group].min()
        step = int(np.gcd.reduce(qs)) or 1
        rhos.append(float(rho[group[0]]))
        starts.append(q0)
        offsets.append(offsets[-1] + int(q[group].max()) + m - q0 + 1)
        firsts.append(m)
        steps.append(step)
        lattice_index[group] = offsets[-2] + q[group] - q0
        chain_of[group] = len(rhos) - 1
        position[group] = qs // step
    return Plan(orders=orders, window=window, terms=terms, width=width, hop=hop, omega=omega,
                chains=(np.array(rhos), np.array(starts, np.int64), np.array(offsets, np.int64)),
                fit_chains=(np.array(firsts, np.int64), np.array(steps, np.int64)),
                lattice_index=lattice_index,
                fit_index=(chain_of, position, np.array([int(position[chain_of == c].max()) + 1
                                                         for c in range(len(rhos))])))


def _groups(rho, q, m):
    """Orders sharing a residue rho (to rounding) and near on the lattice, as index arrays."""
    order = np.lexsort((q, rho))
    groups, current = [], [order[0]]
    for i, j in zip(order[:-1], order[1:], strict=True):
        same = abs(rho[j] - rho[i]) <= 1e-12 * max(1.0, abs(q[j]))
        if same and q[j] - q[i] <= 2 * m + GAP:
            current.append(j)
        else:
            groups.append(np.array(current))
            current = [j]
    groups.append(np.array(current))
    return groups


class Workspace:
    """The kernels' scratch, kept between batches (live: between windows) and grown when a
    batch needs more: no big allocation per batch (the system's allocator would hand big blocks
    back and take them again, page by page), and the same views while it suffices."""

    def __init__(self):
        self.views, self.capacity = None, (0, 0, None)

    def get(self, samples: int, count: int, plan: Plan) -> tuple:
        """Views of the scratch for ``count`` windows of ``samples`` samples (or more), as
        ``window_kernels.track_windows`` takes them: the phasors, the slots' sums (for at most
        as many slots as the hop grid has there), their scratch rows, the windows' buffers."""
        slots = 4 * (count + 2 * math.ceil(plan.width / plan.hop))
        n_cap, slots_cap, planned = self.capacity
        if samples > n_cap or slots > slots_cap or planned is not plan:
            grown = (max(samples, n_cap + n_cap // 2, 1), max(slots, slots_cap + slots_cap // 2))
            self.views, self.capacity = _views(*grown, plan), (*grown, plan)
        return self.views


def _views(n, slots, plan):
    """The scratch of ``Workspace.get``, for n samples and ``slots`` slots."""
    c, lattice = plan.chains[0].size, int(plan.chains[2][-1])
    shapes, rows = plan.terms.size, 7 + 2 * max(plan.terms.size - 1, 1)
    sizes = [2 * n, 2 * c * n, 2 * c * n, 2 * c * n, rows * n, 5 * n,
             slots * kernels.P_MAX * 2 * shapes, 3 * slots]
    floats, complexes = np.empty(sum(sizes)), np.empty(2 * slots * lattice, np.complex128)
    cut = np.cumsum([0, *sizes])
    part = [floats[a:b] for a, b in zip(cut[:-1], cut[1:], strict=True)]
    phasor = (part[0].reshape(2, n), *(p.reshape(c, 2, n) for p in part[1:4]))
    sums = (complexes[:slots * lattice].reshape(slots, lattice),
            complexes[slots * lattice:].reshape(slots, lattice),
            part[6].reshape(slots, kernels.P_MAX, 2 * shapes), part[7].reshape(3, slots),
            np.empty((2, slots), np.int64))
    return phasor, sums, part[4].reshape(rows, n), part[5].reshape(5, n)


def run(t: np.ndarray, theta: np.ndarray, x: np.ndarray, first: int, count: int, plan: Plan,
        previous_mean: float | None, workspace: Workspace | None = None) -> tuple:
    """Estimates of the windows ``first`` .. ``first + count - 1`` of the hop grid (window j
    spans [j hop, j hop + width]); the samples must cover them. ``previous_mean``: the mean
    of window ``first - 1`` (None: the first window only gives its mean, for the next one's
    trend). Returns the kernel's arrays: rows (time, angle, speed, duration, mean, overall
    level) by window, complex amplitudes and gains by window and order, and (amplitudes,
    phases, their uncertainties) by window and order."""
    k = plan.orders.size
    space = (workspace or Workspace()).get(theta.size, count, plan)
    # The kernel fills arrays made here and returns nothing: numba runs Python (unpickling) to
    # hand arrays back, and the exception of a Ctrl-C that came meanwhile, raised in there,
    # crashes the process; this way it is raised here, once the kernel is done.
    out = (np.full((6, count), np.nan), np.full((count, k), np.nan + 0j),
           np.full((count, k), np.nan + 0j), np.full((4, count, k), np.nan))
    window_kernels.track_windows(_plain(t), _plain(theta), _plain(x), first, count,
                                 math.nan if previous_mean is None else previous_mean,
                                 previous_mean is not None, plan.kernel, space, out)
    return out


def windows(t: np.ndarray, theta: np.ndarray, x: np.ndarray, first: int, count: int, plan: Plan,
            previous_mean: float | None, workspace: Workspace | None = None) -> dict:
    """``run`` as a dict of arrays by window (and order)."""
    rows, coefficients, gain, per_order = run(t, theta, x, first, count, plan, previous_mean,
                                              workspace)
    return {'index': first + np.arange(count), 'time': rows[0], 'angle': rows[1],
            'speed': rows[2], 'duration': rows[3], 'mean': rows[4], 'overall_level': rows[5],
            'coefficients': coefficients, 'amplitudes': per_order[0], 'phases': per_order[1],
            'gain': gain, 'amplitude_uncertainties': per_order[2],
            'phase_uncertainties': per_order[3]}


@cache
def compile_kernels() -> None:
    """Compiles (or loads from numba's cache, about a second) the kernels, once per process:
    one window of a tone, so that the first window of a live stream is not late by it."""
    theta = np.linspace(0.0, 4.0 * math.pi, 64)
    windows(theta, theta, np.cos(theta), 0, 1,
            make_plan(np.array([1.5]), 'rectangular', 2.0 * math.pi, 2.0 * math.pi), 0.0)


def _plain(values):
    """``values`` as the kernels are compiled for (contiguous, writable float64): the same
    machine code, so the same bits, live and offline."""
    if values.dtype == np.float64 and values.flags.c_contiguous and values.flags.writeable:
        return values
    return np.array(values, dtype=np.float64)
