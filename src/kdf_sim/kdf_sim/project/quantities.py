"""The building blocks of the project schema: physical quantities with their unit and range,
and the translation of pydantic's errors into kdf's one-line ``InputError``.

A quantity is checked by its own validator, so that the message names the unit and the
allowed range; the same bounds go into the JSON Schema (``minimum`` / ``maximum``, and the
unit in ``description`` and ``x-unit``), so an editor checks a file while it is typed."""
import math
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from pydantic_core import PydanticCustomError

from kdf_sim.common.validation import InputError, shown


class Section(BaseModel):
    """A mapping of a project file: every key known, numbers as numbers (no text, no
    booleans), the model frozen once read."""

    model_config = ConfigDict(extra='forbid', strict=True, frozen=True)


def _interval(low: float, high: float, low_open: bool) -> str:
    return f"{'(' if low_open else '['}{low:g}, {high:g}]"


def quantity(low: float, high: float, unit: str = '', description: str = '',
             low_open: bool = False, default: Any = ...) -> Any:
    """A float in [low, high] (``low_open``: (low, high]) of ``unit``; NaN and infinities
    refused. Use as the annotation of a field, with the default as ``default``."""
    suffix = f' {unit}' if unit else ''

    def check(value: float) -> float:
        if not (math.isfinite(value) and (low < value if low_open else low <= value)
                and value <= high):
            raise PydanticCustomError(
                'kdf_range', 'must lie in {interval}{unit}, got {value}',
                {'interval': _interval(low, high, low_open), 'unit': suffix,
                 'value': shown(value)})
        return float(value)

    bounds = {'exclusiveMinimum' if low_open else 'minimum': low}
    if math.isfinite(high):
        bounds['maximum'] = high
    text = f'{description} ({unit})' if unit and description else description or unit
    field = Field(default, description=text or None,
                  json_schema_extra={**bounds, **({'x-unit': unit} if unit else {})})
    return Annotated[float, AfterValidator(check), field]


def count(low: int, high: int, description: str = '', default: Any = ...) -> Any:
    """An integer in [low, high]."""
    def check(value: int) -> int:
        if not low <= value <= high:
            raise PydanticCustomError('kdf_range', 'must lie in [{low}, {high}], got {value}',
                                      {'low': low, 'high': high, 'value': value})
        return value

    return Annotated[int, AfterValidator(check),
                     Field(default, description=description or None,
                           json_schema_extra={'minimum': low, 'maximum': high})]


_MESSAGES = {
    'float_type': 'must be a number', 'float_parsing': 'must be a number',
    'int_type': 'must be an integer', 'int_from_float': 'must be an integer',
    'string_type': 'must be text', 'list_type': 'must be a list',
    'model_type': 'must be a mapping', 'dict_type': 'must be a mapping',
    'bool_type': 'must be true or false', 'missing': 'is required',
    'too_short': 'has too few entries', 'too_long': 'has too many entries',
}


def path_of(location: tuple) -> str:
    """``engine.firing_order[2]`` from pydantic's location, without the tags of tagged
    unions (``crankshaft.lumped.stiffness``: ``lumped`` is the value of ``model``)."""
    text = ''
    for part in location:
        if isinstance(part, int):
            text += f'[{part}]'
        elif not part.startswith('function-') and part not in TAGS:
            text += f'.{part}' if text else part
    return text or 'project'


# The values of the ``model`` / ``type`` keys of tagged unions: never a field name.
TAGS: set[str] = set()


def tagged(*names: str) -> None:
    """Registers the tag values of a tagged union (left out of error paths)."""
    TAGS.update(names)


def input_error(error: ValidationError, prefix: str = '') -> InputError:
    """The first of pydantic's errors as one ``InputError``: the field's full path, what is
    wrong, and for a range its unit and the allowed interval."""
    first = error.errors(include_url=False)[0]
    field = path_of(first['loc'])
    if prefix:
        field = f'{prefix}.{field}' if field != 'project' else prefix
    kind = first['type']
    if kind == 'extra_forbidden':
        return InputError(field, 'unknown key')
    if kind == 'union_tag_invalid':
        context = first.get('ctx', {})
        return InputError(f"{field}.{context.get('discriminator', 'model').strip(chr(39))}",
                          f"{shown(context.get('tag'))} is not one of "
                          f"{context.get('expected_tags', '')}")
    if kind == 'union_tag_not_found':
        context = first.get('ctx', {})
        return InputError(f"{field}.{context.get('discriminator', 'model').strip(chr(39))}",
                          'is required')
    error_in = first.get('ctx', {}).get('error')
    if kind == 'value_error' and isinstance(error_in, InputError):
        # A validator's own error: its field is relative to the section it checks.
        sub = error_in.field
        if sub and field != 'project':
            field = field + sub if sub.startswith('[') else f'{field}.{sub}'
        elif sub:
            field = sub
        return InputError(field, error_in.message)
    message = _MESSAGES.get(kind)
    if message is None:
        message = first['msg'].removeprefix('Value error, ')
        message = message[0].lower() + message[1:] if message else message
    if kind in _MESSAGES and kind != 'missing':
        message += f", got {shown(first.get('input'))}"
    return InputError(field, message)
