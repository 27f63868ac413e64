"""The built-in engines, by name: the engines of the built-in projects, shipped as project
files in the package (``kdf_sim/data/projects``; ``kdf project show NAME`` prints one).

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
from kdf_sim.common.validation import InputError, shown
from kdf_sim.models.engine import SliderCrankEngine


def builtin_engine(name: str) -> SliderCrankEngine:
    """The engine of the built-in project ``name``."""
    from kdf_sim.project.builtins import load_project, names
    if not isinstance(name, str) or name not in names():
        raise InputError('engine', f'{shown(name)} is not a built-in engine '
                                   f'(known: {", ".join(names())})')
    return load_project(name).engine()


def __getattr__(name: str) -> object:
    # ENGINES: the built-in engines' names (the built-in projects').
    if name == 'ENGINES':
        from kdf_sim.project.builtins import names
        return names()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
