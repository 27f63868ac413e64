"""The drivetrain sections of a project file: ``crankshaft`` (rigid or lumped), ``device``
(the fitted flywheel device and the parameters of each kind), ``kdf`` (the mechanism),
``driveline``, ``load`` and ``rig``. Defaults are those of the built-in models
(``Driveline``, ``DEFAULT_RIG``): read from them, not repeated."""
from typing import Annotated, Any, Literal

from pydantic import Field, create_model, model_validator

from kdf_sim.common.validation import InputError
from kdf_sim.dynamics.drivetrain import Driveline
from kdf_sim.models.mechanism import FLYWHEEL, LENGTH, MASS, MASS_UNITS
from kdf_sim.project.quantities import Section, quantity, tagged
from kdf_sim.rig.model import BOUNDS, LIMITS, RigParameters

tagged('rigid', 'lumped', 'absolute', 'relative', 'loss_factor', 'dyno', 'vehicle')

D = Driveline  # the defaults
INERTIA = (1e-6, 1e3)  # kg m^2
STIFFNESS = (1.0, 1e10)  # N m/rad
DAMPING = (0.0, 1e6)  # N m s/rad


def inertia(description: str, default: Any = ...) -> Any:
    return quantity(*INERTIA, 'kg m^2', description, default=default)


def stiffness(description: str, default: Any = ...) -> Any:
    return quantity(*STIFFNESS, 'N m/rad', description, default=default)


def damping(description: str, default: Any = ...) -> Any:
    return quantity(*DAMPING, 'N m s/rad', description, default=default)


class Rigid(Section):
    """A rigid crankshaft: one inertia, the engine's cylinders all on it."""
    model: Literal['rigid']
    inertia: inertia('crankshaft with its pulley and gears', D.crankshaft)
    inertia_includes_masses: bool = Field(False, description=(
        "True: the inertia is the total mean inertia, the cylinders' rotating and mean "
        'oscillating masses included (kdf takes their share off); False: the crankshaft '
        'alone (the built-in engines)'))


class Absolute(Section):
    model: Literal['absolute']
    values: list[damping('viscous damping of each shaft')]


class Relative(Section):
    model: Literal['relative']
    ratio: quantity(0.0, 1.0, 's', 'damping over stiffness of every shaft')


class LossFactor(Section):
    model: Literal['loss_factor']
    value: quantity(0.0, 1.0, '', 'loss factor: c = value k / frequency of each harmonic')


class Lumped(Section):
    """A crankshaft as a chain of inertias (pulley to flywheel) joined by shafts."""
    model: Literal['lumped']
    names: Annotated[list[Annotated[str, Field(min_length=1)]], Field(min_length=2,
                                                                      max_length=200)]
    inertia: list[inertia('of each node')]
    stiffness: list[stiffness('of each shaft, node k to k + 1')]
    throws: list[str] = Field(description='the node each cylinder acts on, cylinder 1 first')
    node_damping: list[damping('to ground at each node')] | None = None
    shaft_damping: Annotated[Absolute | Relative | LossFactor,
                             Field(discriminator='model')] | None = None
    inertias_include_masses: bool = Field(True, description=(
        "True (as published data give them): each throw's inertia is its total mean "
        'inertia, the oscillating masses included; False: kdf adds their mean'))

    @model_validator(mode='after')
    def _check(self):
        n = len(self.names)
        if len(set(self.names)) != n:
            raise InputError('names', 'must be distinct')
        for field, size in (('inertia', n), ('stiffness', n - 1), ('node_damping', n)):
            values = getattr(self, field)
            if values is not None and len(values) != size:
                raise InputError(field, f'needs {size} values ({n} nodes), got {len(values)}')
        if isinstance(self.shaft_damping, Absolute) and len(self.shaft_damping.values) != n - 1:
            raise InputError('shaft_damping.values', f'needs {n - 1} values, one per shaft')
        for k, name in enumerate(self.throws):
            if name not in self.names:
                raise InputError(f'throws[{k}]', f'{name!r} is not one of names')
        return self


class Smf(Section):
    """Single mass flywheel with a clutch-disc damper."""
    flywheel: inertia('flywheel', D.smf_flywheel)
    clutch_stiffness: stiffness('clutch-disc damper', D.clutch_stiffness)
    clutch_damping: damping('clutch-disc damper', D.clutch_damping)


class Dmf(Section):
    """Dual mass flywheel: two arc-spring stages, an end stop, friction, the input shaft."""
    primary: inertia('primary side, on the crankshaft', D.dmf_primary)
    secondary: inertia('secondary side', D.dmf_secondary)
    arc_stiffness: stiffness('first stage', D.arc_stiffness)
    arc_angle1: quantity(0.0, 3.2, 'rad', 'end of the first stage', default=D.arc_angle1)
    arc_stiffness2: stiffness('second stage', D.arc_stiffness2)
    arc_stop: quantity(0.0, 3.2, 'rad', 'end stop', low_open=True, default=D.arc_stop)
    arc_stop_stiffness: stiffness('end stop', D.arc_stop_stiffness)
    arc_friction: quantity(0.0, 1e4, 'N m', 'Coulomb friction', default=D.arc_friction)
    arc_slip: quantity(1e-4, 100.0, 'rad/s', 'regularisation of the friction',
                       default=D.arc_slip)
    arc_damping: damping('viscous, across the springs', D.arc_damping)
    input_shaft_stiffness: stiffness('gearbox input shaft', D.input_shaft_stiffness)
    input_shaft_damping: damping('gearbox input shaft', D.input_shaft_damping)


class Cpva(Section):
    """Centrifugal pendulums on the DMF's secondary (the DMF of ``dmf``)."""
    tuning_order: quantity(0.1, 50.0, '', 'order the pendulums are tuned to',
                           default=(D.cpva_radius / D.cpva_length) ** 0.5)
    mass: quantity(1e-3, 100.0, 'kg', 'all pendulums together', default=D.cpva_mass)
    pivot_radius: quantity(1e-3, 1.0, 'm', 'radius of the pivots', default=D.cpva_radius)
    damping: quantity(0.0, 1e3, 'N m s/rad', 'of the pendulum motion', default=D.cpva_damping)
    path: Literal['circular'] = Field('circular', description='circular paths (the model has '
                                                             'no other)')


class KdfHub(Section):
    """The parts of the KDF drivetrain around the mechanism."""
    carrier: inertia('planet carrier on the crankshaft', D.kdf_carrier)
    clutch_stiffness: stiffness('clutch-disc damper', D.clutch_stiffness)
    clutch_damping: damping('clutch-disc damper', D.clutch_damping)


class Device(Section):
    """The flywheel device fitted (``fitted``), and the parameters of each kind, for the
    comparisons of ``kdf sweep``."""
    fitted: Literal['smf', 'dmf', 'dmf_cpva', 'kdf', 'none'] = 'kdf'
    smf: Smf = Smf()
    dmf: Dmf = Dmf()
    dmf_cpva: Cpva = Cpva()
    kdf: KdfHub = KdfHub()


def _length(description):
    return quantity(*LENGTH, 'm', description)


class Geometry(Section):
    r_cg: _length('centre gear radius')
    r_pg: _length('planet radius: r_cg / r_pg is the order compensated')
    crank_radius: _length('output crank (the flywheel pin circle)')
    rod_length: _length('connecting rod')
    branch: Literal[1, -1] = 1


Masses = create_model(
    'Masses', __base__=Section,
    **{name: (quantity(*(FLYWHEEL if name == 'flywheel' else MASS), unit, name.replace('_', ' ')),
              ...) for name, unit in MASS_UNITS.items()},
    rod_centre=(quantity(0.0, 1.0, '', "rod's centre of mass from the pin, over its length"),
                ...))


class Actuators(Section):
    eccentricity_rate_limit: quantity(1e-9, 100.0, 'm/s', default=0.02)
    phase_rate_limit: quantity(1e-9, 1000.0, 'rad/s', default=3.0)
    time_constant: quantity(1e-6, 100.0, 's', 'of both actuators', default=0.02)


class Kdf(Section):
    """The KDF mechanism: geometry, masses, eccentricity travel, actuators."""
    geometry: Geometry
    masses: Masses
    eccentricity_max: quantity(1e-6, 1.0, 'm', 'end of the eccentricity travel')
    actuators: Actuators = Actuators()


class Drive(Section):
    """Gearbox input and the driveline behind it, reduced to the crankshaft."""
    gearbox_input: inertia('gearbox input', D.gearbox_input)
    stiffness: stiffness('driveline', D.driveline_stiffness)
    damping: damping('driveline', D.driveline_damping)


class Dyno(Section):
    type: Literal['dyno']
    inertia: inertia('dynamometer', D.load_inertia)
    bandwidth: quantity(1e-3, 100.0, 'Hz', 'of its speed control', default=D.dyno_bandwidth)


class Vehicle(Section):
    type: Literal['vehicle']
    inertia: inertia('vehicle reduced to the crankshaft', D.vehicle_inertia)
    rolling: quantity(0.0, 1e4, 'N m', 'rolling resistance torque', default=D.road_rolling)
    aero: quantity(0.0, 1.0, 'N m s^2/rad^2', 'aerodynamic drag coefficient',
                   default=D.road_aero)


def _rig_field(name):
    low, high = BOUNDS.get(name) or LIMITS.get(name) or (0.0, 1e12)
    default = RigParameters.__dataclass_fields__[name].default
    return quantity(low, high, low_open=name not in BOUNDS and name != 'drive_damping'), default


RIG_FIELDS = [name for name in RigParameters.__dataclass_fields__ if name != 'design']
Rig = create_model(
    'Rig', __base__=Section, **{name: _rig_field(name) for name in RIG_FIELDS},
    eccentricity_max=(quantity(1e-6, 1.0, 'm', "the rig mechanism's eccentricity travel "
                               "(default: the kdf section's)") | None, None))
Crankshaft = Annotated[Rigid | Lumped, Field(discriminator='model')]
Load = Annotated[Dyno | Vehicle, Field(discriminator='type')]
