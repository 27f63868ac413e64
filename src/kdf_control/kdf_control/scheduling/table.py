"""Lookup tables of eccentricity and phase over speed and load (paper section 7) for a
fixed mechanism geometry: one synthesis per grid point, the eccentricity bounded by the
design's travel and marked saturated where the demand needs more.

File format (YAML, what the controller reads): ``speed_rpm`` and ``load`` are the axes;
``eccentricity`` (m), ``phase`` (rad), ``saturated``, ``relative_residual`` (RMS of what is
left over the RMS of the demand) and ``main_order_residual`` (the same for the main order
alone) are grids with one row per speed and one column per load (``grid[i][j]`` at
``speed_rpm[i]``, ``load[j]``). ``phase_period`` (rad, ``2 pi / i``) is the period in which
phases are equivalent: interpolate them on that circle."""
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import ArrayLike

from kdf_control.scheduling.lookup import Lookup
from kdf_control.scheduling.synthesis import engine_demand, period_angles, synthesise
from kdf_sim.common.batch import run_jobs
from kdf_sim.common.outputs import write_file
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import Design
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.engines import builtin_engine
from kdf_sim.models.mechanism import Geometry, Masses
from kdf_sim.models.operating_grid import check_axis

FORMAT = 'kdf lookup table 1'
# The work a table may ask for: one synthesis per grid point, each over ``points`` angles (the
# default 30 x 11 at 360 angles takes 2.3 s on two cores; these bounds about 12 minutes).
MAX_GRID_POINTS = 100_000
MAX_ANGLE_EVALUATIONS = MAX_GRID_POINTS * 360
HEADER = ('# Lookup table of the kinematically driven flywheel, written by `kdf table`.\n'
          '# Grids: one row per speed_rpm, one column per load. eccentricity in m, phase in rad\n'
          '# (equivalent modulo phase_period), saturated: the demand needs more than '
          'eccentricity_max.\n')


@dataclass
class LookupTable:
    """A table built for ``design``: the axes ``speed_rpm`` (rpm) and ``load`` (0 .. 1), and
    grids (one row per speed) of eccentricity (m), phase (rad), whether the demand saturates
    the travel, and the residuals relative to the demand (all of it, its main order)."""

    engine: str
    design: Design
    speed_rpm: np.ndarray
    load: np.ndarray
    eccentricity: np.ndarray
    phase: np.ndarray
    saturated: np.ndarray
    relative_residual: np.ndarray
    main_order_residual: np.ndarray

    @property
    def phase_period(self) -> float:
        """The period (rad) in which the table's phases are equivalent: ``2 pi / i``."""
        return 2 * math.pi / self.design.geometry.ratio

    def to_dict(self) -> dict:
        """The mapping of the file format."""
        g, m = self.design.geometry, self.design.masses
        return {
            'format': FORMAT,
            'engine': self.engine,
            'eccentricity_max': self.design.eccentricity_max,
            'phase_period': self.phase_period,
            'geometry': {k: getattr(g, k) for k in Geometry.__dataclass_fields__},
            'masses': {k: getattr(m, k) for k in Masses.__dataclass_fields__},
            'speed_rpm': self.speed_rpm.tolist(),
            'load': self.load.tolist(),
            'eccentricity': self.eccentricity.tolist(),
            'phase': self.phase.tolist(),
            'saturated': self.saturated.tolist(),
            'relative_residual': self.relative_residual.tolist(),
            'main_order_residual': self.main_order_residual.tolist(),
        }


def write_table(table: LookupTable, path: str | Path) -> None:
    """Writes ``table`` to the YAML file ``path``, with a header that says how to read it:
    whole or not at all (a temporary file beside it, renamed when complete), so that a reader
    never sees half a table and a full disk leaves the previous file as it was."""
    def write(stream):
        stream.write(HEADER)
        yaml.safe_dump(table.to_dict(), stream, sort_keys=False, default_flow_style=None,
                       width=200)
    write_file(path, write)


def check_size(speeds: int, loads: int, points: int) -> None:
    """InputError unless a table of ``speeds`` x ``loads`` grid points at ``points`` angles per
    period is within the work a table may ask for (``MAX_GRID_POINTS``,
    ``MAX_ANGLE_EVALUATIONS``)."""
    grid = speeds * loads
    if grid > MAX_GRID_POINTS:
        raise InputError('speed_rpm x load', f'{speeds} x {loads} = {grid} grid points; at most '
                                             f'{MAX_GRID_POINTS} (one synthesis each)')
    if grid * points > MAX_ANGLE_EVALUATIONS:
        raise InputError('points', f'{grid} grid points x {points} angles = {grid * points:.3g}; '
                                   f'at most {MAX_ANGLE_EVALUATIONS:.3g} (fewer points or a '
                                   'smaller grid)')


def _worker_row(job):
    """One speed row, loads in order, each fit started from the previous one."""
    engine, design, speed_rpm, loads, points = job
    phi = period_angles(design, points)
    speed = speed_rpm * RPM
    row, start = [], None
    for load in loads:
        result = synthesise(design, phi, engine_demand(engine, speed, load, phi), speed,
                            start=start)
        e = result.values['eccentricity']
        row.append((e, result.values['phase'], result.active_bounds.get('eccentricity') == 'upper',
                    result.relative_residual, result.main_order_residual))
        start = result.values if e > 1e-3 * design.eccentricity_max else None
    return row


def build_table(design: Design, speeds_rpm: ArrayLike, loads: ArrayLike, points: int = 360,
                workers: int = 2, progress: Callable[[int, int], None] | None = None,
                engine: SliderCrankEngine | None = None) -> LookupTable:
    """Synthesises eccentricity and phase over the grid for ``engine`` (default: the built-in
    engine the design names); ``progress(done, total)`` is called as speed rows complete.
    Rows run in ``workers`` processes (the engine is sent to them: it pickles)."""
    speeds_rpm = check_axis('speed_rpm', speeds_rpm, 1.0, 20000.0, 'rpm', least=2)
    loads = check_axis('load', loads, 0.0, 1.0, least=2)
    check_size(speeds_rpm.size, loads.size, points)
    # A bad engine name fails here, in one line, before any work.
    engine = builtin_engine(design.engine) if engine is None else engine
    jobs = [(engine, design, float(n), loads.tolist(), points) for n in speeds_rpm]
    rows = run_jobs(_worker_row, jobs, workers, progress)
    grid = np.array(rows, dtype=object)
    return LookupTable(engine=design.engine, design=design, speed_rpm=speeds_rpm, load=loads,
                       eccentricity=grid[:, :, 0].astype(float),
                       phase=grid[:, :, 1].astype(float), saturated=grid[:, :, 2].astype(bool),
                       relative_residual=grid[:, :, 3].astype(float),
                       main_order_residual=grid[:, :, 4].astype(float))


def design_lookup(design: Design, speed_start_rpm: float, speed_stop_rpm: float,
                  workers: int = 2, engine: SliderCrankEngine | None = None) -> Lookup:
    """The lookup of a table built for ``design`` (on ``engine``, default the built-in one it
    names) over the speed range (30 speeds, rpm) and the loads 0 .. 1 (11): the schedule of
    a sweep that is not given a table file."""
    table = build_table(design, np.linspace(speed_start_rpm, speed_stop_rpm, 30),
                        np.linspace(0.0, 1.0, 11), workers=workers, engine=engine)
    return Lookup.from_table(table)
