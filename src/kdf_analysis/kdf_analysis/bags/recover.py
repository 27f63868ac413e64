"""``kdf recover BAG``: a new, complete bag from an MCAP recording that was never closed (a
recorder killed with SIGKILL, a power cut): everything in its complete chunks, read with the
MCAP stream reader; the chunk being written when it stopped is lost (pure; no rclpy)."""
import shutil
from collections.abc import Callable
from pathlib import Path

from kdf_analysis.rig.recording import typestore
from kdf_sim.common.validation import InputError


def mcap_file(bag: str | Path) -> Path:
    """The one MCAP file of ``bag`` (a bag folder or the file itself)."""
    path = Path(bag)
    if not path.exists():
        raise InputError('BAG', f'{bag} does not exist')
    files = [path] if path.is_file() else sorted(path.glob('*.mcap'))
    if len(files) != 1 or files[0].suffix != '.mcap':
        raise InputError('BAG', f'{bag} holds {len(files)} MCAP files; '
                                'kdf recover reads one MCAP recording')
    return files[0]


def recover(bag: str | Path, out: str | Path,
            progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """Copies every message of the complete chunks of ``bag`` into the new bag ``out`` (MCAP,
    with metadata); returns {topic: messages}; ``progress(bytes read, bytes)``."""
    source = mcap_file(bag)
    if Path(out).exists():
        raise InputError('--out', f'{out} exists: give a new folder')
    try:
        return _copy(source, out, progress)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)  # no half-written bag left behind
        raise


def _copy(source, out, progress):
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    schemas, channels, connections, counts = {}, {}, {}, {}
    store = typestore()
    size = source.stat().st_size
    with (open(source, 'rb') as stream,
          Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer):
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    if channel.id not in connections:
                        kind = schemas[channel.schema_id].name
                        if kind not in store.types:
                            raise InputError('BAG', f'{channel.topic} holds {kind}, a type this '
                                                    'installation does not know')
                        connections[channel.id] = writer.add_connection(channel.topic, kind,
                                                                        typestore=store)
                    writer.write(connections[channel.id], record.log_time, record.data)
                    counts[channel.topic] = counts.get(channel.topic, 0) + 1
                    if progress and sum(counts.values()) % 20000 == 0:
                        progress(stream.tell(), size)
        except InputError:
            raise
        except (McapError, EOFError, KeyError, ValueError):
            pass  # the end of what was written: a record cut off, no footer
    if not counts:
        raise InputError('BAG', f'{source}: no complete chunk to recover')
    return counts

