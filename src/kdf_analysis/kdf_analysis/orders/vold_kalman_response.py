"""Closed forms of the Vold-Kalman order filter (``kdf_analysis.orders.vold_kalman``): the
weight of its smoothness penalty for a bandwidth, its response, how fast it forgets, and the
scatter of its envelopes in white noise.

For a tone ``f`` Hz off order ``k`` the envelope passes ``H(f) = 1 / (1 + 2 lam (2 pi f)^2p)``
(``p`` the order of the structural equation): the cost's data term, weighted by time, is an
integral over time whose fast half (at twice the carrier) averages out, and its penalty is
``lam`` times the integral of ``|c^(p)|^2``. So ``H(B) = 1 / sqrt 2`` at the -3 dB bandwidth
``B`` gives ``lam = (sqrt 2 - 1) / (2 (2 pi B)^2p)``."""
import math

import numpy as np

SEAM = 1e-9  # what the data a block has not seen may still weigh where its output ends


def weight(bandwidth_hz: float, filter_order: int = 2) -> float:
    """``lam`` (s^2p) of the cost for a -3 dB envelope bandwidth ``bandwidth_hz``."""
    return (math.sqrt(2.0) - 1.0) / (2.0 * (2.0 * math.pi * bandwidth_hz) ** (2 * filter_order))


def response(offset_hz: np.ndarray, bandwidth_hz: float, filter_order: int = 2) -> np.ndarray:
    """The envelope's response ``H(f)`` (real: the filter has no phase) to a component
    ``offset_hz`` from its order."""
    ratio = np.asarray(offset_hz, dtype=float) / bandwidth_hz
    return 1.0 / (1.0 + (math.sqrt(2.0) - 1.0) * ratio ** (2 * filter_order))


def decay_rate(bandwidth_hz: float, filter_order: int = 2) -> float:
    """How fast (1/s) the filter forgets: its impulse response and the error after a step decay
    as ``exp(-rate |t|)``, the poles of ``H`` being ``2 pi f_c`` times the 2p-th roots of
    -(-1)^p (``f_c`` where ``H = 1/2``); 5.54 B for the second order."""
    cutoff = bandwidth_hz * (math.sqrt(2.0) - 1.0) ** (-1.0 / (2 * filter_order))
    return 2.0 * math.pi * cutoff * math.sin(math.pi / (2 * filter_order))


def settle_time(bandwidth_hz: float, filter_order: int = 2, tolerance: float = SEAM) -> float:
    """The time (s) after which the filter's memory has decayed to ``tolerance``: 3.7 / B
    for the second order and 1e-9."""
    return math.log(1.0 / tolerance) / decay_rate(bandwidth_hz, filter_order)


def envelope_noise_sd(noise_sd: float, time_step: float, bandwidth_hz: float,
                      filter_order: int = 2) -> float:
    """The standard deviation of an envelope's amplitude (and of amplitude times phase) in
    white noise of ``noise_sd`` sampled every ``time_step`` s: ``2 s^2 dt`` times the
    integral of ``H^2``, which is ``f_c (2p - 1) pi / (2 p^2 sin(pi / 2p))``."""
    p = filter_order
    cutoff = bandwidth_hz * (math.sqrt(2.0) - 1.0) ** (-1.0 / (2 * p))
    power = cutoff * (2 * p - 1) * math.pi / (2 * p * p * math.sin(math.pi / (2 * p)))
    return noise_sd * math.sqrt(2.0 * time_step * power)
