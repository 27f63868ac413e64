"""Units and angle constants of kdf (SI throughout, REP-103): conversions from the units
people quote (rpm, degrees) and the angles of a four-stroke engine."""
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is not loaded for a constant: `kdf --help` stays fast
    import numpy as np

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
DEG = math.pi / 180.0  # rad per degree
REVOLUTION = 2.0 * math.pi  # rad
CYCLE = 4.0 * math.pi  # rad: one four-stroke cycle, two revolutions


def wrap_phase(angle: 'float | np.ndarray', period: float = REVOLUTION) -> 'float | np.ndarray':
    """``angle`` in [-period / 2, period / 2): the equivalent phase nearest 0 (numpy arrays
    too)."""
    return (angle + period / 2) % period - period / 2
