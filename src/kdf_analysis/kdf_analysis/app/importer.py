"""``kdf import FILE --out BAG``: a test-bench recording (ASAM MDF4, NI TDMS or CSV) as a
rosbag2 MCAP bag that every kdf command and any MCAP tool reads; ``--list`` prints its
channels (units, rates, lengths) so that a map can be written."""
import datetime
import sys
import time

from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError


def add_parser(commands):
    parser = commands.add_parser(
        'import', help='a test-bench file (MDF4, TDMS, CSV) into an MCAP bag',
        description='Writes each channel of an ASAM MDF4 (.mf4), NI TDMS (.tdms) or CSV file '
                    '(a header row of "name [unit]") as a topic of a new rosbag2 MCAP bag: '
                    'std_msgs/msg/Float64 at each sample time unless --map puts it elsewhere '
                    '(a field of a shared topic, e.g. /joint_states:position[crankshaft]), its '
                    'unit in the bag\'s metadata, the bag starting at the file\'s start time. '
                    'The bag is written whole or not at all. --list prints the channels.')
    add = parser.add_argument
    add('file', metavar='FILE', help='the .mf4, .tdms or .csv file')
    add('--out', metavar='BAG', help='the new bag folder (must not exist)')
    add('--map', metavar='MAP.yaml',
        help='topics and fields for the channels, the angle channel and its unit, and how to '
             'read a file that does not say (time column, start time, CSV delimiter)')
    add('--list', action='store_true',
        help='print the channels (units, rates, lengths, the topic each becomes) instead')
    add('--json', action='store_true', help='print the result as one JSON object')
    add('--no-progress', action='store_true', help='do not show progress on stderr')
    return parser


def main(args, ros):
    from kdf_analysis.rigdata.channels import read_recording
    from kdf_analysis.rigdata.mapping import load_map
    imap = load_map(args.map)
    if args.list and args.out:
        raise InputError('--list', 'prints the channels and writes no bag: give it without --out')
    if not args.list:
        if not args.out:
            raise InputError('--out', 'is required: the new bag folder (or --list to print the '
                                      'channels)')
        from kdf_analysis.bags.recover import new_bag
        new_bag(args.out)  # refused before the file is read
    recording = read_recording(args.file, imap.time, imap.delimiter, imap.decimal,
                               imap.start_ns())
    for note in dict.fromkeys(recording.notes):  # what the reading library warned of
        print(f'kdf import: {args.file}: {note}', file=sys.stderr)
    try:
        if args.list:
            return listing(recording, imap, args.json)
        return convert(recording, imap, args)
    finally:
        recording.close()


def convert(recording, imap, args):
    """Writes the bag and prints what it holds."""
    from kdf_analysis.rigdata.convert import write_bag
    from kdf_analysis.rigdata.plan import plan
    from kdf_sim.common.outputs import dumps
    planned = plan(recording, imap)
    samples = sum(t.time.seconds.size for t in planned.topics)
    bar = Progress('kdf import', samples, 'samples', enabled=not args.no_progress)
    started = time.monotonic()
    try:
        topics = write_bag(recording, planned, args.out, bar.update)
    finally:
        bar.close()
    wall = time.monotonic() - started
    for topic in planned.topics:
        topics[topic.name]['fields'] = {s.path: {'channel': s.key, 'unit': s.unit}
                                        for s in topic.sources}
    result = {'file': str(args.file), 'format': recording.kind, 'out': str(args.out),
              'start_time': iso(planned.start_ns), 'start_ns': planned.start_ns,
              'angle': planned.angle, 'topics': topics, 'messages': samples,
              'channels': sum(len(t.sources) for t in planned.topics),
              'notes': list(dict.fromkeys(recording.notes)), 'wall_time_s': wall}
    if args.json:
        print(dumps(result))
        return 0
    print(f"{result['channels']} channels of {args.file} ({recording.kind}) -> {args.out}: "
          f"{samples} messages in {wall:.1f} s, start {result['start_time']}")
    for name, topic in topics.items():
        fields = ', '.join(f"{path} [{f['unit'] or '-'}] <- {f['channel']}"
                           for path, f in topic['fields'].items())
        print(f"  {name} ({topic['type']}, {topic['messages']}): {fields}")
    if planned.angle:
        print(f'  angle {planned.angle} (rad)')
    return 0


def listing(recording, imap, as_json):
    """Prints the channels of ``recording`` and the topic the map makes of each."""
    from kdf_analysis.rigdata.plan import target
    from kdf_sim.common.outputs import dumps
    base = recording.start_ns or 0
    rows = []
    for channel in recording.channels:
        seconds = channel.time.seconds if channel.time is not None else None
        held = seconds is not None and seconds.size
        offset = (channel.time.start_ns - base) * 1e-9 if channel.time is not None else 0.0
        key = recording.key(channel)
        rows.append({'channel': key, 'name': channel.name, 'group': channel.group,
                     'unit': channel.unit, 'samples': channel.length,
                     'rate_hz': channel.time.rate() if channel.time is not None else None,
                     'start_s': offset + float(seconds[0]) if held else None,
                     'end_s': offset + float(seconds[-1]) if held else None,
                     'time_base': channel.time.label if channel.time is not None else None,
                     'topic': target(recording, imap, channel),
                     'angle': imap.angle is not None and imap.angle.channel == key,
                     'why': channel.why or None})
    skipped = [{'name': n, 'group': g, 'why': w} for n, g, w in recording.skipped]
    result = {'file': str(recording.path), 'format': recording.kind,
              'start_time': iso(recording.start_ns) if recording.start_ns is not None else None,
              'start_ns': recording.start_ns, 'channels': rows, 'skipped': skipped,
              'notes': list(dict.fromkeys(recording.notes))}
    if as_json:
        print(dumps(result))
        return 0
    groups = len({c.group for c in recording.channels})
    start = result['start_time'] or 'none (0, 1970-01-01, unless the map gives start_time)'
    print(f'{recording.path}: {recording.kind}, start {start}, {len(rows)} channels'
          + (f' in {groups} groups' if recording.kind != 'CSV' else ''))
    table = [('channel', 'unit', 'samples', 'rate Hz', 'from s', 'to s', 'topic')]
    for row in rows:
        topic = row['topic'] or 'skipped (others: skip)'
        if row['why']:
            topic = f"no time base: {row['why']}"
        elif row['angle']:
            topic += ' (the angle, in rad)'
        table.append((row['channel'], row['unit'] or '-', str(row['samples']),
                      _number(row['rate_hz'], '.6g'), _number(row['start_s'], '.6f'),
                      _number(row['end_s'], '.6f'), topic))
    table += [(f"{s['group']}/{s['name']}" if s['group'] else s['name'], '-', '-', '-', '-', '-',
               f"not imported: {s['why']}") for s in skipped]
    widths = [max(len(line[i]) for line in table) for i in range(6)]
    for line in table:
        cells = [line[0].ljust(widths[0]), line[1].ljust(widths[1])]
        cells += [cell.rjust(width) for cell, width in zip(line[2:6], widths[2:], strict=True)]
        print('  '.join(cells + [line[6]]))
    return 0


def _number(value, spec):
    return '-' if value is None else format(value, spec)


def iso(ns):
    """ns since the Unix epoch as an ISO 8601 UTC time to the ns."""
    seconds, rest = divmod(int(ns), 10 ** 9)
    moment = datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc)
    return f'{moment:%Y-%m-%dT%H:%M:%S}.{rest:09d}Z'
