"""The channels of a test-bench file, whatever its format: each with its unit, its length and
the time base of its group (a start time and the sample times in seconds from it), its values
read when they are needed. ``read_recording`` opens an MDF4, TDMS or CSV file by its content.

Bad input raises InputError naming ``FILE`` (the file) or the map's field that chose what
was read."""
import contextlib
import gc
import logging
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kdf_sim.common.validation import InputError, shown

MDF_MAGIC = b'MDF     '  # MDF 3 and 4 files start with it (the version follows)
TDMS_MAGIC = b'TDSm'  # the lead-in of a TDMS segment
CSV_SUFFIXES = ('.csv', '.txt', '.tsv')
NS = 1_000_000_000


@dataclass(frozen=True, eq=False)
class Timebase:
    """Sample times shared by the channels of one group: ``start_ns`` (ns since the Unix epoch,
    UTC) and ``seconds`` after it (float64, non-decreasing); ``label`` names it in messages."""
    label: str
    start_ns: int
    seconds: np.ndarray

    def ns(self) -> np.ndarray:
        """The times as int64 ns since the Unix epoch (rounded to the ns)."""
        return self.start_ns + np.rint(self.seconds * 1e9).astype(np.int64)

    def rate(self) -> float | None:
        """The mean sample rate (Hz), None for fewer than two samples or no time span."""
        n = self.seconds.size
        span = float(self.seconds[-1] - self.seconds[0]) if n else 0.0
        return (n - 1) / span if n > 1 and span > 0 else None

    def same_as(self, other: 'Timebase') -> bool:
        """Whether ``other`` holds the same sample times."""
        return self is other or (self.seconds.size == other.seconds.size
                                 and np.array_equal(self.ns(), other.ns()))


@dataclass(eq=False)
class Channel:
    """A numeric channel: ``name`` in its ``group`` ('' where the format has no groups), its
    ``unit`` ('' if the file gives none), ``length`` samples at the times of ``time`` (None:
    no time base, ``why`` says why), its values (float64) from ``load()``."""
    name: str
    group: str
    unit: str
    length: int
    time: Timebase | None
    load: Callable[[], np.ndarray]
    why: str = ''


@dataclass
class Recording:
    """The channels of one file (``kind`` MDF4, TDMS or CSV), its own start time (ns since the
    Unix epoch, None if it has none), what could not be imported (``skipped``: (name, group,
    why)) and what the reading library warned of (``notes``); ``close()`` releases the file."""
    path: Path
    kind: str
    start_ns: int | None
    channels: list[Channel]
    skipped: list[tuple[str, str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    close: Callable[[], object] = lambda: None

    def key(self, channel: Channel) -> str:
        """The name a map gives ``channel`` by: its name, or GROUP/NAME where another group
        has a channel of that name."""
        twins = [c for c in self.channels if c.name == channel.name]
        return channel.name if len(twins) == 1 else f'{channel.group}/{channel.name}'

    def find(self, key: str, where: str) -> Channel:
        """The channel whose ``key`` is ``key``; InputError naming ``where`` if there is none
        (the keys listed) or the name is that of channels in several groups."""
        for channel in self.channels:
            if self.key(channel) == key:
                return channel
        twins = [f'{c.group}/{c.name}' for c in self.channels if c.name == key]
        if twins:
            raise InputError(where, f'{shown(key)} names channels of several groups: give '
                                    f'GROUP/NAME ({shown(", ".join(twins), 200, quote=False)})')
        if any(name == key for name, _, _ in self.skipped):
            why = next(w for name, _, w in self.skipped if name == key)
            raise InputError(where, f'{shown(key)} cannot be imported: {why}')
        keys = ', '.join(self.key(c) for c in self.channels) or 'none'
        raise InputError(where, f'{shown(key)} is not a channel of {name_of(self.path)} '
                                f'(channels: {shown(keys, 300, quote=False)})')


@contextlib.contextmanager
def library_log(name: str, opening: bool = False) -> Iterator[list[str]]:
    """The warnings the library logging as ``name`` gives in the block, collected instead of
    printed (kdf reports them itself, an error in one line); when ``opening`` a file, what the
    library's objects complain of when collected after a failure is dropped with them."""
    notes = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = lambda record: notes.append(record.getMessage().splitlines()[0])
    top = logging.getLogger(name)
    # The library's module loggers may print themselves (npTDMS's do): theirs go to ``top``.
    loggers = [top] + [logging.getLogger(n) for n in list(logging.root.manager.loggerDict)
                       if n.startswith(f'{name}.')]
    saved = [(logger, logger.handlers, logger.propagate) for logger in loggers]
    for logger in loggers:
        logger.handlers = [handler] if logger is top else []
        logger.propagate = logger is not top
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None
    try:
        yield notes
    finally:
        if opening:
            gc.collect()  # a half-made reader object freed here, its complaints unheard
        sys.unraisablehook = hook
        for logger, handlers, propagate in saved:
            logger.handlers, logger.propagate = handlers, propagate


def check_unique(channels: list[Channel], path: Path) -> None:
    """InputError for two channels of one name in one group: no map can tell them apart."""
    seen = set()
    for channel in channels:
        if (channel.group, channel.name) in seen:
            group = f' of group {shown(channel.group)}' if channel.group else ''
            raise InputError('FILE', f'{name_of(path)} has two channels named '
                                     f'{shown(channel.name)}{group}: kdf import needs each name '
                                     'once in a group')
        seen.add((channel.group, channel.name))


def check_seconds(seconds: np.ndarray, label: str, path: Path) -> np.ndarray:
    """``seconds`` as float64 if they are finite and never go backwards; InputError naming the
    sample where they do not."""
    seconds = np.asarray(seconds, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(seconds))
    if bad.size:
        raise InputError('FILE', f'{name_of(path)}: the time of {label} is not finite at sample '
                                 f'{bad[0] + 1} ({seconds[bad[0]]})')
    back = np.flatnonzero(np.diff(seconds) < 0)
    if back.size:
        i = int(back[0])
        raise InputError('FILE', f'{name_of(path)}: the time of {label} goes backwards at '
                                 f'sample {i + 2} ({seconds[i]:.9g} s, then '
                                 f'{seconds[i + 1]:.9g} s)')
    return seconds


def numeric(values: np.ndarray) -> bool:
    """Whether ``values`` are one number a sample (integers, floats, booleans)."""
    return values.ndim == 1 and values.dtype.kind in 'biuf'


def file_kind(path: Path) -> str:
    """MDF4, TDMS or CSV, by the file's first bytes (a CSV by its name); InputError for
    anything else."""
    try:
        with open(path, 'rb') as stream:
            head = stream.read(8)
    except FileNotFoundError:
        raise InputError('FILE', f'{name_of(path)} does not exist') from None
    except IsADirectoryError:
        raise InputError('FILE', f'{name_of(path)} is a folder, not a file') from None
    except OSError as error:
        raise InputError('FILE', f'{name_of(path)} cannot be read: {error.strerror}') from None
    if head.startswith(MDF_MAGIC):
        return 'MDF4'
    if head.startswith(TDMS_MAGIC):
        return 'TDMS'
    if path.suffix.lower() in CSV_SUFFIXES:
        return 'CSV'
    raise InputError('FILE', f'{name_of(path)} is not an MDF4, TDMS or CSV file (MDF4 and TDMS '
                             'are known by their first bytes, a CSV by a name ending .csv, '
                             '.txt or .tsv)')


def read_recording(path: str | Path, time: str | None = None, delimiter: str | None = None,
                   decimal: str = '.', start_ns: int | None = None) -> Recording:
    """The channels of the MDF4, TDMS or CSV file ``path``; ``time`` names the time channel
    (TDMS) or column (CSV) where it is not found by its name, ``delimiter`` and ``decimal``
    are the CSV's; ``start_ns`` (ns since the Unix epoch) replaces the file's start time (a
    file without one starts at 0), every time base moved with it."""
    path = Path(path)
    kind = file_kind(path)
    if kind != 'CSV' and (delimiter is not None or decimal != '.'):
        raise InputError('map.delimiter' if delimiter is not None else 'map.decimal',
                         f'is for CSV files, and {name_of(path)} is {kind}')
    if kind == 'MDF4':
        if time is not None:
            raise InputError('map.time', 'is for TDMS and CSV files: the channel groups of an '
                                         'MDF4 file have their own master channels')
        from kdf_analysis.rigdata.mdf import read_mdf
        recording = read_mdf(path)
    elif kind == 'TDMS':
        from kdf_analysis.rigdata.tdms import read_tdms
        recording = read_tdms(path, time)
    else:
        from kdf_analysis.rigdata.csvfile import read_csv
        recording = read_csv(path, time, delimiter, decimal)
    check_unique(recording.channels, path)
    if start_ns is not None:
        shift = start_ns - (recording.start_ns or 0)
        moved = {}
        for channel in recording.channels:
            old = channel.time
            if old is not None and id(old) not in moved:
                moved[id(old)] = Timebase(old.label, old.start_ns + shift, old.seconds)
            channel.time = moved[id(old)] if old is not None else None
        recording.start_ns = start_ns
    return recording


def reason(error: BaseException) -> str:
    """The first line of a library's error, cut to 200 characters (its kind if empty)."""
    text = str(error).strip().splitlines()
    return shown(text[0], 200, quote=False) if text else type(error).__name__


def name_of(path: str | Path) -> str:
    """The file's name for a message, cut to 200 characters."""
    return shown(str(path), 200, quote=False)
