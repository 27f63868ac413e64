"""A KDF design: the mechanism's geometry and masses, its eccentricity travel, and the
engine it is made for. The built-in designs fit the built-in engines."""
from dataclasses import dataclass, replace

from kdf_sim.common.validation import InputError, in_range, shown
from kdf_sim.models.mechanism import Geometry, Masses, check_assembly

ECCENTRICITY_MIN = 1e-6  # m: the least travel of the eccentricity (its most: the planet radius)


@dataclass(frozen=True)
class Design:
    """A KDF mechanism (geometry and masses), its eccentricity travel from 0 to
    ``eccentricity_max`` (m), and the name of the engine it is made for."""

    engine: str
    geometry: Geometry
    masses: Masses
    eccentricity_max: float

    def __post_init__(self):
        if not isinstance(self.engine, str):
            raise InputError('design.engine', f'must be a name, got {shown(self.engine)}')
        object.__setattr__(self, 'eccentricity_max', in_range(
            'design.eccentricity_max', self.eccentricity_max, ECCENTRICITY_MIN, self.geometry.r_pg,
            'm'))
        check_assembly(self.geometry, self.eccentricity_max)

    def with_parameters(self, **values: float) -> 'Design':
        """A copy with some parameters changed, by name: ``flywheel`` and the other mass
        names, ``r_cg``, ``r_pg``, ``crank_radius``, ``rod_length``, ``eccentricity_max``."""
        geometry = {k: v for k, v in values.items() if k in Geometry.__dataclass_fields__}
        masses = {k: v for k, v in values.items() if k in Masses.__dataclass_fields__}
        rest = {k: v for k, v in values.items() if k not in geometry and k not in masses}
        unknown = [k for k in rest if k != 'eccentricity_max']
        if unknown:
            names = ', '.join([*Geometry.__dataclass_fields__, *Masses.__dataclass_fields__,
                               'eccentricity_max'])
            raise InputError(shown(unknown[0], quote=False),
                             f'is not a parameter of the design (allowed: {names})')
        return replace(self, geometry=replace(self.geometry, **geometry),
                       masses=replace(self.masses, **masses), **rest)


# Mechanism for the 1.0 l three-cylinder: planet ratio 1.5 (the main order), 60 mm carrier.
# Flywheel inertia and eccentricity travel put full compensation at full load near 1700 rpm,
# as in the paper's Fig. 6, with moving masses of a compact design.
I3_DESIGN = Design(
    engine='i3_1l0_turbo',
    geometry=Geometry(r_cg=0.036, r_pg=0.024, crank_radius=0.070, rod_length=0.080),
    masses=Masses(flywheel=0.08, planet_mass=0.5, planet_inertia=1.5e-4, pin_mass=0.05,
                  rod_mass=0.15, rod_inertia=1.0e-4, rod_centre=0.5, counterweight_inertia=2.0e-3),
    eccentricity_max=0.003)

# Mechanism for the 2.0 l four-cylinder diesel: planet ratio 2.
I4_DESIGN = Design(
    engine='i4_2l0_turbo_diesel',
    geometry=Geometry(r_cg=0.040, r_pg=0.020, crank_radius=0.070, rod_length=0.080),
    masses=Masses(flywheel=0.10, planet_mass=0.45, planet_inertia=1.0e-4, pin_mass=0.05,
                  rod_mass=0.15, rod_inertia=1.0e-4, rod_centre=0.5, counterweight_inertia=2.0e-3),
    eccentricity_max=0.003)

DESIGNS = {I3_DESIGN.engine: I3_DESIGN, I4_DESIGN.engine: I4_DESIGN}


def builtin_design(engine: str) -> Design:
    """The built-in design for the engine called ``engine``."""
    if not isinstance(engine, str) or engine not in DESIGNS:
        raise InputError('engine', f'no built-in KDF design for {shown(engine)} (designs exist '
                                   f'for: {", ".join(sorted(DESIGNS))})')
    return DESIGNS[engine]
