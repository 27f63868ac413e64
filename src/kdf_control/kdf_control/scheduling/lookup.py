"""Lookup of eccentricity and phase in a table over speed and load (the controller's map).

Bilinear in speed and load; the phase on its circle (period ``phase_period``, 2 pi / i),
so that no interpolation runs the long way round; inputs outside the grid are clamped to
its edges. Tables come from the YAML file of ``kdf table`` or from flat ROS parameters
(axes plus a row-major grid, one row per speed)."""
import math
from bisect import bisect_right
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from kdf_sim.common.config import load_config
from kdf_sim.common.validation import InputError, in_range, shown
from kdf_sim.models.designs import ECCENTRICITY_MIN, Design
from kdf_sim.models.mechanism import Geometry, Masses

if TYPE_CHECKING:  # for an annotation only: table imports this module
    from kdf_control.scheduling.table import LookupTable

# What ``kdf table`` writes; the controller needs the first five.
REQUIRED_KEYS = ('speed_rpm', 'load', 'eccentricity', 'phase', 'eccentricity_max')
TABLE_KEYS = REQUIRED_KEYS + ('format', 'engine', 'phase_period', 'geometry', 'masses',
                              'saturated', 'relative_residual', 'main_order_residual')
FORMAT = 'kdf lookup table 1'  # as kdf_control.scheduling.table writes it
# Physical ranges: the engine speeds of the models (rpm), load as a fraction, the travel of
# the eccentricity (m), phases of a few hundred turns (rad), 2 pi / i for i = r_cg / r_pg
# from 1/1000 to 1000 (rad).
SPEED_RPM = (1.0, 20000.0)
LOAD = (0.0, 1.0)
ECCENTRICITY_MAX = (ECCENTRICITY_MIN, 1.0)
PHASE = 1e3
PHASE_PERIOD = (2 * math.pi / 1000, 2 * math.pi * 1000)


def read_table_file(path: str | Path) -> dict:
    """The mapping in a table file, with every required key and no unknown one (a misspelt key
    would otherwise be ignored)."""
    data = load_config(path, 'table', 'a lookup table', root='table')
    if not data:
        raise InputError('table', f'{path} does not hold a lookup table')
    for key in data:
        if key not in TABLE_KEYS:
            raise InputError(f'table.{shown(key, quote=False)}',
                             f'unknown key in {path} (allowed: {", ".join(TABLE_KEYS)})')
    for key in REQUIRED_KEYS:
        if key not in data:
            raise InputError(f'table.{key}', f'missing in {path}')
    if data.get('format', FORMAT) != FORMAT:
        raise InputError('table.format', f'must be {FORMAT!r} (this version of kdf reads no '
                                         f'other), got {shown(data["format"])}')
    return data


def recorded_design(data: dict, path: str | Path) -> Design | None:
    """The design a table file records (geometry, masses, e_max, engine), or None when it does
    not record one (a table made elsewhere)."""
    if not {'geometry', 'masses', 'engine'} <= set(data):
        return None
    for key, kind in (('geometry', Geometry), ('masses', Masses)):
        if not isinstance(data[key], dict):
            raise InputError(f'table.{key}', f'must be a mapping, got {type(data[key]).__name__}')
        for name in data[key]:
            if name not in kind.__dataclass_fields__:
                allowed = ', '.join(kind.__dataclass_fields__)
                raise InputError(f'table.{key}.{shown(name, quote=False)}',
                                 f'unknown field (allowed: {allowed})')
    try:
        return Design(engine=data['engine'], geometry=Geometry(**data['geometry']),
                      masses=Masses(**data['masses']), eccentricity_max=data['eccentricity_max'])
    except InputError as error:
        raise error.within('', 'table') from None
    except TypeError as error:
        raise InputError('table', f'{path}: geometry or masses incomplete ({error})') from None


class Lookup:
    """A table of eccentricity (m) and phase (rad) over ``speed_rpm`` (rpm) and ``load``
    (0 .. 1), grids with one row per speed; ``eccentricity_max`` (m) bounds it, and phases are
    equivalent modulo ``phase_period`` (rad). ``design`` is the mechanism it was made for,
    where it is known."""

    def __init__(self, speed_rpm: ArrayLike, load: ArrayLike, eccentricity: ArrayLike,
                 phase: ArrayLike, eccentricity_max: float, phase_period: float = 2 * math.pi):
        self.speed_rpm = _axis('speed_rpm', speed_rpm, *SPEED_RPM, 'rpm')
        self.load = _axis('load', load, *LOAD)
        shape = (self.speed_rpm.size, self.load.size)
        self.eccentricity = _grid('eccentricity', eccentricity, shape)
        self.phase = _grid('phase', phase, shape)
        self.eccentricity_max = in_range('table.eccentricity_max', eccentricity_max,
                                         *ECCENTRICITY_MAX, 'm')
        _within('eccentricity', self.eccentricity, 0.0, self.eccentricity_max * (1 + 1e-9), 'm')
        _within('phase', self.phase, -PHASE, PHASE, 'rad')
        self.phase_period = in_range('table.phase_period', phase_period, *PHASE_PERIOD, 'rad')
        self.design = None  # the mechanism the table was made for, where it is known
        # ``at`` runs for every engine state (1-10 kHz): plain floats, and the phases as unit
        # vectors once, cost a tenth of numpy indexing per cell.
        angle = 2 * math.pi / self.phase_period * self.phase
        self._axes = (self.speed_rpm.tolist(), self.load.tolist())
        self._cells = (self.eccentricity.tolist(), np.cos(angle).tolist(),
                       np.sin(angle).tolist())

    @classmethod
    def from_file(cls, path: str | Path) -> 'Lookup':
        """The table in a file of ``kdf table``, with the design it records (checked too)."""
        data = read_table_file(path)
        lookup = cls(data['speed_rpm'], data['load'], data['eccentricity'], data['phase'],
                     data['eccentricity_max'], data.get('phase_period', 2 * math.pi))
        lookup.design = recorded_design(data, path)
        if lookup.design is not None and 'phase_period' in data:
            own = 2 * math.pi / lookup.design.geometry.ratio
            if abs(lookup.phase_period - own) > 1e-9 * own:
                raise InputError('table.phase_period', f'must be 2 pi / i = {own:.9g} rad for the '
                                                       f'recorded design, got '
                                                       f'{lookup.phase_period:.9g}')
        for name, low, high in (('saturated', None, None), ('relative_residual', 0.0, 1e6),
                                ('main_order_residual', 0.0, 1e6)):
            if name in data:
                grid = _grid(name, data[name], lookup.eccentricity.shape, low is None)
                if low is not None:
                    _within(name, grid, low, high, '')
        return lookup

    @classmethod
    def from_table(cls, table: 'LookupTable') -> 'Lookup':
        """From a ``kdf_control.scheduling.table.LookupTable``."""
        lookup = cls(table.speed_rpm, table.load, table.eccentricity, table.phase,
                     table.design.eccentricity_max, table.phase_period)
        lookup.design = table.design
        return lookup

    @classmethod
    def from_flat(cls, speed_rpm: Sequence[float], load: Sequence[float],
                  eccentricity: Sequence[float], phase: Sequence[float], eccentricity_max: float,
                  phase_period: float) -> 'Lookup':
        """From ROS parameters: axes and row-major grids (row = speed) as flat lists."""
        rows, columns = len(speed_rpm), len(load)
        for name, values in (('eccentricity', eccentricity), ('phase', phase)):
            if len(values) != rows * columns:
                raise InputError(f'table.{name}',
                                 f'needs {rows} x {columns} = {rows * columns} values '
                                 f'(speed_rpm x load), got {len(values)}')
        return cls(speed_rpm, load, np.reshape(eccentricity, (rows, columns)),
                   np.reshape(phase, (rows, columns)), eccentricity_max, phase_period)

    def at(self, speed_rpm: float, load: float) -> tuple[float, float]:
        """(eccentricity in m, phase in rad) at the operating point, clamped to the grid."""
        i, u = _cell(self._axes[0], speed_rpm)
        j, v = _cell(self._axes[1], load)
        # Bilinear; the phase as the weighted mean of unit vectors on the circle of period
        # phase_period.
        e, c, s = ((1 - u) * ((1 - v) * g[i][j] + v * g[i][j + 1])
                   + u * ((1 - v) * g[i + 1][j] + v * g[i + 1][j + 1]) for g in self._cells)
        return e, math.atan2(s, c) * self.phase_period / (2 * math.pi)

    def full_compensation_speed(self, load: float) -> float | None:
        """The lowest table speed (rpm) at which the table's eccentricity is below e_max at
        ``load``: from there on the mechanism compensates fully; None if it never does."""
        for speed in self.speed_rpm:
            if self.at(speed, load)[0] < self.eccentricity_max * (1 - 1e-6):
                return float(speed)
        return None


def _cell(axis, x):
    """(i, u): ``x`` clamped to the ``axis`` (a list) lies at ``u`` of [axis[i], axis[i + 1]]."""
    x = min(max(float(x), axis[0]), axis[-1])
    i = min(bisect_right(axis, x) - 1, len(axis) - 2)
    return i, (x - axis[i]) / (axis[i + 1] - axis[i])


def _axis(field, values, low, high, unit=''):
    _no_bools(field, values)
    try:
        values = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f'table.{field}', 'must be a list of numbers') from None
    if values.ndim != 1 or values.size < 2:
        raise InputError(f'table.{field}', 'needs at least two values')
    if not np.all(np.isfinite(values)):
        raise InputError(f'table.{field}', 'values must be finite')
    bad = np.flatnonzero((values < low) | (values > high))
    if bad.size:
        suffix = f' {unit}' if unit else ''
        raise InputError(f'table.{field}[{bad[0]}]', f'must be in [{low:g}, {high:g}]{suffix}, '
                                                     f'got {values[bad[0]]:g}{suffix}')
    if np.any(np.diff(values) <= 0):
        raise InputError(f'table.{field}', 'values must increase strictly')
    return values


def _grid(field, values, shape, flags=False):
    """A grid of ``shape`` (rows of speeds, columns of loads) of finite numbers (of booleans
    if ``flags``)."""
    if isinstance(values, list):
        for i, row in enumerate(values):
            if not isinstance(row, list) or len(row) != shape[1]:
                size = len(row) if isinstance(row, list) else 'a scalar'
                raise InputError(f'table.{field}[{i}]',
                                 f'must be a row of {shape[1]} values (one per load), got {size}')
            if flags:
                for j, cell in enumerate(row):
                    if not isinstance(cell, bool):
                        raise InputError(f'table.{field}[{i}][{j}]',
                                         f'must be true or false, got {shown(cell)}')
            else:
                _no_bools(f'{field}[{i}]', row)
    try:
        values = np.asarray(values, dtype=bool if flags else float)
    except (TypeError, ValueError):
        raise InputError(f'table.{field}', 'must be a grid of numbers') from None
    if values.shape != shape:
        got = 'x'.join(map(str, values.shape)) or 'a single value'
        raise InputError(f'table.{field}', f'must be {shape[0]} x {shape[1]} (speed_rpm x load), '
                                           f'got {got}')
    holes = ~np.isfinite(values)
    if holes.any():
        i, j = np.argwhere(holes)[0]
        raise InputError(f'table.{field}[{i}][{j}]',
                         'is not a finite number (a hole in the table)')
    return values


def _no_bools(field, values):
    """InputError at the first boolean in a list (numpy would read true as 1)."""
    if isinstance(values, list):
        for i, value in enumerate(values):
            if isinstance(value, bool):
                raise InputError(f'table.{field}[{i}]', f'must be a number, got {value}')


def _within(field, grid, low, high, unit):
    """InputError at the first cell of ``grid`` outside [low, high]."""
    bad = (grid < low) | (grid > high)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        suffix = f' {unit}' if unit else ''
        raise InputError(f'table.{field}[{i}][{j}]',
                         f'must be in [{low:g}, {high:g}]{suffix}, got {grid[i, j]:g}{suffix}')
