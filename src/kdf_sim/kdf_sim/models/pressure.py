"""Cylinder pressure over the four-stroke cycle of one cylinder.

The cylinder angle ``alpha`` (rad) is counted from top dead centre at the start of the power
stroke (firing TDC), over [0, 4 pi). Pressures are absolute, in Pa. Every model answers
``pressure(alpha, speed, load)`` (vectorised in ``alpha``)."""
import csv
import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError, finite, in_range, positive
from kdf_sim.models.operating_grid import check_axis, grid_weights

AMBIENT = 1.0e5  # Pa
GRID = 2880  # points over the cycle for tabulated pressures (0.25 degree)


@dataclass(frozen=True)
class Cylinder:
    """Slider-crank geometry of one cylinder (m): bore, crank radius r, rod length l;
    compression ratio; oscillating mass (kg: piston, pin, rings, share of the rod)."""
    bore: float
    crank_radius: float
    rod_length: float
    compression_ratio: float
    oscillating_mass: float

    def __post_init__(self):
        positive('cylinder.bore', self.bore, 'm')
        positive('cylinder.crank_radius', self.crank_radius, 'm')
        in_range('cylinder.rod_length', self.rod_length, self.crank_radius, math.inf, 'm',
                 low_open=True)
        in_range('cylinder.compression_ratio', self.compression_ratio, 1.0, 40.0, low_open=True)
        in_range('cylinder.oscillating_mass', self.oscillating_mass, 0.0, 1000.0, 'kg')

    @property
    def area(self) -> float:
        """Piston area (m^2)."""
        return math.pi * self.bore ** 2 / 4

    @property
    def displacement(self) -> float:
        """Swept volume (m^3)."""
        return self.area * 2 * self.crank_radius

    def stroke(self, alpha: float | np.ndarray) -> tuple[float | np.ndarray, float | np.ndarray,
                                                         float | np.ndarray]:
        """Piston travel from TDC x, and its first and second derivatives by alpha (m)."""
        r, lam = self.crank_radius, self.crank_radius / self.rod_length
        s, c = np.sin(alpha), np.cos(alpha)
        q = np.sqrt(1 - (lam * s) ** 2)
        x = r * (1 - c) + self.rod_length * (1 - q)
        dx = r * (s + lam * s * c / q)
        ddx = r * (c + lam * (c * c - s * s) / q + lam ** 3 * (s * c) ** 2 / q ** 3)
        return x, dx, ddx

    def volume(self, alpha: float | np.ndarray) -> tuple[float | np.ndarray, float | np.ndarray]:
        """Cylinder volume (m^3) and its derivative by alpha."""
        x, dx, _ = self.stroke(alpha)
        clearance = self.displacement / (self.compression_ratio - 1)
        return clearance + self.area * x, self.area * dx


@dataclass(frozen=True)
class Wiebe:
    """Heat release: burned fraction 1 - exp(-a ((alpha - start) / duration)^(m + 1)),
    angles in rad from firing TDC."""
    start: float
    duration: float
    a: float = 5.0
    m: float = 2.0

    def rate(self, alpha: float | np.ndarray) -> float | np.ndarray:
        """d(burned fraction)/d(alpha) (1/rad)."""
        y = np.clip((np.asarray(alpha) - self.start) / self.duration, 0.0, None)
        return (self.a * (self.m + 1) / self.duration * y ** self.m
                * np.exp(-self.a * y ** (self.m + 1)))

    def fraction(self, alpha: float | np.ndarray) -> float | np.ndarray:
        """Burned fraction (0 .. 1)."""
        y = np.clip((np.asarray(alpha) - self.start) / self.duration, 0.0, None)
        return 1 - np.exp(-self.a * y ** (self.m + 1))


class SingleZonePressure:
    """Single-zone model: polytropic compression and expansion (exponent ``polytropic``)
    with Wiebe heat release between intake valve closing and exhaust valve opening;
    intake pressure during the intake stroke, exhaust pressure during the exhaust stroke,
    a linear blow-down between exhaust valve opening and bottom dead centre.

    Intake pressure ``idle_intake + load (full_intake(speed) - idle_intake)``, the full-load
    intake (boost) rising linearly to ``boost`` above ambient at ``boost_speed``. The heat
    released per cycle scales with load and is calibrated at each speed so that the mean
    engine torque is ``load * full_load_torque(speed)`` (``calibrate``). The pressure is linear in
    the intake pressure and the heat released, so it is the sum of two tabulated shapes."""

    def __init__(self, cylinder: Cylinder, wiebe: Wiebe, polytropic: float = 1.33,
                 intake_closing: float = -150 * math.pi / 180,
                 exhaust_opening: float = 130 * math.pi / 180, idle_intake: float = AMBIENT,
                 boost: float = 1.0e5, boost_speed: float = 200.0, exhaust_ratio: float = 1.0):
        self.cylinder = cylinder
        self.wiebe = wiebe
        self.polytropic = in_range('pressure.polytropic', polytropic, 1.0, 1.7, low_open=True)
        self.intake_closing = in_range('pressure.intake_closing', intake_closing, -math.pi, 0.0,
                                       'rad')
        self.exhaust_opening = in_range('pressure.exhaust_opening', exhaust_opening, 0.0, math.pi,
                                        'rad')
        self.idle_intake = positive('pressure.idle_intake', idle_intake, 'Pa')
        self.boost = in_range('pressure.boost', boost, 0.0, 1e7, 'Pa')
        self.boost_speed = positive('pressure.boost_speed', boost_speed, 'rad/s')
        self.exhaust_ratio = positive('pressure.exhaust_ratio', exhaust_ratio)
        self.alpha = np.linspace(0.0, CYCLE, GRID, endpoint=False)
        self.motored, self.heat = self._shapes()
        # Set by calibrate: (speeds in rad/s, J per cycle at full load); arrays, so that an
        # engine pickles (the batch commands send it to their worker processes).
        self.heat_table = None

    def intake(self, speed: float, load: float) -> float:
        """Intake pressure (Pa) at ``speed`` (rad/s) and ``load``."""
        full = AMBIENT + self.boost * min(1.0, max(speed, 0.0) / self.boost_speed)
        return self.idle_intake + load * (full - self.idle_intake)

    def _shapes(self):
        """Pressure over the cycle for a unit intake pressure without combustion, and for
        no intake pressure and 1 J released (Pa per Pa, Pa per J)."""
        c, kappa = self.cylinder, self.polytropic
        closed_from, closed_to = self.intake_closing, self.exhaust_opening

        def rhs(alpha: float, p: np.ndarray) -> list[float]:
            v, dv = c.volume(alpha)
            return [-kappa * p[0] / v * dv + (kappa - 1) / v * self.wiebe.rate(alpha),
                    -kappa * p[1] / v * dv]

        # Both solutions at once: [heat, motored] with initial values [0, 1]; the last
        # evaluation point is the exhaust valve opening, where the blow-down starts.
        alpha = self.alpha
        wrapped = np.where(alpha >= CYCLE + closed_from, alpha - CYCLE, alpha)
        closed = (wrapped >= closed_from) & (wrapped < closed_to)
        order = np.argsort(wrapped[closed])
        points = np.append(wrapped[closed][order], closed_to)
        solution = solve_ivp(rhs, (closed_from, closed_to), [0.0, 1.0], t_eval=points, rtol=1e-10,
                             atol=1e-12, method='DOP853')
        heat, motored = np.zeros_like(alpha), np.zeros_like(alpha)
        index = np.flatnonzero(closed)[order]
        heat[index], motored[index] = solution.y[0, :-1], solution.y[1, :-1]
        end_heat, end_motored = solution.y[:, -1]
        # Gas exchange: blow-down to the exhaust pressure at BDC, exhaust stroke, intake stroke.
        blowdown = (alpha >= closed_to) & (alpha <= math.pi)
        w = (alpha[blowdown] - closed_to) / (math.pi - closed_to)
        heat[blowdown] = (1 - w) * end_heat
        motored[blowdown] = (1 - w) * end_motored + w * self.exhaust_ratio
        motored[(alpha > math.pi) & (alpha <= 2 * math.pi)] = self.exhaust_ratio
        motored[(alpha > 2 * math.pi) & ~closed] = 1.0
        return motored, heat

    def calibrate(self, torque_of_heat: Callable[[float, float, float], float],
                  full_load_torque: Callable[[float], float]) -> None:
        """Sets the heat released so that the mean torque follows the full-load curve.
        ``torque_of_heat(speed, load, heat)`` is the engine's mean torque, affine in heat.
        Tabulated over speed (every 50 rpm up to 10000 rpm), interpolated in between."""
        speeds = np.linspace(0.0, 10000 * 2 * math.pi / 60, 201)
        heats = np.array([_heat_for(torque_of_heat, w, full_load_torque(w)) for w in speeds])
        self.heat_table = (speeds, heats)

    @property
    def shapes(self) -> tuple[np.ndarray, np.ndarray]:
        """The two tabulated pressure shapes over ``alpha``: p = c1 shape1 + c2 shape2."""
        return self.motored, self.heat

    def coefficients(self, speed: float, load: float) -> tuple[float, float]:
        """(c1, c2) of the pressure at ``speed`` (rad/s) and ``load``: intake pressure (Pa)
        and heat released per cycle (J)."""
        heat = load * float(np.interp(speed, *self.heat_table)) if self.heat_table else 0.0
        return self.intake(speed, load), heat

    def pressure(self, alpha: float | np.ndarray, speed: float,
                 load: float) -> float | np.ndarray:
        """Pressure (Pa) at the cylinder angle ``alpha`` (rad), ``speed`` (rad/s) and ``load``."""
        return self.pressure_with_heat(alpha, speed, load, self.coefficients(speed, load)[1])

    def pressure_with_heat(self, alpha: float | np.ndarray, speed: float, load: float,
                           heat: float) -> float | np.ndarray:
        """Pressure (Pa) with ``heat`` (J per cycle) released instead of the calibrated heat."""
        shape = self.intake(speed, load) * self.motored + heat * self.heat
        return _periodic_interp(alpha, self.alpha, shape)


def _heat_for(torque_of_heat, speed, target):
    """Heat (J per cycle and cylinder) at full load giving the mean torque ``target``; the
    mean torque is affine in the heat, so two evaluations give it. Never negative."""
    base = torque_of_heat(speed, 1.0, 0.0)
    slope = torque_of_heat(speed, 1.0, 1.0) - base
    return max(0.0, (target - base) / slope)


class MeasuredPressure:
    """A measured pressure trace over the cycle (angle, absolute pressure), linearly
    interpolated and periodic. Over speed, scaled by a peak-pressure curve if given
    (peak(speed) / peak of the trace: all the data allows). Below full load, the pressure
    above the polytropic compression line is scaled by the load: the compression
    pressure of the trace is kept, the combustion part shrinks."""

    def __init__(self, cylinder: Cylinder, angle: ArrayLike, pressure: ArrayLike,
                 peak_speed: ArrayLike | None = None, peak_pressure: ArrayLike | None = None,
                 polytropic: float = 1.35):
        angle = np.asarray(angle, dtype=float)
        pressure = np.asarray(pressure, dtype=float)
        if angle.size < 8 or angle.shape != pressure.shape:
            raise InputError('pressure.trace', 'needs at least 8 (angle, pressure) pairs')
        if np.any(np.diff(angle) <= 0) or angle[-1] - angle[0] > CYCLE + 1e-9:
            raise InputError('pressure.trace',
                             'angles must increase within one cycle of 720 degrees')
        if np.any(~np.isfinite(pressure)) or np.any(pressure <= 0):
            raise InputError('pressure.trace', 'pressures must be finite and > 0 (absolute)')
        self.cylinder = cylinder
        self.alpha = np.linspace(0.0, CYCLE, GRID, endpoint=False)
        full = _periodic_interp(self.alpha, np.mod(angle, CYCLE), pressure)
        self.trace_peak = float(full.max())
        # Polytropic compression line through the trace 60 degrees before firing TDC, on the
        # closed part of the cycle (from 120 degrees before to 120 degrees after TDC).
        kappa = in_range('pressure.polytropic', polytropic, 1.0, 1.7, low_open=True)
        v, _ = cylinder.volume(self.alpha)
        reference = CYCLE - math.pi / 3
        p_ref = float(_periodic_interp(reference, self.alpha, full))
        v_ref = float(cylinder.volume(reference)[0])
        compression = p_ref * (v_ref / v) ** kappa
        wrapped = np.where(self.alpha > 2 * math.pi, self.alpha - CYCLE, self.alpha)
        closed = np.abs(wrapped) <= 2 * math.pi / 3
        self.base = np.where(closed, np.minimum(compression, full), full)
        self.combustion = full - self.base
        if peak_speed is not None:
            order = np.argsort(peak_speed)
            self.peak_speed = np.asarray(peak_speed, dtype=float)[order]
            self.peak_pressure = np.asarray(peak_pressure, dtype=float)[order]
        else:
            self.peak_speed = self.peak_pressure = None

    def speed_scale(self, speed: float) -> float:
        """Factor on the trace at ``speed`` (rad/s): peak pressure over the trace's peak."""
        if self.peak_speed is None:
            return 1.0
        return float(np.interp(speed, self.peak_speed, self.peak_pressure)) / self.trace_peak

    @property
    def shapes(self) -> tuple[np.ndarray, np.ndarray]:
        """The two tabulated pressure shapes over ``alpha``: p = c1 shape1 + c2 shape2."""
        return self.base, self.combustion

    def coefficients(self, speed: float, load: float) -> tuple[float, float]:
        """(c1, c2) of the pressure at ``speed`` (rad/s) and ``load``: factors on the
        compression and on the combustion part of the trace."""
        scale = self.speed_scale(speed)
        return scale, scale * load

    def pressure(self, alpha: float | np.ndarray, speed: float,
                 load: float) -> float | np.ndarray:
        """Pressure (Pa) at the cylinder angle ``alpha`` (rad), ``speed`` (rad/s) and ``load``."""
        c1, c2 = self.coefficients(speed, load)
        return _periodic_interp(alpha, self.alpha, c1 * self.base + c2 * self.combustion)


class MeasuredPressureMap:
    """Measured traces at operating points (speed x load), one per point: at each point the
    trace, between them interpolated bilinearly (held at the grid's edges). The pressure is
    linear in the points' traces, which are the model's shapes; the coefficients are the
    interpolation weights."""

    def __init__(self, cylinder: Cylinder, speeds: ArrayLike, loads: ArrayLike,
                 traces: list[list[tuple[np.ndarray, np.ndarray]]]):
        self.cylinder = cylinder
        self.speeds = check_axis('pressure.traces.speed', speeds, 0.0, 1e4, 'rad/s')
        self.loads = check_axis('pressure.traces.load', loads, 0.0, 1.0, '')
        self.alpha = np.linspace(0.0, CYCLE, GRID, endpoint=False)
        shapes = []
        for row in traces:
            for angle, pressure in row:
                if np.any(~np.isfinite(pressure)) or np.any(pressure <= 0):
                    raise InputError('pressure.traces',
                                     'pressures must be finite and > 0 (absolute)')
                shapes.append(_periodic_interp(self.alpha, np.mod(angle, CYCLE), pressure))
        if len(shapes) != self.speeds.size * self.loads.size:
            raise InputError('pressure.traces', f'needs one trace per point of the '
                                                f'{self.speeds.size} x {self.loads.size} grid')
        self.shapes = tuple(shapes)

    def coefficients(self, speed: float, load: float) -> np.ndarray:
        """The weights of the points' traces at ``speed`` (rad/s) and ``load``."""
        return grid_weights(self.speeds, self.loads, speed, load)

    def pressure(self, alpha: float | np.ndarray, speed: float,
                 load: float) -> float | np.ndarray:
        """Pressure (Pa) at the cylinder angle ``alpha`` (rad), ``speed`` (rad/s) and ``load``."""
        shape = self.coefficients(speed, load) @ np.array(self.shapes)
        return _periodic_interp(alpha, self.alpha, shape)


# What an engine takes as its cylinder pressure.
PressureModel = SingleZonePressure | MeasuredPressure | MeasuredPressureMap


def read_trace(path: str | os.PathLike, angle_unit: str = 'deg', pressure_unit: str = 'MPa',
               tdc: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(angle in rad from firing TDC, absolute pressure in Pa) from a CSV file of
    ``angle; pressure`` rows (comma or semicolon). ``tdc`` is the firing TDC in the file's
    angle unit."""
    angle_scale = {'deg': math.pi / 180, 'rad': 1.0}
    pressure_scale = {'Pa': 1.0, 'kPa': 1e3, 'bar': 1e5, 'MPa': 1e6}
    if angle_unit not in angle_scale:
        raise InputError('angle_unit', f'{angle_unit!r} is not one of {sorted(angle_scale)}')
    if pressure_unit not in pressure_scale:
        raise InputError('pressure_unit',
                         f'{pressure_unit!r} is not one of {sorted(pressure_scale)}')
    rows = read_pairs(path)
    angle = np.mod((np.array([a for a, _ in rows]) - finite('tdc', tdc)) * angle_scale[angle_unit],
                   CYCLE)
    pressure = np.array([p for _, p in rows]) * pressure_scale[pressure_unit]
    # A trace over a closed cycle names its first angle twice (0 and 720 degrees): keep one.
    angle, first = np.unique(np.round(angle, 12), return_index=True)
    return angle, pressure[first]


def read_pairs(path: str | os.PathLike) -> list[tuple[float, float]]:
    """Rows of two numbers from a CSV file (',' or ';'); InputError naming the line."""
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
    except OSError as error:
        raise InputError(str(path), f'cannot read: {error.strerror}') from None
    delimiter = ';' if ';' in text else ','
    rows = []
    for number, row in enumerate(csv.reader(text.splitlines(), delimiter=delimiter), start=1):
        if not row or not ''.join(row).strip() or row[0].lstrip().startswith('#'):
            continue
        try:
            a, b = (float(v) for v in row[:2])
        except ValueError:
            if number == 1:
                continue  # a header line
            raise InputError(f'{path}:{number}', f'expected two numbers, got {row!r}') from None
        rows.append((a, b))
    return rows


def _periodic_interp(alpha, grid, values):
    """Linear interpolation of cycle-periodic tabulated values at ``alpha`` (any range)."""
    return np.interp(np.mod(alpha, CYCLE), grid, values, period=CYCLE)
