"""The sizing problem of ``kdf design``: the search box and limits (``SizingBounds``), a
candidate mechanism from a point of the unit box, and its objectives and constraints over
the operating map (through the fast settings of ``sizing_settings``).

A candidate is five numbers in [0, 1]: flywheel inertia, output crank radius, rod length and
planet radius over their bounds, and the eccentricity travel over its bounds clipped to the
planet radius and the actuator's travel (so every candidate keeps those two by construction).
The carrier radius follows from the engine's main order, ``r_cg = i r_pg``; the other masses
are the base design's, scaled with the dimensions (``scaled_masses``)."""
import math
from dataclasses import dataclass, replace

import numpy as np

from kdf_control.scheduling.sizing_irregularity import DEFAULT_CRANK, CrankSide
from kdf_control.scheduling.sizing_settings import MapDemand, on_maps, response
from kdf_sim.common.validation import InputError, in_range, positive
from kdf_sim.models.designs import Design
from kdf_sim.models.mechanism import Masses, parameter_range

# Least clearance of the crank pin's reach from a toggle position, relative to the carrier:
# there the rod force grows without bound (the limit rejects such designs long before).
CLEARANCE = 1e-3
# Violation added to a candidate that cannot assemble: it ranks after every one that can
# (whose force and torque, however near a toggle, stay far below 1e6 times their limits).
UNBUILT = 1e6
# Candidates x map points fitted at once: arrays of a few MB.
BLOCK = 50_000
VARIABLES = ('flywheel', 'crank_radius', 'rod_length', 'r_pg', 'eccentricity_max')


@dataclass(frozen=True)
class SizingBounds:
    """The search box of ``kdf design`` and the limits a design must keep (SI units). The
    defaults suit a passenger-car engine of 1 to 2.5 l: the mechanism sits in the flywheel
    housing (output crank up to 120 mm, carrier r_cg + r_pg up to about 105 mm at i = 2);
    the flywheel inertia spans a single-mass flywheel's range (0.02 to 0.25 kg m^2).

    - ``flywheel`` (kg m^2), ``crank_radius``, ``rod_length``, ``r_pg`` (m): (low, high); the
      carrier radius follows, ``r_cg = i r_pg``, with ``i`` the engine's main order.
    - ``eccentricity_max`` (m): (low, high) of the travel, which also stays within the planet
      radius and ``actuator_travel``.
    - ``actuator_travel`` (m): the most travel the eccentricity actuator gives (6 mm, the
      stroke of a compact spindle or cam actuator in the rotating planet).
    - ``rod_force_limit`` (N): the most axial rod force at the settings over the map (20 kN:
      a forged steel rod of about 1.5 cm^2 section at half its fatigue strength of about
      270 MPa; the built-in designs need 7 and 13 kN on their engines over 1000..4000 rpm).
    - ``drive_torque_limit`` (N m): the most drive torque of the mechanism (the load of the
      gears and the carrier) over the map (1000 N m: about three times the engines' peak
      mean torque; the built-in designs need 360 and 660 N m).
    - ``irregularity_limit`` (dimensionless, (0, 2]): the most cyclic irregularity
      ``(w_max - w_min) / w_mean`` of the crankshaft at the settings over the map
      (``sizing_irregularity``; a design whose driveline mode is unstable somewhere has no
      bound). 0.25, +-12.5 % of the mean speed: a passenger car's crankshaft on a single
      mass flywheel at 1000 rpm full load swings by about +-15 % (this drivetrain's 0.16 kg m^2
      one: 0.34 with the 2.0 l diesel, 0.28 with the 1.0 l petrol engine, by the same
      estimate); a KDF may not make it rougher, with a margin for the estimate's 15 % below
      the time domain near the driveline's mode. The built-in designs keep 0.18 and 0.20 on
      their engines over 1000..4000 rpm."""

    flywheel: tuple[float, float] = (0.02, 0.25)
    crank_radius: tuple[float, float] = (0.04, 0.12)
    rod_length: tuple[float, float] = (0.04, 0.15)
    r_pg: tuple[float, float] = (0.010, 0.035)
    eccentricity_max: tuple[float, float] = (0.0005, 0.008)
    actuator_travel: float = 0.006
    rod_force_limit: float = 20e3
    drive_torque_limit: float = 1000.0
    irregularity_limit: float = 0.25

    def __post_init__(self):
        for name in ('flywheel', 'crank_radius', 'rod_length', 'r_pg', 'eccentricity_max'):
            low, high, unit = parameter_range('r_pg' if name == 'eccentricity_max' else name)
            object.__setattr__(self, name, _pair(f'design.bounds.{name}', getattr(self, name),
                                                 low, high, unit))
        for name, unit in (('actuator_travel', 'm'), ('rod_force_limit', 'N'),
                           ('drive_torque_limit', 'N m')):
            object.__setattr__(self, name, positive(f'design.bounds.{name}', getattr(self, name),
                                                    unit))
        object.__setattr__(self, 'irregularity_limit', in_range(
            'design.bounds.irregularity_limit', self.irregularity_limit, 0.0, 2.0,
            low_open=True))
        least = min(self.actuator_travel, self.r_pg[0], self.eccentricity_max[1])
        if self.eccentricity_max[0] >= least:
            raise InputError('design.bounds.eccentricity_max',
                             f'the lower bound {self.eccentricity_max[0]:g} m must be below the '
                             f'actuator travel, the least planet radius and its upper bound '
                             f'(here {least:g} m)')


def _pair(field, value, low, high, unit):
    try:
        first, second = value
    except (TypeError, ValueError):
        raise InputError(field, f'must be a pair (low, high) in {unit}') from None
    first = in_range(f'{field}[0]', first, low, high, unit)
    second = in_range(f'{field}[1]', second, low, high, unit)
    if not first < second:
        raise InputError(field, f'the bounds (low, high) must increase, got ({first:g}, '
                                f'{second:g}) {unit}')
    return first, second


def scaled_masses(base: Design, flywheel: float, r_pg: float, rod_length: float) -> Masses:
    """The base design's masses for new dimensions: the planet a disc of the same thickness
    (mass ~ r_pg^2, inertia ~ r_pg^4), the counterweight balancing it at the carrier radius
    (inertia ~ r_pg^4, the carrier ~ r_pg at a fixed ratio), the rod of the same section
    (mass ~ length, inertia ~ length^3); the pin block is kept."""
    m, g = base.masses, base.geometry
    planet, rod = r_pg / g.r_pg, rod_length / g.rod_length
    return replace(m, flywheel=flywheel, planet_mass=m.planet_mass * planet ** 2,
                   planet_inertia=m.planet_inertia * planet ** 4,
                   counterweight_inertia=m.counterweight_inertia * planet ** 4,
                   rod_mass=m.rod_mass * rod, rod_inertia=m.rod_inertia * rod ** 3)


def clearance(carrier: float, eccentricity_max: float, crank_radius: float,
              rod_length: float) -> float:
    """Least distance (m) of the crank pin's reach ``[k - e_max, k + e_max]`` from the ends
    of the rod and crank's ``[|a - l|, a + l]`` (triangle inequality of A, C, D): negative
    where the mechanism cannot assemble at some angle and eccentricity."""
    return min(crank_radius + rod_length - carrier - eccentricity_max,
               carrier - eccentricity_max - abs(crank_radius - rod_length))


@dataclass
class Evaluation:
    """A candidate's design (None where it cannot assemble), objectives (weighted RMS
    main-order residual, N m; added inertia, kg m^2), peaks over the map at its settings
    (N, N m), the largest irregularity (infinite where the driveline's mode is unstable; NaN
    if not built) and ``violation`` of the four constraints (assembly clearance, rod force,
    drive torque, irregularity; each <= 0 when kept, as a fraction of its limit; the last
    the larger of the irregularity's and the first mode's Floquet multiplier's excess)."""

    design: Design | None
    residual: float
    added_inertia: float
    rod_force: float
    drive_torque: float
    irregularity: float
    violation: np.ndarray

    @property
    def feasible(self) -> bool:
        """Whether every constraint is kept."""
        return bool(np.all(self.violation <= 0.0))


@dataclass(frozen=True)
class Problem:
    """The sizing of a KDF for the map ``demand`` within ``bounds``, from ``base`` (its masses,
    branch and engine name), at the main order ``ratio``, on a crankshaft with ``crank``;
    ``below``: points below the map's speeds where the driveline's first mode must be stable
    too (the irregularity limit holds on the map)."""

    base: Design
    demand: MapDemand
    bounds: SizingBounds
    ratio: float
    crank: CrankSide = DEFAULT_CRANK
    below: MapDemand | None = None

    def parameters(self, x: np.ndarray) -> dict[str, float]:
        """The parameters (SI) of the candidate ``x`` in the unit box, by name."""
        b = self.bounds
        values = {name: low + float(v) * (high - low) for name, v, (low, high)
                  in zip(VARIABLES[:4], x[:4], (b.flywheel, b.crank_radius, b.rod_length, b.r_pg),
                         strict=True)}
        low = b.eccentricity_max[0]
        high = min(b.eccentricity_max[1], b.actuator_travel, values['r_pg'])
        values['eccentricity_max'] = low + float(x[4]) * (high - low)
        return values

    def design(self, values: dict[str, float]) -> Design:
        """The design of the parameters ``values`` (InputError if it cannot assemble)."""
        geometry = replace(self.base.geometry, r_cg=self.ratio * values['r_pg'],
                           r_pg=values['r_pg'], crank_radius=values['crank_radius'],
                           rod_length=values['rod_length'])
        masses = scaled_masses(self.base, values['flywheel'], values['r_pg'],
                               values['rod_length'])
        return Design(self.base.engine, geometry, masses, values['eccentricity_max'])

    def evaluate(self, x: np.ndarray) -> list[Evaluation]:
        """The candidates ``x`` (candidates x 5, in the unit box) over the map."""
        done, built = [], {}
        for i, row in enumerate(x):
            v = self.parameters(row)
            carrier = (1 + self.ratio) * v['r_pg']
            gap = clearance(carrier, v['eccentricity_max'], v['crank_radius'], v['rod_length'])
            if gap < CLEARANCE * carrier:
                # Objectives of no use (the constraint ranks it): those of no compensation.
                done.append(Evaluation(None, self.demand.rms, v['flywheel'], 0.0, 0.0, np.nan,
                                       np.array([UNBUILT + CLEARANCE - gap / carrier, 0, 0,
                                                 0])))
            else:
                done.append(None)
                built[i] = self.design(v)
        for i, e in zip(built, self.evaluate_designs(list(built.values())), strict=True):
            done[i] = e
        return done

    def evaluate_designs(self, designs: list[Design]) -> list[Evaluation]:
        """The designs over the map (the baseline is evaluated so too), fitted together in
        blocks of a bounded size."""
        below = self.below
        block = max(1, BLOCK // (self.demand.weight.size
                                 + (0 if below is None else below.weight.size)))
        evaluations = []
        for start in range(0, len(designs), block):
            part = designs[start:start + block]
            tables = [response(d) for d in part]
            margins = ([None] * len(part) if below is None
                       else [m.multiplier for m in on_maps(tables, below, self.crank)])
            for d, table, figures, margin in zip(part, tables,
                                                 on_maps(tables, self.demand, self.crank),
                                                 margins, strict=True):
                g, b = d.geometry, self.bounds
                gap = clearance(g.carrier, d.eccentricity_max, g.crank_radius, g.rod_length)
                multiplier = float(np.max(figures.multiplier if margin is None
                                          else np.append(figures.multiplier, margin)))
                worst = float(np.max(figures.irregularity))
                # The multiplier's excess keeps the ranking smooth where the mode is unstable.
                violation = np.array([CLEARANCE - gap / g.carrier,
                                      figures.rod_force / b.rod_force_limit - 1.0,
                                      figures.drive_torque / b.drive_torque_limit - 1.0,
                                      max(worst / b.irregularity_limit, multiplier) - 1.0])
                evaluations.append(Evaluation(d, figures.rms, table.inertia, figures.rod_force,
                                              figures.drive_torque,
                                              worst if multiplier < 1.0 else math.inf,
                                              violation))
        return evaluations
