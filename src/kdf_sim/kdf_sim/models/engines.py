"""The built-in engines, by name.

- ``i3_1l0_turbo``: 3-cylinder turbocharged petrol engine of 1.0 l, the size of the current
  small three-cylinders (bore 71.9 mm, stroke 82 mm, compression ratio 10, about 170 N m
  from 1400 to 4500 rpm); firing order 1-2-3.
- ``i4_2l0_turbo_diesel``: 4-cylinder turbocharged diesel of 2.0 l (bore 81 mm, stroke
  95.5 mm, rod 144 mm, compression ratio 16.2, 340 N m from 1750 to 3000 rpm); firing order
  1-3-4-2.
- ``mendes2008_6cyl``: the 6-cylinder diesel of Mendes, Meirelles and Zampieri (2008), with its
  measured pressure trace and peak pressure over speed (data of the openTorsion project,
  MIT licence), firing order 1-5-3-6-2-4.

Rod lengths of the first two and all oscillating masses are typical values for engines of
that size (rod ratio about 0.3), not data of a particular engine."""
from collections.abc import Callable
from pathlib import Path

from kdf_sim.common.units import DEG, RPM
from kdf_sim.common.validation import InputError, shown
from kdf_sim.models.engine import SliderCrankEngine
from kdf_sim.models.pressure import (
    Cylinder,
    MeasuredPressure,
    SingleZonePressure,
    Wiebe,
    read_pairs,
    read_trace,
)

# The openTorsion data (MIT licence: its LICENSE and README beside it), installed with kdf_sim.
OPENTORSION_DATA = Path(__file__).resolve().parents[1] / 'data' / 'opentorsion_ice'


def i3_1l0_turbo() -> SliderCrankEngine:
    """The 1.0 l turbocharged petrol three-cylinder."""
    cylinder = Cylinder(bore=0.0719, crank_radius=0.041, rod_length=0.137, compression_ratio=10.0,
                        oscillating_mass=0.45)
    pressure = SingleZonePressure(cylinder, Wiebe(start=-12 * DEG, duration=50 * DEG),
                                  polytropic=1.32, idle_intake=0.45e5, boost=1.0e5,
                                  boost_speed=1800 * RPM)
    full_load = ((600, 1000, 1400, 4500, 5500, 6000),
                 (100.0, 130.0, 170.0, 170.0, 160.0, 150.0))
    return SliderCrankEngine('i3_1l0_turbo', cylinder, (1, 2, 3), pressure, full_load)


def i4_2l0_turbo_diesel() -> SliderCrankEngine:
    """The 2.0 l turbocharged four-cylinder diesel."""
    cylinder = Cylinder(bore=0.081, crank_radius=0.04775, rod_length=0.144, compression_ratio=16.2,
                        oscillating_mass=1.0)
    pressure = SingleZonePressure(cylinder, Wiebe(start=-6 * DEG, duration=60 * DEG),
                                  polytropic=1.34, idle_intake=1.0e5, boost=1.5e5,
                                  boost_speed=1750 * RPM)
    full_load = ((600, 1000, 1500, 1750, 3000, 3500, 4500),
                 (120.0, 200.0, 300.0, 340.0, 340.0, 300.0, 220.0))
    return SliderCrankEngine('i4_2l0_turbo_diesel', cylinder, (1, 3, 4, 2), pressure, full_load)


def mendes2008_6cyl() -> SliderCrankEngine:
    """The six-cylinder diesel of Mendes et al. (2008) on its measured pressure trace."""
    folder = OPENTORSION_DATA
    cylinder = Cylinder(bore=0.105, crank_radius=0.0685, rod_length=0.207, compression_ratio=17.0,
                        oscillating_mass=2.521)
    angle, pressure = read_trace(folder / 'pressure_data.csv', 'deg', 'MPa', tdc=360.0)
    peaks = read_pairs(folder / 'peak_data.csv')
    model = MeasuredPressure(cylinder, angle, pressure, [n * RPM for n, _ in peaks],
                             [p * 1e6 for _, p in peaks])
    return SliderCrankEngine('mendes2008_6cyl', cylinder, (1, 5, 3, 6, 2, 4), model)


ENGINES: dict[str, Callable[[], SliderCrankEngine]] = {
    'i3_1l0_turbo': i3_1l0_turbo, 'i4_2l0_turbo_diesel': i4_2l0_turbo_diesel,
    'mendes2008_6cyl': mendes2008_6cyl}


def builtin_engine(name: str) -> SliderCrankEngine:
    """The built-in engine called ``name``."""
    if not isinstance(name, str) or name not in ENGINES:
        raise InputError('engine', f'{shown(name)} is not a built-in engine '
                                   f'(known: {", ".join(sorted(ENGINES))})')
    return ENGINES[name]()
