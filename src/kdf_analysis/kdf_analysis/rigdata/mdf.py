"""ASAM MDF4 files (asammdf): every numeric channel with the master time of its channel group
(seconds from the file's start time, the header's ns since the Unix epoch); channels of a group
without a time master are kept with the reason, so that importing one is a clear error."""
from pathlib import Path

import numpy as np

from kdf_analysis.rigdata.channels import (
    Channel,
    Recording,
    Timebase,
    check_seconds,
    library_log,
    name_of,
    reason,
)
from kdf_sim.common.validation import InputError, shown

NUMERIC_TYPES = range(6)  # MDF4 data types 0-5: unsigned, signed integers and floats
NUMERIC_CONVERSIONS = range(7)  # none, linear, rational, algebraic, tables, range to value
MASTER, VIRTUAL_MASTER = 2, 3  # channel types
LOCAL_TIME = 1  # the header's flag: its start time is local time, not UTC
SYNC = {0: 'none', 1: 'time', 2: 'angle', 3: 'distance', 4: 'index'}


def read_mdf(path: Path) -> Recording:
    """The channels of the MDF4 file ``path`` (their values read on demand, the file open
    until ``Recording.close``); InputError if it is no MDF4 file asammdf reads."""
    from asammdf import MDF
    failure = None
    with library_log('asammdf', opening=True) as notes:
        try:
            mdf = MDF(path)
        except MemoryError:
            failure = 'is damaged: a block claims more memory than there is'
        except Exception as error:  # asammdf raises many kinds for a damaged file
            failure = f'cannot be read as MDF4: {reason(error)}'
    if failure is not None:  # raised here, so that asammdf's half-read file is gone
        raise InputError('FILE', f'{name_of(path)} {failure}')
    try:
        if not str(mdf.version).startswith('4'):
            raise InputError('FILE', f'{name_of(path)} is MDF {mdf.version}: kdf import reads '
                                     'MDF 4 (asammdf converts: MDF(file).convert("4.10"))')
        recording = Recording(path, 'MDF4', int(mdf.header.abs_time), [], close=mdf.close,
                              notes=notes)
        if mdf.header.time_flags & LOCAL_TIME:
            notes.append('its start time is local time of an unknown zone: taken as UTC (the '
                         "map's start_time replaces it)")
        with library_log('asammdf') as more:
            for index, group in enumerate(mdf.groups):
                _add_group(mdf, index, group, recording)
        notes += more
    except InputError:
        mdf.close()
        raise
    except Exception as error:  # a damaged block met on the way
        mdf.close()
        raise InputError('FILE', f'{name_of(path)} is damaged: {reason(error)}') from None
    return recording


def _add_group(mdf, index, group, recording):
    """The channels of channel group ``index`` into ``recording``, with its master time."""
    label = str(index)
    master = mdf.masters_db.get(index)
    time, why = None, ''
    if master is None:
        why = f'channel group {index} has no master channel (no time base)'
    elif group.channels[master].sync_type != 1:
        kind = SYNC.get(group.channels[master].sync_type, 'unknown')
        why = f'the master of channel group {index} is {kind}, not time (no time base)'
    else:
        seconds = check_seconds(mdf.get_master(index), f'channel group {index}',
                                recording.path)
        time = Timebase(f'channel group {index}', recording.start_ns, seconds)
    cycles = int(group.channel_group.cycles_nr)
    for number, channel in enumerate(group.channels):
        if number == master or channel.channel_type in (MASTER, VIRTUAL_MASTER):
            continue
        conversion = channel.conversion
        if (channel.data_type not in NUMERIC_TYPES or channel.component_addr
                or (conversion is not None
                    and conversion.conversion_type not in NUMERIC_CONVERSIONS)):
            recording.skipped.append((channel.name, label, 'not one number a sample'))
            continue
        unit = channel.unit or (conversion.unit if conversion is not None else '') or ''
        recording.channels.append(Channel(
            channel.name, label, str(unit).strip(), cycles, time,
            lambda n=channel.name, g=index, i=number: _samples(mdf, n, g, i, recording.path),
            why))


def _samples(mdf, name, group, index, path):
    """The values of one channel as float64, NaN where the file marks a sample invalid."""
    failure = None
    with library_log('asammdf'):
        try:
            signal = mdf.get(name, group=group, index=index)
        except Exception as error:  # a damaged data block
            failure = reason(error)
    if failure is not None:
        raise InputError('FILE', f'{name_of(path)}: channel {shown(name)} of group {group} '
                                 f'cannot be read: {failure}')
    values = np.asarray(signal.samples, dtype=np.float64)
    if signal.invalidation_bits is not None:
        invalid = np.asarray(signal.invalidation_bits, dtype=bool)
        values = np.where(invalid, np.nan, values)
    return values

