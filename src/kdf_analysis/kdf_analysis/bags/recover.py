"""``kdf recover BAG``: a new, complete bag from an MCAP recording that was never closed (a
recorder killed with SIGKILL, a power cut): everything in its complete chunks, read with the
MCAP stream reader; the chunk being written when it stopped is lost (pure; no rclpy).

The new bag is written into a hidden folder beside ``--out`` and renamed to it when it is
complete: an interrupted or failed recovery leaves nothing behind, and an existing ``--out``
is refused before anything is read."""
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from kdf_analysis.rig.recording import typestore
from kdf_sim.common.outputs import ResourceError, output_folder
from kdf_sim.common.validation import InputError, shown

MAGIC = b'\x89MCAP0\r\n'


def mcap_file(bag: str | Path) -> Path:
    """The one MCAP file of ``bag`` (a bag folder or the file itself)."""
    if not str(bag):
        raise InputError('BAG', 'is empty: give an MCAP file or a bag folder')
    path, name = Path(bag), _name(bag)
    try:
        kind = path.stat().st_mode
    except FileNotFoundError:
        raise InputError('BAG', f'{name} does not exist') from None
    except OSError as error:
        raise InputError('BAG', f'{name} cannot be read: {error.strerror}') from None
    if stat.S_ISREG(kind):
        return path
    if not stat.S_ISDIR(kind):
        raise InputError('BAG', f'{name} is neither a folder nor a file')
    files = sorted(p for p in path.glob('*.mcap') if p.is_file())
    if len(files) != 1:
        hint = ' (a sqlite3 bag needs no recovery)' if any(path.glob('*.db3')) else ''
        raise InputError('BAG', f'{name} holds {len(files)} MCAP files; kdf recover reads one '
                                f'MCAP recording{hint}')
    return files[0]


def new_bag(out: str | Path) -> Path:
    """``out`` as the folder of a new bag: not there yet, its parent a folder kdf may write
    (created if missing). InputError naming --out otherwise."""
    if not str(out):
        raise InputError('--out', 'is empty: give a new folder')
    target = Path(out)
    try:
        there = target.exists() or target.is_symlink()
    except OSError as error:
        raise InputError('--out', f'{_name(out)} cannot be used: {error.strerror}') from None
    if there:
        raise InputError('--out', f'{_name(out)} exists: give a new folder')
    output_folder(target.parent, '--out')
    return target


def recover(bag: str | Path, out: str | Path,
            progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """Copies every message of the complete chunks of ``bag`` into the new bag ``out`` (MCAP,
    with metadata); returns {topic: messages}; ``progress(bytes read, bytes)``. InputError
    for a bag that is no MCAP recording or holds no complete chunk, or an ``out`` that
    exists; ResourceError if the disk fails the new bag (nothing is left of it then)."""
    source = mcap_file(bag)
    with staged_bag(out) as (staged, target):
        return _copy(source, staged, progress, target)


@contextmanager
def staged_bag(out: str | Path) -> Iterator[tuple[Path, Path]]:
    """(where to write the new bag ``out``, ``out`` checked by ``new_bag``): a folder beside
    ``out`` that becomes ``out`` when the block ends without an exception; nothing is left of
    it otherwise, also after Ctrl-C or SIGTERM. InputError if ``out`` appeared meanwhile."""
    target = new_bag(out)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f'.{target.name}.', suffix='.partial',
                                        dir=target.parent))
    except OSError as error:
        raise InputError('--out', f'{_name(out)} cannot be created: {error.strerror}') from None
    try:
        yield staging / target.name, target
        if target.exists() or target.is_symlink():
            raise InputError('--out', f'{_name(target)} exists: give a new folder')
        try:
            os.rename(staging / target.name, target)
        except OSError as error:  # a folder made there since the check
            raise InputError('--out', f'{_name(target)} cannot be written: {error.strerror}'
                             ) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _copy(source, out, progress, target):
    """Writes the messages of ``source`` into the new bag ``out``; {topic: messages}."""
    from mcap.records import Channel, Message, Schema
    from rosbags.rosbag2 import StoragePlugin, Writer
    channels, connections, counts, added = {}, {}, {}, {}
    schemas, store = {}, typestore()
    try:
        stream = open(source, 'rb')  # closed by the with below
        size = os.fstat(stream.fileno()).st_size
    except OSError as error:
        raise InputError('BAG', f'{_name(source)} cannot be read: {error.strerror}') from None
    try:
        with stream, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            for record in _records(stream, source, size):
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or channel.schema_id not in schemas:
                        break  # a message without its channel or type: the file is damaged here
                    if channel.id not in connections:
                        connections[channel.id] = _connection(writer, channel, schemas, store,
                                                              added)
                    writer.write(connections[channel.id], record.log_time, record.data)
                    counts[channel.topic] = counts.get(channel.topic, 0) + 1
                    if progress and sum(counts.values()) % 20000 == 0:
                        progress(stream.tell(), size)
    except (InputError, ResourceError):
        raise
    except OSError as error:
        raise ResourceError(f'{_name(target)}: the new bag cannot be written: '
                            f'{error.strerror or error}') from None
    if not counts:
        raise InputError('BAG', f'{_name(source)}: no complete chunk to recover')
    return counts


def _connection(writer, channel, schemas, store, added):
    """The new bag's connection for ``channel`` (one per topic and type, however many
    channels the recorder opened for them), with the recording's own message definition
    where it has one that reads (the copy is faithful), else this installation's."""
    kind = schemas[channel.schema_id].name
    if kind not in store.types:
        raise InputError('BAG', f'{shown(channel.topic, quote=False)} holds {shown(kind)}, a '
                                'type this installation does not know')
    if (channel.topic, kind) not in added:
        own = _definition(schemas[channel.schema_id])
        added[channel.topic, kind] = (
            writer.add_connection(channel.topic, kind, msgdef=own[0], rihs01=own[1]) if own
            else writer.add_connection(channel.topic, kind, typestore=store))
    return added[channel.topic, kind]


def _definition(schema):
    """(text, RIHS01 hash) of a schema's ROS 2 .msg definition; None if it has none that
    reads."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    if schema.encoding != 'ros2msg' or not schema.data:
        return None
    try:
        text = schema.data.decode()
        local = get_typestore(Stores.EMPTY)
        local.register(get_types_from_msg(text, schema.name))
        return text, local.hash_rihs01(schema.name)
    except Exception:  # rosbags' parser raises several kinds for a definition it cannot read
        return None


def _records(stream, source, size) -> Iterator:
    """The records of the MCAP ``stream`` up to the first that cannot be read: the end of
    what was written (a record cut off, no footer) or a damaged chunk. InputError if the
    file is no MCAP file at all."""
    from mcap.stream_reader import StreamReader
    if stream.read(len(MAGIC)) != MAGIC:
        raise InputError('BAG', f'{_name(source)} is not an MCAP file (no MCAP magic at its '
                                'start)')
    stream.seek(0)
    records = StreamReader(stream, skip_magic=False, validate_crcs=True,
                           record_size_limit=max(size, 1)).records
    while True:
        try:
            record = next(records)
        except StopIteration:
            return
        except MemoryError:
            raise ResourceError(f'{_name(source)}: not enough memory to read it') from None
        except OSError as error:
            raise ResourceError(f'{_name(source)}: cannot be read: {error.strerror or error}'
                                ) from None
        except Exception:  # the mcap reader raises many kinds on a cut or damaged record
            return
        yield record


def _name(path):
    return shown(str(path), 200, quote=False)
