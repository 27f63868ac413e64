"""The built-in projects, shipped as project files in the package (``kdf_sim/data/
projects``), and the one way to name a project: a built-in's name or a file's path."""
import functools
from pathlib import Path
from typing import TYPE_CHECKING

from kdf_sim.common.validation import InputError, shown

if TYPE_CHECKING:
    from kdf_sim.project.build import LoadedProject

PROJECTS = Path(__file__).resolve().parents[1] / 'data' / 'projects'


def names() -> list[str]:
    """The built-in projects' names."""
    return sorted(path.stem for path in PROJECTS.glob('*.yaml'))


def builtin_path(name: str) -> Path:
    """The file of the built-in project ``name``."""
    if not isinstance(name, str) or name not in names():
        raise InputError('project', f'{shown(name)} is neither a file nor a built-in project '
                                    f'(built-in: {", ".join(names())})')
    return PROJECTS / f'{name}.yaml'


@functools.lru_cache(maxsize=16)
def _builtin(name: str):
    from kdf_sim.project.build import read_project
    return read_project(builtin_path(name))


def load_project(reference: str) -> 'LoadedProject':
    """The project a user names: a built-in's name, or the path of a project file (a name
    with a slash or a .yaml / .yml ending is a path). Read and checked once per process
    for a built-in."""
    from kdf_sim.project.build import read_project
    text = str(reference)
    if '/' in text or text.endswith(('.yaml', '.yml')) or Path(text).is_file():
        return read_project(text)
    return _builtin(builtin_path(text).stem)
