"""Data given at operating points on a grid of speed x load: the bilinear weights that
interpolate between them (held at the grid's edges)."""
import numpy as np

from kdf_sim.common.validation import InputError


def check_axis(field: str, values: object, low: float, high: float, unit: str = '',
               least: int = 1) -> np.ndarray:
    """An axis of a grid: at least ``least`` numbers, increasing, within [low, high]."""
    try:
        values = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, 'values must be numbers') from None
    if values.ndim != 1 or values.size < least:
        raise InputError(field, f'needs at least {least} value{"s" if least > 1 else ""}')
    if not np.all(np.isfinite(values)) or np.any(values < low) or np.any(values > high):
        raise InputError(field, f'values must lie in [{low:g}, {high:g}] {unit}'.rstrip())
    if np.any(np.diff(values) <= 0):
        raise InputError(field, 'values must increase')
    return values


def _axis_weights(axis: np.ndarray, x: float) -> np.ndarray:
    weights = np.zeros(axis.size)
    if axis.size == 1 or x <= axis[0]:
        weights[0] = 1.0
    elif x >= axis[-1]:
        weights[-1] = 1.0
    else:
        i = int(np.searchsorted(axis, x, side='right')) - 1
        frac = (x - axis[i]) / (axis[i + 1] - axis[i])
        weights[i], weights[i + 1] = 1.0 - frac, frac
    return weights


def grid_weights(speeds: np.ndarray, loads: np.ndarray, speed: float, load: float) -> np.ndarray:
    """Weights of the grid points (speed-major: point ``i * len(loads) + j`` at
    ``speeds[i]``, ``loads[j]``) that interpolate bilinearly at (``speed``, ``load``)."""
    return np.outer(_axis_weights(speeds, speed), _axis_weights(loads, load)).ravel()
