"""The ``engine`` section of a project file: an in-line four-stroke engine, its geometry and
masses, and its gas excitation as one of a pressure model (single-zone, a measured trace,
measured traces per operating point) or a gas torque model (harmonics or traces per
operating point). Angles in degrees where the field's name says so (``_deg``), speeds in rpm
(``_rpm``); everything else SI."""
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from kdf_sim.common.validation import InputError
from kdf_sim.project.quantities import Section, count, quantity, tagged

tagged('single_zone', 'measured', 'measured_map', 'harmonics', 'torque_map')

SPEED_RPM = quantity(1.0, 20000.0, 'rpm', 'engine speed')
LOAD = quantity(0.0, 1.0, '', 'fraction of full load')
TORQUE = quantity(-1e5, 1e5, 'N m')
PRESSURE_UNITS = Literal['Pa', 'kPa', 'bar', 'MPa']


def _same_length(model: Section, first: str, second: str) -> None:
    a, b = getattr(model, first), getattr(model, second)
    if len(a) != len(b):
        raise InputError(second, f'needs as many values as {first} ({len(a)}), got {len(b)}')


def _increasing(values: list[float], field: str = '') -> list[float]:
    for k in range(1, len(values)):
        if values[k] <= values[k - 1]:
            raise InputError(f'{field}[{k}]', f'must be greater than the value before it '
                                              f'({values[k - 1]:g}): values increase')
    return values


class Wiebe(Section):
    """Heat release: burned fraction 1 - exp(-a ((angle - start) / duration)^(m + 1))."""
    start_deg: quantity(-90.0, 90.0, 'deg', 'start of combustion from firing TDC')
    duration_deg: quantity(1.0, 180.0, 'deg', 'combustion duration')
    a: quantity(0.1, 50.0, '', 'efficiency parameter', default=5.0)
    m: quantity(0.0, 10.0, '', 'shape parameter', default=2.0)


class FullLoad(Section):
    """Mean torque at full load over speed."""
    speed_rpm: Annotated[list[SPEED_RPM], Field(min_length=1, max_length=200)]
    torque: Annotated[list[TORQUE], Field(min_length=1, max_length=200)]

    @model_validator(mode='after')
    def _check(self):
        _increasing(self.speed_rpm, 'speed_rpm')
        _same_length(self, 'speed_rpm', 'torque')
        return self


class SingleZone(Section):
    """The single-zone model: polytropic compression and expansion, Wiebe heat release
    calibrated to the full-load torque curve, intake pressure rising with the boost."""
    model: Literal['single_zone']
    wiebe: Wiebe
    polytropic: quantity(1.0, 1.7, '', 'polytropic exponent', low_open=True, default=1.33)
    intake_closing_deg: quantity(-180.0, 0.0, 'deg', 'intake valve closing from firing TDC',
                                 default=-150.0)
    exhaust_opening_deg: quantity(0.0, 180.0, 'deg', 'exhaust valve opening from firing TDC',
                                  default=130.0)
    idle_intake: quantity(1e3, 1e7, 'Pa', 'intake pressure at no load', default=1.0e5)
    boost: quantity(0.0, 1e7, 'Pa', 'full-load intake pressure above ambient', default=1.0e5)
    boost_speed_rpm: quantity(1.0, 20000.0, 'rpm', 'speed where the full boost is reached',
                              default=1900.0)
    exhaust_ratio: quantity(0.1, 10.0, '', 'exhaust over ambient pressure', default=1.0)
    full_load: FullLoad


class TraceFile(Section):
    """A CSV file of (angle, pressure) rows, relative to the project file."""
    file: Annotated[str, Field(min_length=1, description='CSV path, relative to the project')]
    angle_unit: Literal['deg', 'rad'] = 'deg'
    pressure_unit: PRESSURE_UNITS = 'bar'
    firing_tdc: quantity(-1e4, 1e4, '', "angle of firing TDC in the file's angle unit",
                         default=0.0)


class PeakPressure(Section):
    """Peak pressure over speed, inline (``speed_rpm``, ``pressure`` in Pa) or from a CSV of
    (rpm, pressure in ``pressure_unit``) rows."""
    file: str | None = None
    pressure_unit: PRESSURE_UNITS = 'Pa'
    speed_rpm: list[SPEED_RPM] | None = None
    pressure: list[quantity(1e4, 1e9, 'Pa')] | None = None

    @model_validator(mode='after')
    def _check(self):
        if (self.file is None) == (self.speed_rpm is None):
            raise InputError('file', 'give either file or speed_rpm with pressure')
        if self.speed_rpm is not None:
            if self.pressure is None:
                raise InputError('pressure', 'is required with speed_rpm')
            _same_length(self, 'speed_rpm', 'pressure')
        elif self.pressure is not None:
            raise InputError('pressure', 'comes from the file: give one of the two')
        return self


class Measured(Section):
    """A measured trace over the cycle, scaled over speed by a peak-pressure curve if given;
    below full load the combustion part scales with the load."""
    model: Literal['measured']
    trace: TraceFile
    peak_pressure: PeakPressure | None = None
    polytropic: quantity(1.0, 1.7, '', 'exponent of the compression line', low_open=True,
                         default=1.35)


class PointFile(Section):
    """A trace at one operating point."""
    speed_rpm: SPEED_RPM
    load: LOAD
    file: Annotated[str, Field(min_length=1, description='CSV path, relative to the project')]


def _grid_points(points: list[PointFile]) -> tuple[list[float], list[float]]:
    """The speed and load axes of points that must fill a full grid, each point once."""
    speeds = sorted({p.speed_rpm for p in points})
    loads = sorted({p.load for p in points})
    seen = set()
    for k, p in enumerate(points):
        if (p.speed_rpm, p.load) in seen:
            raise InputError(f'traces[{k}]', f'a second trace at {p.speed_rpm:g} rpm, load '
                                             f'{p.load:g}')
        seen.add((p.speed_rpm, p.load))
    if len(seen) != len(speeds) * len(loads):
        raise InputError('traces', f'must fill the grid of their {len(speeds)} speeds x '
                                   f'{len(loads)} loads ({len(speeds) * len(loads)} traces), got '
                                   f'{len(seen)}')
    return speeds, loads


class PointTraces(Section):
    """Traces at the points of a speed x load grid, each point once, filling the grid."""
    angle_unit: Literal['deg', 'rad'] = 'deg'
    firing_tdc: quantity(-1e4, 1e4, '', "angle of firing TDC (of cylinder 1, for torque) in "
                                        "the files' angle unit", default=0.0)
    traces: Annotated[list[PointFile], Field(min_length=1, max_length=2000)]

    @model_validator(mode='after')
    def _check(self):
        _grid_points(self.traces)
        return self


class MeasuredMap(PointTraces):
    """Measured traces at the points of a speed x load grid, interpolated between them."""
    model: Literal['measured_map']
    pressure_unit: PRESSURE_UNITS = 'bar'


class Order(Section):
    """One order of the gas torque: amplitude (N m) and phase (rad) at each grid point, one
    row per speed."""
    order: quantity(0.0, 100.0, '', 'order of the crank speed', low_open=True)
    amplitude: list[list[quantity(0.0, 1e5, 'N m')]]
    phase: list[list[quantity(-1e3, 1e3, 'rad')]]


class Harmonics(Section):
    """The gas torque of all cylinders as mean and harmonics at the points of a speed x load
    grid: ``mean_torque[i][j]`` at ``speed_rpm[i]``, ``load[j]``, each order's amplitude and
    phase likewise; ``torque = mean + sum amplitude cos(order angle + phase)``, the angle
    from cylinder 1's firing TDC."""
    model: Literal['harmonics']
    speed_rpm: Annotated[list[SPEED_RPM], Field(min_length=1, max_length=200)]
    load: Annotated[list[LOAD], Field(min_length=1, max_length=50)]
    mean_torque: list[list[TORQUE]]
    orders: Annotated[list[Order], Field(max_length=200)]

    @model_validator(mode='after')
    def _check(self):
        _increasing(self.speed_rpm, 'speed_rpm')
        _increasing(self.load, 'load')
        shape = (len(self.speed_rpm), len(self.load))
        grids = [('mean_torque', self.mean_torque)]
        grids += [(f'orders[{k}].{name}', getattr(o, name)) for k, o in enumerate(self.orders)
                  for name in ('amplitude', 'phase')]
        for name, grid in grids:
            if len(grid) != shape[0] or any(len(row) != shape[1] for row in grid):
                raise InputError(name, f'must be {shape[0]} rows (speeds) of {shape[1]} values '
                                       '(loads)')
        return self


class TorqueMap(PointTraces):
    """Traces of the gas torque of all cylinders over crank angle (CSV rows: angle, torque in
    N m) at the points of a speed x load grid."""
    model: Literal['torque_map']


Pressure = Annotated[SingleZone | Measured | MeasuredMap, Field(discriminator='model')]
GasTorque = Annotated[Harmonics | TorqueMap, Field(discriminator='model')]


class Engine(Section):
    """An in-line four-stroke engine."""
    name: Annotated[str, Field(min_length=1, max_length=100)] = 'engine'
    firing_order: Annotated[list[count(1, 24)], Field(min_length=1, max_length=24)]
    firing_angles_deg: list[quantity(0.0, 720.0, 'deg')] | None = None
    bore: quantity(0.01, 1.0, 'm', 'cylinder bore')
    stroke: quantity(0.01, 2.0, 'm', 'piston stroke (twice the crank radius)')
    rod_length: quantity(0.02, 5.0, 'm', 'connecting rod, centre to centre')
    compression_ratio: quantity(1.0, 40.0, '', low_open=True)
    oscillating_mass: quantity(0.0, 1000.0, 'kg', 'piston, pin, rings, share of the rod, per '
                                                   'cylinder')
    rotating_mass: quantity(0.0, 1000.0, 'kg', 'big end share of the rod, per cylinder, at the '
                                                'crank radius', default=0.0)
    crankcase_pressure: quantity(1e4, 1e6, 'Pa', default=1.0e5)
    pressure: Pressure | None = None
    torque: GasTorque | None = None

    @field_validator('firing_order')
    @classmethod
    def _permutation(cls, order):
        z = len(order)
        if order[0] != 1:
            raise InputError('[0]', f'must be 1: the firing order starts with cylinder 1, got '
                                    f'{order[0]}')
        seen = set()
        for k, n in enumerate(order):
            if n > z or n in seen:
                wrong = 'is named twice' if n in seen else 'is no cylinder'
                raise InputError(f'[{k}]', f'{n} {wrong}: the order must name each of '
                                           f'cylinders 1..{z} once')
            seen.add(n)
        return order

    @model_validator(mode='after')
    def _check(self):
        if (self.pressure is None) == (self.torque is None):
            raise InputError('pressure', 'give either pressure (a pressure model) or torque '
                                         '(a gas torque model), one of the two')
        if self.firing_angles_deg is not None:
            if len(self.firing_angles_deg) != len(self.firing_order):
                raise InputError('firing_angles_deg', f'needs one angle per cylinder '
                                                      f'({len(self.firing_order)})')
            if self.firing_angles_deg[0] != 0.0:
                raise InputError('firing_angles_deg[0]', 'must be 0 (the first firing)')
            _increasing(self.firing_angles_deg, 'firing_angles_deg')
            if self.firing_angles_deg[-1] >= 720.0:
                raise InputError(f'firing_angles_deg[{len(self.firing_angles_deg) - 1}]',
                                 'must be below 720 deg (one cycle)')
        if self.rod_length <= self.stroke / 2:
            raise InputError('rod_length', f'must exceed the crank radius (stroke / 2 = '
                                           f'{self.stroke / 2:g} m), got {self.rod_length:g} m')
        return self
