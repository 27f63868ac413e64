"""Compiled core of the torsional drivetrain models: the equations of motion of a set of
rotating bodies and their fixed-step integration (classical Runge-Kutta, 4th order).

A model is a set of plain arrays (built by ``kdf_sim.dynamics.assembly``):

- degrees of freedom ``q`` (rad) with constant inertias and absolute damping;
- *variable inertias* on a degree of freedom: an inertia ``J(u)`` that depends on the angle
  ``u = ratio * q_node - offset`` (the KDF mechanism with ``u = i (phi - beta)``, the oscillating
  masses of the cylinders with ``u`` the crank angle). ``J`` and ``dJ/du`` are tabulated on a
  periodic grid over 2 pi and interpolated by cubic Hermite polynomials, so that the
  interpolated ``J'`` is exactly the derivative of the interpolated ``J`` (energy is conserved);
- the equation of a degree of freedom with a variable inertia is the Lagrange equation
  ``J(q) qddot + J'(q) qdot^2 / 2 = torques``;
- *torque tables*: a torque on a degree of freedom tabulated over its angle in the
  four-stroke cycle (the gas torque of the cylinders at the operating point), linearly
  interpolated;
- *springs* between two degrees of freedom (or one and the ground): piecewise-linear
  stiffness with a second stage and an end stop, viscous damping and regularised Coulomb
  friction (the DMF arc spring; a plain shaft has only the first stage and damping);
- *centrifugal pendulums* on a rotor: a point mass ``m`` on a pendulum of length ``r``
  pivoted at radius ``R`` on the rotor, with its own relative angle as a degree of freedom
  (``theta`` the rotor, ``v`` the pendulum): kinetic energy
  ``m/2 [R^2 thetadot^2 + r^2 (thetadot + vdot)^2 + 2 R r thetadot (thetadot + vdot) cos v]``;
  the rotor and its pendulums are solved together (the pendulums' rows eliminated);
- a *load* on one degree of freedom: a dynamometer holding a reference speed (PI with
  feed-forward) or a road load ``a + b qdot^2``.

The state holds, after the angles and speeds, the dynamometer's integral and three energy
accounts (work of the torque tables, work of the load, energy dissipated), so that the
energy balance of any model can be checked."""
import math

import numpy as np
from numba import njit

from kdf_sim.common.units import CYCLE

# Columns of the spring parameter rows.
K1, ANGLE1, K2, STOP, K_STOP, DAMPING, FRICTION, SLIP = range(8)
# Columns of the pendulum parameter rows: mass, pivot radius, length, damping (N m s/rad).
P_MASS, P_RADIUS, P_LENGTH, P_DAMPING = range(4)
# Load modes.
LOAD_NONE, LOAD_DYNO, LOAD_ROAD = 0, 1, 2
# Extra states after q and qdot.
DYNO, WORK_TABLES, WORK_LOAD, DISSIPATED = range(4)
EXTRA = 4


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def cell(u: float, period: float, count: int) -> tuple[int, int, float, float]:
    """The cell of ``u`` on a periodic uniform grid of ``count`` points over ``period``:
    (index, next index, position 0..1 in the cell, cell width)."""
    h = period / count
    s = (u % period) / h
    i = int(s)
    if i >= count:
        i = count - 1
    j = i + 1 if i + 1 < count else 0
    return i, j, s - i, h


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def hermite(values: np.ndarray, slopes: np.ndarray, u: float,
            period: float) -> tuple[float, float]:
    """Periodic cubic Hermite interpolation on a uniform grid: (value, d value / du)."""
    i, j, t, h = cell(u, period, values.shape[0])
    y0, y1 = values[i], values[j]
    d0, d1 = slopes[i] * h, slopes[j] * h
    t2 = t * t
    t3 = t2 * t
    y = ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * d0 + (-2 * t3 + 3 * t2) * y1
         + (t3 - t2) * d1)
    dy = ((6 * t2 - 6 * t) * y0 + (3 * t2 - 4 * t + 1) * d0 + (-6 * t2 + 6 * t) * y1
          + (3 * t2 - 2 * t) * d1)
    return y, dy / h


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def linear(values: np.ndarray, u: float, period: float) -> float:
    """Periodic linear interpolation on a uniform grid."""
    i, j, t, _ = cell(u, period, values.shape[0])
    return values[i] + t * (values[j] - values[i])


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def spring_torque(p: np.ndarray, delta: float, rate: float) -> tuple[float, float]:
    """Elastic torque of a spring row ``p`` at the relative angle ``delta`` and its
    dissipative torque at the relative speed ``rate`` (both act against ``delta``)."""
    a = abs(delta)
    if a <= p[ANGLE1]:
        elastic = p[K1] * a
    else:
        elastic = p[K1] * p[ANGLE1] + p[K2] * (a - p[ANGLE1])
    if a > p[STOP]:
        elastic += p[K_STOP] * (a - p[STOP])
    if delta < 0:
        elastic = -elastic
    dissipative = p[DAMPING] * rate
    if p[FRICTION] > 0:
        dissipative += p[FRICTION] * math.tanh(rate / p[SLIP])
    return elastic, dissipative


@njit(cache=True, error_model='numpy', fastmath=True)
def spring_energy(p: np.ndarray, delta: float) -> float:
    """Potential energy of a spring row at the relative angle ``delta`` (J)."""
    a = abs(delta)
    if a <= p[ANGLE1]:
        energy = 0.5 * p[K1] * a * a
    else:
        b = a - p[ANGLE1]
        energy = 0.5 * p[K1] * p[ANGLE1] ** 2 + p[K1] * p[ANGLE1] * b + 0.5 * p[K2] * b * b
    if a > p[STOP]:
        energy += 0.5 * p[K_STOP] * (a - p[STOP]) ** 2
    return energy


# Not inline='always': inlined in numba's IR it slowed the whole integrator by a quarter
# (kdf bench: 205 -> 155 sim s / wall s of the KDF drivetrain); LLVM inlines it where it pays.
@njit(cache=True, error_model='numpy', fastmath=True)
def pendulums(q: np.ndarray, w: np.ndarray, pd_rotor: np.ndarray, pd_dof: np.ndarray,
              pd_par: np.ndarray, mass: np.ndarray, torque: np.ndarray, m_tv: np.ndarray,
              m_vv: np.ndarray, t_v: np.ndarray, dissipated: float) -> float:
    """Centrifugal pendulums at angles ``q`` and speeds ``w``: each pendulum's row
    (M_tv thetaddot + M_vv vddot = t_v) is solved for vddot and substituted into its rotor's
    row of ``mass`` and ``torque`` (a Schur complement of the mass matrix); the pendulum's own
    row is left to ``derivatives`` with its ``m_tv``, ``m_vv``, ``t_v``. Returns
    ``dissipated`` (W) with the pendulums' damping added."""
    for k in range(pd_rotor.shape[0]):
        rotor, v = pd_rotor[k], pd_dof[k]
        p = pd_par[k]
        m, big, small = p[P_MASS], p[P_RADIUS], p[P_LENGTH]
        c = math.cos(q[v])
        sn = math.sin(q[v])
        wt, wv = w[rotor], w[v]
        m_tv[k] = m * (small * small + big * small * c)
        m_vv[k] = m * small * small
        t_v[k] = -p[P_DAMPING] * wv - m * big * small * wt * wt * sn
        dissipated += p[P_DAMPING] * wv * wv
        mass[rotor] += (m * (big * big + small * small + 2 * big * small * c)
                        - m_tv[k] * m_tv[k] / m_vv[k])
        torque[rotor] += (m * big * small * sn * (2 * wt * wv + wv * wv)
                          - m_tv[k] * t_v[k] / m_vv[k])
        mass[v] = 1.0  # its row is solved by derivatives
    return dissipated


@njit(cache=True, error_model='numpy', fastmath=True, inline='always')
def derivatives(y: np.ndarray, out: np.ndarray, n: int, inertia: np.ndarray, damping: np.ndarray,
                vi_node: np.ndarray, vi_ratio: np.ndarray, vi_offset: np.ndarray,
                vi_values: np.ndarray, vi_slopes: np.ndarray,
                tt_node: np.ndarray, tt_offset: np.ndarray, tt_tables: np.ndarray,
                sp_i: np.ndarray, sp_j: np.ndarray, sp_par: np.ndarray,
                pd_rotor: np.ndarray, pd_dof: np.ndarray, pd_par: np.ndarray,
                load_mode: int, load_node: int, load_par: np.ndarray, mass: np.ndarray,
                torque: np.ndarray, m_tv: np.ndarray, m_vv: np.ndarray, t_v: np.ndarray) -> None:
    """Time derivative of the state ``y`` into ``out``. ``load_par``: dyno [reference speed,
    feed-forward torque, gain, integral gain]; road [a, b]. ``mass`` and ``torque`` are
    scratch arrays of length n, ``m_tv``, ``m_vv``, ``t_v`` of the number of pendulums."""
    q = y[:n]
    w = y[n:2 * n]
    dissipated = 0.0
    for k in range(n):
        mass[k] = inertia[k]
        torque[k] = -damping[k] * w[k]
        dissipated += damping[k] * w[k] * w[k]
    # Variable inertias: J(u) qddot + J'(q) qdot^2 / 2 on their degree of freedom.
    for k in range(vi_node.shape[0]):
        node = vi_node[k]
        u = vi_ratio[k] * q[node] - vi_offset[k]
        j0, dj0 = hermite(vi_values[k], vi_slopes[k], u, 2 * math.pi)
        mass[node] += j0
        torque[node] -= 0.5 * dj0 * vi_ratio[k] * w[node] * w[node]
    # Torque tables over the four-stroke cycle.
    work_tables = 0.0
    for k in range(tt_node.shape[0]):
        node = tt_node[k]
        t = linear(tt_tables[k], q[node] - tt_offset[k], CYCLE)
        torque[node] += t
        work_tables += t * w[node]
    # Springs.
    for k in range(sp_i.shape[0]):
        i = sp_i[k]
        j = sp_j[k]
        delta = q[i] - (q[j] if j >= 0 else 0.0)
        rate = w[i] - (w[j] if j >= 0 else 0.0)
        elastic, dissipative = spring_torque(sp_par[k], delta, rate)
        torque[i] -= elastic + dissipative
        if j >= 0:
            torque[j] += elastic + dissipative
        dissipated += dissipative * rate
    # Load.
    work_load = 0.0
    out[2 * n + DYNO] = 0.0
    if load_mode == LOAD_DYNO:
        error = w[load_node] - load_par[0]
        t = -(load_par[1] + load_par[2] * error + y[2 * n + DYNO])
        out[2 * n + DYNO] = load_par[3] * error
        torque[load_node] += t
        work_load = t * w[load_node]
    elif load_mode == LOAD_ROAD:
        s = w[load_node]
        t = -(load_par[0] + load_par[1] * s * abs(s))
        torque[load_node] += t
        work_load = t * s
    # Centrifugal pendulums, their rows eliminated.
    dissipated = pendulums(q, w, pd_rotor, pd_dof, pd_par, mass, torque, m_tv, m_vv, t_v,
                           dissipated)
    for k in range(n):
        out[k] = w[k]
        out[n + k] = torque[k] / mass[k]
    for k in range(pd_rotor.shape[0]):
        out[n + pd_dof[k]] = (t_v[k] - m_tv[k] * out[n + pd_rotor[k]]) / m_vv[k]
    out[2 * n + WORK_TABLES] = work_tables
    out[2 * n + WORK_LOAD] = work_load
    out[2 * n + DISSIPATED] = dissipated


@njit(cache=True, error_model='numpy', fastmath=True)
def integrate(y: np.ndarray, h: float, steps: int, n: int, inertia: np.ndarray,
              damping: np.ndarray, vi_node: np.ndarray, vi_ratio: np.ndarray,
              vi_offset: np.ndarray, vi_values: np.ndarray, vi_slopes: np.ndarray,
              tt_node: np.ndarray, tt_offset: np.ndarray, tt_tables: np.ndarray,
              sp_i: np.ndarray, sp_j: np.ndarray, sp_par: np.ndarray,
              pd_rotor: np.ndarray, pd_dof: np.ndarray, pd_par: np.ndarray,
              load_mode: int, load_node: int, load_par: np.ndarray) -> None:
    """Advances ``y`` in place by ``steps`` RK4 steps of ``h`` seconds."""
    size = y.shape[0]
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    tmp = np.empty(size)
    mass = np.empty(n)
    torque = np.empty(n)
    m_tv = np.empty(pd_rotor.shape[0])
    m_vv = np.empty(pd_rotor.shape[0])
    t_v = np.empty(pd_rotor.shape[0])
    for _ in range(steps):
        derivatives(y, k1, n, inertia, damping, vi_node, vi_ratio, vi_offset, vi_values,
                    vi_slopes, tt_node, tt_offset, tt_tables, sp_i, sp_j, sp_par, pd_rotor,
                    pd_dof, pd_par, load_mode, load_node, load_par, mass, torque, m_tv, m_vv, t_v)
        for m in range(size):
            tmp[m] = y[m] + 0.5 * h * k1[m]
        derivatives(tmp, k2, n, inertia, damping, vi_node, vi_ratio, vi_offset, vi_values,
                    vi_slopes, tt_node, tt_offset, tt_tables, sp_i, sp_j, sp_par, pd_rotor,
                    pd_dof, pd_par, load_mode, load_node, load_par, mass, torque, m_tv, m_vv, t_v)
        for m in range(size):
            tmp[m] = y[m] + 0.5 * h * k2[m]
        derivatives(tmp, k3, n, inertia, damping, vi_node, vi_ratio, vi_offset, vi_values,
                    vi_slopes, tt_node, tt_offset, tt_tables, sp_i, sp_j, sp_par, pd_rotor,
                    pd_dof, pd_par, load_mode, load_node, load_par, mass, torque, m_tv, m_vv, t_v)
        for m in range(size):
            tmp[m] = y[m] + h * k3[m]
        derivatives(tmp, k4, n, inertia, damping, vi_node, vi_ratio, vi_offset, vi_values,
                    vi_slopes, tt_node, tt_offset, tt_tables, sp_i, sp_j, sp_par, pd_rotor,
                    pd_dof, pd_par, load_mode, load_node, load_par, mass, torque, m_tv, m_vv, t_v)
        for m in range(size):
            y[m] += h / 6.0 * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m])


@njit(cache=True, error_model='numpy', fastmath=True)
def record(y: np.ndarray, h: float, every: int, samples: np.ndarray, n: int,
           inertia: np.ndarray, damping: np.ndarray, vi_node: np.ndarray, vi_ratio: np.ndarray,
           vi_offset: np.ndarray, vi_values: np.ndarray, vi_slopes: np.ndarray,
           tt_node: np.ndarray, tt_offset: np.ndarray, tt_tables: np.ndarray,
           sp_i: np.ndarray, sp_j: np.ndarray, sp_par: np.ndarray,
           pd_rotor: np.ndarray, pd_dof: np.ndarray, pd_par: np.ndarray,
           load_mode: int, load_node: int, load_par: np.ndarray) -> int:
    """Integrates ``every`` steps per row of ``samples`` and writes the state after each
    row's steps into it; returns the number of rows."""
    rows = samples.shape[0]
    for r in range(rows):
        integrate(y, h, every, n, inertia, damping, vi_node, vi_ratio, vi_offset, vi_values,
                  vi_slopes, tt_node, tt_offset, tt_tables, sp_i, sp_j, sp_par, pd_rotor, pd_dof,
                  pd_par, load_mode, load_node, load_par)
        samples[r, :] = y
    return rows
