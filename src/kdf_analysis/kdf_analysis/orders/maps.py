"""Order maps, Campbell data and order cuts as arrays: what ``kdf orders`` plots, for other
tools. By window (rows) and order (columns): the speed, the complex amplitude
``c = amplitude exp(i phase)`` (the component ``Re(c exp(i k angle))``), the frequency of
each order (the Campbell view: ``k * speed / 2 pi``) and the overall level (rms of the
signal less its mean and trend over the window)."""
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kdf_sim.common.outputs import dumps, write_file
from kdf_sim.common.units import RPM


def order_map(arrays: dict, tracked: Sequence[float], map_orders: np.ndarray,
              cuts: Sequence[float], unit: str) -> dict:
    """The map of ``map_orders`` and the cuts at ``cuts`` (both among ``tracked``, the
    columns of ``arrays``: a ``track_arrays`` result) as arrays."""
    columns = [list(tracked).index(float(k)) for k in map_orders]
    cut_columns = [list(tracked).index(float(k)) for k in cuts]
    coefficients = arrays['coefficients']
    speed = arrays['speed']
    return {
        'unit': unit, 'window': arrays['plan'].window,
        'window_angle': arrays['plan'].width, 'hop_angle': arrays['plan'].hop,
        'time_s': arrays['time'], 'angle_rad': arrays['angle'], 'speed_rpm': speed / RPM,
        'orders': np.asarray(map_orders, dtype=float),
        'amplitude': coefficients[:, columns],
        'frequency_hz': speed[:, None] * np.asarray(map_orders)[None, :] / (2 * np.pi),
        'overall_level': arrays['overall_level'],
        'cut_orders': np.asarray(cuts, dtype=float), 'cuts': coefficients[:, cut_columns],
        'cut_uncertainty': arrays['amplitude_uncertainties'][:, cut_columns],
    }


def write_order_map(folder: Path, arrays: dict, tracked: Sequence[float],
                    map_orders: np.ndarray, cuts: Sequence[float], unit: str) -> list[Path]:
    """order_map.npz (complex amplitudes as they are) and order_map.json (amplitudes and
    phases apart, a value that is not finite as null) in ``folder``, each written whole."""
    data = order_map(arrays, tracked, map_orders, cuts, unit)
    npz = write_file(folder / 'order_map.npz', lambda s: np.savez(s, **data), 'wb')
    plain = {}
    for name, value in data.items():
        if isinstance(value, np.ndarray) and np.iscomplexobj(value):
            plain[f'{name}_magnitude'] = np.abs(value).tolist()
            plain[f'{name}_phase_rad'] = np.angle(value).tolist()
        else:
            plain[name] = value.tolist() if isinstance(value, np.ndarray) else value
    text = write_file(folder / 'order_map.json', lambda s: s.write(dumps(plain)))
    return [Path(npz), Path(text)]
