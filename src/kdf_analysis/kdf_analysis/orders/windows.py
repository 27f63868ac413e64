"""Window shapes of the order tracker: cosine sums over the window's exact angle span.

A window of angle length ``W`` starting at ``s`` weighs the signal by

    w(theta) = sum_m a_m cos(m Omega (theta - s)),   Omega = 2 pi / W,   s <= theta <= s + W,

so ``w exp(-i k theta)`` is a sum of exponentials at orders ``k - m Omega``: each integrates in
closed form against the piecewise-linear signal, and the window's edges are exact whatever the
samples. Its integral over the window is ``a_0 W`` (every other term spans whole periods), so
``2 / (a_0 W)`` makes an order's amplitude right (the amplitude-correct normalisation). For
stationary orders, a window of M terms has nulls at every multiple of Omega from M Omega on:
orders that many window harmonics apart are orthogonal, nearer ones leak ``a_j / (2 a_0)``.
"""
import math

import numpy as np

from kdf_sim.common.validation import InputError

# a_m of each shape. The flat top is the standard 5-term one (as MATLAB's flattopwin and scipy's
# flattop): passband ripple below 0.01 dB, for amplitudes of components between window harmonics.
WINDOWS = {
    'rectangular': (1.0,),
    'hann': (0.5, -0.5),
    'flattop': (0.21557895, -0.41663158, 0.277263158, -0.083578947, 0.006947368),
}


def window_terms(name: str) -> np.ndarray:
    """The cosine coefficients a_m of the window ``name`` (one of WINDOWS)."""
    if name not in WINDOWS:
        raise InputError('window', f'{str(name)[:40]!r} is not one of {", ".join(WINDOWS)}')
    return np.array(WINDOWS[name], dtype=float)


def window_weight(name: str, fraction: np.ndarray) -> np.ndarray:
    """w at ``fraction`` (0 .. 1) of the window's span."""
    a = window_terms(name)
    m = np.arange(a.size)
    return np.cos(2.0 * math.pi * np.multiply.outer(np.asarray(fraction, dtype=float), m)) @ a


def noise_bandwidth(name: str) -> float:
    """Equivalent noise bandwidth in window harmonics (1 for rectangular, 1.5 for Hann): the
    factor on the noise power of an estimate against a rectangular window of the same span."""
    a = window_terms(name)
    return float((a[0] ** 2 + 0.5 * np.sum(a[1:] ** 2)) / a[0] ** 2)


def main_lobe(name: str) -> int:
    """Half width of the main lobe in window harmonics: orders at least this many harmonics
    apart do not leak into each other (stationary, whole harmonics apart)."""
    return window_terms(name).size
