"""The ideal transfer function psi(phi) for a desired compensation torque (paper section 3).

At uniform crank speed ``Omega`` the flywheel (inertia ``I``) driven at ``psi(phi)`` needs the
torque ``M_c = I psi' psi'' Omega^2`` (eq. 3). Integrating (eq. 4-6):
``psi'^2 = C1 + 2 W(phi) / (I Omega^2)``, ``W = integral of M_c from 0``, and ``psi`` is the
integral of ``psi'``, with ``psi(0) = 0`` and ``C1`` such that ``psi(Phi) = Phi`` (eq. 7).
Here ``C1`` is ``psi'(0)^2``, the constant under the root of eq. 5.

``M_c`` is the fluctuating part of the demand: its mean over the period is removed. The demand
is infeasible when no ``C1`` keeps the radicand positive (the flywheel would have to stop)."""
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_simpson, simpson
from scipy.optimize import brentq

from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range, integer

# The physical ranges of the inputs: a flywheel from a watch's to a ship engine's, the engine
# speeds of the models (rpm), a period at least that of the highest order (1000) and at most
# two four-stroke cycles; up to 10^6 angles (about 100 MB of arrays).
INERTIA = (1e-6, 1e4)  # kg m^2
SPEED_RPM = (1.0, 20000.0)
PERIOD = (2 * math.pi / 1000, 8 * math.pi)  # rad
POINTS = (11, 10 ** 6)


@dataclass
class Transfer:
    """The result. Arrays over ``phi`` (rad, 0 .. period); ``psi``, ``dpsi`` (psi'),
    ``ddpsi`` (psi'') are None when infeasible. Speeds in rad/s, inertias in kg m^2."""
    feasible: bool
    period: float
    speed: float
    inertia: float
    mean_removed: float
    phi: np.ndarray
    demand: np.ndarray
    c1: float
    psi: np.ndarray | None
    dpsi: np.ndarray | None
    ddpsi: np.ndarray | None
    min_feasible_speed: float
    min_feasible_inertia: float

    @property
    def psi_minus_phi_pp(self) -> float:
        """Peak-to-peak of psi - phi (rad)."""
        return float(np.ptp(self.psi - self.phi)) if self.feasible else math.nan

    @property
    def relative_acceleration_max(self) -> float:
        """Largest |psi_ddot - phi_ddot| (rad/s^2); phi_ddot = 0, so |psi''| Omega^2."""
        return float(np.max(np.abs(self.ddpsi)) * self.speed ** 2) if self.feasible else math.nan

    def recomputed_torque(self) -> np.ndarray:
        """Eq. 3 applied to the result, psi'' by differentiating psi' numerically: the
        torque the transfer function really demands (N m)."""
        return self.inertia * self.dpsi * np.gradient(self.dpsi, self.phi) * self.speed ** 2


def ideal_transfer(torque: Callable[[np.ndarray], np.ndarray], inertia: float, speed: float,
                   period: float, points: int = 10001) -> Transfer:
    """Transfer function for the demand ``torque(phi)`` (N m, vectorised in ``phi``) with
    period ``period`` (rad), flywheel ``inertia`` (kg m^2) at crank speed ``speed`` (rad/s),
    on ``points`` angles."""
    inertia = in_range('inertia', inertia, *INERTIA, 'kg m^2')
    speed = in_range('speed', speed, SPEED_RPM[0] * RPM, SPEED_RPM[1] * RPM, 'rad/s')
    period = in_range('period', period, *PERIOD, 'rad')
    points = integer('points', points, *POINTS)
    points += 1 - points % 2  # Simpson's rule wants an odd count
    phi = np.linspace(0.0, period, points)
    demand = np.asarray(torque(phi), dtype=float)
    probe = phi[:: max(1, points // 16)]
    scale = max(np.max(np.abs(demand)), 1e-300)
    shift = np.asarray(torque(probe + period)) - np.asarray(torque(probe))
    if np.max(np.abs(shift)) > 1e-5 * scale:
        raise InputError('period', f'{period:g} rad is not a period of the torque')
    mean = simpson(demand, x=phi) / period
    fluctuating = demand - mean
    work = cumulative_simpson(fluctuating, x=phi, initial=0.0)
    stiffness = inertia * speed ** 2
    w = 2.0 * work / stiffness
    # Feasible iff with the radicand just touching zero the flywheel still lags behind.
    reach = simpson(np.sqrt(np.maximum(work - work.min(), 0.0)), x=phi)
    min_speed = math.sqrt(2.0 / inertia) * reach / period
    min_inertia = 2.0 * reach ** 2 / (speed ** 2 * period ** 2)
    result = Transfer(feasible=False, period=period, speed=speed, inertia=inertia,
                      mean_removed=mean, phi=phi, demand=fluctuating, c1=math.nan, psi=None,
                      dpsi=None, ddpsi=None, min_feasible_speed=min_speed,
                      min_feasible_inertia=min_inertia)
    if speed <= min_speed:
        return result

    def closure(c1: float) -> float:
        return simpson(np.sqrt(np.maximum(c1 + w, 0.0)), x=phi) - period

    low = -w.min()
    c1 = brentq(closure, low, low + 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    dpsi = np.sqrt(c1 + w)
    result.feasible = True
    result.c1 = c1
    result.dpsi = dpsi
    result.psi = cumulative_simpson(dpsi, x=phi, initial=0.0)
    result.ddpsi = fluctuating / (stiffness * dpsi)
    return result
