"""Periodic steady state of a torsional model solved directly: harmonic balance.

On a dynamometer holding the speed ``Omega`` the steady response repeats with the engine cycle
``T = 4 pi / Omega``: each node's angle is ``q = Omega t + x(t)`` with ``x`` periodic, a sum of
harmonics ``h`` of the cycle (order ``h / 2``). The model's linear parts (constant and mean
inertias, springs, dampers, the dynamometer's loop) act on each harmonic alone through the
dynamic stiffness ``Z_h = K - w_h^2 M + i w_h C``; a loss factor ``eta`` of a shaft is exact
here, ``i eta k`` at every harmonic (``c = eta k / w_h``). The rest is evaluated over the cycle
at the node's actual angle, as the time-domain model does: the variable inertias (the cylinders'
oscillating masses ``J(q) x'' + J'(q) q'^2 / 2``, a time-periodic inertia and the velocity-squared
term) and the torque tables of the gas forces. The balance of the two is the fixed point
``U = -Z^-1 F(U)``, ``Z^-1`` per harmonic (the model with the variable inertias at their
mean): what is left to iterate on is the coupling of harmonics through the inertias'
variation and the gas torques' dependence on the twist, a contraction of about 0.25 a step
for a crankshaft, accelerated by Anderson's method.

The phase of the solution is free (an autonomous system: no torque depends on time), fixed by
a zero mean of ``x`` at the dynamometer's node; that mean's equation gives instead the mean
torque the dynamometer takes."""
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics import torsion

if TYPE_CHECKING:  # for the annotation only: this module needs nothing of the assembly
    from kdf_sim.dynamics.assembly import Model

# Harmonics of the cycle kept: orders 0 .. 31.5, on 4 points per harmonic (the products
# of two signals alias nothing back onto them). Convergence study: README. With a loss
# factor at every harmonic a crankshaft's highest modes (1.4 to 3 kHz for mendes2008_6cyl)
# are damped lightly (eta / 2), and the inertias' variation couples the harmonics near them
# more than Z^-1 alone captures: kept to order 31.5 the iteration converges at every speed of
# that crankshaft, beyond about order 48 not always (the state says so).
HARMONICS = 64
MEMORY = 5  # steps Anderson's acceleration blends


@dataclass
class PeriodicState:
    """The periodic steady state at ``speed`` (rad/s): complex peak amplitudes over the
    harmonics of the cycle (index h: order h / 2, index 0 the mean) of each node's angle
    ``angles`` (rad, about ``Omega t``) and each spring's torque ``torques`` (N m, elastic and
    dissipative: what the shaft carries). ``dyno_torque``: the mean torque the dynamometer
    takes (N m)."""
    speed: float
    load: float
    names: tuple[str, ...]
    spring_names: tuple[str, ...]
    angles: np.ndarray
    torques: np.ndarray
    dyno_torque: float
    iterations: int
    converged: bool

    def sum_of_orders(self, max_order: float = 12.0) -> dict[str, float]:
        """Each spring's vibratory torque as published data give it: the sum of the peak
        amplitudes of its orders 0.5 .. ``max_order`` (N m)."""
        top = int(2 * max_order) + 1
        return {name: float(np.sum(np.abs(row[1:top])))
                for name, row in zip(self.spring_names, self.torques, strict=True)}

    def half_peak_to_peak(self) -> dict[str, float]:
        """Each spring's half peak-to-peak torque over the cycle, all harmonics (N m),
        sampled finely enough to find the peaks (16 points a harmonic)."""
        signals = _signal(self.torques, 16 * self.torques.shape[-1])
        return {name: 0.5 * float(np.ptp(row))
                for name, row in zip(self.spring_names, signals, strict=True)}

    def speed_amplitude(self, name: str, order: float) -> float:
        """Peak amplitude of order ``order`` of the speed of node ``name`` (rad/s)."""
        h = round(2 * order)
        return float(abs(self.angles[self.names.index(name), h]) * h * self.speed / 2)


def _signal(amplitudes, points):
    """``points`` samples over the cycle of rows of peak amplitudes (index 0 the mean)."""
    spectrum = amplitudes * (points / 2)  # as numpy's rfft of the samples has them
    spectrum[..., 0] *= 2
    return np.fft.irfft(spectrum, points, axis=-1)


@njit(cache=True, error_model='numpy', fastmath=True)
def _cycle(q: np.ndarray, q_tables: np.ndarray, w: np.ndarray, xdd: np.ndarray,
           vi_row: np.ndarray,
           vi_ratio: np.ndarray, vi_offset: np.ndarray, vi_values: np.ndarray,
           vi_slopes: np.ndarray, vi_mean: np.ndarray, tt_row: np.ndarray, tt_offset: np.ndarray,
           tt_tables: np.ndarray, force: np.ndarray) -> None:
    """Over the cycle, at the active nodes' angles ``q``, speeds ``w`` and accelerations
    ``xdd`` (rows x samples): the torques of the variable inertias (their variation about the
    mean, ``(J - mean J) x'' + J'(q) w^2 / 2``) and, negated, of the torque tables at the angles
    ``q_tables``, into ``force``; interpolated as the time-domain model's are."""
    force[:] = 0.0
    for k in range(vi_row.shape[0]):
        r, ratio = vi_row[k], vi_ratio[k]
        for s in range(q.shape[1]):
            j, dj = torsion.hermite(vi_values[k], vi_slopes[k], ratio * q[r, s] - vi_offset[k],
                                    2 * math.pi)
            force[r, s] += (j - vi_mean[k]) * xdd[r, s] + 0.5 * ratio * dj * w[r, s] * w[r, s]
    for k in range(tt_row.shape[0]):
        r = tt_row[k]
        for s in range(q.shape[1]):
            force[r, s] -= torsion.linear(tt_tables[k], q_tables[r, s] - tt_offset[k], CYCLE)


@njit(cache=True, error_model='numpy')
def _inverse(z: np.ndarray) -> np.ndarray:
    """The inverses of a stack of small complex matrices (Gauss-Jordan, partial pivoting):
    at this size LAPACK's overhead per matrix is most of its time."""
    count, n = z.shape[0], z.shape[1]
    result = np.zeros_like(z)
    a = np.empty((n, n), dtype=z.dtype)
    for k in range(count):
        a[:, :] = z[k]
        inv = result[k]
        for i in range(n):
            inv[i, i] = 1.0
        for c in range(n):
            p = c
            for r in range(c + 1, n):
                if abs(a[r, c]) > abs(a[p, c]):
                    p = r
            for col in range(n):
                a[c, col], a[p, col] = a[p, col], a[c, col]
                inv[c, col], inv[p, col] = inv[p, col], inv[c, col]
            pivot = 1.0 / a[c, c]
            for col in range(n):
                a[c, col] *= pivot
                inv[c, col] *= pivot
            for r in range(n):
                f = a[r, c]
                if r != c and f != 0:
                    for col in range(n):
                        a[r, col] -= f * a[c, col]
                        inv[r, col] -= f * inv[c, col]
    return result


class PeriodicSolver:
    """Harmonic balance of ``model`` (``periodic_steady_state``'s), what does not depend on
    the operating point worked out once. Unknowns: the rfft coefficients ``U`` (nodes x
    harmonics) of ``x`` over the cycle's samples, with ``U[load, 0]`` the dynamometer's mean
    torque in place of the mean angle there (held at zero). As ``Z U + F(U) + drag = 0``
    with ``F`` on the active nodes alone (those with a variable inertia or a torque table),
    ``U = -Z^-1 (F + drag)``: the iteration runs on the active nodes' rows ``V``."""

    def __init__(self, model: 'Model', loss_factors: np.ndarray | None = None,
                 harmonics: int = HARMONICS, nominal_excitation: bool = False):
        _check(model, loss_factors, harmonics)
        self.model, self.count, self.samples = model, harmonics, 4 * harmonics
        self.nominal_tables, self.load = nominal_excitation, int(model.load_node)
        self.nominal = np.arange(self.samples) * (CYCLE / self.samples)  # Omega t
        self.springs, self.matrices = _matrices(model, loss_factors)
        self.active = sorted(set(model.vi_node.tolist()) | set(model.tt_node.tolist()))
        row = {node: r for r, node in enumerate(self.active)}
        self.vi_row = np.array([row[v] for v in model.vi_node.tolist()], dtype=np.int64)
        self.tt_row = np.array([row[t] for t in model.tt_node.tolist()], dtype=np.int64)
        self.load_row = row.get(self.load, -1)
        self.vi_mean = model.vi_values.mean(axis=1)
        self.force = np.zeros((len(self.active), self.samples))
        self.parts = [self._exact(offset, parts)
                      for offset, parts in zip(model.tt_offset, model.tt_parts, strict=True)]

    def _exact(self, offset, parts):
        """What replaces, in ``_forces``, the spectrum of a torque table's rows sampled at the
        nominal angle by their exact spectrum: the gas torques hold orders far above the
        harmonics kept, which sampling would fold back onto them. The exact coefficients of a
        piecewise-linear interpolant of S samples: their DFT times sinc^2(h / S)."""
        h = np.arange(self.count)
        size = parts.shape[1]
        exact = np.fft.fft(parts, axis=-1)[:, h % size] / size * np.sinc(h / size) ** 2
        exact *= self.samples * np.exp(-0.5j * h * offset)
        grid = np.arange(size) * (CYCLE / size)
        angle = np.mod(self.nominal - offset, CYCLE)
        sampled = np.array([np.interp(angle, grid, row, period=CYCLE) for row in parts])
        return np.fft.rfft(sampled, axis=-1)[:, :self.count] - exact  # as forces, negated

    def setup(self, speed: float, load: float) -> None:
        """The operating point: the model's, ``Z^-1`` at its harmonics, the drag."""
        model = self.model
        model.set_operating_point(speed, load)
        self.speed = speed
        self.w = np.arange(self.count) * speed / 2  # rad/s of each harmonic
        self.d1, self.d2 = 1j * self.w, -self.w * self.w
        z = _dynamic_stiffness(model, self.matrices, self.w)
        z[0, :, self.load] = 0.0
        z[0, self.load, self.load] = self.samples  # the mean torque's column
        z_inv = _inverse(z)
        self.gain = np.ascontiguousarray(z_inv[:, :, self.active])  # harmonics x nodes x active
        self.gain_active = np.ascontiguousarray(self.gain[:, self.active])
        # The absolute damping of the mean speed: a constant drag on the nodes.
        self.drag = np.zeros((model.n, self.count), complex)
        self.drag[:, 0] = z_inv[0] @ (model.damping * speed * self.samples)
        coefficients = model.excitation_gain * np.asarray(
            model.excitation.coefficients(speed, load), dtype=float)
        self.tables = np.zeros((len(self.active), self.count), complex)
        for r, parts in zip(self.tt_row, self.parts, strict=True):
            self.tables[r] += coefficients @ parts

    def _motion(self, v):
        """x, x', x'' over the cycle at the active nodes (rows x samples each)."""
        x = v.copy()
        if self.load_row >= 0:
            x[self.load_row, 0] = 0.0
        rows = x.shape[0]
        y = np.fft.irfft(np.concatenate([x, self.d1 * x, self.d2 * x]), self.samples, axis=-1)
        return y[:rows], y[rows:2 * rows], y[2 * rows:]

    def _forces(self, v):
        """F at the active nodes' ``V``."""
        model = self.model
        x, xd, xdd = self._motion(v)
        q = self.nominal + x
        _cycle(q, np.broadcast_to(self.nominal, q.shape) if self.nominal_tables else q,
               self.speed + xd, xdd, self.vi_row, model.vi_ratio, model.vi_offset,
               model.vi_values, model.vi_slopes, self.vi_mean, self.tt_row, model.tt_offset,
               model.tt_tables, self.force)
        return np.fft.rfft(self.force, axis=-1)[:, :self.count] + self.tables

    def _fixed_point(self, f):
        """``-Z^-1 (F + drag)`` at the active nodes for the forces ``f``."""
        return -(np.einsum('hij,jh->ih', self.gain_active, f) + self.drag[self.active])

    def _solution(self, f):
        """``U`` at all nodes for the forces ``f``."""
        return -(np.einsum('hij,jh->ih', self.gain, f) + self.drag)

    def solve(self, speed: float, load: float, start: PeriodicState | None = None,
              tolerance: float = 1e-6, max_iterations: int = 40) -> PeriodicState:
        """The periodic steady state at ``speed`` (rad/s) and ``load`` (0..1), as
        ``periodic_steady_state`` has it."""
        if speed <= 0:
            raise InputError('speed', f'must be > 0 rad/s, got {speed:g}')
        self.setup(speed, load)
        v = np.zeros((len(self.active), self.count), complex)
        if start is not None and start.angles.shape[1] == self.count:
            v = start.angles[self.active] * (self.samples / 2)
            v[:, 0] *= 2
            if self.load_row >= 0:
                v[self.load_row, 0] = start.dyno_torque
        # Anderson's acceleration of the fixed point V = T(V): the least-squares blend of
        # the last steps (for a linear T, GMRES; it converges where T alone would not
        # contract).
        xs, steps = [], []  # the last iterates and their steps, as real vectors
        converged, iterations = False, 0
        while iterations < max_iterations:
            iterations += 1
            f = self._forces(v)
            image = self._fixed_point(f)
            x, step = v.ravel().view(float), (image - v).ravel().view(float)
            if np.linalg.norm(step) <= tolerance * np.linalg.norm(image):
                converged = True
                break
            xs, steps = [*xs[-MEMORY:], x.copy()], [*steps[-MEMORY:], step]
            new = x + step
            if len(xs) > 1:
                dx = np.array(xs[1:]) - np.array(xs[:-1])
                dg = np.array(steps[1:]) - np.array(steps[:-1])
                gram = dg @ dg.T
                gram.flat[::len(gram) + 1] *= 1 + 1e-12  # against a singular blend
                new -= (dx + dg).T @ np.linalg.solve(gram, dg @ step)
            v = new.view(complex).reshape(v.shape)
        return self._state(self._solution(f), load, iterations, converged)

    def _state(self, u, load, iterations, converged):
        dyno = float(u[self.load, 0].real)
        u[self.load, 0] = 0.0
        amplitudes = u * (2.0 / self.samples)
        amplitudes[:, 0] *= 0.5
        positive = (self.w > 0).astype(float)
        torques = np.zeros((len(self.springs), self.count), complex)
        for s, (i, j, k, c, eta) in enumerate(self.springs):
            twist = amplitudes[i] - (amplitudes[j] if j >= 0 else 0.0)
            torques[s] = (k + 1j * self.w * c + 1j * eta * k * positive) * twist
        return PeriodicState(
            speed=self.speed, load=load, names=self.model.names,
            spring_names=tuple(s.name for s in self.model.springs), angles=amplitudes,
            torques=torques, dyno_torque=dyno, iterations=iterations, converged=converged)


def periodic_steady_state(model: 'Model', speed: float, load: float,
                          loss_factors: np.ndarray | None = None, harmonics: int = HARMONICS,
                          tolerance: float = 1e-6, max_iterations: int = 40,
                          start: PeriodicState | None = None,
                          nominal_excitation: bool = False) -> PeriodicState:
    """The periodic steady state of ``model`` on its dynamometer at ``speed`` (rad/s) and
    ``load`` (0..1), by harmonic balance with ``harmonics`` harmonics of the cycle (orders 0 ..
    (harmonics - 1) / 2). ``loss_factors`` (one per spring, 0 for none): a spring's damping
    as ``i eta k`` at every harmonic in place of its viscous damping. ``tolerance``: the last
    step relative to the solution. ``start``: a neighbouring state to start from (default:
    the linear response). ``nominal_excitation``: the torque tables at the nominal angle
    ``Omega t`` rather than at their node's (the forcing of a linear model, independent of
    the response). ``PeriodicSolver`` keeps what serves every operating point."""
    solver = PeriodicSolver(model, loss_factors, harmonics, nominal_excitation)
    return solver.solve(speed, load, start, tolerance, max_iterations)


def _matrices(model, loss_factors):
    """The springs (upstream, downstream, k, c, eta) and the matrices of ``Z``: stiffness,
    viscous damping, hysteretic damping (``eta k``), mean inertia."""
    n = model.n
    mean = model.inertia.astype(float).copy()
    np.add.at(mean, model.vi_node, model.vi_values.mean(axis=1))
    stiffness, viscous, hysteretic = np.zeros((n, n)), np.diag(model.damping), np.zeros((n, n))
    springs = []
    for s, row in enumerate(model.sp_par):
        i, j = int(model.sp_i[s]), int(model.sp_j[s])
        eta = 0.0 if loss_factors is None else float(loss_factors[s])
        c = 0.0 if eta > 0 else row[torsion.DAMPING]
        springs.append((i, j, row[torsion.K1], c, eta))
        for matrix, value in ((stiffness, row[torsion.K1]), (viscous, c),
                              (hysteretic, eta * row[torsion.K1])):
            _stamp(matrix, i, j, value)
    return springs, (stiffness, viscous, hysteretic, np.diag(mean))


def _dynamic_stiffness(model, matrices, w):
    """``Z_h`` at the frequencies ``w``: the variable inertias at their mean, the
    dynamometer's PI loop as a damper and a spring to its reference."""
    stiffness, viscous, hysteretic, mean = matrices
    h = w[:, None, None]
    z = stiffness - h * h * mean + 1j * h * viscous + 1j * hysteretic
    z[0] = stiffness  # no damping of a constant twist
    node, gain, integral = model.load_node, model.load_par[2], model.load_par[3]
    z[1:, node, node] += 1j * w[1:] * gain + integral
    return z


def _stamp(matrix, i, j, value):
    matrix[i, i] += value
    matrix[j, j] += value
    matrix[i, j] -= value
    matrix[j, i] -= value


def _check(model, loss_factors, harmonics):
    """InputError unless harmonic balance can solve ``model``: linear springs between two
    bodies, no pendulums, a dynamometer holding the speed."""
    if model.load_mode != torsion.LOAD_DYNO:
        raise InputError('model', 'harmonic balance needs a dynamometer holding the speed')
    if model.pd_rotor.size:
        raise InputError('model', 'harmonic balance does not take centrifugal pendulums')
    for s, row in zip(model.springs, model.sp_par, strict=True):
        if row[torsion.ANGLE1] < 1e9 or row[torsion.STOP] < 1e9 or row[torsion.FRICTION] > 0:
            raise InputError('model', f'harmonic balance needs linear springs: {s.name} has '
                                      'a second stage, an end stop or friction')
        if s.downstream < 0:  # a rotating body on a spring to the ground cannot turn
            raise InputError('model', f'harmonic balance needs springs between two bodies: '
                                      f'{s.name} is grounded')
    if loss_factors is not None and len(loss_factors) != len(model.springs):
        raise InputError('loss_factors', f'needs one per spring ({len(model.springs)}), got '
                                         f'{len(loss_factors)}')
    if not 4 <= harmonics <= 4096:
        raise InputError('harmonics', f'must be 4 .. 4096, got {harmonics}')
