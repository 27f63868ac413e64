"""A project file read and checked (``load_project``), and the models it describes: the
engine, the KDF design, the drivetrain's parts for each flywheel device, the crankshaft, the
rig. Paths in the file are relative to the file's folder."""
import functools
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from pydantic import ValidationError

from kdf_sim.common.config import load_config
from kdf_sim.common.units import DEG, RPM
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.drivetrain import Driveline
from kdf_sim.models.designs import Design
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.mechanism import Geometry, Masses
from kdf_sim.models.pressure import (
    Cylinder,
    MeasuredPressure,
    MeasuredPressureMap,
    SingleZonePressure,
    Wiebe,
    read_pairs,
    read_trace,
)
from kdf_sim.models.torque_map import GasTorqueMap
from kdf_sim.project import engine_schema as es
from kdf_sim.project.drivetrain_schema import Absolute, LossFactor, Lumped, Relative, Vehicle
from kdf_sim.project.quantities import input_error
from kdf_sim.project.schema import Project
from kdf_sim.rig.model import RigParameters

if TYPE_CHECKING:
    from kdf_sim.models.crankshaft import Crankshaft

T = TypeVar('T')
PRESSURE_SCALE = {'Pa': 1.0, 'kPa': 1e3, 'bar': 1e5, 'MPa': 1e6}


@dataclass(frozen=True)
class LoadedProject:
    """A checked project file: ``project`` (the schema's object), ``folder`` (where its
    relative paths start), ``source`` (the file, or the built-in's name)."""
    project: Project
    folder: Path
    source: str

    @property
    def name(self) -> str:
        return self.project.name

    def path(self, relative: str, field: str) -> Path:
        """A file the project names, relative to its folder; InputError if it is missing."""
        path = Path(relative) if os.path.isabs(relative) else self.folder / relative
        if not path.is_file():
            raise InputError(field, f'{relative}: no such file (looked for {path})')
        return path

    def engine(self) -> SliderCrankEngine:
        """The engine of the ``engine`` section (built once: a single-zone model's
        calibration takes a quarter of a second)."""
        return self._engine

    @functools.cached_property
    def _engine(self) -> SliderCrankEngine:
        e = self.project.engine
        cylinder = Cylinder(bore=e.bore, crank_radius=e.stroke / 2, rod_length=e.rod_length,
                            compression_ratio=e.compression_ratio,
                            oscillating_mass=e.oscillating_mass)
        angles = None if e.firing_angles_deg is None else [a * DEG for a in e.firing_angles_deg]
        full_load = None
        if e.pressure is not None:
            model, full_load = self._pressure(cylinder, e.pressure)
        else:
            model = self._torque(e.torque)
        return SliderCrankEngine(self.name, cylinder, tuple(e.firing_order), model, full_load,
                                 crankcase=e.crankcase_pressure, firing_angles=angles,
                                 rotating_mass=e.rotating_mass)

    def _pressure(self, cylinder, p):
        where = 'engine.pressure'
        if isinstance(p, es.SingleZone):
            model = SingleZonePressure(
                cylinder, Wiebe(p.wiebe.start_deg * DEG, p.wiebe.duration_deg * DEG, p.wiebe.a,
                                p.wiebe.m), polytropic=p.polytropic,
                intake_closing=p.intake_closing_deg * DEG,
                exhaust_opening=p.exhaust_opening_deg * DEG, idle_intake=p.idle_intake,
                boost=p.boost, boost_speed=p.boost_speed_rpm * RPM, exhaust_ratio=p.exhaust_ratio)
            return model, (tuple(p.full_load.speed_rpm), tuple(p.full_load.torque))
        if isinstance(p, es.Measured):
            angle, pressure = self._trace(p.trace, f'{where}.trace')
            peaks = (None, None)
            if p.peak_pressure is not None:
                peaks = self._peaks(p.peak_pressure, f'{where}.peak_pressure')
            return with_field(where, lambda: MeasuredPressure(
                cylinder, angle, pressure, *peaks, polytropic=p.polytropic)), None
        speeds, loads = es._grid_points(p.traces)
        traces = self._grid(p.traces, f'{where}.traces', speeds, loads,
                            lambda point, field: self._trace(
            es.TraceFile(file=point.file, angle_unit=p.angle_unit, pressure_unit=p.pressure_unit,
                         firing_tdc=p.firing_tdc), field))
        return with_field(where, lambda: MeasuredPressureMap(
            cylinder, [n * RPM for n in speeds], loads, traces)), None

    def _torque(self, t):
        where = 'engine.torque'
        if isinstance(t, es.Harmonics):
            harmonics = [(o.order, np.array(o.amplitude), np.array(o.phase)) for o in t.orders]
            return with_field(where, lambda: GasTorqueMap.from_harmonics(
                [n * RPM for n in t.speed_rpm], t.load, np.array(t.mean_torque), harmonics))
        speeds, loads = es._grid_points(t.traces)
        scale = DEG if t.angle_unit == 'deg' else 1.0

        def trace(point, field):
            rows = np.array(read_pairs(self.path(point.file, f'{field}.file')))
            if rows.shape[0] < 8:
                raise InputError(f'{field}.file', f'{point.file}: needs at least 8 (angle, '
                                                  'torque) rows')
            return (rows[:, 0] - t.firing_tdc) * scale, rows[:, 1]

        traces = self._grid(t.traces, f'{where}.traces', speeds, loads, trace)
        return with_field(where, lambda: GasTorqueMap.from_traces(
            [n * RPM for n in speeds], loads, traces))

    def _grid(self, points, field, speeds, loads, read):
        """``read(point, its field)`` of each point, as rows by speed of columns by load."""
        at = {(p.speed_rpm, p.load): (k, p) for k, p in enumerate(points)}
        return [[read(at[(n, x)][1], f'{field}[{at[(n, x)][0]}]') for x in loads]
                for n in speeds]

    def _trace(self, trace, field):
        path = self.path(trace.file, f'{field}.file')
        return read_trace(path, trace.angle_unit, trace.pressure_unit, trace.firing_tdc)

    def _peaks(self, peak, field):
        if peak.file is None:
            return [n * RPM for n in peak.speed_rpm], list(peak.pressure)
        rows = read_pairs(self.path(peak.file, f'{field}.file'))
        if not rows:
            raise InputError(f'{field}.file', f'{peak.file}: no (rpm, pressure) rows')
        scale = PRESSURE_SCALE[peak.pressure_unit]
        return [n * RPM for n, _ in rows], [p * scale for _, p in rows]

    def design(self) -> Design | None:
        """The KDF design of the ``kdf`` section (None without one)."""
        k = self.project.kdf
        if k is None:
            return None
        try:
            return Design(engine=self.name, geometry=Geometry(**k.geometry.model_dump()),
                          masses=Masses(**k.masses.model_dump()),
                          eccentricity_max=k.eccentricity_max)
        except InputError as error:  # named where the value sits in the file
            head, _, rest = error.field.partition('.')
            section = 'geometry' if rest in type(k.geometry).model_fields else 'masses'
            field = {'design': f'kdf.{rest}', 'mechanism': f'kdf.{section}.{rest}' if rest
                     else 'kdf'}.get(head, f'kdf.{error.field}')
            raise InputError(field, error.message) from None

    def driveline(self) -> Driveline:
        """The parts around the engine, for every device (``Driveline``'s fields)."""
        p = self.project
        d, c, s, dmf, cpva, hub = (p.driveline, p.crankshaft, p.device.smf, p.device.dmf,
                                   p.device.dmf_cpva, p.device.kdf)
        load = p.load
        values = dict(
            crankshaft=self._rigid_inertia() if c.model == 'rigid' else Driveline.crankshaft,
            smf_flywheel=s.flywheel, kdf_carrier=hub.carrier, gearbox_input=d.gearbox_input,
            driveline_stiffness=d.stiffness, driveline_damping=d.damping,
            load_inertia=load.inertia if load.type == 'dyno' else Driveline.load_inertia,
            dmf_primary=dmf.primary, dmf_secondary=dmf.secondary,
            cpva_mass=cpva.mass, cpva_radius=cpva.pivot_radius,
            cpva_length=cpva.pivot_radius / cpva.tuning_order ** 2, cpva_damping=cpva.damping,
            **{k: getattr(dmf, k) for k in ('arc_stiffness', 'arc_angle1', 'arc_stiffness2',
                                            'arc_stop', 'arc_stop_stiffness', 'arc_friction',
                                            'arc_slip', 'arc_damping', 'input_shaft_stiffness',
                                            'input_shaft_damping')})
        if load.type == 'dyno':
            values['dyno_bandwidth'] = load.bandwidth
        else:
            values.update(vehicle_inertia=load.inertia, road_rolling=load.rolling,
                          road_aero=load.aero)
        return Driveline(**values)

    def _rigid_inertia(self) -> float:
        """The rigid crankshaft's constant inertia beside the cylinders' variable inertia
        ``m x'^2``: the given one less the masses' mean if it includes them, else plus the
        rotating masses' ``m r^2``."""
        c = self.project.crankshaft
        engine = self.engine()
        oscillating, rotating = engine.mass_inertias
        if not c.inertia_includes_masses:
            return c.inertia + engine.cylinders * rotating
        inertia = c.inertia - engine.cylinders * oscillating
        if inertia <= 0:
            raise InputError('crankshaft.inertia', f'{c.inertia:g} kg m^2 is less than the mean '
                                                   'inertia of the oscillating masses: it must '
                                                   f'exceed {c.inertia - inertia:g} kg m^2')
        return inertia

    def clutch(self, device: str) -> Driveline:
        """``driveline()`` with the clutch damper of ``device`` (the SMF's or the KDF's)."""
        hub = self.project.device.kdf if device == 'kdf' else self.project.device.smf
        return replace(self.driveline(), clutch_stiffness=hub.clutch_stiffness,
                       clutch_damping=hub.clutch_damping)

    @property
    def load_side(self) -> str:
        return 'vehicle' if isinstance(self.project.load, Vehicle) else 'dyno'

    def crankshaft(self) -> 'Crankshaft | None':
        """The lumped crankshaft (None for a rigid one)."""
        from kdf_sim.models.crankshaft import Crankshaft
        c = self.project.crankshaft
        if not isinstance(c, Lumped):
            return None
        damping = c.shaft_damping
        return with_field('crankshaft', lambda: Crankshaft(
            names=tuple(c.names), inertias=tuple(c.inertia), stiffnesses=tuple(c.stiffness),
            throws=tuple(c.names.index(name) for name in c.throws),
            node_damping=None if c.node_damping is None else tuple(c.node_damping),
            shaft_damping=tuple(damping.values) if isinstance(damping, Absolute) else None,
            relative_damping=damping.ratio if isinstance(damping, Relative) else None,
            loss_factor=damping.value if isinstance(damping, LossFactor) else None,
            inertias_include_masses=c.inertias_include_masses))

    def rig(self) -> RigParameters:
        """The rig of the ``rig`` section, with the project's mechanism (its travel
        ``rig.eccentricity_max`` where given)."""
        values = self.project.rig.model_dump()
        e_max = values.pop('eccentricity_max', None)
        design = self.design()
        if design is None:
            raise InputError('kdf', 'the rig needs the project\'s KDF mechanism (a kdf section)')
        if e_max is not None:
            design = with_field('rig', lambda: design.with_parameters(eccentricity_max=e_max))
        return with_field('rig', lambda: RigParameters(design=design, **values))

    def table_path(self) -> Path | None:
        """The controller's lookup table the project names, if any."""
        table = self.project.table
        return None if table is None else self.path(table, 'table')


def with_field(prefix: str, make: Callable[[], T]) -> T:
    """``make()``, its InputError's field put under ``prefix`` (where it sits in the file)
    unless the model already names a section of the file."""
    try:
        return make()
    except InputError as error:
        head = error.field.split('.')[0].split('[')[0]
        if head in ('engine', 'pressure', 'design', 'mechanism', 'rig', 'crankshaft', 'kdf'):
            raise
        raise error.within('', prefix) from None


def check(data: object, source: str, folder: Path) -> LoadedProject:
    """The project of the mapping ``data`` (a file's content), checked by the schema."""
    if not isinstance(data, dict):
        raise InputError(source, 'must be a mapping (a kdf project file)')
    try:
        project = Project.model_validate(data)
    except ValidationError as error:
        raise input_error(error) from None
    return LoadedProject(project, folder, source)


def read_project(path: str | os.PathLike) -> LoadedProject:
    """The project file ``path``, read and checked."""
    path = Path(path)
    return check(load_config(str(path), 'project'), str(path), path.resolve().parent)
