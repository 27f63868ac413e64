"""Vold-Kalman order filter (second generation, all orders joint): the waveform of each
order of a signal, its complex envelope, and the signal with chosen orders taken out.

The carrier of order ``k`` is ``exp(1j k angle)`` with the shaft angle as given (the encoder's,
unwrapped, counted from the cycle start), so phases are kdf's: the component is
``|env| cos(k angle + arg env)``. The envelopes of all orders (and a slowly varying mean) are
solved together, so close orders do not leak into one another; ``bandwidth_hz`` is the -3 dB
bandwidth of each envelope, the same at every speed. Time stamps may be uneven: the smoothness
penalty is an integral over time, the data term weighs each sample by the time it stands for.
How it is solved: ``vold_kalman_solver``; the relations of bandwidth, weight, time constant and
noise: ``vold_kalman_response``."""
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from kdf_analysis.orders.vold_kalman_response import settle_time
from kdf_analysis.orders.vold_kalman_solver import (
    BANDWIDTH_RANGE,
    Envelopes,
    StreamingVoldKalman,
    check_orders,
)
from kdf_sim.common.outputs import output_folder, write_file
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError, in_range

__all__ = ['StreamingVoldKalman', 'VoldKalmanResult', 'vold_kalman', 'write_vold_kalman']

MAX_WORK = 1e8  # samples x orders of one call: the result alone takes about 16 bytes each
FEED = 1 << 16  # samples fed to the solver at a time (progress)


@dataclass
class VoldKalmanResult:
    """The filter's output per sample: ``envelopes[k]`` is complex, order ``orders[k]`` being
    ``Re(envelopes[k] * exp(1j * orders[k] * angle))``; ``residual`` is the value less every
    order's waveform (the signal's mean and noise, and what no order explains)."""

    time: np.ndarray
    angle: np.ndarray
    speed: np.ndarray  # rad/s
    orders: np.ndarray
    envelopes: np.ndarray
    residual: np.ndarray
    bandwidth_hz: float

    def waveforms(self) -> np.ndarray:
        """The waveform of each order (orders, samples)."""
        return np.real(self.envelopes * np.exp(1j * self.orders[:, None] * self.angle[None, :]))

    def removed(self, orders: Iterable[float]) -> np.ndarray:
        """The signal with the waveforms of ``orders`` (some of ``self.orders``) taken out."""
        chosen = self._indices(orders, 'orders')
        waveforms = self.waveforms()
        return self.residual + waveforms.sum(axis=0) - waveforms[chosen].sum(axis=0)

    def _indices(self, orders, field):
        indices = []
        for i, k in enumerate(orders):
            match = np.flatnonzero(np.isclose(self.orders, k, rtol=1e-12, atol=0.0))
            if not match.size:
                raise InputError(f'{field}[{i}]', f'{k!r} is not one of the filtered orders '
                                                  f'{[float(o) for o in self.orders]}')
            indices.append(int(match[0]))
        return indices


def _samples(time, angle, value):
    """The three arrays, checked: 1-D, equal lengths, finite, time increasing."""
    arrays = {}
    for name, data in (('time', time), ('angle', angle), ('value', value)):
        try:
            array = np.asarray(data, dtype=float)
        except (TypeError, ValueError):
            raise InputError(name, 'must be an array of numbers') from None
        if array.ndim != 1:
            raise InputError(name, f'must be 1-D, got shape {array.shape}')
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            raise InputError(name, f'must be finite, sample {bad[0]} is {array[bad[0]]!r}')
        arrays[name] = array
    n = arrays['time'].size
    for name in ('angle', 'value'):
        if arrays[name].size != n:
            raise InputError(name, f'has {arrays[name].size} samples, time has {n}')
    if n < 2:
        raise InputError('time', f'need at least 2 samples, got {n}')
    back = np.flatnonzero(np.diff(arrays['time']) <= 0.0)
    if back.size:
        raise InputError('time', f'must increase (s), sample {back[0] + 1} is not after the one '
                                 'before')
    return arrays['time'], arrays['angle'], arrays['value']


def vold_kalman(time: ArrayLike, angle: ArrayLike, value: ArrayLike, orders: Iterable[float],
                bandwidth_hz: float = 1.0,
                progress: Callable[[int, int], None] | None = None) -> VoldKalmanResult:
    """The Vold-Kalman filter of a whole record: time (s, increasing, any steps), the shaft
    angle (rad, unwrapped), the signal; ``orders`` (1 to 32 distinct, each in (0, 1000]) and
    the envelopes' -3 dB bandwidth (Hz, 0.01 to 1000). The record is solved in overlapping
    blocks of a few ``settle_time``; ``progress(samples done, samples)`` after each part."""
    time, angle, value = _samples(time, angle, value)
    orders = check_orders(orders)
    bandwidth_hz = in_range('bandwidth_hz', bandwidth_hz, *BANDWIDTH_RANGE, 'Hz')
    if time.size * orders.size > MAX_WORK:
        raise InputError('value', f'{time.size} samples x {orders.size} orders is more than '
                                  f'{MAX_WORK:g}: filter the record in parts')
    settle = settle_time(bandwidth_hz)
    # The output of a block is what it has seen at least settle_time of data beyond: the
    # offline solution to 1e-9 (the data cut off weigh less), and the past is carried exactly.
    stream = StreamingVoldKalman(orders, bandwidth_hz, look_ahead=settle, hop=2.0 * settle)
    parts = []
    for start in range(0, time.size, FEED):
        part = slice(start, start + FEED)
        parts.append(stream.advance(time[part], angle[part], value[part]))
        if progress:
            progress(min(start + FEED, time.size), time.size)
    parts.append(stream.finish())
    out = Envelopes.join(parts, orders.size)
    result = VoldKalmanResult(time=time, angle=angle, speed=np.gradient(angle, time),
                              orders=orders, envelopes=out.envelopes, residual=value,
                              bandwidth_hz=bandwidth_hz)
    result.residual = value - result.waveforms().sum(axis=0)
    return result


def write_vold_kalman(result: VoldKalmanResult, folder: str | Path,
                      remove: Iterable[float] = ()) -> list[str]:
    """Writes ``order_waveforms.npz`` (every array of the result, the waveforms, and with
    ``remove`` the orders removed and the signal without them) and ``order_waveforms.csv``
    (time_s, angle_rad, speed_rpm; per order its waveform, amplitude and phase (rad); the
    residual; with ``remove`` a column 'removed') into ``folder``, each file whole; returns
    their paths."""
    remove = list(remove)
    chosen = result._indices(remove, 'remove')
    target = output_folder(folder, 'folder')
    waveforms = result.waveforms()
    arrays = {'time': result.time, 'angle': result.angle, 'speed': result.speed,
              'orders': result.orders, 'envelopes': result.envelopes, 'waveforms': waveforms,
              'residual': result.residual, 'bandwidth_hz': np.float64(result.bandwidth_hz)}
    header = ['time_s', 'angle_rad', 'speed_rpm']
    columns = [result.time, result.angle, result.speed / RPM]
    for k, envelope, waveform in zip(result.orders, result.envelopes, waveforms, strict=True):
        header += [f'order_{k:g}_waveform', f'order_{k:g}_amplitude', f'order_{k:g}_phase_rad']
        columns += [waveform, np.abs(envelope), np.angle(envelope)]
    header.append('residual')
    columns.append(result.residual)
    if remove:
        removed = result.removed(remove)
        arrays.update(removed_orders=result.orders[chosen], removed=removed)
        header.append('removed')
        columns.append(removed)
    npz = write_file(target / 'order_waveforms.npz', lambda s: np.savez(s, **arrays), 'wb')
    table = np.column_stack(columns)
    csv = write_file(target / 'order_waveforms.csv',
                     lambda s: np.savetxt(s, table, fmt='%.10g', delimiter=',',
                                          header=','.join(header), comments=''))
    return [str(npz), str(csv)]

