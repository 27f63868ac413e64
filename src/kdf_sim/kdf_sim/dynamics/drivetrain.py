"""Drivetrain models: the engine with its flywheel device (single mass flywheel, dual mass
flywheel, KDF) and the driveline behind it on a dynamometer, as torsional models assembled
by ``kdf_sim.dynamics.assembly``, with the parts that attach the engine and the KDF
mechanism to an assembly; and a crankshaft of several inertias (``kdf_sim.models.crankshaft``)
alone on a dynamometer. SI units."""
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError
from kdf_sim.dynamics import outputs
from kdf_sim.dynamics.assembly import GRID, Assembly, Model
from kdf_sim.models.crankshaft import Crankshaft
from kdf_sim.models.designs import Design
from kdf_sim.models.engine import HarmonicTorque, SliderCrankEngine
from kdf_sim.models.mechanism import dynamics

BLEND = 17  # eccentricities tabulated between 0 and e_max for the KDF


@dataclass
class Sample:
    """What a model reports at one instant. Angles in rad, speeds in rad/s, torques in N m,
    forces in N; a quantity the model does not have is NaN."""
    time: float
    joint_names: tuple
    joint_positions: tuple
    joint_velocities: tuple
    joint_efforts: tuple
    crank_angle: float
    speed: float
    load: float
    engine_torque: float
    mean_torque: float
    compensation_torque: float = math.nan
    clutch_torque: float = math.nan
    load_torque: float = math.nan
    rod_force: float = math.nan
    torque_sensor_torque: float = math.nan


@dataclass(frozen=True)
class Driveline:
    """Parameters of the parts around the engine (kg m^2, N m/rad, N m s/rad, N m, rad).
    Illustrative values of a passenger car, not of one vehicle: a single mass flywheel of
    0.12 kg m^2 with a clutch-disc damper puts the gearbox-input resonance near 60 Hz
    (the 1.5th order at about 2500 rpm); the DMF's arc spring (300 N m/rad, 5.2 N m/deg, then
    1200 N m/rad beyond 0.7 rad and an end stop at 1.0 rad) puts its resonance near 13 Hz,
    the 1.5th order at about 540 rpm, below idle."""
    crankshaft: float = 0.04
    smf_flywheel: float = 0.12
    kdf_carrier: float = 0.03
    clutch_stiffness: float = 1500.0
    clutch_damping: float = 2.0
    gearbox_input: float = 0.01
    driveline_stiffness: float = 6000.0
    driveline_damping: float = 20.0
    load_inertia: float = 2.0
    dmf_primary: float = 0.10
    dmf_secondary: float = 0.05
    arc_stiffness: float = 300.0
    arc_angle1: float = 0.7
    arc_stiffness2: float = 1200.0
    arc_stop: float = 1.0
    arc_stop_stiffness: float = 3.0e4
    arc_friction: float = 5.0
    arc_slip: float = 0.2
    arc_damping: float = 0.5
    # Centrifugal pendulums on the DMF secondary (dmf_cpva): 4 x 0.25 kg, pivots at 90 mm,
    # length 37.5 mm: tuned to order sqrt(90 / 37.5) = 1.55, 3 % above the main order 1.5
    # (the usual over-tuning against the softening of circular paths).
    cpva_mass: float = 1.0
    cpva_radius: float = 0.09
    cpva_length: float = 0.0375
    cpva_damping: float = 1e-4
    input_shaft_stiffness: float = 5000.0
    input_shaft_damping: float = 2.0
    dyno_bandwidth: float = 1.0
    # The vehicle reduced to the crankshaft in a middle gear (1200 kg, wheel radius 0.3 m,
    # overall ratio 5.5): inertia, rolling resistance and aerodynamic drag torque coefficient.
    vehicle_inertia: float = 3.6
    road_rolling: float = 7.7
    road_aero: float = 6.8e-5


DEVICES = ('smf', 'dmf', 'kdf', 'dmf_cpva')


LOADS = ('dyno', 'vehicle')
EngineModel = HarmonicTorque | SliderCrankEngine


def build_drivetrain(engine: EngineModel, device: str, design: Design | None = None,
                     driveline: Driveline | None = None, load_side: str = 'dyno',
                     crankshaft: Crankshaft | None = None) -> Model:
    """The drivetrain of ``engine`` with the flywheel ``device`` (smf, dmf or kdf with the
    ``design``): crankshaft -> [flywheel device] -> gearbox input -> driveline -> load, the
    load a dynamometer that holds the operating speed (``dyno``) or the vehicle with its
    road load (``vehicle``). ``driveline``: the parts around the engine (default
    ``Driveline()``). ``crankshaft``: a chain of inertias in place of the rigid crankshaft
    (``driveline.crankshaft``), the cylinders on its throws and the device on its last node,
    which is then the node called ``crankshaft``; a loss factor of its shafts is taken as
    viscous damping at the chain's first natural frequency (the mode it damps)."""
    if device not in DEVICES:
        raise InputError('device', f'{device!r} is not one of {", ".join(DEVICES)}')
    if load_side not in LOADS:
        raise InputError('load_side', f'{load_side!r} is not one of {", ".join(LOADS)}')
    d = driveline or Driveline()
    a = Assembly()
    extra = {'smf': d.smf_flywheel, 'kdf': d.kdf_carrier}.get(device, d.dmf_primary)
    if crankshaft is None:
        crank = a.node('crankshaft', d.crankshaft + extra)
    else:
        for i, name in enumerate(crankshaft.names[:-1]):
            if name in ('crankshaft', 'dmf_secondary', 'gearbox_input', 'load', 'cpva'):
                raise InputError(f'crankshaft.names[{i}]', f'{name!r} names a part of the '
                                                           'drivetrain: choose another name')
        crank = _chain(a, engine, crankshaft, crankshaft.natural_frequencies()[0],
                       'crankshaft', extra)[-1]
    if device == 'smf':
        upstream = crank
    elif device == 'kdf':
        if design is None:
            raise InputError('design', 'a KDF drivetrain needs a design')
        attach_kdf(a, design, crank)
        upstream = crank
    else:
        secondary = a.node('dmf_secondary', d.dmf_secondary)
        a.spring('arc_spring', crank, secondary, d.arc_stiffness, damping=d.arc_damping,
                 angle1=d.arc_angle1, stiffness2=d.arc_stiffness2, stop=d.arc_stop,
                 stop_stiffness=d.arc_stop_stiffness, friction=d.arc_friction, slip=d.arc_slip)
        upstream = secondary
    gearbox = a.node('gearbox_input', d.gearbox_input)
    if device == 'dmf_cpva':
        a.pendulum('cpva', secondary, d.cpva_mass, d.cpva_radius, d.cpva_length, d.cpva_damping)
    if device in ('dmf', 'dmf_cpva'):
        a.spring('input_shaft', upstream, gearbox, d.input_shaft_stiffness,
                 damping=d.input_shaft_damping)
    else:
        a.spring('clutch_damper', upstream, gearbox, d.clutch_stiffness, damping=d.clutch_damping)
    load = a.node('load', d.load_inertia if load_side == 'dyno' else d.vehicle_inertia)
    a.spring('driveline', gearbox, load, d.driveline_stiffness, damping=d.driveline_damping)
    if crankshaft is None:
        attach_engine(a, engine, [crank])
    if load_side == 'dyno':
        a.dyno(load, a.total_inertia(), d.dyno_bandwidth)
    else:
        a.road(load, d.road_rolling, d.road_aero)
    model = a.build()
    model.device = device
    return model


def build_crankshaft_chain(engine: SliderCrankEngine, crankshaft: Crankshaft, speed: float,
                           order: float | None = None, dyno_bandwidth: float = 1.0) -> Model:
    """``crankshaft`` as a chain of inertias with the cylinders of ``engine`` on its throws and
    a dynamometer on its last node (the flywheel) holding ``speed`` (rad/s). A loss factor of
    the shafts is taken as viscous damping at the frequency of ``order`` (default: the main
    order) at ``speed``, the one frequency a time-domain model can have."""
    order = engine.main_order if order is None else order
    a = Assembly()
    nodes = _chain(a, engine, crankshaft, order * speed, crankshaft.names[-1], 0.0)
    a.dyno(nodes[-1], a.total_inertia(), dyno_bandwidth)
    model = a.build()
    model.device = 'none'
    return model


def chain_inertias(engine: EngineModel, crankshaft: Crankshaft) -> list[float]:
    """The constant inertia of each node of ``crankshaft`` (kg m^2) beside the variable
    inertia ``m x'^2`` of the cylinders' oscillating masses that ``attach_engine`` puts on the
    throws: the given inertia less the mean of ``m x'^2`` if the inertias include the masses,
    else the given one with the rotating masses' ``m r^2`` added."""
    if not isinstance(engine, SliderCrankEngine):
        raise InputError('crankshaft', 'a crankshaft chain needs an engine of cylinders, not a '
                                       f'{type(engine).__name__}')
    if len(crankshaft.throws) != engine.cylinders:
        raise InputError('crankshaft.throws', f'{len(crankshaft.throws)} throws for the '
                                              f'{engine.cylinders} cylinders of {engine.name}')
    oscillating, rotating = engine.mass_inertias
    inertias = list(crankshaft.inertias)
    for t in crankshaft.throws:
        inertias[t] += -oscillating if crankshaft.inertias_include_masses else rotating
    for t in crankshaft.throws:
        if inertias[t] <= 0:
            raise InputError(f'crankshaft.inertia[{t}]',
                             f'{crankshaft.inertias[t]:g} kg m^2 is less than the mean inertia '
                             f'of the oscillating masses on it: it must exceed '
                             f'{crankshaft.inertias[t] - inertias[t]:g} kg m^2')
    return inertias


def _chain(a, engine, crankshaft, frequency, last_name, last_extra):
    """The chain's nodes (the last one named ``last_name`` with ``last_extra`` kg m^2 added)
    and shafts, its shafts' damping at ``frequency`` (rad/s), the engine on its throws."""
    inertias = chain_inertias(engine, crankshaft)
    names = (*crankshaft.names[:-1], last_name)
    inertias[-1] += last_extra
    nodes = [a.node(name, j, damping)
             for name, j, damping in zip(names, inertias, crankshaft.node_damping, strict=True)]
    for k, (name, stiffness, damping) in enumerate(zip(
            crankshaft.shaft_names(), crankshaft.stiffnesses,
            crankshaft.viscous_damping(frequency), strict=True)):
        a.spring(name, nodes[k], nodes[k + 1], stiffness, damping=damping)
    attach_engine(a, engine, [nodes[t] for t in crankshaft.throws])
    return nodes


class Excitation:
    """The engine's torque tables' coefficients at an operating point,
    ``coefficients(speed rad/s, load 0..1)``, and its mean torque there,
    ``mean_torque(speed, load)`` (N m)."""

    def __init__(self, engine: EngineModel, coefficients: Callable[[float, float], list],
                 mean_torque: Callable[[float, float], float]):
        self.engine = engine
        self.coefficients = coefficients
        self.mean_torque = mean_torque


def attach_engine(assembly: Assembly, engine: EngineModel, nodes: list[int]) -> None:
    """Adds the engine's torques: per cylinder its gas torque (tables over the cycle that the
    engine's excitation coefficients combine) and its oscillating masses (a variable
    inertia ``m x'^2`` over the cylinder's angle) on ``nodes[cylinder - 1]``, one node per
    cylinder for a crankshaft chain. On a single node (a rigid crankshaft) the cylinders'
    tables are summed into one (a gas torque map has only those). A HarmonicTorque is one
    table on nodes[0], scaled by load."""
    if isinstance(engine, HarmonicTorque):
        alpha = np.linspace(0.0, CYCLE, 2880, endpoint=False)
        assembly.torque_table(nodes[0], 0.0, [engine.torque(alpha)])
        assembly.excitation = Excitation(engine, lambda speed, load: [load], engine.mean_torque)
        return
    if not isinstance(engine, SliderCrankEngine):
        raise InputError('engine', f'cannot attach a {type(engine).__name__}')
    if len(nodes) not in (1, engine.cylinders):
        raise InputError('engine', f'{engine.cylinders} cylinders on {len(nodes)} nodes: '
                                   'give 1 or one per cylinder')
    c = engine.cylinder
    alpha = engine.pressure_model.alpha
    u = np.linspace(0.0, 2 * math.pi, GRID, endpoint=False)
    mass = c.oscillating_mass
    if len(nodes) == 1:
        assembly.torque_table(nodes[0], 0.0, engine.excitation_tables(alpha, per_cylinder=False))
        _, du, ddu = c.stroke(np.mod(u[None, :] - engine.offsets[:, None], 2 * math.pi))
        assembly.variable_inertia(nodes[0], 1.0, np.sum(mass * du * du, axis=0),
                                  np.sum(2 * mass * du * ddu, axis=0), name='cylinders')
    else:
        tables = engine.excitation_tables(alpha, per_cylinder=True)
        _, du, ddu = c.stroke(u)
        for cylinder in range(engine.cylinders):
            offset = engine.offsets[cylinder]
            assembly.torque_table(nodes[cylinder], offset, tables)
            assembly.variable_inertia(nodes[cylinder], 1.0, mass * du * du, 2 * mass * du * ddu,
                                      offset=offset, name=f'cylinder{cylinder + 1}')
    assembly.excitation = Excitation(engine, engine.excitation_coefficients, engine.mean_torque)


class KdfAttachment:
    """The KDF mechanism as a variable inertia on the crankshaft: ``J(chi; e)`` tabulated
    over ``chi = i (phi - beta)`` for eccentricities 0 .. e_max and blended linearly in e.
    Kept beside it, for the outputs (``kdf_sim.dynamics.outputs.kdf_outputs``): ``psi - phi``,
    ``psi'``, ``psi''`` and the rod's lever ``u . D'`` over the same grid, and the
    mechanism's ratio, phase and flywheel inertia."""

    OUTPUTS = ('psi_minus_phi', 'dpsi', 'ddpsi', 'lever')  # rows outputs.PSI_MINUS_PHI ... LEVER

    def __init__(self, design: Design, index: int, tables: dict[str, np.ndarray]):
        self.design = design
        self.index = index
        self.bank = np.array([tables[name] for name in self.OUTPUTS])  # (4, BLEND, GRID)
        self.current = self.bank[:, 0].copy()  # the tables at the eccentricity set
        self.parameters = np.array([design.geometry.ratio, 0.0, design.masses.flywheel])
        self.eccentricity = 0.0
        self.phase = 0.0

    def set(self, model: Model, eccentricity: float, phase: float) -> None:
        """Sets the mechanism of ``model`` to ``eccentricity`` (m, held within the travel)
        and ``phase`` (rad)."""
        e_max = self.design.eccentricity_max
        eccentricity = min(max(eccentricity, 0.0), e_max)
        if eccentricity != self.eccentricity:
            position = eccentricity / e_max * (BLEND - 1)
            model.blend(self.index, position)
            lower = min(int(position), BLEND - 2)
            frac = position - lower
            bank = self.bank
            self.current[:] = bank[:, lower] + frac * (bank[:, lower + 1] - bank[:, lower])
        self.eccentricity = eccentricity
        self.phase = phase
        self.parameters[outputs.PHASE] = phase
        model.vi_offset[self.index] = self.design.geometry.ratio * phase


def attach_kdf(assembly: Assembly, design: Design, node: int) -> KdfAttachment:
    """Adds the KDF mechanism of ``design`` on ``node`` (the crankshaft)."""
    ratio = design.geometry.ratio
    chi = np.linspace(0.0, 2 * math.pi, GRID, endpoint=False)
    values, slopes = [], []
    tables = {name: [] for name in KdfAttachment.OUTPUTS}
    for e in np.linspace(0.0, design.eccentricity_max, BLEND):
        d = dynamics(design.geometry, design.masses, e, 0.0, chi / ratio)
        values.append(d.inertia)
        slopes.append(d.dinertia / ratio)  # dJ/dchi
        k = d.kinematics
        u = (k.d - k.c) / np.abs(k.d - k.c)
        tables['psi_minus_phi'].append(k.psi - k.phi)
        tables['dpsi'].append(k.dpsi)
        tables['ddpsi'].append(k.ddpsi)
        tables['lever'].append(np.real(np.conj(u) * k.dd))
    index = assembly.variable_inertia(node, ratio, np.array(values), np.array(slopes), name='kdf')
    assembly.kdf = KdfAttachment(design, index, {name: np.array(v) for name, v in tables.items()})
    return assembly.kdf
