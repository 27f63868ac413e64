"""Shaft angle from a tacho pulse train, and from the signal itself where there is no tacho.

``pulse_times`` finds the rising edges of a pulse-train signal (a Schmitt trigger: a pulse is
counted when the signal rises above threshold + hysteresis / 2 after being below threshold -
hysteresis / 2), each at the time the signal crosses the threshold, interpolated linearly
between the two samples around it.

``pulse_angles`` numbers the pulses by tooth: each interval between pulses is divided by the
local period (the median of the intervals around it) and rounded to a whole number of tooth
pitches. An interval of about ``missing_teeth + 1`` pitches recurring once a revolution is
the reference gap of a wheel such as 60-2, and angle 0 is the first tooth after the first gap;
any other long interval is a missing pulse (2 pitches for one), which the numbering skips; an
interval far shorter than a pitch holds a spurious pulse, which is dropped.

``angle_at`` interpolates the pulses' angles onto a signal's time base with a monotone cubic
(PCHIP): the angle never steps back between pulses (no negative speed at the gap, where the
pitch in time triples), a pulse moves only its neighbouring intervals, and the speed is
continuous; exact at constant speed and within the linear interpolation's
``acceleration * interval^2 / 8`` otherwise.

``speed_from_signal`` is for records without a tacho: the frequency of the dominant order is
the peak of a short-time spectrum within the speed range (interpolated between bins), its
integral a first phase; the phase of a Vold-Kalman envelope on that carrier corrects it. The
angle is the phase over the order, so it counts from the first sample, not from a cycle start.
"""
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import median_filter
from scipy.signal import ShortTimeFFT
from scipy.signal.windows import hann

from kdf_analysis.orders.vold_kalman_solver import StreamingVoldKalman
from kdf_sim.common.units import REVOLUTION
from kdf_sim.common.validation import InputError, finite, in_range, integer

LOCAL = 15  # intervals of the median that is the local period
SPURIOUS = 0.6  # an interval shorter than this many pitches holds a spurious pulse
WHOLE = 0.3  # how far from a whole number of pitches an interval may be
MAX_PULSES_PER_REV = 10_000
WINDOW_CYCLES = 8  # of the lowest order frequency, in a spectrum frame
EDGE_FRAMES = 6  # frames of the line the frequency follows beyond the first and last frame
REFINE_HZ = 2.0  # bandwidth of the envelope that corrects the ridge's phase


@dataclass
class PulseReport:
    """What ``pulse_angles`` repaired: the times of the spurious pulses dropped, the times of
    the pulses after which pulses were missing with how many each, the times of the reference
    teeth (angle 0 mod 2 pi), and the intervals no whole number of pitches fits (kept as
    rounded)."""

    pulses: int
    spurious: list[float] = field(default_factory=list)
    missing: list[tuple[float, int]] = field(default_factory=list)
    references: list[float] = field(default_factory=list)
    irregular: list[float] = field(default_factory=list)

    @property
    def missing_count(self) -> int:
        """The number of missing pulses."""
        return sum(n for _, n in self.missing)


def _series(name, values, minimum=2):
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, 'must be an array of numbers') from None
    if array.ndim != 1 or array.size < minimum:
        raise InputError(name, f'must be a 1-D array of at least {minimum} values')
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise InputError(name, f'must be finite, value {bad[0]} is {array[bad[0]]!r}')
    return array


def _increasing(name, values, minimum=2):
    array = _series(name, values, minimum)
    back = np.flatnonzero(np.diff(array) <= 0.0)
    if back.size:
        raise InputError(name, f'must increase (s), value {back[0] + 1} is not after the one '
                               'before')
    return array


def pulse_times(time: ArrayLike, signal: ArrayLike, threshold: float | None = None,
                hysteresis: float | None = None) -> np.ndarray:
    """The times (s) of the rising edges of a pulse-train ``signal`` sampled at ``time``:
    crossings of ``threshold`` (default mid-range) upward, each after the signal was below
    threshold - hysteresis / 2 (default a tenth of the range) and up to where it rises above
    threshold + hysteresis / 2."""
    t = _increasing('time', time)
    x = _series('signal', signal)
    if x.size != t.size:
        raise InputError('signal', f'has {x.size} samples, time has {t.size}')
    low, high = float(x.min()), float(x.max())
    level = 0.5 * (low + high) if threshold is None else in_range(
        'threshold', threshold, low, high, low_open=True, high_open=True)
    band = 0.1 * (high - low) if hysteresis is None else in_range(
        'hysteresis', hysteresis, 0.0, high - low, high_open=True)
    # The trigger's state: +1 above the upper level, -1 below the lower one, else as before.
    state = np.where(x >= level + 0.5 * band, 1, np.where(x < level - 0.5 * band, -1, 0))
    decided = np.flatnonzero(state)
    if decided.size == 0:
        return np.empty(0)
    held = state[decided][np.maximum(np.searchsorted(decided, np.arange(x.size), 'right') - 1,
                                     0)]
    rising = np.flatnonzero((held[1:] == 1) & (held[:-1] == -1)) + 1
    # Each edge at the last upward crossing of the level before the trigger fired.
    crossings = np.flatnonzero((x[:-1] < level) & (x[1:] >= level))
    before = crossings[np.searchsorted(crossings, rising, 'left') - 1]
    fraction = (level - x[before]) / (x[before + 1] - x[before])
    return t[before] + fraction * (t[before + 1] - t[before])


def _local_period(intervals):
    """The median of the LOCAL intervals around each (fewer at the ends)."""
    if intervals.size <= LOCAL:
        return np.full(intervals.size, np.median(intervals))
    half = LOCAL // 2
    padded = np.concatenate([intervals[:half][::-1], intervals, intervals[-half:][::-1]])
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, LOCAL), axis=1)


def _drop_spurious(times, report):
    """Drops pulses that cut an interval far shorter than a pitch: of the two around such an
    interval, the one whose removal leaves an interval nearer a whole number of pitches."""
    while times.size > 3:
        intervals = np.diff(times)
        period = _local_period(intervals)
        short = np.flatnonzero(intervals < SPURIOUS * period)
        if not short.size:
            return times
        i = int(short[0])
        options = []
        for pulse in (i, i + 1):
            if 0 < pulse < times.size - 1:
                merged = (times[pulse + 1] - times[pulse - 1]) / period[i]
                options.append((abs(merged - round(merged)), pulse))
            else:  # the first or last pulse: dropped without a merge to judge
                options.append((0.5, pulse))
        pulse = min(options)[1]
        report.spurious.append(float(times[pulse]))
        times = np.delete(times, pulse)
    return times


def pulse_angles(times: ArrayLike, pulses_per_rev: int,
                 missing_teeth: int = 0) -> tuple[np.ndarray, np.ndarray, PulseReport]:
    """The pulses kept (spurious ones dropped), the angle of each (rad, unwrapped, 0 at the
    reference tooth: the first after the first gap of ``missing_teeth``, or without a gap the
    first pulse) and the report. ``pulses_per_rev`` counts the tooth places, missing ones
    included (60 for a 60-2 wheel)."""
    t = _increasing('times', times, minimum=4)
    places = integer('pulses_per_rev', pulses_per_rev, 1, MAX_PULSES_PER_REV)
    gap = integer('missing_teeth', missing_teeth, 0, max(0, places // 2 - 1))
    report = PulseReport(pulses=t.size)
    t = _drop_spurious(t, report)
    intervals = np.diff(t)
    ratio = intervals / _local_period(intervals)
    pitches = np.maximum(np.rint(ratio), 1).astype(np.int64)
    report.irregular = t[:-1][np.abs(ratio - pitches) > WHOLE].tolist()
    place = np.concatenate([[0], np.cumsum(pitches)])  # tooth place of each pulse
    reference = 0
    is_gap = np.zeros(pitches.size, dtype=bool)
    if gap:
        # The gap is where the commonest place (mod a revolution) after an interval of at
        # least gap + 1 pitches says; an interval holds it if it spans all its places (a
        # tooth lost beside the gap makes it longer, not another gap).
        long = np.flatnonzero(pitches >= gap + 1)
        if not long.size:
            raise InputError('missing_teeth', f'no gap of {gap} missing teeth among '
                                              f'{t.size} pulses')
        after = np.bincount(place[long + 1] % places, minlength=places).argmax()
        start = place[:-1] + 1  # the first place each interval skips
        first_gap = start + (after - gap - start) % places
        is_gap = first_gap + gap <= place[1:]
        reference = int(first_gap[np.flatnonzero(is_gap)[0]] + gap)
        report.references = t[(place % places == after) & (place >= reference)].tolist()
    extra = pitches - 1 - np.where(is_gap, gap, 0)
    report.missing = [(float(t[i]), int(extra[i])) for i in np.flatnonzero(extra > 0)]
    return t, (place - reference) * (REVOLUTION / places), report


def angle_at(times_pulse: ArrayLike, angles_pulse: ArrayLike,
             sample_times: ArrayLike) -> np.ndarray:
    """The shaft angle (rad) at ``sample_times`` from the pulses' times and angles, by monotone
    cubic interpolation; NaN outside the pulses' span (the tracker and the filters skip such
    samples)."""
    t = _increasing('times_pulse', times_pulse)
    a = _series('angles_pulse', angles_pulse)
    if a.size != t.size:
        raise InputError('angles_pulse', f'has {a.size} values, times_pulse has {t.size}')
    if np.any(np.diff(a) < 0):
        raise InputError('angles_pulse', 'must not decrease (a shaft turning forward)')
    s = np.asarray(sample_times, dtype=float)
    return PchipInterpolator(t, a, extrapolate=False)(s)


def _ridge(t, x, low_hz, high_hz):
    """Frame centre times and the frequency of the spectrum's peak within the band in each,
    from a parabola through the log magnitudes of the three bins at the peak."""
    rate = 1.0 / float(np.median(np.diff(t)))
    length = max(16, int(round(WINDOW_CYCLES / low_hz * rate)))
    if length > x.size // 2:
        raise InputError('time', f'{x.size} samples are too few: a spectrum frame needs '
                                 f'{length} ({WINDOW_CYCLES} periods of {low_hz:g} Hz)')
    stft = ShortTimeFFT(hann(length, sym=False), hop=max(1, length // 8), fs=rate,
                        mfft=8 * length)
    frames = np.abs(stft.stft(x - x.mean()))
    first, last = np.searchsorted(stft.f, [low_hz, high_hz])
    band = np.log(frames[first:last + 1] + 1e-300)
    peak = np.clip(band.argmax(axis=0), 1, band.shape[0] - 2)
    columns = np.arange(band.shape[1])
    left, centre, right = (band[peak + d, columns] for d in (-1, 0, 1))
    offset = 0.5 * (left - right) / np.where(left - 2 * centre + right == 0, -1.0,
                                             left - 2 * centre + right)
    frequency = stft.f[first + peak] + offset * stft.delta_f
    centres = t[0] + stft.t(x.size)
    half = 0.5 * length / rate  # frames wholly inside the record
    inside = (centres - t[0] >= half) & (t[-1] - centres >= half)
    return centres[inside], median_filter(frequency[inside], 5, mode='nearest')


def speed_from_signal(time: ArrayLike, value: ArrayLike, order: float,
                      speed_range_rpm: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The shaft angle (rad, 0 at the first sample) and speed (rad/s) at each sample of a signal
    whose strongest component in the speed range is ``order``."""
    t = _increasing('time', time, minimum=64)
    x = _series('value', value, minimum=64)
    if x.size != t.size:
        raise InputError('value', f'has {x.size} samples, time has {t.size}')
    k = in_range('order', order, 0.0, 1000.0, low_open=True)
    try:
        low_rpm, high_rpm = (finite('speed_range_rpm', v) for v in speed_range_rpm)
    except (TypeError, ValueError):
        raise InputError('speed_range_rpm', 'must be two speeds (rpm)') from None
    nyquist_rpm = 0.5 / float(np.median(np.diff(t))) * 60.0 / k
    if not 0.0 < low_rpm < high_rpm < nyquist_rpm:
        raise InputError('speed_range_rpm', f'must be 0 < low < high < {nyquist_rpm:g} rpm (the '
                                            f'order below half the sample rate), got '
                                            f'{low_rpm:g}, {high_rpm:g}')
    centres, frequency = _ridge(t, x, k * low_rpm / 60.0, k * high_rpm / 60.0)
    # The first phase: the ridge's frequency integrated (trapezoids) over the samples; before
    # the first frame's centre and after the last, the line through the nearest EDGE_FRAMES.
    track = np.interp(t, centres, frequency)
    for end, outside in ((slice(None, EDGE_FRAMES), t < centres[0]),
                         (slice(-EDGE_FRAMES, None), t > centres[-1])):
        line = np.polyfit(centres[end] - centres[end].mean(), frequency[end], 1)
        track[outside] = np.polyval(line, t[outside] - centres[end].mean())
    phase = np.concatenate([[0.0], np.cumsum(np.pi * (track[1:] + track[:-1]) * np.diff(t))])
    stream = StreamingVoldKalman([1.0], REFINE_HZ)
    out = stream.advance(t, phase, x)
    out = type(out).join([out, stream.finish()], 1)
    correction = np.unwrap(np.angle(out.envelopes[0]))
    angle = (phase + correction - correction[0]) / k
    return angle, np.gradient(angle, t)

