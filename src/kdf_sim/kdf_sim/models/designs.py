"""A KDF design: the mechanism's geometry and masses, its eccentricity travel, and the
engine it is made for. The built-in designs are those of the built-in projects."""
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


def builtin_design(engine: str) -> Design:
    """The KDF design of the built-in project ``engine`` (``kdf_sim/data/projects``)."""
    from kdf_sim.project.builtins import load_project
    if not isinstance(engine, str) or engine not in designed():
        raise InputError('engine', f'no built-in KDF design for {shown(engine)} (designs exist '
                                   f'for: {", ".join(designed())})')
    return load_project(engine).design()


def designed() -> list[str]:
    """The built-in projects with a KDF design."""
    from kdf_sim.project.builtins import load_project, names
    return [name for name in names() if load_project(name).project.kdf is not None]


def __getattr__(name: str) -> object:
    # The built-in designs, from the built-in projects' files (read at first use).
    if name == 'I3_DESIGN':
        return builtin_design('i3_1l0_turbo')
    if name == 'I4_DESIGN':
        return builtin_design('i4_2l0_turbo_diesel')
    if name == 'DESIGNS':
        return {engine: builtin_design(engine) for engine in designed()}
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
