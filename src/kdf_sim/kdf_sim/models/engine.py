"""Engine excitation: crank-angle resolved torque of the engine on the crankshaft.

Every engine model answers ``torque(angle, speed, load)`` (N m) with ``angle`` the crank
angle from the start of the four-stroke cycle (rad), ``speed`` in rad/s and ``load`` the
fraction of full load, and ``mean_torque(speed, load)``."""
import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from fractions import Fraction
from functools import reduce

import numpy as np

from kdf_sim.common.units import CYCLE, RPM
from kdf_sim.common.validation import InputError, in_range, positive, shown
from kdf_sim.models.pressure import AMBIENT, Cylinder, PressureModel
from kdf_sim.models.torque_map import GasTorqueMap

# Physical ranges of a harmonic torque: orders of an engine (their common period at most
# 2000 pi, which the period below needs), torques up to a large ship engine's, phases of a few
# hundred turns, up to 1000 harmonics.
ORDER = (1e-3, 1000.0)
TORQUE = 1e7  # N m, |mean| and |amplitude|
PHASE = 1e3  # rad, |phase|
MAX_HARMONICS = 1000


class HarmonicTorque:
    """A mean torque plus harmonics ``amplitude * cos(order * angle + phase)``, given at
    full load and scaled in proportion to the load."""

    def __init__(self, mean: float, harmonics: Iterable[Sequence[float]]):
        self.mean = in_range('torque.mean', mean, -TORQUE, TORQUE, 'N m')
        self.harmonics = []
        for i, h in enumerate(harmonics):
            if i >= MAX_HARMONICS:
                raise InputError('torque.harmonics', f'at most {MAX_HARMONICS} harmonics')
            order = in_range(f'torque.harmonics[{i}].order', h[0], *ORDER)
            amplitude = in_range(f'torque.harmonics[{i}].amplitude', h[1], -TORQUE, TORQUE,
                                 'N m')
            phase = in_range(f'torque.harmonics[{i}].phase', h[2], -PHASE, PHASE, 'rad')
            self.harmonics.append((order, amplitude, phase))

    @classmethod
    def from_config(cls, config: object, field: str = 'torque') -> 'HarmonicTorque':
        """From ``{mean: N m, harmonics: [{order, amplitude, phase}, ...]}``."""
        if not isinstance(config, dict):
            raise InputError(field, 'must be a mapping with mean and harmonics')
        unknown = [key for key in config if key not in ('mean', 'harmonics')]
        if unknown:
            raise InputError(f'{field}.{shown(unknown[0], quote=False)}',
                             'unknown key (allowed: mean, harmonics)')
        harmonics = config.get('harmonics', [])
        if not isinstance(harmonics, list):
            raise InputError(f'{field}.harmonics', 'must be a list of {order, amplitude, phase}')
        if len(harmonics) > MAX_HARMONICS:
            raise InputError(f'{field}.harmonics', f'must hold at most {MAX_HARMONICS} '
                                                   f'harmonics, got {len(harmonics)}')
        rows = []
        for i, h in enumerate(harmonics):
            if not isinstance(h, dict) or set(h) - {'order', 'amplitude', 'phase'} \
                    or 'order' not in h or 'amplitude' not in h:
                raise InputError(f'{field}.harmonics[{i}]',
                                 'must be {order, amplitude, phase (optional)}')
            rows.append((h['order'], h['amplitude'], h.get('phase', 0.0)))
        try:
            return cls(config.get('mean', 0.0), rows)
        except InputError as error:
            raise error.within('torque', field) from None

    def torque(self, angle: float | np.ndarray, speed: float = 0.0,
               load: float = 1.0) -> float | np.ndarray:
        """Torque (N m) at the crank angle ``angle`` (rad: a float, or an array); ``speed``
        (rad/s) does not enter."""
        cos = math.cos if isinstance(angle, float) else np.cos
        total = self.mean if isinstance(angle, float) else np.full(np.shape(angle), self.mean)
        for order, amplitude, phase in self.harmonics:
            total = total + amplitude * cos(order * angle + phase)
        return load * total

    def mean_torque(self, speed: float = 0.0, load: float = 1.0) -> float:
        """Mean torque (N m) at ``load``, the same at every ``speed`` (rad/s)."""
        return load * self.mean

    @property
    def period(self) -> float:
        """The torque's own period in crank angle (rad): 2 pi over the greatest common
        divisor of its orders (orders taken as fractions with denominators up to 1000)."""
        if not self.harmonics:
            return CYCLE
        fractions = [Fraction(order).limit_denominator(1000) for order, _, _ in self.harmonics]
        fundamental = reduce(_fraction_gcd, fractions)
        return 2.0 * math.pi / float(fundamental)


def _firing_angles(angles, z):
    """The firing angles (rad) of a z-cylinder engine: equal intervals unless given."""
    if angles is None:
        return [k * CYCLE / z for k in range(z)]
    angles = [in_range(f'engine.firing_angles[{k}]', a, 0.0, CYCLE, 'rad')
              for k, a in enumerate(angles)]
    if len(angles) != z:
        raise InputError('engine.firing_angles', f'needs one angle per cylinder ({z}), got '
                                                 f'{len(angles)}')
    if angles[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(angles)) \
            or angles[-1] >= CYCLE:
        raise InputError('engine.firing_angles', 'must start at 0 and increase within the '
                                                 'cycle (720 degrees)')
    return angles


def _fraction_gcd(a, b):
    return Fraction(math.gcd(a.numerator * b.denominator, b.numerator * a.denominator),
                    a.denominator * b.denominator)


def harmonic_analysis(torque: Callable[[np.ndarray], np.ndarray], max_order: float = 12.0,
                      points: int = 4096) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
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
    return (float(spectrum[0].real), bins / 2.0, 2.0 * np.abs(spectrum[bins]),
            np.angle(spectrum[bins]))


class SliderCrankEngine:
    """In-line four-stroke engine: per cylinder the gas torque ``(p - p_crankcase) A x'``
    and the torque of the oscillating masses ``-m x' x'' omega^2`` (at the crank speed
    ``omega``; ``x`` the piston travel, ``'`` derivatives by the cylinder's crank angle),
    the cylinders phased by the firing order, at equal intervals of ``4 pi / z`` unless
    ``firing_angles`` (rad, one per firing in the order, the first 0, increasing within the
    cycle) says otherwise.

    ``pressure`` is a model of ``kdf_sim.models.pressure``, or a ``GasTorqueMap`` (the gas
    torque of all cylinders together, from a simulation or a test bed); ``full_load``
    ((speed in rpm, ...), (torque in N m, ...)) the mean torque at full load over speed, to
    which a single-zone pressure model is calibrated. ``rotating_mass`` (kg per cylinder, at
    the crank radius: big end, crank pin) is a constant inertia ``m r^2`` per throw."""

    def __init__(self, name: str, cylinder: Cylinder, firing_order: Sequence[int],
                 pressure: 'PressureModel | GasTorqueMap',
                 full_load: tuple[Sequence[float], Sequence[float]] | None = None,
                 crankcase: float = AMBIENT, firing_angles: Sequence[float] | None = None,
                 rotating_mass: float = 0.0):
        self.name = name
        self.cylinder = cylinder
        z = len(firing_order)
        if sorted(firing_order) != list(range(1, z + 1)) or firing_order[0] != 1:
            raise InputError('engine.firing_order',
                             f'must start with 1 and name each of cylinders 1..{z} once, '
                             f'got {list(firing_order)}')
        self.firing_order = tuple(firing_order)
        self.firing_angles = _firing_angles(firing_angles, z)
        # Angle of each cylinder's firing TDC in the cycle, by cylinder number 1..z.
        self.offsets = np.array([self.firing_angles[self.firing_order.index(n)]
                                 for n in range(1, z + 1)])
        self.pressure_model = pressure
        self.crankcase = positive('engine.crankcase', crankcase, 'Pa')
        self.rotating_mass = in_range('engine.rotating_mass', rotating_mass, 0.0, 1000.0, 'kg')
        self.full_load = None
        if full_load is not None:
            speeds, torques = (np.asarray(v, dtype=float) for v in full_load)
            if speeds.size < 1 or speeds.shape != torques.shape or np.any(np.diff(speeds) <= 0):
                raise InputError('engine.full_load',
                                 'needs increasing speeds (rpm) and as many torques (N m)')
            self.full_load = (speeds * RPM, torques)
            if hasattr(pressure, 'calibrate'):
                pressure.calibrate(self._mean_torque_with_heat, self.full_load_torque)

    @property
    def cylinders(self) -> int:
        """Number of cylinders."""
        return len(self.firing_order)

    @property
    def main_order(self) -> float:
        """z / 2: the lowest order in which identical cylinders add up."""
        return self.cylinders / 2

    def full_load_torque(self, speed: float) -> float:
        """Mean torque at full load (N m) at ``speed`` (rad/s), held beyond the curve's ends."""
        speeds, torques = self.full_load
        return float(np.interp(speed, speeds, torques))

    def cylinder_angles(self, angle: float | np.ndarray) -> np.ndarray:
        """Each cylinder's angle from its firing TDC (rad): array (cylinders, len(angle))."""
        return np.mod(np.atleast_1d(angle)[None, :] - self.offsets[:, None], CYCLE)

    @property
    def mass_inertias(self) -> tuple[float, float]:
        """Per cylinder: the mean of the oscillating masses' variable inertia ``m x'^2`` and
        the rotating masses' ``m r^2`` (kg m^2), what a throw's total mean inertia holds."""
        c = self.cylinder
        _, dx, _ = c.stroke(np.linspace(0.0, 2 * math.pi, 4096, endpoint=False))
        return (float(np.mean(c.oscillating_mass * dx * dx)),
                self.rotating_mass * c.crank_radius ** 2)

    @property
    def per_cylinder(self) -> bool:
        """True if the gas torque is known per cylinder (a pressure model), False for a gas
        torque map of all cylinders together."""
        return not isinstance(self.pressure_model, GasTorqueMap)

    def gas_torques(self, angle: float | np.ndarray, speed: float, load: float) -> np.ndarray:
        """Gas torque of each cylinder (N m), array (cylinders, len(angle)); for a gas
        torque map, one row: all cylinders together."""
        if not self.per_cylinder:
            return np.atleast_2d(self.pressure_model.torque(np.atleast_1d(angle), speed, load))
        alpha = self.cylinder_angles(angle)
        _, dx, _ = self.cylinder.stroke(alpha)
        p = self.pressure_model.pressure(alpha, speed, load)
        return (p - self.crankcase) * self.cylinder.area * dx

    def mass_torques(self, angle: float | np.ndarray, speed: float) -> np.ndarray:
        """Torque of the oscillating masses of each cylinder at constant speed (N m)."""
        _, dx, ddx = self.cylinder.stroke(self.cylinder_angles(angle))
        return -self.cylinder.oscillating_mass * dx * ddx * speed ** 2

    def cylinder_torques(self, angle: float | np.ndarray, speed: float, load: float) -> np.ndarray:
        """Gas and mass torque of each cylinder (N m), array (cylinders, len(angle))."""
        return self.gas_torques(angle, speed, load) + self.mass_torques(angle, speed)

    def torque(self, angle: float | np.ndarray, speed: float,
               load: float = 1.0) -> float | np.ndarray:
        """Total engine torque on the crankshaft (N m); a float for a float ``angle``."""
        total = (self.gas_torques(angle, speed, load).sum(axis=0)
                 + self.mass_torques(angle, speed).sum(axis=0))
        return float(total[0]) if np.ndim(angle) == 0 else total

    def mean_torque(self, speed: float, load: float = 1.0) -> float:
        """Mean torque over the cycle (N m): the indicated work of the cylinders per 4 pi.
        The pressure is c1 shape1 + c2 shape2 on the model's grid, so the mean is
        ``c1 M1 + c2 M2 + M0`` with the shapes' mean torques, computed once."""
        if not self.per_cylinder:
            return self.pressure_model.mean_torque(speed, load)
        if not hasattr(self, '_mean_parts'):
            model = self.pressure_model
            _, dx, _ = self.cylinder.stroke(model.alpha)
            lever = self.cylinder.area * dx * self.cylinders
            self._mean_parts = np.array([np.mean(shape * lever) for shape in model.shapes]
                                        + [np.mean(-self.crankcase * lever)])
        return float(self._mean_parts @ (*self.pressure_model.coefficients(speed, load), 1.0))

    def excitation_tables(self, alpha: np.ndarray, per_cylinder: bool) -> list[np.ndarray]:
        """The gas torque as rows over the cycle angle ``alpha`` (rad) that the excitation's
        coefficients (``excitation_coefficients``) combine: per cylinder (each over its own
        angle from its firing TDC) or, for all cylinders together, over the engine's angle."""
        if not self.per_cylinder:
            if per_cylinder:
                raise InputError('engine.torque', 'a gas torque map acts on the crankshaft as '
                                                  'a whole: it needs a rigid crankshaft')
            return list(self.pressure_model.tables_at(alpha))
        c, model = self.cylinder, self.pressure_model
        rows = [*model.shapes, np.full_like(model.alpha, -self.crankcase)]
        if per_cylinder:
            lever = c.area * c.stroke(model.alpha)[1]
            return [row * lever for row in rows]
        # Summed over cylinders, each shifted by its firing angle (evaluated exactly, not
        # shifted tables).
        angles = self.cylinder_angles(alpha)
        return [np.sum(np.interp(angles, model.alpha, row, period=CYCLE) * c.area
                       * c.stroke(angles)[1], axis=0) for row in rows]

    def excitation_coefficients(self, speed: float, load: float) -> list[float]:
        """The factors on ``excitation_tables``'s rows at ``speed`` (rad/s) and ``load``."""
        if not self.per_cylinder:
            return list(self.pressure_model.coefficients(speed, load))
        return [*self.pressure_model.coefficients(speed, load), 1.0]

    def _mean_torque_with_heat(self, speed, load, heat):
        """Mean torque for a given heat release per cycle and cylinder (J), for calibration."""
        model = self.pressure_model
        alpha = model.alpha
        _, dx, _ = self.cylinder.stroke(alpha)
        p = model.pressure_with_heat(alpha, speed, load, heat)
        return float(np.mean((p - self.crankcase) * self.cylinder.area * dx) * self.cylinders)
