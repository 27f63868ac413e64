"""Signals named by path read out of a bag and put on one time base (pure; no rclpy).

Each topic is read once, every path on it at the same time (``bulk``). Its times are the
header stamps where the type has a header (a zero stamp replaced by the receive time, as
``read_joint_signal`` does), else the bag's receive (log) times; where the stamps do not
increase message by message, the receive times are taken if they do, and where neither
does, that is an InputError naming the option. The signal keeps its own times; the shaft
angle, from another topic at another rate, is put onto them (``angles.onto``)."""
import json
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from kdf_analysis.bags import angles
from kdf_analysis.bags.bulk import decode
from kdf_analysis.bags.options import AngleSource
from kdf_analysis.bags.paths import SignalPath, resolve, stamp_paths
from kdf_analysis.bags.reader import Bag, _name, reading
from kdf_sim.common.validation import InputError, shown

STAMP, RECEIVE = 'header.stamp', 'receive time'
ANGLE_KINDS = ('position', 'speed', 'pulses')


@dataclass
class Series:
    """The samples of one path: times (s, increasing), values, the clock of the times, and
    the unit the bag gives the path ('' where it gives none)."""
    path: SignalPath
    time: np.ndarray
    value: np.ndarray
    clock: str
    unit: str = ''


@dataclass
class Samples:
    """A signal with its shaft angle on its own times, and what they were made of."""
    time: np.ndarray
    angle: np.ndarray
    value: np.ndarray
    info: dict = field(default_factory=dict)


def read_series(bag: Bag, wanted: dict[str, SignalPath],
                progress: Callable[[int, int], None] | None = None) -> dict[str, Series]:
    """{option: Series} of the paths ``wanted`` (each named by its option): the bag opened
    once, each topic read once; ``progress(messages done, messages)``."""
    topics = {}
    for option, path in wanted.items():
        topics.setdefault(path.topic, []).append((option, path))
    found = {}
    with reading(bag) as reader:
        units = _units(reader)
        chosen = {topic: _connections(reader, bag, items) for topic, items in topics.items()}
        total = sum(c.msgcount for connections, *_ in chosen.values() for c in connections)
        done = 0
        for topic, (connections, msgtype, resolved) in chosen.items():
            def step(count, _, before=done):
                if progress:
                    progress(before + count, max(total, before + count))
            stamps = stamp_paths(msgtype, reader.typestore.fielddefs)
            columns = decode(reader, connections, msgtype, [r.steps for _, r in resolved],
                             stamps and (stamps[0].steps, stamps[1].steps), step)
            done += columns.receive.size
            times, clock = _clock(columns, resolved[0][0], topic)
            for k, (option, r) in enumerate(resolved):
                present, values = columns.present[k], columns.values[k]
                if not present.any():
                    raise InputError(option, f'{r.path}: none of the {present.size} messages on '
                                             f'{topic} has it (a joint not in their names, an '
                                             'index beyond their arrays)')
                kept = times
                if not present.all():  # else no copies: the columns are the series
                    values, kept = values[present], times[present]
                found[option] = Series(r.path, kept, values, clock, units.get(str(r.path), ''))
            del columns  # its log times and masks, before the next topic's are read
    return found


def _units(reader):
    """{TOPIC:FIELD: unit} of a bag's custom data ``kdf.units`` (what kdf import writes);
    empty for a bag without it."""
    units = {}
    for bag in reader.readers:
        custom = getattr(getattr(getattr(bag, 'storage', None), 'metadata', None), 'custom',
                         None)
        try:
            given = json.loads((custom or {}).get('kdf.units', '{}'))
        except (TypeError, ValueError):
            continue  # custom data of another tool
        if isinstance(given, dict):
            units.update({str(k): str(v) for k, v in given.items()})
    return units


def _connections(reader, bag, items):
    """(connections, message type, [(option, resolved path)]) of the paths ``items`` on one
    topic: the topic's connections of the first type that every path resolves in."""
    option, path = items[0]
    on_topic = [c for c in reader.connections if c.topic == path.topic]
    if not on_topic:
        topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
        raise InputError(option, f'{path}: {shown(path.topic, quote=False)} is not in '
                                 f'{_name(bag)} (topics: {shown(topics, 200, quote=False)})')
    types = list(dict.fromkeys(c.msgtype for c in on_topic))
    fielddefs = reader.typestore.fielddefs
    first_error = None
    for msgtype in types:
        try:
            resolved = [(o, resolve(p, msgtype, fielddefs, o)) for o, p in items]
        except InputError as error:
            first_error = first_error or error
            continue
        return [c for c in on_topic if c.msgtype == msgtype], msgtype, resolved
    raise first_error


def _clock(columns, option, topic):
    """(times s, clock) of a topic's messages: their header stamps (zero ones replaced by the
    receive time) if they increase, else the receive times if they do."""
    stamps = columns.stamp
    if stamps is not None:
        zero = stamps <= 0
        if zero.any():
            stamps[zero] = columns.receive[zero]
        stamps_back = _first_back(stamps)
        if stamps_back is None:
            return stamps, STAMP
    receive = columns.receive
    back = _first_back(receive)
    if back is None:
        return receive, RECEIVE
    i = back
    told = (f'the receive time of message {i + 2} is {receive[i + 1]:.9g} s, of message '
            f'{i + 1} {receive[i]:.9g} s')
    if stamps is not None:
        j = stamps_back
        raise InputError(option, f'{topic}: neither the header stamps nor the receive times '
                                 f'increase (the stamp of message {j + 2} is {stamps[j + 1]:.9g} '
                                 f's, of message {j + 1} {stamps[j]:.9g} s; {told})')
    raise InputError(option, f'{topic} has no header stamps and its receive times do not '
                             f'increase ({told})')


def _first_back(times):
    """The index of the first time not after the one before it (minus one), or None."""
    back = np.flatnonzero(times[1:] <= times[:-1])
    return int(back[0]) if back.size else None


def order_samples(bag: Bag, signal: SignalPath, source: AngleSource, signal_option: str,
                  progress: Callable[[int, int], None] | None = None) -> Samples:
    """The signal at ``signal`` on its own times with the shaft angle of ``source`` put on
    them (NaN outside the angle's span: the tracker skips those samples)."""
    series = read_series(bag, {signal_option: signal, source.option: source.path}, progress)
    x, s = series[signal_option], series[source.option]
    t_angle, angle, extra = angle_of(s, source)
    info = {'signal': str(signal), 'unit': x.unit, 'time_source': x.clock,
            'angle': str(source.path),
            'angle_from': source.kind, 'angle_time_source': s.clock, **extra}
    return Samples(x.time, angles.onto(t_angle, angle, x.time, source.option,
                                       str(source.path)), x.value, info)


def angle_of(series: Series, source: AngleSource,
             from_cycle: bool = True) -> tuple[np.ndarray, np.ndarray, dict]:
    """(times, angles, what the pulse repair found) of the shaft angle ``source`` names; a
    position counted from its first cycle start unless not ``from_cycle``."""
    what = str(source.path)
    if source.kind == 'position':
        return (*angles.position_angle(series.time, series.value, source.option, what,
                                       from_cycle), {})
    if source.kind == 'speed':
        return (*angles.integrated_angle(series.time, series.value, source.option, what), {})
    times, pulse_angles, report = angles.pulse_angle(
        series.time, series.value, source.pulses_per_rev, source.missing_teeth, source.option,
        what)
    return times, pulse_angles, {'pulses': {
        'pulses': report.pulses, 'spurious': len(report.spurious),
        'missing': report.missing_count, 'references': len(report.references),
        'irregular': len(report.irregular)}}
