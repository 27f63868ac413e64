"""CSV files with a header row (``name [unit]`` per column): one time column, every other
column a channel whose samples are its non-empty cells, at the times of their rows (a slower
channel leaves the rows between its samples empty). No start time of its own: the map's or 0."""
import csv
import re
from pathlib import Path

import numpy as np

from kdf_analysis.rigdata.channels import Channel, Recording, Timebase, check_seconds, name_of
from kdf_sim.common.validation import InputError, shown

DELIMITERS = (',', ';', '\t')
TIME_NAMES = ('time', 't', 'timestamp')
TIME_UNITS = {'': 1.0, 's': 1.0, 'ms': 1e-3, 'us': 1e-6, 'µs': 1e-6, 'ns': 1e-9}
HEADER = re.compile(r'^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]$')
MAX_HEADER = 1 << 20  # bytes of the header row


def read_csv(path: Path, time: str | None = None, delimiter: str | None = None,
             decimal: str = '.') -> Recording:
    """The channels of the CSV file ``path``: ``time`` names the time column (default: the
    one named time, t or timestamp, or with unit s), ``delimiter`` separates the cells
    (default: whichever of , ; and tab the header row holds most), ``decimal`` is the
    decimal mark. InputError for a file without a header row, a time column or numbers."""
    columns, delimiter = _header(path, delimiter, decimal)
    names = [name for name, _ in columns]
    index = _time_column(columns, time, path)
    scale = TIME_UNITS.get(columns[index][1])
    if scale is None:
        raise InputError('map.time', f'the time column {shown(names[index])} of '
                                     f'{name_of(path)} is in {shown(columns[index][1])}: give it '
                                     'in s, ms, us or ns')
    table = _table(path, len(columns), delimiter, decimal)
    seconds = table[:, index] * scale
    if np.isnan(seconds).any():
        row = int(np.flatnonzero(np.isnan(seconds))[0]) + 2
        raise InputError('FILE', f'{name_of(path)}: line {row} has no time '
                                 f'({shown(names[index])})')
    seconds = check_seconds(seconds, f'column {shown(names[index])}', path)
    recording = Recording(path, 'CSV', None, [])
    shared = {}
    for number, (name, unit) in enumerate(columns):
        if number == index:
            continue
        values = table[:, number]
        present = ~np.isnan(values)
        key = present.tobytes()
        if key not in shared:  # the columns sampled in the same rows share their times
            shared[key] = Timebase(f'the rows of column {shown(name)}', 0, seconds[present])
        kept = np.ascontiguousarray(values[present])
        recording.channels.append(Channel(name, '', unit, kept.size, shared[key],
                                          lambda v=kept: v))
    return recording


def _header(path, delimiter, decimal):
    """The (name, unit) of each column in the header row, and the delimiter."""
    try:
        with open(path, encoding='utf-8-sig', newline='') as stream:
            line = stream.readline(MAX_HEADER)
    except UnicodeDecodeError:
        raise InputError('FILE', f'{name_of(path)} is not a CSV file (not UTF-8 text)') from None
    except OSError as error:
        raise InputError('FILE', f'{name_of(path)} cannot be read: {error.strerror}') from None
    if delimiter is None:
        delimiter = max(DELIMITERS, key=line.count)
    if delimiter == decimal:
        raise InputError('map.decimal', f'{shown(decimal)} is also the delimiter of the '
                                        'cells: give the map a delimiter')
    cells = next(csv.reader([line], delimiter=delimiter), [])
    if len(cells) < 2 or not all(cell.strip() for cell in cells):
        raise InputError('FILE', f'{name_of(path)} has no header row of two or more named '
                                 f'columns separated by {shown(delimiter)} (its first line: '
                                 f'{shown(line.strip())})')
    columns = []
    for cell in cells:
        match = HEADER.match(cell.strip())
        columns.append((match['name'], match['unit'].strip()) if match else (cell.strip(), ''))
    seen = set()
    for name, _ in columns:
        if name in seen:
            raise InputError('FILE', f'{name_of(path)} has two columns named {shown(name)}: '
                                     'kdf import needs each name once')
        seen.add(name)
    return columns, delimiter


def _time_column(columns, time, path):
    """The index of the time column: the one named ``time``, else the one found by its name
    or unit."""
    names = [name for name, _ in columns]
    if time is not None:
        if time not in names:
            raise InputError('map.time', f'{shown(time)} is not a column of {name_of(path)} '
                                         f'(columns: {shown(", ".join(names), 300, quote=False)})')
        return names.index(time)
    found = [i for i, (name, unit) in enumerate(columns)
             if name.lower() in TIME_NAMES or unit == 's']
    if len(found) != 1:
        which = 'none is' if not found else ', '.join(names[i] for i in found) + ' are'
        raise InputError('map.time', f'{name_of(path)}: name its time column in the map\'s '
                                     f'time ({which} named time, t or timestamp or in s)')
    return found[0]


def _table(path, count, delimiter, decimal):
    """The cells below the header as float64 (NaN where empty)."""
    import pandas
    try:
        frame = pandas.read_csv(path, sep=delimiter, decimal=decimal, header=0,
                                names=list(range(count)), dtype=np.float64, engine='c',
                                encoding='utf-8-sig', skip_blank_lines=True)
    except (ValueError, pandas.errors.ParserError, UnicodeDecodeError) as error:
        text = str(error).strip().splitlines()
        raise InputError('FILE', f'{name_of(path)}: a cell is not a number or a line has '
                                 f'more cells than the header row: '
                                 f'{shown(text[-1] if text else error, 200, quote=False)}'
                         ) from None
    table = frame.to_numpy(dtype=np.float64)
    if not table.shape[0]:
        raise InputError('FILE', f'{name_of(path)} has a header row but no data')
    return table
