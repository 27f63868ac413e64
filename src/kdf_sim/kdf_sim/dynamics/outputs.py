"""Compiled outputs of a torsional model (``kdf_sim.dynamics.assembly.Model``) in its state:
the torques in it (torque tables, variable inertias, springs, the dynamometer) and the
channels a simulation reports at each sample, for a block of samples stepped in one call
(no Python per sample).

Compiled without fastmath (the integrator's core has it): under fastmath the same
interpolation gave results that depend on the code it is inlined into (a reciprocal hoisted
out of a loop, a multiply-add fused or not), so that a torque computed in a block and the same
torque asked of the model one at a time differed in their last bits. Without it, they are the
same wherever they are computed and in every process."""
import math

import numpy as np
from numba import njit

from kdf_sim.common.units import CYCLE
from kdf_sim.dynamics import torsion

# Entries of the layout array of ``sample_outputs``: the degrees of freedom and springs the
# channels come from (-1: the model has none).
CRANK, GEARBOX, SECONDARY, CLUTCH, ARC, KDF = range(6)
# Entries of its KDF parameters: the mechanism's ratio i, its phase beta (rad), the flywheel's
# inertia (kg m^2).
RATIO, PHASE, FLYWHEEL = range(3)
# Rows of the KDF's output tables: psi - phi, psi', psi'' (over chi) and the rod's lever.
PSI_MINUS_PHI, DPSI, DDPSI, LEVER = range(4)
TWO_PI = 2 * math.pi


@njit(cache=True, error_model='numpy')
def gas_torque(y: np.ndarray, node: int, tt_node: np.ndarray, tt_offset: np.ndarray,
               tt_tables: np.ndarray) -> float:
    """The torque tables' torque on ``node`` (N m) at its angle in the state ``y``."""
    total = 0.0
    for k in range(tt_node.shape[0]):
        if tt_node[k] == node:
            total += torsion.linear(tt_tables[k], y[node] - tt_offset[k], CYCLE)
    return total


@njit(cache=True, error_model='numpy')
def variable_inertia(y: np.ndarray, k: int, vi_node: np.ndarray, vi_ratio: np.ndarray,
                     vi_offset: np.ndarray, vi_values: np.ndarray,
                     vi_slopes: np.ndarray) -> tuple[float, float]:
    """(J, dJ/dq) of variable inertia ``k`` in the state ``y``."""
    u = vi_ratio[k] * y[vi_node[k]] - vi_offset[k]
    j, dj = torsion.hermite(vi_values[k], vi_slopes[k], u, TWO_PI)
    return j, dj * vi_ratio[k]


@njit(cache=True, error_model='numpy')
def inertia_torque(y: np.ndarray, n: int, k: int, acceleration: float, vi_node: np.ndarray,
                   vi_ratio: np.ndarray, vi_offset: np.ndarray, vi_values: np.ndarray,
                   vi_slopes: np.ndarray) -> float:
    """Inertia torque of variable inertia ``k`` on its node (N m), ``-(J q'' + J' q'^2 / 2)``
    at the node's speed q' in ``y`` and ``acceleration`` q'' (rad/s^2)."""
    j, dj = variable_inertia(y, k, vi_node, vi_ratio, vi_offset, vi_values, vi_slopes)
    w = y[n + vi_node[k]]
    return -(j * acceleration + 0.5 * dj * w * w)


@njit(cache=True, error_model='numpy')
def mass_torque(y: np.ndarray, n: int, node: int, acceleration: float, skip: int,
                vi_node: np.ndarray, vi_ratio: np.ndarray, vi_offset: np.ndarray,
                vi_values: np.ndarray, vi_slopes: np.ndarray) -> float:
    """Inertia torque (N m) of the variable inertias on ``node`` but ``skip`` (the KDF's; -1:
    none) at the node's ``acceleration`` (rad/s^2): the engine's oscillating masses."""
    total = 0.0
    for k in range(vi_node.shape[0]):
        if vi_node[k] == node and k != skip:
            total += inertia_torque(y, n, k, acceleration, vi_node, vi_ratio, vi_offset,
                                    vi_values, vi_slopes)
    return total


@njit(cache=True, error_model='numpy')
def spring_torque(y: np.ndarray, n: int, k: int, sp_i: np.ndarray, sp_j: np.ndarray,
                  sp_par: np.ndarray) -> float:
    """Torque that spring ``k`` carries (N m): elastic at its twist in ``y``, dissipative at
    its rate of twist."""
    i, j = sp_i[k], sp_j[k]
    delta = y[i] - (0.0 if j < 0 else y[j])
    rate = y[n + i] - (0.0 if j < 0 else y[n + j])
    elastic, dissipative = torsion.spring_torque(sp_par[k], delta, rate)
    return 0.0 + elastic + dissipative


@njit(cache=True, error_model='numpy')
def dyno_torque(y: np.ndarray, n: int, load_mode: int, load_node: int,
                load_par: np.ndarray) -> float:
    """Torque the dynamometer takes from its node in ``y`` (N m): feed-forward of the mean
    torque and PI on the speed error; NaN for another load."""
    if load_mode != torsion.LOAD_DYNO:
        return math.nan
    return load_par[1] + load_par[2] * (y[n + load_node] - load_par[0]) + y[2 * n + torsion.DYNO]


@njit(cache=True, error_model='numpy')
def kdf_outputs(phi: float, speed: float, acceleration: float, tables: np.ndarray,
                kdf: np.ndarray) -> tuple[float, float, float]:
    """The KDF's flywheel angle (rad) and speed (rad/s) and its rod force (tension positive,
    N) at the crank angle ``phi`` (rad), speed (rad/s) and acceleration (rad/s^2), from its
    output ``tables`` at the eccentricity set (rows PSI_MINUS_PHI ... over chi) and ``kdf``
    (RATIO, PHASE, FLYWHEEL)."""
    chi = kdf[RATIO] * (phi - kdf[PHASE])
    offset = torsion.linear(tables[PSI_MINUS_PHI], chi, TWO_PI)
    dpsi = torsion.linear(tables[DPSI], chi, TWO_PI)
    ddpsi = torsion.linear(tables[DDPSI], chi, TWO_PI)
    lever = torsion.linear(tables[LEVER], chi, TWO_PI)
    psi_ddot = ddpsi * (speed * speed) + dpsi * acceleration
    force = -kdf[FLYWHEEL] * psi_ddot * dpsi / lever
    return phi + offset, dpsi * speed, force


@njit(cache=True, error_model='numpy')
def sample_outputs(y: np.ndarray, n: int, inertia: np.ndarray, damping: np.ndarray,
                   vi_node: np.ndarray, vi_ratio: np.ndarray, vi_offset: np.ndarray,
                   vi_values: np.ndarray, vi_slopes: np.ndarray, tt_node: np.ndarray,
                   tt_offset: np.ndarray, tt_tables: np.ndarray, sp_i: np.ndarray,
                   sp_j: np.ndarray, sp_par: np.ndarray, pd_rotor: np.ndarray,
                   pd_dof: np.ndarray, pd_par: np.ndarray, load_mode: int, load_node: int,
                   load_par: np.ndarray, layout: np.ndarray, engine_nodes: np.ndarray,
                   kdf_tables: np.ndarray, kdf: np.ndarray, out: np.ndarray, column: int) -> None:
    """The channels of the state ``y`` into ``out[:, column]``: the joints' positions (rad),
    then their velocities (rad/s), then their efforts (N m), the dynamometer's torque (N m)
    and the KDF's rod force (N). The joints are the crankshaft, the flywheel (the KDF's, else
    the crankshaft), the gearbox input and the DMF secondary if there is one (``layout``:
    CRANK ... KDF); the efforts the engine's torque (gas and oscillating masses on every
    node of ``engine_nodes``), the KDF's inertia torque (NaN without one), the clutch's and
    the arc spring's torques."""
    derivative, pendulums = np.empty(y.shape[0]), pd_rotor.shape[0]
    torsion.derivatives(y, derivative, n, inertia, damping, vi_node, vi_ratio, vi_offset,
                        vi_values, vi_slopes, tt_node, tt_offset, tt_tables, sp_i, sp_j, sp_par,
                        pd_rotor, pd_dof, pd_par, load_mode, load_node, load_par, np.empty(n),
                        np.empty(n), np.empty(pendulums), np.empty(pendulums),
                        np.empty(pendulums))
    crank, gearbox, secondary = layout[CRANK], layout[GEARBOX], layout[SECONDARY]
    vi = (vi_node, vi_ratio, vi_offset, vi_values, vi_slopes)
    engine = 0.0
    for node in engine_nodes:
        engine += (gas_torque(y, node, tt_node, tt_offset, tt_tables)
                   + mass_torque(y, n, node, derivative[n + node], layout[KDF], *vi))
    phi, w, a = y[crank], y[n + crank], derivative[n + crank]
    compensation, psi, psi_dot, rod = math.nan, phi, w, math.nan
    if layout[KDF] >= 0:
        compensation = inertia_torque(y, n, layout[KDF], a, *vi)
        psi, psi_dot, rod = kdf_outputs(phi, w, a, kdf_tables, kdf)
    joints = 4 if secondary >= 0 else 3
    out[0, column], out[1, column], out[2, column] = phi, psi, y[gearbox]
    out[joints, column], out[joints + 1, column] = w, psi_dot
    out[joints + 2, column] = y[n + gearbox]
    out[2 * joints, column], out[2 * joints + 1, column] = engine, compensation
    out[2 * joints + 2, column] = spring_torque(y, n, layout[CLUTCH], sp_i, sp_j, sp_par)
    if secondary >= 0:
        out[3, column], out[joints + 3, column] = y[secondary], y[n + secondary]
        out[2 * joints + 3, column] = spring_torque(y, n, layout[ARC], sp_i, sp_j, sp_par)
    out[3 * joints, column] = dyno_torque(y, n, load_mode, load_node, load_par)
    out[3 * joints + 1, column] = rod


@njit(cache=True, error_model='numpy')
def advance_block(y: np.ndarray, h: float, steps: int, clock: np.ndarray, period: float,
                  n: int, inertia: np.ndarray, damping: np.ndarray, vi_node: np.ndarray,
                  vi_ratio: np.ndarray, vi_offset: np.ndarray, vi_values: np.ndarray,
                  vi_slopes: np.ndarray, tt_node: np.ndarray, tt_offset: np.ndarray,
                  tt_tables: np.ndarray, sp_i: np.ndarray, sp_j: np.ndarray,
                  sp_par: np.ndarray, pd_rotor: np.ndarray, pd_dof: np.ndarray,
                  pd_par: np.ndarray, load_mode: int, load_node: int, load_par: np.ndarray,
                  layout: np.ndarray, engine_nodes: np.ndarray, kdf_tables: np.ndarray,
                  kdf: np.ndarray, out: np.ndarray) -> None:
    """Steps ``y`` through one sample per column of ``out`` (``steps`` RK4 steps of ``h``
    s each) and writes each sample's channels (``sample_outputs``) into its column;
    ``clock`` (the simulation's time and the model's, s) advances by ``period`` and by
    ``h * steps`` per sample, as one sample at a time would add them."""
    model = (n, inertia, damping, vi_node, vi_ratio, vi_offset, vi_values, vi_slopes, tt_node,
             tt_offset, tt_tables, sp_i, sp_j, sp_par, pd_rotor, pd_dof, pd_par, load_mode,
             load_node, load_par)
    for column in range(out.shape[1]):
        torsion.integrate(y, h, steps, *model)
        clock[1] += h * steps
        clock[0] += period
        sample_outputs(y, *model, layout, engine_nodes, kdf_tables, kdf, out, column)
