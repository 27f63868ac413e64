"""One implementation of a window's math, vectorised over any number of windows: the live
tracker calls it for the window a sample completes, the offline ``track`` for thousands.

Each window's estimate of order k is ``2 / (a_0 W) int w(theta) y(theta) exp(-i k theta)``
over the window's exact angle span, ``y`` the piecewise-linear signal less its line (the
window's mean and the trend between this window's mean and the last one's), divided by what a
unit tone ``exp(i k theta)`` sampled at the same angles gives through the same segments and
window: exact for a tone whatever the stamps (the interpolation's loss, about
``(k h)^2 / 12`` at a sample spacing of h rad, is gone). A real tone ``Re(c exp(i k theta))``
is also its conjugate, which uneven segments (and a window over no whole number of its
periods) pass to order k: with G and H what a unit ``exp(i k theta)`` and a unit
``exp(-i k theta)`` give there through the same segments, window and line removal, the window
gives ``(G c + H conj(c)) / 2``, solved for c exactly. Orders whose ``k h`` exceeds
0.8 pi somewhere in the window (beyond 0.4 of the sample rate) are NaN: muted, not aliased.
A window's sums are made of slots that do not depend on which other windows are computed, so
the live and the offline estimates are the same to the last bit."""
import math
import threading
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np

from kdf_analysis.orders import window_kernels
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
    tone_pairs: tuple  # (kinds, starts, slot, back, mean_of): the unit tones' sums

    @cached_property
    def kernel(self) -> tuple:
        """The plan as ``window_kernels.track_windows`` takes it."""
        return (self.orders, self.lattice_index, self.chains, self.fit_chains + self.fit_index,
                self.terms, self.omega, self.width, self.hop, self.tone_pairs)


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
                                                         for c in range(len(rhos))])),
                tone_pairs=_tone_pairs(lattice_index, m, offsets[-1]))


def _tone_pairs(lattice_index, m, size):
    """Where the kernel sums what the unit tones give: window term t (-m .. m) of order j
    pairs the order's lattice point L with L - t, summed at the later of the two (``back``:
    t; the other is |t| points before) as the kernel walks the lattice (``starts``: the pairs
    of each point, in order), into sum j (2m + 1) + m + t of the unit tone (and as many on,
    of its conjugate); t = 0 also puts the trapezoid sum of the order's phasors into sum
    2 k (2m + 1) + j (``mean_of``; k orders). ``kinds``: 2 at an order's point, 1 at the
    other points a pair takes."""
    k, terms = lattice_index.size, np.arange(-m, m + 1)
    step = (lattice_index[:, None] + np.maximum(0, -terms)).ravel()
    back = np.broadcast_to(terms, (k, terms.size)).ravel()
    mean_of = np.where(terms == 0, 2 * k * terms.size + np.arange(k)[:, None], -1).ravel()
    by_step = np.argsort(step, kind='stable')
    kinds = np.zeros(size, np.int64)
    kinds[step], kinds[step - np.abs(back)] = 1, 1
    kinds[lattice_index] = 2
    return (kinds, np.searchsorted(step[by_step], np.arange(size + 1)),
            by_step.astype(np.int64), back[by_step].astype(np.int64),
            mean_of[by_step].astype(np.int64))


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
    """The kernels' scratch, kept between batches (live: between windows; offline: between
    records, ``shared_workspace``) and grown when a batch needs more: no big allocation per
    batch (the system's allocator would hand big blocks back and take them again, page by
    page), and the same views while it suffices."""

    def __init__(self):
        self.views, self.capacity = None, (0, 0, None)

    def get(self, samples: int, count: int, plan: Plan) -> tuple:
        """Views of the scratch for ``count`` windows of ``samples`` samples (or more), as
        ``window_kernels.track_windows`` takes them: the phasors, the slots' sums (for at most
        as many slots as the hop grid has there), their scratch rows, the windows' buffers."""
        slots = 4 * (count + 2 * math.ceil(plan.width / plan.hop))
        n_cap, slots_cap, layout = self.capacity
        if layout != _layout(plan):  # another plan's: sized anew
            n_cap, slots_cap = 0, 0
        if samples > n_cap or slots > slots_cap:
            grown = (max(samples, n_cap + n_cap // 2, 1), max(slots, slots_cap + slots_cap // 2))
            self.views, self.capacity = _views(*grown, plan), (*grown, _layout(plan))
        return self.views


_SHARED = threading.local()


def shared_workspace() -> Workspace:
    """This thread's workspace for offline records, kept from one to the next (a new one's
    pages would be touched anew every record: 15 % of the time of a map of 24 orders)."""
    if not hasattr(_SHARED, 'workspace'):
        _SHARED.workspace = Workspace()
    return _SHARED.workspace


def _layout(plan):
    """What the scratch's shapes depend on: the chains, the lattice, the window's terms and
    the orders."""
    return plan.chains[0].size, int(plan.chains[2][-1]), plan.terms.size, plan.orders.size


def _views(n, slots, plan):
    """The scratch of ``Workspace.get``, for n samples and ``slots`` slots."""
    c, lattice = plan.chains[0].size, int(plan.chains[2][-1])
    rows, tones = 6 + 2 * plan.terms.size, plan.orders.size * (4 * plan.terms.size - 1)
    sizes = [2 * n, 2 * c * n, 2 * c * n, 2 * c * n, rows * n, 5 * n, 3 * slots]
    floats = np.empty(sum(sizes))
    complexes = np.empty(slots * (2 * lattice + tones), np.complex128)
    cut = np.cumsum([0, *sizes])
    part = [floats[a:b] for a, b in zip(cut[:-1], cut[1:], strict=True)]
    phasor = (part[0].reshape(2, n), *(p.reshape(c, 2, n) for p in part[1:4]))
    sums = (complexes[:slots * lattice].reshape(slots, lattice),
            complexes[slots * lattice:2 * slots * lattice].reshape(slots, lattice),
            part[6].reshape(3, slots), np.empty(slots, np.int64),
            complexes[2 * slots * lattice:].reshape(slots, tones))
    return phasor, sums, part[4].reshape(rows, n), part[5].reshape(5, n)


def outputs(count: int, orders: int) -> tuple:
    """The arrays ``run`` fills for ``count`` windows (NaN where there is no estimate): by
    window the rows (time, angle, speed, duration, mean, overall level); by window and order
    the complex amplitudes, gains (G) and image gains (H); the unit tones' means of the last
    window; by window the rows (amplitudes, phases, their uncertainties) by order. Window
    first, so that a batch's windows are a contiguous part (``part``); in one block (freed
    and taken again whole, not page by page)."""
    k = orders
    block = np.empty(count * (5 * k + 3), np.complex128)  # floats as pairs after the complexes
    complexes, floats = block[:count * 3 * k], block[count * 3 * k:].view(np.float64)
    complexes[:] = np.nan
    floats[:] = np.nan
    parts = complexes.reshape(3, count, k)
    return (floats[:count * 6].reshape(count, 6), parts[0], parts[1], parts[2],
            np.zeros(k, np.complex128), floats[count * 6:].reshape(count, 4, k))


def part(out: tuple, start: int, count: int) -> tuple:
    """Windows ``start`` .. ``start + count - 1`` of ``outputs`` (views; the means shared)."""
    return tuple(a if a.ndim == 1 else a[start:start + count] for a in out)


def arrays(out: tuple, first: int) -> dict:
    """``outputs`` of windows from ``first`` as a dict of arrays by window (and order; views),
    with ``last``: the ``previous`` of the windows after them."""
    rows, coefficients, gain, image, means, per_order = out
    return {'index': first + np.arange(len(rows)), 'time': rows[:, 0], 'angle': rows[:, 1],
            'speed': rows[:, 2], 'duration': rows[:, 3], 'mean': rows[:, 4],
            'overall_level': rows[:, 5], 'coefficients': coefficients,
            'amplitudes': per_order[:, 0], 'phases': per_order[:, 1], 'gain': gain,
            'image': image, 'amplitude_uncertainties': per_order[:, 2],
            'phase_uncertainties': per_order[:, 3], 'last': (float(rows[-1, 4]), means)}


def run(t: np.ndarray, theta: np.ndarray, x: np.ndarray, first: int, count: int, plan: Plan,
        previous: tuple | None, workspace: Workspace | None = None,
        out: tuple | None = None) -> tuple:
    """Estimates of the windows ``first`` .. ``first + count - 1`` of the hop grid (window j
    spans [j hop, j hop + width]) into ``out`` (``outputs`` for them; None: new ones, which
    are returned); the samples must cover them. ``previous``: the mean of window
    ``first - 1`` and its unit tones' means (as ``arrays``'s ``last``; None: the first window
    only gives its means, for the next one's trend)."""
    space = (workspace or Workspace()).get(theta.size, count, plan)
    # The kernel fills arrays made here and returns nothing: numba runs Python (unpickling) to
    # hand arrays back, and the exception of a Ctrl-C that came meanwhile, raised in there,
    # crashes the process; this way it is raised here, once the kernel is done.
    out = outputs(count, plan.orders.size) if out is None else out
    mean, means = (math.nan, out[4]) if previous is None else previous
    window_kernels.track_windows(_plain(t), _plain(theta), _plain(x), first, count, mean,
                                 means, previous is not None, plan.kernel, space, out)
    return out


def windows(t: np.ndarray, theta: np.ndarray, x: np.ndarray, first: int, count: int, plan: Plan,
            previous: tuple | None, workspace: Workspace | None = None) -> dict:
    """``run`` as ``arrays``."""
    return arrays(run(t, theta, x, first, count, plan, previous, workspace), first)


@cache
def compile_kernels() -> None:
    """Compiles (or loads from numba's cache, about a second) the kernels, once per process:
    one window of a tone, so that the first window of a live stream is not late by it."""
    theta = np.linspace(0.0, 4.0 * math.pi, 64)
    windows(theta, theta, np.cos(theta), 0, 1,
            make_plan(np.array([1.5]), 'rectangular', 2.0 * math.pi, 2.0 * math.pi),
            (0.0, np.zeros(1, np.complex128)))


def _plain(values):
    """``values`` as the kernels are compiled for (contiguous, writable float64): the same
    machine code, so the same bits, live and offline."""
    if values.dtype == np.float64 and values.flags.c_contiguous and values.flags.writeable:
        return values
    return np.array(values, dtype=np.float64)
