"""An import plan written as a rosbag2 MCAP bag, and what the bag says of its import.

Every message's log time is its sample time (header stamps too); chunks of about
``CHUNK_BYTES`` hold the messages of all topics in time order. The bag is written into a
hidden folder beside ``out`` and renamed to it when complete: an import that fails or is
stopped (Ctrl-C, SIGTERM) leaves nothing.

The bag's rosbag2 metadata (``custom_data``, in metadata.yaml and in the MCAP file's
``rosbag2`` metadata record) holds ``kdf.units`` (JSON {"TOPIC:FIELD": unit}), ``kdf.angle``
(the angle's TOPIC:FIELD, in rad; absent without one), ``kdf.channels`` (JSON {"TOPIC:FIELD":
the file's channel}), ``kdf.source`` (the file's name and format) and ``kdf.start_time_ns``
(the file's start time, ns since the Unix epoch, which is also the bag's starting time).
Each MCAP channel's metadata holds ``units`` (JSON {FIELD: unit})."""
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from kdf_analysis.rigdata.channels import NS, Recording, name_of
from kdf_analysis.rigdata.plan import Plan
from kdf_sim.common.outputs import ResourceError
from kdf_sim.common.validation import InputError, shown

CHUNK_BYTES = 4 << 20
MAX_STAMP_NS = 2 ** 31 * NS  # a header stamp's seconds are an int32


def write_bag(recording: Recording, plan: Plan, out: str | Path,
              progress: Callable[[float, float], None] | None = None) -> dict:
    """Writes ``plan`` into the new bag ``out``; returns {topic: {type, messages}}.
    ``progress(samples done, samples)`` after each chunk. InputError for times a bag cannot
    hold; ResourceError if the disk fails (nothing is left of the bag then)."""
    from kdf_analysis.bags.recover import staged_bag
    with staged_bag(out) as (staged, target):
        try:
            return _write(recording, plan, staged, progress)
        except OSError as error:
            if isinstance(error, ResourceError):
                raise
            raise ResourceError(f'{name_of(target)}: the bag cannot be written: '
                                f'{error.strerror or error}') from None


def _write(recording, plan, bag, progress):
    from kdf_analysis.rig.recording import typestore
    from kdf_analysis.rigdata.mcapbulk import BulkWriter, records
    from kdf_analysis.rigdata.messages import layout
    store = typestore()
    layouts = [layout(store, t.msgtype, [(s.path, s.where) for s in t.sources], t.constants,
                      t.chosen) for t in plan.topics]
    times = {}
    for topic in plan.topics:  # one ns array a time base, checked once
        if id(topic.time) not in times:
            times[id(topic.time)] = _checked_ns(topic, recording)
    columns = [[_values(s, t, recording) for s in t.sources] for t in plan.topics]
    stamped = [(t, times[id(t.time)]) for t, lay in zip(plan.topics, layouts, strict=True)
               if lay.stamp is not None]
    for topic, ns in stamped:
        if ns.size and ns[-1] >= MAX_STAMP_NS:
            raise InputError('FILE', f'{topic.name}: its times reach beyond 2038, which a '
                                     'header stamp (int32 s) cannot hold')
    total = sum(t.time.seconds.size for t in plan.topics)
    with BulkWriter(bag) as writer:
        writer.start_ns = plan.start_ns
        connections = [writer.add_topic(t.name, t.msgtype, store, t.units())
                       for t in plan.topics]
        done = 0
        for bounds in _blocks(plan, layouts, times):
            parts = []
            for topic, lay, connection, cols, (i, j) in zip(plan.topics, layouts, connections,
                                                             columns, bounds, strict=True):
                ns = times[id(topic.time)][i:j]
                rows = records(connection, ns, lay.size)
                lay.fill(rows[:, -lay.size:], ns, [c[i:j] for c in cols])
                parts.append((connection, ns, rows))
                done += j - i
            writer.write_chunk(parts)
            if progress:
                progress(done, total)
        _set_metadata(writer, recording, plan)
    return {t.name: {'type': t.msgtype, 'messages': int(t.time.seconds.size)}
            for t in plan.topics}


def _values(source, topic, recording):
    """The values of a topic's field, in its unit; InputError if the file holds another
    number of them than of times."""
    values = source.channel.load()
    if values.size != topic.time.seconds.size:
        raise InputError('FILE', f'{name_of(recording.path)}: channel {shown(source.key)} has '
                                 f'{values.size} values for {topic.time.seconds.size} times '
                                 f'({topic.time.label}): the file is damaged')
    return values * source.scale if source.scale != 1.0 else values


def _checked_ns(topic, recording):
    """The int64 ns of a topic's time base; InputError for times before 1970."""
    ns = topic.time.ns()
    if ns.size and ns[0] < 0:
        raise InputError('FILE', f'{name_of(recording.path)}: {topic.time.label} starts '
                                 f'{-ns[0] * 1e-9:.9g} s before 1970-01-01 (a bag\'s times '
                                 'cannot): give the map a start_time')
    return ns


def _blocks(plan, layouts, times):
    """The (start, stop) sample of each topic in each chunk: chunks of equal time spans, about
    CHUNK_BYTES each."""
    arrays = [times[id(t.time)] for t in plan.topics]
    held = [a for a in arrays if a.size]
    if not held:
        return
    first, last = min(int(a[0]) for a in held), max(int(a[-1]) for a in held)
    from kdf_analysis.rigdata.mcapbulk import PREFIX
    size = sum(a.size * (lay.size + PREFIX) for a, lay in zip(arrays, layouts, strict=True))
    count = max(1, math.ceil(size / CHUNK_BYTES))
    edges = np.linspace(first, last, count + 1)[1:-1].astype(np.int64)
    cuts = [np.concatenate(([0], np.searchsorted(a, edges, 'right'), [a.size])) for a in arrays]
    for k in range(count):
        yield [(int(c[k]), int(c[k + 1])) for c in cuts]


def _set_metadata(writer, recording, plan):
    """The import's custom data of the bag (the keys in the module's docstring)."""
    units = {f'{t.name}:{s.path}': s.unit for t in plan.topics for s in t.sources}
    channels = {f'{t.name}:{s.path}': s.key for t in plan.topics for s in t.sources}
    writer.set_custom_data('kdf.units', json.dumps(units))
    writer.set_custom_data('kdf.channels', json.dumps(channels))
    writer.set_custom_data('kdf.source', json.dumps({'file': recording.path.name,
                                                     'format': recording.kind}))
    writer.set_custom_data('kdf.start_time_ns', str(plan.start_ns))
    if plan.angle is not None:
        writer.set_custom_data('kdf.angle', plan.angle)


def imported(bag: str | Path) -> dict:
    """What the bag says of its import: {'units': {TOPIC:FIELD: unit}, 'angle': TOPIC:FIELD or
    None, 'channels': {TOPIC:FIELD: channel}, 'source': {file, format}, 'start_ns': int or
    None}, read from the MCAP file's rosbag2 metadata record (a bag folder or its .mcap file);
    empty values for a bag kdf import did not write. InputError if it is no MCAP bag."""
    import yaml
    from mcap.reader import make_reader
    path = Path(bag)
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    if len(files) != 1 or not files[0].is_file():
        raise InputError('BAG', f'{name_of(bag)} holds no one MCAP file')
    custom = {}
    try:
        with open(files[0], 'rb') as stream:
            for record in make_reader(stream).iter_metadata():
                if record.name == 'rosbag2':
                    info = yaml.safe_load(record.metadata.get('serialized_metadata', '')) or {}
                    custom = info.get('custom_data') or {}
    except Exception as error:  # the mcap reader raises many kinds for a damaged file
        raise InputError('BAG', f'{name_of(bag)} cannot be read as MCAP: '
                                f'{shown(str(error), 200, quote=False)}') from None
    start = custom.get('kdf.start_time_ns')
    return {'units': json.loads(custom.get('kdf.units', '{}')),
            'angle': custom.get('kdf.angle'),
            'channels': json.loads(custom.get('kdf.channels', '{}')),
            'source': json.loads(custom.get('kdf.source', '{}')),
            'start_ns': int(start) if start is not None else None}
