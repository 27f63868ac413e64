"""NI TDMS files (npTDMS): every numeric channel with its time, from its waveform properties
(``wf_start_time`` + ``wf_start_offset`` + i ``wf_increment``) or from the time channel of
its group (seconds, or TDMS timestamps); the file starts at the earliest absolute time it
holds (none: 0). Channels without either keep the reason, so that importing one is a clear
error."""
from pathlib import Path

import numpy as np

from kdf_analysis.rigdata.channels import (
    NS,
    Channel,
    Recording,
    Timebase,
    check_seconds,
    library_log,
    name_of,
    reason,
)
from kdf_sim.common.validation import InputError, shown

TDMS_EPOCH = 2_082_844_800  # s from 1904-01-01 (TDMS time zero) to 1970-01-01, both UTC
TIME_NAMES = ('time', 't', 'timestamp')


def read_tdms(path: Path, time: str | None = None) -> Recording:
    """The channels of the TDMS file ``path`` (values read on demand, the file open until
    ``Recording.close``); ``time`` names the time channel of groups without waveform
    properties (default: the one named time, t or timestamp, or with unit s)."""
    from nptdms import TdmsFile
    failure = None
    with library_log('nptdms', opening=True) as notes:
        try:
            tdms = TdmsFile.open(path, raw_timestamps=True)
        except MemoryError:
            failure = 'is damaged: a segment claims more memory than there is'
        except Exception as error:  # npTDMS raises many kinds for a damaged file
            failure = f'cannot be read as TDMS: {reason(error)}'
    if failure is not None:
        raise InputError('FILE', f'{name_of(path)} {failure}')
    try:
        with library_log('nptdms') as more:
            groups = [(group, _group_time(group, time, path)) for group in tdms.groups()]
        starts = [s for _, (_, s) in groups if s is not None]
        starts += [_ns(c.properties['wf_start_time']) for g, _ in groups for c in g.channels()
                   if _waveform(c) and 'wf_start_time' in c.properties]
        start = min(starts) if starts else None
        recording = Recording(path, 'TDMS', start, [], close=tdms.close, notes=notes + more)
        for group, (clock, _) in groups:
            _add_group(group, clock, recording, 0 if start is None else start)
    except InputError:
        tdms.close()
        raise
    except Exception as error:  # a damaged segment met on the way
        tdms.close()
        raise InputError('FILE', f'{name_of(path)} is damaged: {reason(error)}') from None
    if time is not None and not any(c.name == time for g, _ in groups for c in g.channels()):
        tdms.close()
        raise InputError('map.time', f'{shown(time)} is no channel of {name_of(path)}')
    return recording


def _group_time(group, time, path):
    """(the time channel of ``group`` and its times: (channel, ns or seconds, absolute), its
    first absolute ns or None) or (None, None) if it has none."""
    named = [c for c in group.channels()
             if (c.name == time if time is not None else
                 c.name.lower() in TIME_NAMES or _unit(c) == 's')]
    if len(named) != 1:
        return None, None
    channel = named[0]
    data = channel[:]
    if hasattr(data, 'seconds'):  # TDMS timestamps: absolute
        ns = _ns_array(data)
        check_seconds((ns - ns[0]) * 1e-9 if ns.size else ns, f'{shown(channel.name)}',
                      path)
        return (channel, ns, True), (int(ns[0]) if ns.size else None)
    if not (data.ndim == 1 and data.dtype.kind in 'iuf'):
        return None, None
    label = f'{shown(channel.name)} of group {shown(group.name)}'
    return (channel, check_seconds(data, label, path), False), None


def _add_group(group, clock, recording, start):
    """The numeric channels of ``group`` into ``recording``, each with its time base."""
    shared = {}
    for channel in group.channels():
        if clock is not None and channel is clock[0]:
            continue
        if channel.dtype is None or np.dtype(channel.dtype).kind not in 'biuf':
            recording.skipped.append((channel.name, group.name, 'not one number a sample'))
            continue
        n = len(channel)
        time, why = None, ''
        if _waveform(channel):
            time = _waveform_time(channel, n, start, shared, recording.path)
        elif clock is not None:
            time = _clock_time(group, clock, n, start, shared)
            if time is None:
                why = (f'its {n} samples do not match the {len(clock[1])} of the time channel '
                       f'{shown(clock[0].name)} of group {shown(group.name)}')
        else:
            why = (f'group {shown(group.name)} has no time channel and the channel no '
                   'waveform properties (wf_increment): no time base (name the time channel '
                   'with the map\'s time)')
        recording.channels.append(Channel(channel.name, group.name, _unit(channel), n, time,
                                          lambda c=channel: _values(c), why))


def _values(channel):
    """A channel's values as float64 (npTDMS's warnings of a cut file are noted at opening)."""
    with library_log('nptdms'):
        return np.asarray(channel[:], np.float64)


def _waveform_time(channel, n, start, shared, path):
    """The time base of a waveform channel: its start time, offset and increment."""
    properties = channel.properties
    increment = properties['wf_increment']
    offset = float(properties.get('wf_start_offset', 0.0))
    if not (np.isfinite(increment) and increment > 0 and np.isfinite(offset)):
        raise InputError('FILE', f'{name_of(path)}: channel {shown(channel.name)} has '
                                 f'wf_increment {increment} and wf_start_offset {offset}: the '
                                 'increment must be a positive number of seconds')
    begin = _ns(properties['wf_start_time']) if 'wf_start_time' in properties else start
    key = (begin, offset, float(increment), n)
    if key not in shared:
        shared[key] = Timebase(f'waveform {shown(channel.name)}', begin,
                               offset + np.arange(n) * float(increment))
    return shared[key]


def _clock_time(group, clock, n, start, shared):
    """The time base the group's time channel gives a channel of ``n`` samples (None if the
    lengths differ)."""
    channel, times, absolute = clock
    if len(times) != n:
        return None
    if 'clock' not in shared:
        label = f'time channel {shown(channel.name)} of group {shown(group.name)}'
        shared['clock'] = (Timebase(label, start, (times - start) * 1e-9) if absolute
                           else Timebase(label, start, times))
    return shared['clock']


def _waveform(channel):
    return 'wf_increment' in channel.properties


def _unit(channel):
    return str(channel.properties.get('unit_string', '')).strip()


def _ns(stamp):
    """A TDMS timestamp (seconds from 1904 and 2^-64 fractions) as ns since the Unix epoch,
    rounded to the ns."""
    return (int(stamp.seconds) - TDMS_EPOCH) * NS + ((int(stamp.second_fractions) * NS
                                                      + 2 ** 63) >> 64)


def _ns_array(stamps):
    """TDMS timestamps as int64 ns since the Unix epoch, each rounded to the ns."""
    seconds = stamps['seconds'].astype(np.int64) - TDMS_EPOCH
    fractions = stamps['second_fractions'].astype(np.uint64)
    # ns = fractions * 1e9 / 2^64, rounded: in two 32-bit halves to stay within 64 bits.
    high, low = fractions >> np.uint64(32), fractions & np.uint64(0xFFFFFFFF)
    ns = (high * np.uint64(NS) + ((low * np.uint64(NS)) >> np.uint64(32))
          + np.uint64(2 ** 31)) >> np.uint64(32)
    return seconds * NS + ns.astype(np.int64)
