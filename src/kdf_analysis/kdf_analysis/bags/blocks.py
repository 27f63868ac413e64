"""Samples in blocks (``kdf_msgs/SampleBlock``: consecutive samples of several channels at
one sample period, channel after channel) as order tracking takes them: the value of one
joint's field and the shaft angle from another joint's position or velocity, live a block at
a time (the analysis node, ``BlockSamples``) or out of a recording (``read_block_signal``;
``read_signal`` reads either kind of topic).

A channel is named ``joint/field`` (``crankshaft/velocity``) with the fields of
``sensor_msgs/JointState``; sample i of a block is stamped ``round(i * sample_period * 1e9)``
ns after the block's stamp, so that its time is the one a JointState of that sample has."""
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from kdf_analysis.bags.angles import from_cycle_start, speed_angles, unwrapped
from kdf_analysis.bags.reader import (
    JOINT_STATE,
    Bag,
    read_joint_signal,
    reading,
    typed_connections,
)
from kdf_analysis.orders.joints import FIELDS, JointPick
from kdf_sim.common.validation import InputError, shown

SAMPLE_BLOCK = 'kdf_msgs/msg/SampleBlock'
NANOSECONDS = 1_000_000_000


def block_stamps_ns(stamp_ns: int, sample_period: float, count: int) -> np.ndarray:
    """The stamps (ns) of the ``count`` samples of a block stamped ``stamp_ns`` with
    ``sample_period`` (s) between its samples."""
    return stamp_ns + np.rint(np.arange(count) * (sample_period * 1e9)).astype(np.int64)


class _Sample:
    """One sample of a block as a JointState brings it: the two joints ``JointPick`` asks
    for and their fields (NaN where the block has no channel for them)."""

    __slots__ = ('name', 'position', 'velocity', 'effort')


class BlockSamples:
    """The value and angle ``pick`` takes, out of blocks: ``picked`` finds them in a block,
    ``samples`` turns them into one JointState-like sample after another (for
    ``kdf_analysis.orders.joints.JointSamples``, which checks and unwraps them as it does
    live JointState messages)."""

    def __init__(self, pick: JointPick):
        self.pick = pick
        self.channels = (f'{pick.joint}/{pick.field}', f'{pick.angle_joint}/{pick.angle_field}')
        self._rows = {}  # the channel names of a block -> the rows of value and angle, or None
        view = _Sample()
        view.name = [pick.joint, pick.angle_joint]
        view.position, view.velocity, view.effort = ([np.nan, np.nan] for _ in FIELDS)
        self._view = view
        self._value = getattr(view, pick.field)
        self._angle = getattr(view, pick.angle_field)
        self._angle_at = view.name.index(pick.angle_joint)

    def picked(self, channels: Sequence[str], count: int,
               samples: Sequence[float]) -> tuple[np.ndarray, np.ndarray] | None:
        """(value, angle) arrays of a block with these ``channels`` of ``count`` samples
        each; None if it lacks either channel or its samples are not channels x count."""
        key = tuple(channels)
        if key not in self._rows:
            self._rows[key] = (tuple(key.index(c) for c in self.channels)
                               if all(c in key for c in self.channels) else None)
        rows = self._rows[key]
        data = np.asarray(samples, dtype=float)
        if rows is None or count < 0 or data.size != len(key) * count:
            return None
        data = data.reshape(len(key), count)
        return data[rows[0]], data[rows[1]]

    def samples(self, value: np.ndarray, angle: np.ndarray) -> Iterator[object]:
        """One sample after another of a block's ``value`` and ``angle`` arrays, each as a
        JointState with the picked joints (the same object, refilled: take it before the
        next)."""
        view, values, angles, at = self._view, self._value, self._angle, self._angle_at
        for v, a in zip(value.tolist(), angle.tolist(), strict=True):
            values[0] = v
            angles[at] = a
            yield view


def read_signal(bag: Bag, topic: str, joint: str, field: str, angle_joint: str | None = None,
                progress: Callable[[int, int], None] | None = None,
                angle_from_speed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``read_block_signal`` if ``topic`` holds SampleBlocks, else ``read_joint_signal``
    (JointState): the same (time, angle, value) arrays either way. InputError naming
    ``--topic`` and both types for a topic of neither."""
    with reading(bag) as reader:
        connections = typed_connections(reader, topic, (JOINT_STATE, SAMPLE_BLOCK),
                                        shown(str(bag), 200, quote=False))
    blocks = any(c.msgtype == SAMPLE_BLOCK for c in connections)
    read = read_block_signal if blocks else read_joint_signal
    return read(bag, topic, joint, field, angle_joint, progress, angle_from_speed)


def read_block_signal(bag: Bag, topic: str, joint: str, field: str,
                      angle_joint: str | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      angle_from_speed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, shaft angle rad, value) arrays from a SampleBlock topic, as
    ``kdf_analysis.bags.reader.read_joint_signal`` gives them from a JointState topic of the
    same samples: the value the channel ``joint/field``, the angle the channel
    ``angle_joint/position`` (default: ``joint``), or with ``angle_from_speed``
    ``angle_joint/velocity`` integrated. ``progress(done, total)`` every 200 blocks.
    InputError for anything the bag lacks (field ``--topic`` or ``--joint``: the channels it
    asks for and those the blocks have)."""
    if field not in FIELDS:
        raise InputError('--field', f'{shown(field)} is not one of {", ".join(FIELDS)}')
    pick = BlockSamples(JointPick(joint, field, angle_joint or '', angle_from_speed))
    parts, missing, held = [], 0, set()
    with reading(bag) as reader:
        connections = _block_connections(reader, topic)
        total = sum(c.msgcount for c in connections) or 1
        for done, (connection, _, raw) in enumerate(
                reader.messages(connections=connections), start=1):
            msg = reader.deserialize(raw, connection.msgtype)
            picked = pick.picked(msg.channels, msg.count, msg.samples)
            if picked is None:
                missing += 1
                held.update(msg.channels)
            else:
                stamp = msg.header.stamp.sec * NANOSECONDS + msg.header.stamp.nanosec
                parts.append((block_stamps_ns(stamp, msg.sample_period, msg.count), *picked))
            if progress and done % 200 == 0:
                progress(done, total)
        if progress:
            progress(total, total)
    if not parts:
        have = ', '.join(sorted(held)) or 'none'
        raise InputError('--joint', f'{shown(topic, quote=False)}: no block has the channels '
                                    f'{shown(pick.channels[0])} and {shown(pick.channels[1])} '
                                    f'({missing} blocks; their channels: '
                                    f'{shown(have, 200, quote=False)})')
    t_ns, x, a = (np.concatenate(column) for column in zip(*parts, strict=True))
    sec, nanosec = np.divmod(t_ns, NANOSECONDS)
    # Seconds as read_joint_signal makes them of a JointState's stamp (a block's stamp 0 is
    # the sim's start, not a stamp left unset).
    return signal_arrays(sec + nanosec * 1e-9, a, x, angle_from_speed, shown(topic, quote=False))


def _block_connections(reader, topic):
    """The SampleBlock connections of ``topic`` (the bag's definition of the message, or the
    installed one for a bag without definitions); InputError naming what the bag has."""
    connections = typed_connections(reader, topic, SAMPLE_BLOCK, 'the bag')
    if SAMPLE_BLOCK not in reader.typestore.fielddefs:
        from rosbags.typesys import get_types_from_msg

        from kdf_analysis.rig.recording import message_definition
        reader.typestore.register(get_types_from_msg(message_definition(SAMPLE_BLOCK),
                                                     SAMPLE_BLOCK))
    return connections


def signal_arrays(t: np.ndarray, a: np.ndarray, x: np.ndarray, angle_from_speed: bool,
                  what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (time, angle, value) arrays of picked samples in time order, the angle unwrapped
    as the live analysis node unwraps it and counted from the first sample's cycle start (or,
    with ``angle_from_speed``, the angle joint's velocity integrated from 0: the whole-array
    forms of ``kdf_analysis.bags.angles``, as read_joint_signal takes them); samples whose
    angle or value is NaN or infinite stay as they are and are left out of the unwrapping.
    InputError (``--joint``, naming ``what``) for fewer than two usable samples."""
    usable = int(np.count_nonzero(np.isfinite(a) & np.isfinite(x)))
    if usable < 2:
        raise InputError('--joint', f'{what} has {usable} samples with a finite angle and value '
                                    f'(of {len(t)})')
    order = np.argsort(t, kind='stable')
    t, a, x = t[order], a[order], x[order]
    if angle_from_speed:
        return t, speed_angles(t, a), x
    finite = np.isfinite(a)
    a = a.copy()
    a[finite] = unwrapped(a[finite])
    return t, from_cycle_start(a), x
