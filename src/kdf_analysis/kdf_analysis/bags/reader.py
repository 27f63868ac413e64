"""Signals out of rosbag2 recordings (MCAP or sqlite3), read with ``rosbags``: any bag with
``sensor_msgs/JointState``, not only kdf's own topics, decoded in bulk (``bulk``; signals of
any other message type by path: ``signals``).

Whatever a bag holds, a reader returns a result or raises InputError (a bag that is missing,
not a bag, damaged, or without what was asked for; field ``BAG``, ``--topic`` or ``--joint``),
or ResourceError when the machine has not the memory to hold it."""
import contextlib
import os
import stat
from array import array
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kdf_analysis.bags.angles import from_cycle_start, speed_angles, unwrapped
from kdf_analysis.orders.joints import FIELDS, JointPick, Unwrap
from kdf_analysis.orders.tracker import SpeedAngle
from kdf_sim.common.outputs import ResourceError
from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError, shown

if TYPE_CHECKING:  # rosbags loads where a bag is read
    from rosbags.highlevel import AnyReader

Bag = str | Path  # a rosbag2 folder or file
JOINT_STATE = 'sensor_msgs/msg/JointState'


def read_joint_signal(bag: Bag, topic: str, joint: str, field: str, angle_joint: str | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      angle_from_speed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, shaft angle rad, value) arrays from a JointState topic: the value is the
    ``field`` of ``joint``, the angle the position of ``angle_joint`` (default: ``joint``),
    counted from the first sample's cycle start and unwrapped as the live analysis node
    unwraps it; with ``angle_from_speed`` the angle is that joint's velocity integrated over
    time (from 0 at the first sample). Times are the header stamps (the bag's receive times
    where a stamp is zero), in time order. A sample whose angle or value is NaN or infinite
    stays in the arrays as it is (the tracker skips it) and is left out of the unwrapping.
    ``progress(done, total)`` as the messages are read. InputError for anything the bag
    lacks, and for fewer than two samples with a finite angle and value. Read in bulk
    (``bulk``): the arrays of ``read_joint_signal_per_message``, many times faster."""
    if field not in FIELDS:
        raise InputError('--field', f'{shown(field)} is not one of {", ".join(FIELDS)}')
    pick = JointPick(joint, field, angle_joint or '', angle_from_speed)
    t, a, x = _checked(*_bulk_samples(bag, topic, pick, progress), topic, pick)
    if angle_from_speed:
        return t, speed_angles(t, a), x
    finite = np.isfinite(a)
    if finite.all():  # without masked copies: the memory of the samples, not twice it
        return t, from_cycle_start(unwrapped(a)), x
    a = a.copy()
    a[finite] = unwrapped(a[finite])
    return t, from_cycle_start(a), x


def read_joint_signal_per_message(bag: Bag, topic: str, joint: str, field: str,
                                  angle_joint: str | None = None,
                                  progress: Callable[[int, int], None] | None = None,
                                  angle_from_speed: bool = False
                                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``read_joint_signal`` as kdf read bags before issue 15: every message deserialised by
    rosbags and picked, the angle unwrapped sample by sample (the baseline of ``kdf
    bench``, and the reference the bulk reader is tested against)."""
    if field not in FIELDS:
        raise InputError('--field', f'{shown(field)} is not one of {", ".join(FIELDS)}')
    pick = JointPick(joint, field, angle_joint or '', angle_from_speed)
    times, angles, values = _picked_samples(bag, topic, pick, progress)
    t, a, x = _checked(*(np.frombuffer(v, dtype=float) if len(v) else np.zeros(0) for v in
                         (times, angles, values)), topic, pick)
    if angle_from_speed:
        return t, SpeedAngle().feed(t, a), x
    finite = np.isfinite(a)
    unwrap = Unwrap()
    a = a.copy()
    a[finite] = [unwrap.unwrap(angle) for angle in a[finite].tolist()]
    # Counted from the first sample's cycle start.
    with np.errstate(over='ignore', invalid='ignore'):
        a = a - CYCLE * np.floor(a[finite][0] / CYCLE)
    return t, a, x


def _checked(t, a, x, topic, pick):
    """The samples in time order (stable); InputError naming --joint unless two of them
    have a finite angle and value."""
    usable = int(np.count_nonzero(np.isfinite(a) & np.isfinite(x)))
    if usable < 2:
        bad = len(t) - usable
        bad = f', {bad} of them NaN or infinite' if bad else ''
        raise InputError('--joint', f'{shown(topic, quote=False)} has no {pick.field} of '
                                    f'{shown(pick.joint)} with a {pick.angle_field} of '
                                    f'{shown(pick.angle_joint)} ({len(t)} samples{bad})')
    if np.all(t[1:] >= t[:-1]):
        return t, a, x
    order = np.argsort(t, kind='stable')
    return t[order], a[order], x[order]


def _joint_connections(reader, bag, topic):
    """The JointState connections of ``topic``; InputError naming --topic if there are none."""
    return typed_connections(reader, topic, JOINT_STATE, _name(bag))


def typed_connections(reader: 'AnyReader', topic: str, msgtype: str | tuple[str, ...],
                      where: str) -> list:
    """The connections of ``topic`` with messages of ``msgtype`` (or of any of several);
    InputError naming --topic (and the topics ``where``, a bag's name, has) if there are
    none."""
    msgtypes = (msgtype,) if isinstance(msgtype, str) else msgtype
    on_topic = [c for c in reader.connections if c.topic == topic]
    name = shown(topic, quote=False)
    if not on_topic:
        topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
        raise InputError('--topic', f'{name} is not in {where} (topics: '
                                    f'{shown(topics, 200, quote=False)})')
    connections = [c for c in on_topic if c.msgtype in msgtypes]
    if not connections:
        raise InputError('--topic', f'{name} holds {shown(on_topic[0].msgtype, quote=False)}'
                                    f', not {" or ".join(msgtypes)}')
    return connections


def _bulk_samples(bag, topic, pick, progress):
    """The stamps, angles and values ``pick`` takes from the JointState messages on
    ``topic``, in the bag's order, decoded in bulk."""
    from kdf_analysis.bags.bulk import decode
    from kdf_analysis.bags.paths import SignalPath, resolve, stamp_paths
    with reading(bag) as reader:
        connections = _joint_connections(reader, bag, topic)
        fielddefs = reader.typestore.fielddefs
        wanted = ((pick.field, pick.joint), (pick.angle_field, pick.angle_joint))
        try:
            paths = [resolve(SignalPath(topic, f'{f}[{j}]', ((f, j),)), JOINT_STATE, fielddefs,
                             '--topic').steps for f, j in wanted]
        except InputError:
            paths = []
        stamps = stamp_paths(JOINT_STATE, fielddefs)
        if not paths or stamps is None:
            raise InputError('--topic', f'{shown(topic, quote=False)}: the bag\'s definition of '
                                        f'{JOINT_STATE} lacks name, position, velocity or effort')
        columns = decode(reader, connections, JOINT_STATE, paths,
                         (stamps[0].steps, stamps[1].steps), progress)
        if progress:
            progress(1, 1)
    times, zero = columns.stamp, columns.stamp <= 0
    if zero.any():  # a zero stamp: the receive time instead
        times[zero] = columns.receive[zero]
    picked = columns.present[0] & columns.present[1]
    if picked.all():  # no copies: the columns are the samples
        return times, columns.values[1], columns.values[0]
    return times[picked], columns.values[1][picked], columns.values[0][picked]


def _picked_samples(bag, topic, pick, progress):
    """The stamps, angles and values ``pick`` takes from the JointState messages on
    ``topic``, in the bag's order (arrays of doubles: 8 bytes a number)."""
    with reading(bag) as reader:
        connections = _joint_connections(reader, bag, topic)
        name = shown(topic, quote=False)
        total = sum(c.msgcount for c in connections) or 1
        times, angles, values = array('d'), array('d'), array('d')
        messages = reader.messages(connections=connections)
        for done, (connection, bag_time, raw) in enumerate(messages, start=1):
            msg = reader.deserialize(raw, connection.msgtype)
            try:
                picked = pick.pick(msg)
            except (AttributeError, TypeError):  # the bag defines JointState otherwise
                raise InputError('--topic', f'{name}: the bag\'s definition of {JOINT_STATE} '
                                            'lacks name, position, velocity or effort') from None
            if picked is None:
                continue
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            times.append(stamp if stamp > 0 else bag_time * 1e-9)
            angles.append(picked[1])
            values.append(picked[0])
            if progress and done % 2000 == 0:
                progress(done, total)
        if progress:
            progress(total, total)
    return times, angles, values


def open_bag(bag: Bag) -> 'AnyReader':
    """An open rosbags AnyReader of ``bag`` (a rosbag2 folder or file); InputError naming the
    bag if it does not exist or cannot be read."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    if not str(bag):
        raise InputError('BAG', 'is empty: give a rosbag2 folder or file')
    path = Path(bag)
    try:
        kind = path.stat().st_mode
    except FileNotFoundError:
        raise InputError('BAG', f'{_name(bag)} does not exist') from None
    except OSError as error:  # a name too long, a loop of links, a folder not searchable
        raise InputError('BAG', f'{_name(bag)} cannot be read: {error.strerror}') from None
    if not (stat.S_ISDIR(kind) or stat.S_ISREG(kind)):  # a pipe or a device: no bag
        raise InputError('BAG', f'{_name(bag)} is neither a folder nor a file')
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except MemoryError as error:
        raise _memory(bag, error) from None
    except Exception as error:  # rosbags raises several kinds for broken bags
        hint = ''
        if path.is_dir() and not (path / 'metadata.yaml').exists() and any(path.glob('*.mcap')):
            hint = (' (a recording that was never closed? kdf recover BAG --out NEW reads its '
                    'complete chunks)')
        raise InputError('BAG', f'{_name(bag)} cannot be read as a rosbag2: {_reason(error)}'
                                f'{hint}') from None
    return reader


def bag_topics(bag: Bag, topics: list[str] | None = None) -> tuple[dict[str, str], float]:
    """{topic: message type} of the bag's topics that hold messages (only ``topics`` if
    given) and the bag's duration (s, 0 or more); InputError for a requested topic the bag
    lacks or a bag without messages."""
    with reading(bag) as reader:
        held = {c.topic: c.msgtype for c in reader.connections if c.msgcount > 0}
        duration = max((reader.end_time - reader.start_time) * 1e-9, 0.0) if held else 0.0
    if topics:
        missing = [t for t in topics if t not in held]
        if missing:
            have = ', '.join(sorted(held)) or 'none'
            raise InputError('--topics', f'{shown(", ".join(missing), 200, quote=False)} not in '
                                         f'{_name(bag)} with messages (topics: '
                                         f'{shown(have, 200, quote=False)})')
        held = {t: held[t] for t in topics}
    if not held:
        raise InputError('BAG', f'{_name(bag)} holds no messages')
    return held, duration


def raw_messages(bag: Bag, topics: set[str]) -> Iterator[tuple[int, str, bytes]]:
    """(receive time ns, topic, CDR bytes) of ``topics`` in time order, streamed; InputError
    if the bag turns out damaged on the way."""
    with reading(bag) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for connection, bag_time, raw in reader.messages(connections=connections):
            yield bag_time, connection.topic, bytes(raw)


@contextlib.contextmanager
def reading(bag: Bag) -> Iterator['AnyReader']:
    """An open reader of ``bag`` (``open_bag``), closed on leaving; anything rosbags raises
    on the way becomes an InputError saying the bag is damaged (a MemoryError of kdf's own
    arrays a ResourceError)."""
    reader = open_bag(bag)
    try:
        yield reader
    except (InputError, ResourceError, GeneratorExit):
        raise
    except MemoryError as error:
        raise _memory(bag, error) from None
    except Exception as error:
        raise InputError('BAG', f'{_name(bag)} is damaged: {_reason(error)}') from None
    finally:
        with contextlib.suppress(Exception):  # a damaged bag may fail to close, too
            reader.close()


def _memory(bag, error):
    """The error for a MemoryError while ``bag`` is read: rosbags asking for it is a damaged
    length in the bag (it reads a record of the size the file claims), an InputError; kdf's
    own arrays growing beyond the machine's memory, a ResourceError."""
    frame = error.__traceback__
    while frame.tb_next is not None:
        frame = frame.tb_next
    if f'{os.sep}rosbags{os.sep}' in frame.tb_frame.f_code.co_filename:
        return InputError('BAG', f'{_name(bag)} is damaged: a record claims more memory than '
                                 'there is')
    return ResourceError(f'{_name(bag)}: not enough memory to read it')


def _name(bag):
    """The bag's path for a message, cut to 200 characters."""
    return shown(str(bag), 200, quote=False)


def _reason(error):
    text = str(error).strip().splitlines()
    return shown(text[0], 200, quote=False) if text else type(error).__name__
