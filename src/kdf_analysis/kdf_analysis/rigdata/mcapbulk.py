"""A rosbag2 MCAP writer that takes messages a chunk at a time: rosbags' writer (metadata.yaml,
schemas, channels, summary) with message records, message indexes and the chunk built as
numpy arrays instead of one Python call a message, the messages of all topics in time order.
A channel's MCAP metadata holds the units of its fields beside rosbag2's QoS profiles.

rosbags' MCAP storage is extended here (its record writers and chunk index): pinned with
rosbags, and read back by rosbags and the mcap library in the tests."""
import json
from io import BytesIO
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import (
    Channel,
    McapWriter,
    write_channel,
    write_record,
    write_string,
    write_uint16,
    write_uint32,
    write_uint64,
)

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.typesys.store import Typestore

PREFIX = 31  # bytes of a message record before its data (opcode, length, channel, sequence,
#              log time, publish time)
# The fields of a message record's head: name, format, byte offset.
HEAD = (('op', 'u1', 0), ('length', '<u8', 1), ('channel', '<u2', 9), ('sequence', '<u4', 11),
        ('log', '<u8', 15), ('publish', '<u8', 23))
MESSAGE, CHUNK, MESSAGE_INDEX = 0x05, 0x06, 0x07
UNITS = 'units'  # the key of the units in an MCAP channel's metadata


class _Storage(McapWriter):
    """rosbags' MCAP storage, with channel metadata (``pending``, set before a connection is
    added) and whole chunks."""

    pending: dict[str, str] = {}

    def add_connection(self, connection: 'Connection', offered_qos_profiles: str) -> None:
        entries = {'offered_qos_profiles': offered_qos_profiles, **self.pending}
        metadata = BytesIO()
        for key, value in entries.items():
            write_string(metadata, key)
            write_string(metadata, value)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     connection.ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def write_chunk(self, data: np.ndarray, start: int, end: int,
                    index: dict[int, np.ndarray]) -> None:
        """Writes the message records ``data`` (uint8) as one chunk from ``start`` to ``end``
        (ns) with the message index of each channel ({id: (n, 2) uint64 of log time and
        offset in ``data``})."""
        if self.chunk.bio.tell():  # the schemas and channels added so far go first
            self.close_chunk()
        self.message_start_time = min(start, self.message_start_time)
        self.message_end_time = max(end, self.message_end_time)
        head = BytesIO()
        for value in (start, end, data.size):
            write_uint64(head, value)
        write_uint32(head, 0)  # no CRC, as rosbags' own chunks
        write_string(head, '')
        write_uint64(head, data.size)
        chunk_start = self.bio.tell()
        self.bio.write(CHUNK.to_bytes(1, 'little'))
        self.bio.write((head.tell() + data.size).to_bytes(8, 'little'))
        self.bio.write(head.getbuffer())
        self.bio.write(data.data)
        chunk_end = self.bio.tell()
        offsets = []
        for channel, entries in index.items():
            offsets.append((channel, self.bio.tell()))
            self.channel_stats[channel] += len(entries)
            record = BytesIO()
            write_uint16(record, channel)
            write_uint32(record, entries.nbytes)
            record.write(np.ascontiguousarray(entries, '<u8').data)
            write_record(self.bio, MESSAGE_INDEX, record)
        entry = BytesIO()
        for value in (start, end, chunk_start, chunk_end - chunk_start):
            write_uint64(entry, value)
        write_uint32(entry, len(offsets) * 10)
        for channel, offset in offsets:
            write_uint16(entry, channel)
            write_uint64(entry, offset)
        write_uint64(entry, self.bio.tell() - chunk_end)
        write_string(entry, '')
        write_uint64(entry, data.size)
        write_uint64(entry, data.size)
        self.chunks.append(entry)


class BulkWriter(Writer):
    """A new rosbag2 MCAP bag at ``path`` written a chunk at a time (``write_chunk``); its
    metadata starts at ``start_ns`` if that is earlier than the first message."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: _Storage}

    def __init__(self, path: str | Path):
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.start_ns: int | None = None

    def add_topic(self, topic: str, msgtype: str, store: 'Typestore',
                  units: dict[str, str]) -> 'Connection':
        """A connection for ``topic``, its fields' ``units`` ({field: unit}) in its channel's
        metadata."""
        self.storage.pending = {UNITS: json.dumps(units)}
        try:
            return self.add_connection(topic, msgtype, typestore=store)
        finally:
            self.storage.pending = {}

    def write_chunk(self, parts: list[tuple['Connection', np.ndarray, np.ndarray]]) -> None:
        """Writes the messages of ``parts`` ((connection, int64 ns, records)) as one chunk in
        time order: ``records`` are (n, PREFIX + size) uint8 rows from ``records()``, ns in time
        order within a part."""
        parts = [p for p in parts if p[1].size]
        if not parts:
            return
        times = np.concatenate([ns for _, ns, _ in parts])
        order = np.argsort(times, kind='stable')
        sizes = np.concatenate([np.full(ns.size, rows.shape[1]) for _, ns, rows in parts])
        begin = np.empty_like(sizes)
        begin[order] = np.cumsum(sizes[order]) - sizes[order]
        widths = {rows.shape[1] for _, _, rows in parts}
        if len(widths) == 1:  # one record size: the rows taken in time order at once
            data = np.concatenate([rows for _, _, rows in parts])[order].reshape(-1)
        else:
            data = np.empty(int(sizes.sum()), np.uint8)
        index, done = {}, 0
        for connection, ns, rows in parts:
            at = begin[done:done + ns.size]
            done += ns.size
            if len(widths) > 1:
                data[at[:, None] + np.arange(rows.shape[1])] = rows
            index[connection.id] = np.column_stack((ns.astype(np.uint64),
                                                    at.astype(np.uint64)))
            self.counts[connection.id] += ns.size
        start, end = int(times[order[0]]), int(times[order[-1]])
        self.min_timestamp = min(start, self.min_timestamp)
        self.max_timestamp = max(end, self.max_timestamp)
        self.storage.write_chunk(data, start, end, index)

    def close(self) -> None:
        if self.start_ns is not None:
            self.min_timestamp = min(self.start_ns, self.min_timestamp)
        super().close()


def records(connection: 'Connection', ns: np.ndarray, size: int) -> np.ndarray:
    """(n, PREFIX + size) uint8 message records of ``connection`` at times ``ns``, their data
    (the last ``size`` bytes of each row) left to fill."""
    rows = np.empty((ns.size, PREFIX + size), np.uint8)
    names, formats, offsets = zip(*HEAD, strict=True)
    head = rows.view(np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                               'itemsize': PREFIX + size}))[:, 0]
    head['op'] = MESSAGE
    head['length'] = PREFIX - 9 + size  # what follows the opcode and the length itself
    head['channel'] = connection.id
    head['sequence'] = 0
    head['log'] = ns
    head['publish'] = ns
    return rows
