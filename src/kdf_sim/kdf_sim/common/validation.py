"""Checks on user input that fail with one clear line naming the field and the allowed range."""
import math
import numbers
import reprlib

# An error line stays one line of bounded length, whatever the input held.
MAX_FIELD = 200
MAX_MESSAGE = 1000
# A repr that looks at no more of a value than it shows (nested lists may share their items).
_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 3, 6, 4
_SHORT.maxstring = _SHORT.maxother = _SHORT.maxlong = 60


class InputError(ValueError):
    """Bad user input: a config field, a parameter, a message field or a file.

    ``str()`` of it is the one line shown to the user; ``field`` names what was wrong."""

    def __init__(self, field: str, message: str):
        field, message = _one_line(str(field), MAX_FIELD), _one_line(str(message), MAX_MESSAGE)
        super().__init__(f'{field}: {message}')
        self.field = field
        self.message = message

    def __reduce__(self):
        # As it is made, so that it crosses from a worker process to the parent whole.
        return type(self), (self.field, self.message)

    def within(self, old: str, new: str) -> 'InputError':
        """The same error with the leading part ``old`` of the field path replaced by
        ``new`` (where the checked value sits in a config file); with ``old`` empty or not
        leading, ``new`` is put in front."""
        if old and self.field[:len(old) + 1] in (old, old + '.', old + '['):
            return InputError(new + self.field[len(old):], self.message)
        return InputError(f'{new}.{self.field}', self.message)


def shown(value: object, limit: int = 60, quote: bool = True) -> str:
    """``repr(value)`` (``str`` of a string unless ``quote``) for an error message, on one
    line and cut to ``limit`` characters: a value from a file may be as long as the file (or,
    through YAML aliases, far longer), and is never echoed whole."""
    if isinstance(value, str) and not quote:
        text = value[:limit + 1]
    else:
        text = _SHORT.repr(value)
    return _one_line(text, limit)


def finite(field: str, value: object) -> float:
    """``value`` as a float; InputError unless it is a finite number."""
    if isinstance(value, bool):
        raise InputError(field, f'must be a number, got {value!r}')
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f'must be a number, got {shown(value)}') from None
    except OverflowError:
        raise InputError(field, f'must be finite, got {shown(value)}') from None
    if not math.isfinite(number):
        raise InputError(field, f'must be finite, got {number!r}')
    return number


def integer(field: str, value: object, low: float = -math.inf, high: float = math.inf,
            unit: str = '') -> int:
    """``value`` as an int; InputError unless it is a whole number (10000 and 1e4 are, 10.5
    is not) within the closed range ``[low, high]``."""
    number = finite(field, value)
    suffix = f' {unit}' if unit else ''
    if not number.is_integer():
        raise InputError(field, f'must be a whole number in {_interval(low, high, False, False)}'
                                f'{suffix}, got {number:g}')
    in_range(field, number, low, high, unit)
    return int(value) if isinstance(value, numbers.Integral) else int(number)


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


def _one_line(text, limit):
    """``text`` on one line (line breaks as ``\\n``), cut to ``limit`` characters."""
    text = text if len(text) <= limit else text[:limit - 3] + '...'
    if '\n' in text or '\r' in text:
        text = text.replace('\r', '\\r').replace('\n', '\\n')
    return text
