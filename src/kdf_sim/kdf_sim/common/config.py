"""YAML configuration files of the kdf commands: every key is known, every value checked."""
import os
from collections.abc import Collection, Iterable

import yaml

from kdf_sim.common.validation import InputError


def load_config(path: str | os.PathLike, field: str = '--config',
                what: str = 'a mapping of sections') -> dict:
    """The mapping in the YAML file at ``path`` (empty for an empty file); InputError naming
    ``field`` if it cannot be read or is not a mapping (``what`` it must hold)."""
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as error:
        raise InputError(field, f'cannot read {path}: {error.strerror}') from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise InputError(field, f'{path} is not valid YAML{where}') from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError(field, f'{path} must hold {what}, got {type(data).__name__}')
    return data


def section(config: dict, name: str, allowed: Collection[str], required: Iterable[str] = (),
            parent: str = '') -> dict:
    """The mapping ``config[name]`` (empty if absent), with only ``allowed`` keys and all
    ``required`` ones. ``parent`` is the dotted path of ``config`` in the file, for the
    error messages."""
    path = f'{parent}.{name}' if parent else name
    value = config.get(name, {})
    if not isinstance(value, dict):
        raise InputError(path, f'must be a mapping, got {type(value).__name__}')
    for key in value:
        if key not in allowed:
            raise InputError(f'{path}.{key}',
                             f'unknown key (allowed: {", ".join(sorted(allowed))})')
    for key in required:
        if key not in value:
            raise InputError(f'{path}.{key}', 'is required')
    return value


def check_sections(config: dict, allowed: Collection[str]) -> None:
    """InputError for a top-level section not in ``allowed``."""
    for key in config:
        if key not in allowed:
            raise InputError(str(key),
                             f'unknown section (allowed: {", ".join(sorted(allowed))})')
