"""Engine excitation: crank-angle resolved torque of the engine on the crankshaft.

Every engine model answers ``torque(angle, speed, load)`` (N m) with ``angle`` the crank
angle from the start of the four-stroke cycle (rad), ``speed`` in rad/s and ``load`` the
fraction of full load, and ``mean_torque(speed, load)``."""
import math
from fractions import Fraction
from functools import reduce

import numpy as np

from .validation import InputError, finite, in_range

CYCLE = 4.0 * math.pi  # rad, one four-stroke cycle


class HarmonicTorque:
    """A mean torque plus harmonics ``amplitude * cos(order * angle + phase)``, given at
    full load and scaled in proportion to the load."""

    def __init__(self, mean, harmonics):
        self.mean = finite('torque.mean', mean)
        self.harmonics = []
        for i, h in enumerate(harmonics):
            order = in_range(f'torque.harmonics[{i}].order', h[0], 0.0, 1000.0, low_open=True)
            amplitude = finite(f'torque.harmonics[{i}].amplitude', h[1])
            phase = finite(f'torque.harmonics[{i}].phase', h[2])
            self.harmonics.append((order, amplitude, phase))

    @classmethod
    def from_config(cls, config, field='torque'):
        """From ``{mean: N m, harmonics: [{order, amplitude, phase}, ...]}``."""
        if not isinstance(config, dict):
            raise InputError(field, 'must be a mapping with mean and harmonics')
        unknown = set(config) - {'mean', 'harmonics'}
        if unknown:
            raise InputError(f'{field}.{sorted(unknown)[0]}', 'unknown key (allowed: mean, harmonics)')
        harmonics = config.get('harmonics', [])
        if not isinstance(harmonics, list):
            raise InputError(f'{field}.harmonics', 'must be a list of {order, amplitude, phase}')
        rows = []
        for i, h in enumerate(harmonics):
            if not isinstance(h, dict) or set(h) - {'order', 'amplitude', 'phase'} or 'order' not in h \
                    or 'amplitude' not in h:
                raise InputError(f'{field}.harmonics[{i}]', 'must be {order, amplitude, phase (optional)}')
            rows.append((h['order'], h['amplitude'], h.get('phase', 0.0)))
        try:
            return cls(config.get('mean', 0.0), rows)
        except InputError as error:
            raise error.within('torque', field) from None

    def torque(self, angle, speed=0.0, load=1.0):
        """Torque (N m) at the crank angle ``angle`` (rad: a float, or an array)."""
        cos = math.cos if isinstance(angle, float) else np.cos
        total = self.mean
        for order, amplitude, phase in self.harmonics:
            total = total + amplitude * cos(order * angle + phase)
        return load * total

    def mean_torque(self, speed=0.0, load=1.0):
        return load * self.mean

    @property
    def period(self):
        """The torque's own period in crank angle (rad): 2 pi over the greatest common
        divisor of its orders (orders taken as fractions with denominators up to 1000)."""
        if not self.harmonics:
            return CYCLE
        fractions = [Fraction(order).limit_denominator(1000) for order, _, _ in self.harmonics]
        fundamental = reduce(_fraction_gcd, fractions)
        return 2.0 * math.pi / float(fundamental)


def _fraction_gcd(a, b):
    return Fraction(math.gcd(a.numerator * b.denominator, b.numerator * a.denominator),
                    a.denominator * b.denominator)


def harmonic_analysis(torque, max_order=12.0, points=4096):
    """Mean and order content of a torque over the four-stroke cycle: ``(mean, orders,
    amplitudes, phases)`` with the torque = mean + sum amplitude cos(order angle + phase).

    ``torque(angle)`` is vectorised in the crank angle (rad). The cycle of 4 pi holds two
    revolutions, so the orders are the multiples of 0.5 up to ``max_order``; ``points``
    uniform samples must exceed 4 ``max_order`` (no aliasing of the orders asked for)."""
    max_order = in_range('max_order', max_order, 0.5, 1e4)
    points = int(in_range('points', points, 4 * max_order + 1, 1e8))
    angle = np.arange(points) * (CYCLE / points)
    spectrum = np.fft.rfft(np.asarray(torque(angle), dtype=float)) / points
    bins = np.arange(1, int(2 * max_order) + 1)
    return (float(spectrum[0].real), bins / 2.0, 2.0 * np.abs(spectrum[bins]), np.angle(spectrum[bins]))
