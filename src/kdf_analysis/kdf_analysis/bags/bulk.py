"""The messages of a topic read in bulk (pure; no rclpy): the values that resolved paths name,
as arrays, at a million messages a second and more.

rosbags hands out messages one at a time (about 180 000 a second, before deserialisation);
here the storage is read a block at a time instead: an MCAP chunk (decompressed once, its
messages located through the chunk's message index, which every indexed MCAP file has), or
65 536 rows of a sqlite3 bag. A block's messages of one layout are decoded together
(``cdr``); any other message, and any bag that is neither (a ROS 1 bag, messages compressed
one by one, an MCAP file without index), goes through rosbags' own reading and
deserialisation, message by message, with the same result."""
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import islice

import numpy as np

from kdf_analysis.bags import cdr
from kdf_analysis.bags.paths import value_of

BATCH = 65_536  # messages of a block where they come one at a time
LAYOUTS = 8  # layouts tried per block before the rest is deserialised one by one
MESSAGE = 0x05  # MCAP opcodes
INDEX = 0x07
RECORD = 31  # bytes of a message record before its data: opcode, length, ids and times


@dataclass
class Block:
    """Messages of one piece of storage: their data at ``starts`` (``lengths`` bytes each) in
    ``buffer``, their log (receive) times in ns; ``cdr`` False for ROS 1 serialisation."""
    buffer: bytes
    starts: np.ndarray
    lengths: np.ndarray
    log: np.ndarray
    cdr: bool = True


@dataclass
class Columns:
    """What ``decode`` read, in the bag's (log time) order: the log (receive) times in s (as
    ``log_ns * 1e-9``), per path the values (NaN where a message lacks it) and whether each
    message has it, and the header stamps (s) where asked for."""
    receive: np.ndarray
    values: list[np.ndarray]
    present: list[np.ndarray]
    stamp: np.ndarray | None = None


class TooMany(Exception):
    """More messages than the reader's limit."""


def blocks(reader: object, connections: list) -> Iterator[Block]:
    """The messages of ``connections`` of an open rosbags AnyReader, block by block, each
    storage file in turn (its blocks in storage order)."""
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader
    owners = {}
    for connection in connections:
        owners.setdefault(id(connection.owner), (connection.owner, []))[1].append(connection)
    for owner, mine in owners.values():
        storages = getattr(owner, 'storages', None)
        mode = getattr(getattr(owner, 'metadata', None), 'compression_mode', None)
        if storages is None and isinstance(owner, (McapReader, Sqlite3Reader)):
            storages, ids = [owner], [{c.id for c in mine}]
        elif storages is not None and mode != 'message':
            wanted = {(c.topic, c.msgtype) for c in mine}
            ids = [{x.id for x in s.connections if (x.topic, x.msgtype) in wanted}
                   for s in storages]
        else:  # ROS 1, or messages compressed one by one: rosbags reads them
            yield from _joined(reader.messages(connections=mine), getattr(reader, 'is2', True))
            continue
        for storage, wanted_ids in zip(storages, ids, strict=True):
            if not wanted_ids:
                continue
            if isinstance(storage, McapReader) and _indexed(storage, wanted_ids):
                yield from _mcap_blocks(storage, wanted_ids)
            elif isinstance(storage, Sqlite3Reader):
                marks = ','.join('?' * len(wanted_ids))
                yield from _joined(storage.dbconn.execute(
                    f'SELECT 0, timestamp, data FROM messages WHERE topic_id IN ({marks}) '
                    'ORDER BY timestamp', tuple(wanted_ids)))
            else:  # an MCAP file without chunk index
                conns = [x for x in storage.connections if x.id in wanted_ids]
                yield from _joined(storage.messages(conns))


def _joined(messages, is_cdr=True):
    """Blocks of up to BATCH messages of an iterator of (connection, log ns, data)."""
    messages = iter(messages)
    while rows := list(islice(messages, BATCH)):
        data = [bytes(row[2]) for row in rows]
        lengths = np.fromiter(map(len, data), dtype=np.int64, count=len(data))
        starts = np.cumsum(lengths) - lengths
        log = np.fromiter((row[1] for row in rows), dtype=np.int64, count=len(rows))
        yield Block(b''.join(data), starts, lengths, log, is_cdr)


def _indexed(storage, ids):
    """Whether the message indexes of an MCAP file's chunks count all its messages of
    ``ids`` (a file written without them is scanned by rosbags instead)."""
    counted = sum(chunk.channel_count.get(cid, 0) for chunk in storage.chunks for cid in ids)
    return bool(storage.chunks) and counted >= sum(c.msgcount for c in storage.connections
                                                   if c.id in ids)


def _mcap_blocks(storage, ids):
    """One block per chunk of an indexed MCAP file that holds messages of ``ids``: the
    chunk decompressed (its CRC checked), its messages found through its message index."""
    from rosbags.rosbag2.storage_mcap import decompress
    bio = storage.bio
    for chunk in storage.chunks:
        mine = [cid for cid in ids if chunk.channel_count.get(cid, 0)]
        if not mine:
            continue
        entries = np.concatenate([_index(bio, chunk.message_index_offsets[cid], cid)
                                  for cid in mine])
        bio.seek(chunk.chunk_start_offset + 9 + 24)
        (crc,) = struct.unpack('<I', bio.read(4))
        bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
        raw = decompress(bio.read(chunk.compressed_size), chunk.compression,
                         chunk.uncompressed_size, crc)
        if len(mine) > 1 or np.any(np.diff(entries[:, 1].astype(np.int64)) < 0):
            entries = entries[np.argsort(entries[:, 1], kind='stable')]  # record order
        yield _located(raw, entries, mine, chunk.chunk_start_offset)


def _index(bio, offset, cid):
    """The (log time, offset) entries of a channel's message index record at ``offset``."""
    bio.seek(offset)
    head = bio.read(15)
    if len(head) != 15:
        raise ValueError(f'message index at {offset} cut short')
    opcode, _, channel, size = struct.unpack('<BQHI', head)
    if opcode != INDEX or channel != cid or size % 16:
        raise ValueError(f'no message index of channel {cid} at {offset}')
    entries = np.frombuffer(bio.read(size), dtype='<u8')
    if entries.size * 8 != size:
        raise ValueError(f'message index at {offset} cut short')
    return entries.reshape(-1, 2)


def _located(raw, entries, ids, where):
    """The block of the message records at the index ``entries`` of a decompressed chunk,
    every record checked to be a message of ``ids`` within the chunk."""
    offsets = entries[:, 1].astype(np.int64)
    size = len(raw)
    if offsets.size and (offsets.min() < 0 or offsets.max() + RECORD > size):
        raise ValueError(f'the message index of the chunk at {where} points outside it')
    step = cdr.spacing(offsets)
    opcodes = cdr.values_at(raw, offsets, 0, 'u1', step)
    lengths = cdr.values_at(raw, offsets, 1, '<u8', step).astype(np.int64)
    channels = cdr.values_at(raw, offsets, 9, '<u2', step)
    other = channels != ids[0] if len(ids) == 1 else ~np.isin(channels, list(ids))
    bad = (opcodes != MESSAGE) | other | (lengths < RECORD - 9) | (offsets + 9 + lengths > size)
    if bad.any():
        raise ValueError(f'the message index of the chunk at {where} does not match its '
                         'records')
    return Block(raw, offsets + RECORD, lengths - (RECORD - 9), entries[:, 0].astype(np.int64))


def decode(reader: object, connections: list, msgtype: str, paths: list[cdr.Steps],
           stamps: tuple[cdr.Steps, cdr.Steps] | None = None,
           progress: Callable[[int, int], None] | None = None,
           limit: int | None = None) -> Columns:
    """The values of the resolved ``paths`` in every message of ``connections`` (all of
    ``msgtype``) of an open rosbags AnyReader, and with ``stamps`` (the steps of the header
    stamp's sec and nanosec) the stamps in s, in log time order (stable); TooMany beyond
    ``limit`` messages; ``progress(done, total)`` after each block. A column takes 8 bytes
    a message (and a byte for whether it is there): nothing of a block outlives it."""
    total = sum(c.msgcount for c in connections)
    built = _Builder(max(total, 1), len(paths), stamps is not None)
    wanted = list(paths) + list(stamps or ())
    for block in blocks(reader, connections):
        at = built.grow(block.starts.size, limit)
        _decode_block(reader, block, msgtype, wanted, built, at)
        if progress:
            progress(built.size, max(total, built.size))
    columns = built.columns()
    receive = columns.receive
    if not built.ordered:
        order = np.argsort(receive, kind='stable')
        columns = Columns(receive[order], [v[order] for v in columns.values],
                          [p[order] for p in columns.present],
                          None if columns.stamp is None else columns.stamp[order])
    return columns


def _decode_block(reader, block, msgtype, paths, built, at):
    """The values of one block into ``built`` from index ``at``: the messages of each of
    up to LAYOUTS layouts at once, the rest one by one."""
    fielddefs = reader.typestore.fielddefs
    left = np.arange(block.starts.size)
    built.log(at, block.log)
    for _ in range(LAYOUTS if block.cdr else 0):
        if not left.size:
            break
        first = int(block.starts[left[0]])
        try:
            shape = cdr.layout(memoryview(block.buffer)[first:first + int(block.lengths[left[0]])],
                               msgtype, fielddefs, paths)
        except cdr.Unsupported:
            break
        rows = left[cdr.matching(block.buffer, block.starts[left], block.lengths[left], shape)]
        if not rows.size:
            break
        whole = rows.size == block.starts.size  # the common case: one layout, slices
        starts = block.starts if whole else block.starts[rows]
        step = cdr.spacing(starts)
        built.put(slice(at, at + rows.size) if whole else at + rows, [
            None if target is None else cdr.gather(block.buffer, starts, target, shape.endian,
                                                   step)
            for target in shape.targets])
        left = left[:0] if whole else np.setdiff1d(left, rows, assume_unique=True)
    view = memoryview(block.buffer)
    for i in left.tolist():
        start = int(block.starts[i])
        msg = reader.deserialize(bytes(view[start:start + int(block.lengths[i])]), msgtype)
        built.put(at + i, [value_of(msg, steps) for steps in paths])


class _Builder:
    """Growing columns: as many rows as the index counts, doubled if the bag holds more."""

    def __init__(self, capacity, count, stamped):
        self.size, self.count = 0, count
        self.receive = np.empty(capacity)
        self.values = [np.full(capacity, np.nan) for _ in range(count)]
        self.present = [np.zeros(capacity, dtype=bool) for _ in range(count)]
        self.stamp = np.zeros(capacity) if stamped else None
        self.ordered, self.last = True, -1  # whether the log times never went back so far

    def log(self, at, log_ns):
        """The log times (ns) of the block from row ``at``."""
        if log_ns.size:
            self.ordered = self.ordered and self.last <= log_ns[0] and bool(
                np.all(log_ns[1:] >= log_ns[:-1]))
            self.last = int(log_ns[-1])
        self.receive[at:at + log_ns.size] = log_ns * 1e-9

    def grow(self, rows, limit):
        """Room for ``rows`` more; the index of the first."""
        at, self.size = self.size, self.size + rows
        if limit is not None and self.size > limit:
            raise TooMany(self.size)
        if self.size > self.receive.size:
            capacity = max(self.size, 2 * self.receive.size)
            self.receive = _grown(self.receive, capacity, 0.0)
            self.values = [_grown(v, capacity, np.nan) for v in self.values]
            self.present = [_grown(p, capacity, False) for p in self.present]
            self.stamp = None if self.stamp is None else _grown(self.stamp, capacity, 0.0)
        return at

    def put(self, rows, values):
        """The values of the paths (then, if stamped, the stamp's sec and nanosec) at
        ``rows``; None where the messages lack them."""
        for k, value in enumerate(values[:self.count]):
            if value is not None:
                self.values[k][rows] = value
                self.present[k][rows] = True
        if self.stamp is not None and values[-2] is not None and values[-1] is not None:
            self.stamp[rows] = values[-2] + values[-1] * 1e-9  # as sec + nanosec * 1e-9

    def columns(self):
        n = self.size
        return Columns(self.receive[:n], [v[:n] for v in self.values],
                       [p[:n] for p in self.present],
                       None if self.stamp is None else self.stamp[:n])


def _grown(array, capacity, fill):
    grown = np.full(capacity, fill, dtype=array.dtype)
    grown[:array.size] = array
    return grown
