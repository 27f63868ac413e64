"""Checks on user input that fail with one clear line naming the field and the allowed range."""
import math


class InputError(ValueError):
    """Bad user input: a config field, a parameter, a message field or a file.

    ``str()`` of it is the one line shown to the user; ``field`` names what was wrong."""

    def __init__(self, field: str, message: str):
        super().__init__(f'{field}: {message}')
        self.field = field
        self.message = message

    def within(self, old: str, new: str) -> 'InputError':
        """The same error with the leading part ``old`` of the field path replaced by
        ``new`` (where the checked value sits in a config file); with ``old`` empty or not
        leading, ``new`` is put in front."""
        if old and self.field[:len(old) + 1] in (old, old + '.', old + '['):
            return InputError(new + self.field[len(old):], self.message)
        return InputError(f'{new}.{self.field}', self.message)


def finite(field: str, value: object) -> float:
    """``value`` as a float; InputError unless it is a finite number."""
    if isinstance(value, bool):
        raise InputError(field, f'must be a number, got {value!r}')
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f'must be a number, got {value!r}') from None
    if not math.isfinite(number):
        raise InputError(field, f'must be finite, got {number!r}')
    return number


def in_range(field: str, value: object, low: float = -math.inf, high: float = math.inf,
             unit: str = '', low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a float; InputError unless it is finite and within the range.

    The bounds are closed unless ``low_open`` / ``high_open``."""
    number = finite(field, value)
    below = number <= low if low_open else number < low
    above = number >= high if high_open else number > high
    if below or above:
        suffix = f' {unit}' if unit else ''
        interval = _interval(low, high, low_open, high_open)
        raise InputError(field, f'must be in {interval}{suffix}, got {number:g}{suffix}')
    return number


def positive(field: str, value: object, unit: str = '') -> float:
    """``value`` as a float; InputError unless it is finite and > 0."""
    return in_range(field, value, 0.0, math.inf, unit, low_open=True)


def _interval(low, high, low_open, high_open):
    left = '(' if low_open or low == -math.inf else '['
    right = ')' if high_open or high == math.inf else ']'
    return f'{left}{low:g}, {high:g}{right}'
