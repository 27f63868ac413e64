"""The gas torque of all cylinders together over the cycle, given at operating points (speed
x load): from torque harmonics (order, amplitude, phase at each point) or from torque traces
over crank angle (a 1-D engine simulation's or a test bed's). Between the points it is
interpolated bilinearly, so it is linear in the points' tables: the drivetrain integrates it
as tables combined by weights, as it does a pressure model's shapes."""
from collections.abc import Sequence

import numpy as np

from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError
from kdf_sim.models.operating_grid import check_axis, grid_weights

GRID = 2880  # points over the cycle (0.25 degree), as the pressure models'


class GasTorqueMap:
    """Tables of gas torque (N m) over the engine's crank angle (rad, from cylinder 1's
    firing TDC, one cycle of 4 pi) at each point of ``speeds`` (rad/s) x ``loads``:
    ``tables[i][j]`` at ``speeds[i]``, ``loads[j]``, each on ``alpha``."""

    def __init__(self, speeds: Sequence[float], loads: Sequence[float], tables: np.ndarray):
        self.speeds = check_axis('speed', speeds, 0.0, 1e4, 'rad/s')
        self.loads = check_axis('load', loads, 0.0, 1.0, '')
        tables = np.asarray(tables, dtype=float)
        if tables.shape != (self.speeds.size, self.loads.size, GRID):
            raise InputError('tables', f'must be {self.speeds.size} x {self.loads.size} tables of '
                                       f'{GRID} points, got shape {tables.shape}')
        if not np.all(np.isfinite(tables)):
            raise InputError('tables', 'torques must be finite')
        self.alpha = np.linspace(0.0, CYCLE, GRID, endpoint=False)
        self.tables = tables.reshape(-1, GRID)
        self.means = self.tables.mean(axis=1)

    @classmethod
    def from_harmonics(cls, speeds: Sequence[float], loads: Sequence[float], mean: np.ndarray,
                       harmonics: Sequence[tuple[float, np.ndarray, np.ndarray]]
                       ) -> 'GasTorqueMap':
        """From the mean (N m) and harmonics ``(order, amplitude grid N m, phase grid rad)``
        at each point, the torque ``mean + sum amplitude cos(order angle + phase)``."""
        alpha = np.linspace(0.0, CYCLE, GRID, endpoint=False)
        tables = np.asarray(mean, dtype=float)[:, :, None] * np.ones(GRID)
        for order, amplitude, phase in harmonics:
            tables = tables + (np.asarray(amplitude)[:, :, None]
                               * np.cos(order * alpha + np.asarray(phase)[:, :, None]))
        return cls(speeds, loads, tables)

    @classmethod
    def from_traces(cls, speeds: Sequence[float], loads: Sequence[float],
                    traces: Sequence[Sequence[tuple[np.ndarray, np.ndarray]]]) -> 'GasTorqueMap':
        """From traces (angle rad from cylinder 1's firing TDC, torque N m) at each point,
        ``traces[i][j]``: each interpolated linearly and periodically onto the grid."""
        alpha = np.linspace(0.0, CYCLE, GRID, endpoint=False)
        tables = np.array([[np.interp(alpha, np.mod(angle, CYCLE), torque, period=CYCLE)
                            for angle, torque in row] for row in traces])
        return cls(speeds, loads, tables)

    def coefficients(self, speed: float, load: float) -> np.ndarray:
        """The weights of the points' tables at ``speed`` (rad/s) and ``load``."""
        return grid_weights(self.speeds, self.loads, speed, load)

    def tables_at(self, angle: np.ndarray) -> np.ndarray:
        """The points' tables (N m) at the crank angles ``angle`` (rad): (points, angles)."""
        return np.array([np.interp(np.mod(angle, CYCLE), self.alpha, table, period=CYCLE)
                         for table in self.tables])

    def torque(self, angle: np.ndarray, speed: float, load: float) -> np.ndarray:
        """Gas torque (N m) at the crank angles ``angle`` (rad), ``speed`` (rad/s), ``load``."""
        table = self.coefficients(speed, load) @ self.tables
        return np.interp(np.mod(angle, CYCLE), self.alpha, table, period=CYCLE)

    def mean_torque(self, speed: float, load: float) -> float:
        """Mean gas torque over the cycle (N m)."""
        return float(self.coefficients(speed, load) @ self.means)
