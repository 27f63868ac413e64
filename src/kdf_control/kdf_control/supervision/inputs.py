"""Checks of the values the controller receives: the engine state it answers, the actuators'
state it takes over from, the order tracks its trim works on, the /clock its sim time comes
from. Each check returns the line reported on /diagnostics for a value it rejects, None for a
valid one."""
import math
from collections.abc import Sequence

from kdf_sim.common.units import RPM

SPEED_MAX = 20000 * RPM  # rad/s: a faster engine state is a wrong unit (rpm as rad/s) or noise
LOAD_TOLERANCE = 1e-9  # a load this far outside [0, 1] is rounding, not a wrong unit
PHASE_TOLERANCE = 1e-9  # rad, the same for the actuators' phase at +-pi


def engine_state_problem(speed: float, load: float) -> str | None:
    """Why an engine state of ``speed`` (rad/s) and ``load`` (0 .. 1) is rejected, or None."""
    if not (math.isfinite(speed) and math.isfinite(load)):
        return f'engine_state rejected: speed {speed!r} rad/s and load {load!r} must be finite'
    if not (0.0 <= speed <= SPEED_MAX and -LOAD_TOLERANCE <= load <= 1.0 + LOAD_TOLERANCE):
        return (f'engine_state rejected: speed {speed:g} rad/s must be in [0, {SPEED_MAX:.0f}] '
                f'and load {load:g} in [0, 1]')
    return None


def actuator_state_problem(eccentricity: float, phase: float) -> str | None:
    """Why an actuators' state of ``eccentricity`` (m) and ``phase`` (rad) is not taken over,
    or None."""
    if not (math.isfinite(eccentricity) and math.isfinite(phase) and 0.0 <= eccentricity <= 1.0
            and abs(phase) <= math.pi + PHASE_TOLERANCE):
        return (f'actuator_state rejected: eccentricity {eccentricity!r} m must be in [0, 1] and '
                f'phase {phase!r} rad in [-pi, pi]; not taken over')
    return None


def order_index(orders: Sequence[float], order: float) -> int | None:
    """The index of ``order`` among the tracked ``orders``, None if it is not tracked."""
    return next((i for i, tracked in enumerate(orders) if abs(tracked - order) < 1e-9), None)


def order_track_problem(speed: float, orders: Sequence[float], amplitudes: Sequence[float],
                        phases: Sequence[float], order: float) -> str | None:
    """Why an order track at ``speed`` (rad/s) is rejected, or None: its arrays of
    ``orders``, ``amplitudes`` and ``phases`` (rad) differ in length, the speed is not finite
    and positive or beyond SPEED_MAX, or the amplitude or phase of ``order`` is not finite or
    the amplitude negative (an order tracker's amplitudes are magnitudes)."""
    if not len(orders) == len(amplitudes) == len(phases):
        return (f'order_tracks rejected: {len(orders)} orders, {len(amplitudes)} amplitudes and '
                f'{len(phases)} phases')
    if not (math.isfinite(speed) and speed > 0):
        return f'order_tracks rejected: speed {speed!r} rad/s must be finite and positive'
    if speed > SPEED_MAX:
        return f'order_tracks rejected: speed {speed:g} rad/s must be in (0, {SPEED_MAX:.0f}]'
    index = order_index(orders, order)
    if index is None:
        return None
    amplitude, phase = amplitudes[index], phases[index]
    if not (math.isfinite(amplitude) and math.isfinite(phase)):
        return (f'order_tracks rejected: order {order:g} with amplitude {amplitude!r} '
                f'and phase {phase!r}')
    if amplitude < 0:
        return (f'order_tracks rejected: order {order:g} with amplitude {amplitude:g}: must be '
                '>= 0')
    return None


def clock_problem(sec: int) -> str | None:
    """Why a /clock time whose seconds are ``sec`` is not taken, or None: a time before 0
    (rclpy's clock raises on it, which would end the node; its nanoseconds are unsigned)."""
    if sec < 0:
        return f'/clock rejected: clock.sec {sec} must be >= 0 (a time before 0); not taken'
    return None
