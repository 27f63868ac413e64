"""Adaptive trim of eccentricity and phase around the table value, from the live order
tracking of the crankshaft speed (beyond the paper: closing the loop).

Phasors ``c`` of ``Re(c exp(j k phi))`` at the main order ``k``. The crankshaft speed's
phasor ``s`` measures the torque the mechanism leaves uncompensated,
``r = j k Omega J s`` (``J`` the inertia at the crankshaft: ``J Omega ds/dphi`` = torque). The
mechanism's torque phasor at eccentricity ``e`` and phase ``beta`` is about ``g e
exp(-j k beta)`` (its torque grows about in proportion to ``e``, and ``beta`` only shifts it
in ``phi``), with ``g`` from the mechanism model at the speed. So the control ``u = e exp(-j k
beta)`` is corrected by ``gain * r / g`` per estimate: a Newton step on the residual, damped
by ``gain``. The trim's authority is bounded in e and in beta."""
import math

import numpy as np

from kdf_control.scheduling.synthesis import (
    main_order_coefficient,
    mechanism_torque,
    period_angles,
)
from kdf_sim.common.units import wrap_phase
from kdf_sim.common.validation import in_range, positive
from kdf_sim.models.designs import Design


class Trim:
    """The trims of eccentricity (m) and phase (rad) that ``update`` adds to the table's
    values for ``design``: ``inertia`` (kg m^2) at the crankshaft in the plant model, ``gain``
    the fraction of the residual corrected per estimate, the authority ``max_eccentricity``
    (m) and ``max_phase`` (rad)."""

    def __init__(self, design: Design, inertia: float, gain: float = 0.3,
                 max_eccentricity: float = 0.0005, max_phase: float = 0.2):
        self.design = design
        self.order = design.geometry.ratio
        self.inertia = positive('trim.inertia', inertia, 'kg m^2')
        self.gain = in_range('trim.gain', gain, 0.0, 1.0, low_open=True)
        self.max_eccentricity = in_range('trim.max_eccentricity', max_eccentricity, 0.0, 0.1, 'm')
        self.max_phase = in_range('trim.max_phase', max_phase, 0.0, math.pi, 'rad')
        self.eccentricity = 0.0
        self.phase = 0.0
        self._phi = period_angles(design, 360)
        self._g = {}

    def mechanism_gain(self, speed: float) -> complex:
        """g: the mechanism's main-order torque phasor per metre of eccentricity at beta = 0
        and ``speed`` (rad/s); its torque scales with speed squared."""
        if 'unit' not in self._g:
            reference = 0.5 * self.design.eccentricity_max
            torque = mechanism_torque(self.design, reference, 0.0, self._phi, 1.0)
            self._g['unit'] = main_order_coefficient(torque, self._phi, self.order) / reference
        return self._g['unit'] * speed * speed

    def update(self, speed: float, amplitude: float, phase: float, table_eccentricity: float,
               table_phase: float) -> tuple[float, float] | None:
        """One step from an order estimate of the crankshaft speed (``amplitude`` rad/s,
        ``phase`` rad) at ``speed`` (rad/s), around the table's values; returns the trims
        (m, rad). None if the step is not finite (an amplitude so large, or a speed so small,
        that the arithmetic overflows): the trims stay as they were."""
        k = self.order
        gain = self.mechanism_gain(speed)
        if gain == 0:
            return None
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            s = amplitude * np.exp(1j * phase)
            residual = 1j * k * speed * self.inertia * s
            u = (table_eccentricity + self.eccentricity) * np.exp(
                -1j * k * (table_phase + self.phase))
            u = u + self.gain * residual / gain
            e = abs(u)
        if not (math.isfinite(e) and np.isfinite(u)):
            return None
        beta = -np.angle(u) / k
        period = 2 * math.pi / k
        turn = wrap_phase(beta - table_phase, period)
        self.eccentricity = float(min(max(e - table_eccentricity, -self.max_eccentricity),
                                      self.max_eccentricity))
        self.phase = float(min(max(turn, -self.max_phase), self.max_phase))
        return self.eccentricity, self.phase
