"""The shaft angle of a recording from what its bag holds (pure; no rclpy): a position that may
wrap, a speed to integrate, or a tacho pulse train (``kdf_analysis.orders.tacho``), and that
angle put on the signal's own time base.

``unwrapped`` and ``speed_angles`` give, over whole arrays, exactly what the live analysis
node's sample-by-sample ``Unwrap`` and ``SpeedAngle`` give (the same floating-point
operations in the same order), so that offline and live tracking agree."""
import math

import numpy as np

from kdf_analysis.orders import tacho
from kdf_analysis.orders.joints import Unwrap
from kdf_analysis.orders.tracker import MAX_ANGLE, SpeedAngle
from kdf_sim.common.units import CYCLE, REVOLUTION
from kdf_sim.common.validation import InputError

PIECE = 65_536  # samples compared at a time: the temporaries stay small

def unwrapped(positions: np.ndarray) -> np.ndarray:
    """Finite positions (rad) unwrapped as ``Unwrap`` does one by one: a step back by more
    than pi is a wrap, undone by whole turns. The positions themselves where nothing wraps;
    temporaries of a position each at most."""
    a = np.asarray(positions, dtype=float)
    if a.size and -MAX_ANGLE <= a.min() and a.max() <= MAX_ANGLE:
        with np.errstate(over='ignore', invalid='ignore'):
            ends = [(lo, min(lo + PIECE, a.size - 1)) for lo in range(0, a.size - 1, PIECE)]
            wraps = np.concatenate([np.flatnonzero(a[lo + 1:hi + 1] < a[lo:hi] - math.pi)
                                    + lo + 1 for lo, hi in ends] or [np.zeros(0, np.int64)])
            if not wraps.size:
                return a
            offsets = np.zeros(a.size)
            offsets[wraps] = REVOLUTION * np.round((a[wraps - 1] - a[wraps]) / REVOLUTION)
            out = np.add(a, np.cumsum(offsets, out=offsets), out=offsets)
        if -MAX_ANGLE <= out.min() and out.max() <= MAX_ANGLE:
            return out
    unwrap = Unwrap()  # restarts beyond +-MAX_ANGLE: the rare case, sample by sample
    return np.array([unwrap.unwrap(angle) for angle in a.tolist()])


def from_cycle_start(angles: np.ndarray) -> np.ndarray:
    """Unwrapped angles counted from the cycle start (4 pi) before the first finite one (the
    angles themselves where that is 0)."""
    finite = np.isfinite(angles)
    if not finite.any():
        return angles
    with np.errstate(over='ignore', invalid='ignore'):
        start = CYCLE * np.floor(angles[int(np.argmax(finite))] / CYCLE)
        return angles - start if start != 0.0 else angles


def speed_angles(time: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """The angles ``SpeedAngle().feed(time, speed)`` gives (trapezoid rule from 0 at the first
    sample; a sample whose time or speed is not finite NaN and left out; a time not after
    the last one's starting the integral again)."""
    t, w = np.asarray(time, dtype=float), np.asarray(speed, dtype=float)
    finite = np.isfinite(t) & np.isfinite(w)
    if finite.all() and (t.size < 2 or np.all(t[1:] > t[:-1])):  # without copies
        out = np.empty(t.size)
        if t.size:
            out[0] = 0.0
            steps = np.multiply(np.subtract(t[1:], t[:-1]), 0.5, out=out[1:])
            steps *= w[:-1] + w[1:]
            np.cumsum(steps, out=steps)
        return out
    out = np.full(t.size, np.nan)
    finite = np.flatnonzero(finite)
    tf, wf = t[finite], w[finite]
    restarts = np.flatnonzero(tf[1:] <= tf[:-1]) + 1
    if restarts.size > 64:  # a saw-tooth of stamps: as the live node, sample by sample
        out[finite] = SpeedAngle().feed(tf, wf)
        return out
    for lo, hi in zip(np.r_[0, restarts], np.r_[restarts, tf.size], strict=True):
        steps = (tf[lo + 1:hi] - tf[lo:hi - 1]) * 0.5 * (wf[lo:hi - 1] + wf[lo + 1:hi])
        out[finite[lo:hi]] = np.concatenate(([0.0], np.cumsum(steps)))[:hi - lo]
    return out


def forward(time: np.ndarray, angle: np.ndarray, option: str, what: str) -> np.ndarray:
    """``angle`` if it never goes back; else InputError naming ``option`` and where."""
    back = np.flatnonzero(angle[1:] < angle[:-1])
    if back.size:
        i = int(back[0])
        raise InputError(option, f'{what} goes backwards at t = {time[i + 1]:.9g} s (by '
                                 f'{angle[i] - angle[i + 1]:.3g} rad, sample {i + 2} of '
                                 f'{angle.size}): kdf tracks a shaft turning forward')
    return angle


def position_angle(time: np.ndarray, position: np.ndarray, option: str, what: str,
                   from_cycle: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(times, angles) of the finite samples of a shaft position: unwrapped, counted from the
    first sample's cycle start (unless not ``from_cycle``), checked to turn forward."""
    keep = np.isfinite(position)
    t, angle = (time, position) if keep.all() else (time[keep], position[keep])
    angle = unwrapped(angle)
    return t, forward(t, from_cycle_start(angle) if from_cycle else angle, option, what)


def integrated_angle(time: np.ndarray, speed: np.ndarray, option: str,
                     what: str) -> tuple[np.ndarray, np.ndarray]:
    """(times, angles) of the finite samples of a speed (rad/s, times increasing): its
    trapezoid integral from 0 at the first, checked never to go back (a negative speed)."""
    keep = np.isfinite(speed)
    t, w = (time, speed) if keep.all() else (time[keep], speed[keep])
    return t, forward(t, speed_angles(t, w), option, f'the angle from {what}')


def pulse_angle(time: np.ndarray, signal: np.ndarray, pulses_per_rev: int, missing_teeth: int,
                option: str, what: str) -> tuple[np.ndarray, np.ndarray, tacho.PulseReport]:
    """(pulse times, their angles, report) of a pulse-train signal: its rising edges
    (``tacho.pulse_times``) numbered by tooth with the reference gap found
    (``tacho.pulse_angles``), angle 0 at the reference tooth."""
    keep = np.isfinite(signal)
    try:
        edges = tacho.pulse_times(time[keep], signal[keep])
    except InputError as error:
        raise InputError(option, f'{what}: {error.message}') from None
    if edges.size < 4:
        raise InputError(option, f'{what}: {edges.size} pulses (rising edges through the '
                                 'middle of its range); a pulse train needs at least 4')
    try:
        return tacho.pulse_angles(edges, pulses_per_rev, missing_teeth)
    except InputError as error:
        if error.field == 'missing_teeth' and 'no gap' in error.message:
            raise InputError(option, f'{what}: no reference gap of {missing_teeth} missing '
                                     f'teeth among {edges.size} pulses (--pulses-per-rev '
                                     f'{pulses_per_rev}; --missing-teeth 0 for a wheel without '
                                     'a gap)') from None
        field = {'missing_teeth': '--missing-teeth', 'pulses_per_rev': '--pulses-per-rev'}
        raise InputError(field.get(error.field, option), error.message) from None


def onto(time: np.ndarray, angle: np.ndarray, signal_time: np.ndarray, option: str,
         what: str) -> np.ndarray:
    """The angle at the signal's times: itself where the times are the same, else a monotone
    cubic through its samples (``tacho.angle_at``), NaN outside their span."""
    if time.size == signal_time.size and np.array_equal(time, signal_time):
        return angle
    if time.size < 2:
        raise InputError(option, f'{what}: {time.size} usable samples; the angle needs two')
    return tacho.angle_at(time, angle, signal_time)
