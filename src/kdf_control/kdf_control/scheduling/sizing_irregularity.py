"""The crankshaft's speed at the settings of a KDF candidate over an operating map, fast (for
``kdf design``'s irregularity constraint), from what ``sizing_settings`` has at each point:
the residual torque's coefficients ``R_h`` at the orders ``h i`` (the demand minus the
mechanism's drive torque) and the mechanism's drive torque per unit speed^2, ``J'(phi) / 2``.

- The cyclic irregularity ``delta = (w_max - w_min) / w_mean`` of a rigid crankshaft of
  inertia ``J`` (the drivetrain's beside the mechanism plus the mechanism's period mean),
  above the driveline's first mode: the speed amplitude of the order ``h i`` is
  ``|R_h| / (J h i W)``, so ``delta <= 2 sum_h |R_h| / (J h i W^2)``, which is taken (an upper
  bound of the peak-to-peak: equal when the harmonics peak together).
- The stability of the driveline's first mode: the crankshaft on the driveline's stiffness
  ``k`` and damping ``c``, the load held (its inertia is tens of times the crankshaft's),
  linearised about uniform rotation. In the crank angle, per unit ``W^2``,
  ``J(phi) x'' + (c / W + J'(phi)) x' + (k - R'(phi)) / W^2 x = 0``: the variable inertia and
  the slope of the residual torque are periodic in ``2 pi / i`` and pump the mode when the
  main order is near twice its frequency (the principal parametric resonance; a single mass
  flywheel is pumped so by the engine's own torque slope). Its Floquet multiplier (the
  largest modulus of the eigenvalues of the map over one period) >= 1: the swing grows."""
import math
from dataclasses import dataclass

import numpy as np

from kdf_sim.common.validation import in_range, positive
from kdf_sim.dynamics.drivetrain import Driveline

_DRIVELINE = Driveline()
# The drivetrain's inertia on the crankshaft beside the mechanism: the crankshaft and the
# KDF's carrier (kdf run's drivetrain).
CRANK_INERTIA = _DRIVELINE.crankshaft + _DRIVELINE.kdf_carrier
# Between the crankshaft and the load: the clutch damper in series with the driveline (the
# gearbox input between them is 0.01 kg m^2: 1 % of the stiffness at the first mode).
DRIVELINE_STIFFNESS = 1.0 / (1.0 / _DRIVELINE.clutch_stiffness
                             + 1.0 / _DRIVELINE.driveline_stiffness)
# The clutch damper's alone: the driveline's, behind the 4 times stiffer spring, adds 3 %.
DRIVELINE_DAMPING = _DRIVELINE.clutch_damping
# RK4 steps over one period 2 pi / i: the multiplier to 2e-3 (measured against 128 steps).
STEPS = 16


@dataclass(frozen=True)
class CrankSide:
    """What the crankshaft carries beside the mechanism: ``inertia`` (kg m^2), and the
    driveline to the load, ``stiffness`` (N m/rad) and ``damping`` (N m s/rad)."""

    inertia: float = CRANK_INERTIA
    stiffness: float = DRIVELINE_STIFFNESS
    damping: float = DRIVELINE_DAMPING

    def __post_init__(self):
        object.__setattr__(self, 'inertia', positive('crank_inertia', self.inertia, 'kg m^2'))
        object.__setattr__(self, 'stiffness', positive('driveline_stiffness', self.stiffness,
                                                       'N m/rad'))
        object.__setattr__(self, 'damping', in_range('driveline_damping', self.damping, 0.0,
                                                     math.inf, 'N m s/rad'))


DEFAULT_CRANK = CrankSide()  # frozen: one instance serves every call


def irregularity(residual: np.ndarray, mechanism: np.ndarray, mean_inertia: np.ndarray,
                 speed: np.ndarray, ratio: float,
                 crank: CrankSide) -> tuple[np.ndarray, np.ndarray]:
    """The rigid-body irregularity and the first mode's Floquet multiplier at each point:
    ``residual`` (N m) and ``mechanism`` (drive torque per unit speed^2, N m s^2, its phase
    applied) coefficients at the orders ``h i`` (points x harmonics 1, 2, ..), the
    mechanism's ``mean_inertia`` (kg m^2) and the ``speed`` (rad/s) of each point."""
    orders = ratio * np.arange(1, residual.shape[-1] + 1)
    inertia = crank.inertia + mean_inertia
    square = speed ** 2
    delta = 2.0 * np.sum(np.abs(residual) / orders, axis=-1) / (inertia * square)
    h = 2 * math.pi / ratio / STEPS
    turns = np.exp(1j * np.outer(orders, np.arange(2 * STEPS + 1) * (h / 2)))
    # J, the coefficient of x' and that of x at the RK4 stages' angles (angles x points).
    j = inertia + np.real((2.0 * mechanism / (1j * orders)) @ turns).T
    s = crank.damping / speed + np.real((2.0 * mechanism) @ turns).T
    k = crank.stiffness / square - np.real((1j * orders * residual / square[:, None])
                                           @ turns).T
    return delta, _multiplier(j, s, k, h)


def _multiplier(j, s, k, h):
    """Largest |eigenvalue| of the map over one period of ``j x'' + s x' + k x = 0`` (tables
    at the RK4 stages: angles x points), both unit starts integrated together."""
    stiffness, damping = k / j, s / j
    x = np.zeros((2,) + j.shape[1:])
    v = np.zeros_like(x)
    x[0] = v[1] = 1.0

    def accel(i, x, v):
        return -(damping[i] * v + stiffness[i] * x)

    half = h / 2
    for step in range(STEPS):
        a, m, b = 2 * step, 2 * step + 1, 2 * step + 2
        # RK4: the slopes of x are the speeds v, v2, v3, v4 of the stages.
        k1 = accel(a, x, v)
        x2, v2 = x + half * v, v + half * k1
        k2 = accel(m, x2, v2)
        x3, v3 = x + half * v2, v + half * k2
        k3 = accel(m, x3, v3)
        x4, v4 = x + h * v3, v + h * k3
        x, v = (x + h / 6 * (v + 2 * v2 + 2 * v3 + v4),
                v + h / 6 * (k1 + 2 * k2 + 2 * k3 + accel(b, x4, v4)))
    trace = x[0] + v[1]
    root = np.sqrt((trace ** 2 - 4 * (x[0] * v[1] - x[1] * v[0])).astype(complex))
    return np.maximum(np.abs(trace + root), np.abs(trace - root)) / 2
