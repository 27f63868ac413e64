"""The ``design`` section of a project file: what ``kdf design`` sizes the KDF for (the
operating map with its weights) and within which bounds. The bounds' meaning, defaults and
cross-checks are ``kdf_control.scheduling.sizing``'s (``SizingBounds``, ``OperatingMap``);
here their types and units, so that the file is checked as it is read."""
from typing import Annotated

from pydantic import Field

from kdf_sim.project.quantities import Section, count, quantity

LENGTH = quantity(1e-4, 10.0, 'm')
PAIR = {'min_length': 2, 'max_length': 2}


class OperatingMapSection(Section):
    """The speed x load map and how long the engine spends at each point."""
    speed_rpm: Annotated[list[quantity(1.0, 20000.0, 'rpm')], Field(min_length=2)] = Field(
        default_factory=lambda: [1000.0 + 100.0 * k for k in range(31)])
    load: Annotated[list[quantity(0.0, 1.0)], Field(min_length=2)] = Field(
        default_factory=lambda: [round(0.1 * k, 12) for k in range(11)])
    weight: list[list[quantity(0.0, 1e12)]] | None = Field(
        None, description='rows by speed of columns by load (normalised); default uniform')


class Bounds(Section):
    """The search box (low, high) and the limits a design keeps; defaults: SizingBounds'."""
    flywheel: Annotated[list[quantity(1e-6, 1e4, 'kg m^2')], Field(**PAIR)] | None = None
    crank_radius: Annotated[list[LENGTH], Field(**PAIR)] | None = None
    rod_length: Annotated[list[LENGTH], Field(**PAIR)] | None = None
    r_pg: Annotated[list[LENGTH], Field(**PAIR)] | None = None
    eccentricity_max: Annotated[list[LENGTH], Field(**PAIR)] | None = None
    actuator_travel: quantity(1e-6, 1.0, 'm') | None = None
    rod_force_limit: quantity(1.0, 1e8, 'N') | None = None
    drive_torque_limit: quantity(1.0, 1e7, 'N m') | None = None
    irregularity_limit: quantity(0.0, 2.0, description='crankshaft (w_max - w_min) / w_mean, '
                                 'dimensionless', low_open=True) | None = None


class DesignSection(Section):
    """``kdf design``'s problem: the map, the bounds, the optimiser's size and seed."""
    map: OperatingMapSection = OperatingMapSection()
    bounds: Bounds = Bounds()
    population: count(4, 10000, 'NSGA-II population', default=100)
    generations: count(1, 100000, 'NSGA-II generations', default=100)
    seed: count(0, 2 ** 32 - 1, 'of the optimiser', default=0)
