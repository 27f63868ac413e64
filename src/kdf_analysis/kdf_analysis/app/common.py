"""What several commands share: the parser with one-line errors, the printing of a result,
and the inputs read from configuration sections and files (the demanded torque, a design, rig
parameters, a rig recording). Only the standard library and ``kdf_sim.common`` are imported
when the parser is built; the models when a command runs, so that every command starts fast."""
import argparse
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import fields
from typing import TYPE_CHECKING, NoReturn

from kdf_sim.common.config import load_config, section
from kdf_sim.common.outputs import dumps
from kdf_sim.common.progress import Progress
from kdf_sim.common.units import CYCLE, RPM
from kdf_sim.common.validation import InputError, in_range, shown

SPEED_RPM = (1.0, 20000.0)  # the engine speeds of the models

if TYPE_CHECKING:
    from kdf_analysis.rig.fit import Recording
    from kdf_sim.models.designs import Design
    from kdf_sim.rig.model import RigParameters


class UsageError(Exception):
    """A command line that does not parse: the message is the one line to print."""


class Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line with exit code 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f'{self.prog}: {message}')


def emit(result: dict, as_json: bool) -> None:
    """Prints ``result`` as one JSON object (strict JSON: NaN and infinities as null), or as
    lines of key and value (a mapping in one line of key=value pairs, floats to 7 significant
    digits)."""
    if as_json:
        print(dumps(result))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            value = ', '.join(f'{k}={v:.6g}' if isinstance(v, float) else f'{k}={v}'
                              for k, v in value.items()) or '-'
        elif isinstance(value, float):
            value = f'{value:.7g}'
        print(f'{key:36} {value}')


def demand_source(spec: dict, where: str) -> tuple[Callable, float, float, str]:
    """The demanded torque of a config section: ``torque`` (harmonics) or ``engine`` with
    ``load``, at ``speed_rpm``. Returns (torque(phi) -> N m, its period in rad, speed rad/s,
    description)."""
    from kdf_sim.models.engine import HarmonicTorque
    from kdf_sim.models.engines import builtin_engine
    speed_rpm = in_range(f'{where}.speed_rpm', spec['speed_rpm'], *SPEED_RPM, 'rpm')
    speed = speed_rpm * RPM
    if ('torque' in spec) == ('engine' in spec):
        raise InputError(where, 'give either torque (harmonics) or engine (with load), '
                                'not both or neither')
    if 'torque' in spec:
        if 'load' in spec:
            raise InputError(f'{where}.load', 'applies to an engine, not to torque harmonics')
        harmonics = HarmonicTorque.from_config(spec['torque'], f'{where}.torque')
        return harmonics.torque, harmonics.period, speed, 'harmonics'
    try:
        engine = builtin_engine(spec['engine'])
    except InputError as error:
        raise error.within('engine', f'{where}.engine') from None
    load = in_range(f'{where}.load', spec.get('load', 1.0), 0.0, 1.0)
    return ((lambda phi: engine.torque(phi, speed, load)), CYCLE / engine.cylinders, speed,
            engine.name)


def design_from(spec: dict, where: str, default: str) -> 'Design':
    """A built-in design (``design``: its engine name) with ``overrides`` of its parameters."""
    from kdf_sim.models.designs import builtin_design
    name = spec.get('design', default)
    try:
        design = builtin_design(name)
    except InputError as error:
        raise error.within('engine', f'{where}.design') from None
    overrides = spec.get('overrides', {})
    if not isinstance(overrides, dict):
        raise InputError(f'{where}.overrides', 'must be a mapping of parameter: value')
    for key in overrides:
        if not isinstance(key, str):
            raise InputError(f'{where}.overrides.{shown(key)}', 'is not a parameter of the design')
    try:
        return design.with_parameters(**overrides)
    except InputError as error:
        raise error.within('', f'{where}.overrides') from None
    except TypeError:
        raise InputError(f'{where}.overrides', 'values must be numbers') from None


def rig_fields() -> list[str]:
    """The names of the rig's numeric parameters (those of a parameter file's ``rig:``)."""
    from kdf_sim.rig.model import RigParameters
    return [f.name for f in fields(RigParameters) if f.name != 'design']


def add_project(parser: argparse.ArgumentParser, what: str) -> None:
    """The ``--project FILE|NAME`` option: a project file or a built-in project's name."""
    parser.add_argument('--project', metavar='FILE|NAME',
                        help=f'project file or built-in project (kdf project list): {what}')


def add_scheduler_option(parser: argparse.ArgumentParser) -> None:
    """The ``--scheduler ADDRESS`` option of a batch command (its tasks on a Dask cluster);
    ``on_scheduler(args)`` puts it to work."""
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='run the tasks on the Dask scheduler at ADDRESS (e.g. '
                             'tcp://host:8786; default $KDF_DASK_SCHEDULER, else the local '
                             'processes; local: the local processes whatever the variable says)')


def on_scheduler(args: argparse.Namespace) -> AbstractContextManager:
    """A context within which the command's batch runs on the Dask scheduler of
    ``--scheduler``, else of ``KDF_DASK_SCHEDULER``, else on the local processes (dask is
    imported only for a scheduler)."""
    from kdf_sim.common import cluster
    return cluster.using(*cluster.scheduler_address(args.scheduler))


def project_of(args: argparse.Namespace):
    """The project of ``--project`` (read and checked), or None without one."""
    if not getattr(args, 'project', None):
        return None
    from kdf_sim.project.builtins import load_project
    try:
        return load_project(args.project)
    except InputError as error:  # a file's errors name its fields; the option itself is this
        if error.field == 'project':
            raise InputError('--project', error.message) from None
        raise


def load_rig(path: str | None, project=None) -> 'RigParameters':
    """The rig of a parameter file's ``rig:`` section on top of the project's rig (its
    ``rig`` section and mechanism), else of the default rig, for fields it leaves out."""
    from kdf_sim.rig.model import DEFAULT_RIG
    base = DEFAULT_RIG if project is None else project.rig()
    if not path:
        return base
    values = section(load_config(path, '--params'), 'rig', set(rig_fields()))
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f'rig.{key}', f'must be a number, got {shown(value)}')
    return base.with_values(**{k: float(v) for k, v in values.items()})


def read_recording(args: argparse.Namespace, label: str) -> 'Recording':
    """The rig recording of ``args.bag`` (a bag with /rig/measurements), with progress as
    ``label`` unless ``--no-progress``."""
    from kdf_analysis.rig import fit as rig_fit
    from kdf_analysis.rig.recording import read_rig_bag
    reading = Progress(f'{label}: reading', 1, 'messages', enabled=not args.no_progress)
    rec = rig_fit.recording(read_rig_bag(args.bag, reading.update))
    reading.close()
    return rec
