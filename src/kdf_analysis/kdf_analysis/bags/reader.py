"""Signals out of rosbag2 recordings (MCAP or sqlite3), read with ``rosbags``: any bag with
``sensor_msgs/JointState``, not only kdf's own topics."""
import contextlib
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kdf_analysis.orders.joints import FIELDS, JointPick, Unwrap
from kdf_analysis.orders.tracker import SpeedAngle
from kdf_sim.common.units import CYCLE
from kdf_sim.common.validation import InputError

if TYPE_CHECKING:  # rosbags loads where a bag is read
    from rosbags.highlevel import AnyReader

Bag = str | Path  # a rosbag2 folder or file


def read_joint_signal(bag: Bag, topic: str, joint: str, field: str, angle_joint: str | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      angle_from_speed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, shaft angle rad, value) arrays from a JointState topic: the value is the
    ``field`` of ``joint``, the angle the position of ``angle_joint`` (default: ``joint``),
    counted from the first sample's cycle start and unwrapped as the live analysis node
    unwraps it; with ``angle_from_speed`` the angle is that joint's velocity integrated over
    time (from 0 at the first sample). Times are the header stamps (the bag's receive times
    where a stamp is zero). ``progress(done, total)`` every 2000 messages. InputError for
    anything the bag lacks."""
    if field not in FIELDS:
        raise InputError('--field', f'{field!r} is not one of {", ".join(FIELDS)}')
    pick = JointPick(joint, field, angle_joint or '', angle_from_speed)
    times, angles, values = _picked_samples(bag, topic, pick, progress)
    if len(times) < 2:
        raise InputError('--joint', f'{topic} has no {field} of {joint!r} with a '
                                    f'{pick.angle_field} of {pick.angle_joint!r} '
                                    f'({len(times)} samples)')
    t, a, x = (np.asarray(v, dtype=float) for v in (times, angles, values))
    order = np.argsort(t, kind='stable')
    t, a, x = t[order], a[order], x[order]
    if angle_from_speed:
        return t, SpeedAngle().feed(t, a), x
    unwrap = Unwrap()
    a = np.array([unwrap.unwrap(angle) for angle in a.tolist()])
    # Counted from the first sample's cycle start.
    a = a - CYCLE * math.floor(a[0] / CYCLE)
    return t, a, x


def _picked_samples(bag, topic, pick, progress):
    """The stamps, angles and values ``pick`` takes from the JointState messages on
    ``topic``, in the bag's order."""
    with reading(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            raise InputError('--topic', f'{topic} is not in {bag} (topics: {topics})')
        if connections[0].msgtype != 'sensor_msgs/msg/JointState':
            raise InputError('--topic', f'{topic} holds {connections[0].msgtype}, '
                                        'not sensor_msgs/msg/JointState')
        total = sum(c.msgcount for c in connections) or 1
        times, angles, values = [], [], []
        messages = reader.messages(connections=connections)
        for done, (connection, bag_time, raw) in enumerate(messages, start=1):
            msg = reader.deserialize(raw, connection.msgtype)
            picked = pick.pick(msg)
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
    path = Path(bag)
    if not path.exists():
        raise InputError('BAG', f'{bag} does not exist')
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as error:  # rosbags raises several kinds for broken bags
        hint = ''
        if path.is_dir() and not (path / 'metadata.yaml').exists() and any(path.glob('*.mcap')):
            hint = (' (a recording that was never closed? kdf recover BAG --out NEW reads its '
                    'complete chunks)')
        raise InputError('BAG', f'{bag} cannot be read as a rosbag2: {_reason(error)}{hint}'
                         ) from None
    return reader


def bag_topics(bag: Bag, topics: list[str] | None = None) -> tuple[dict[str, str], float]:
    """{topic: message type} of the bag's topics that hold messages (only ``topics`` if
    given); InputError for a requested topic the bag lacks or a bag without messages."""
    with reading(bag) as reader:
        held = {c.topic: c.msgtype for c in reader.connections if c.msgcount > 0}
        duration = (reader.end_time - reader.start_time) * 1e-9 if held else 0.0
    if topics:
        missing = [t for t in topics if t not in held]
        if missing:
            raise InputError('--topics', f'{", ".join(missing)} not in {bag} with messages '
                                         f'(topics: {", ".join(sorted(held)) or "none"})')
        held = {t: held[t] for t in topics}
    if not held:
        raise InputError('BAG', f'{bag} holds no messages')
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
    on the way becomes an InputError saying the bag is damaged."""
    reader = open_bag(bag)
    try:
        yield reader
    except (InputError, GeneratorExit):
        raise
    except Exception as error:
        raise InputError('BAG', f'{bag} is damaged: {_reason(error)}') from None
    finally:
        reader.close()


def _reason(error):
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
