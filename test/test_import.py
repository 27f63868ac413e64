"""`kdf import`: MDF4, TDMS and CSV files with a 10 kHz torque and a 2 kHz angle in two channel
groups, read back with rosbags and with the mcap library (values, times, units, start time
exact); channels of one time base in one JointState topic; bad input in one line; an
interrupted import leaves nothing; and a `kdf rig` recording exported to MDF4 and imported
gives `kdf estimate` and `kdf validate-rig` what its own bag gives them."""
import datetime
import json
import math
import re

import numpy as np
import pytest
import yaml
from asammdf import MDF, Signal

from kdf_analysis.app.main import main as kdf

START = datetime.datetime(2024, 5, 1, 10, 0, 0, 123456, tzinfo=datetime.timezone.utc)
START_NS = 1_714_557_600_123_456_000
TORQUE_N, ANGLE_N = 2_000, 400  # 0.2 s at 10 kHz and at 2 kHz
ANGLE_DELAY_NS = 300_000  # the angle group's first sample, after the file's start


def torque_signal():
    i = np.arange(TORQUE_N)
    t = i / 1e4
    return i * 100_000, t, 50.0 * np.sin(2 * np.pi * 25.0 * t) + 3.0, 1.0 + 0.5 * t


def angle_signal():
    i = np.arange(ANGLE_N)
    t = ANGLE_DELAY_NS * 1e-9 + i / 2e3
    return ANGLE_DELAY_NS + i * 500_000, t, 360.0 * 15.0 * t  # deg: 15 rev/s


def run(args, capsys):
    """kdf ARGS in this process: (exit code, stdout, stderr)."""
    code = kdf([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def write_mf4(path, torque_groups=1):
    _, t, torque, speed = torque_signal()
    _, ta, deg = angle_signal()
    mdf = MDF(version='4.10')
    mdf.append([Signal(torque, t, name='torque', unit='N m'),
                Signal(speed, t, name='speed', unit='rad/s')])
    mdf.append([Signal(deg, ta, name='angle', unit='deg')])
    for _ in range(torque_groups - 1):  # another group with a channel of the same name
        mdf.append([Signal(deg, ta, name='torque', unit='kN m')])
    mdf.header.start_time = START
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


def write_tdms(path, angle_time=True):
    from nptdms import ChannelObject, TdmsWriter
    _, _, torque, _ = torque_signal()
    _, ta, deg = angle_signal()
    slow = [ChannelObject('slow', 'angle', deg, properties={'unit_string': 'deg'})]
    if angle_time:
        slow.insert(0, ChannelObject('slow', 'time', ta, properties={'unit_string': 's'}))
    with TdmsWriter(path) as writer:
        writer.write_segment([ChannelObject('fast', 'torque', torque, properties={
            'unit_string': 'N m', 'wf_start_time': np.datetime64(START.replace(tzinfo=None), 'us'),
            'wf_increment': 1e-4})] + slow)
    return path


def write_csv(path):
    """The same signals in one CSV: rows at the times of either, the other's cell empty."""
    _, t, torque, _ = torque_signal()
    _, ta, deg = angle_signal()
    rows = sorted([(x, repr(float(v)), '') for x, v in zip(t, torque, strict=True)]
                  + [(x, '', repr(float(v))) for x, v in zip(ta, deg, strict=True)])
    lines = ['time [s],torque [N m],angle [deg]']
    lines += [f'{float(x)!r},{a},{b}' for x, a, b in rows]
    path.write_text('\n'.join(lines) + '\n')
    return path


WRITERS = {'mf4': write_mf4, 'tdms': write_tdms, 'csv': write_csv}


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp('files')
    return {kind: write(folder / f'run.{kind}') for kind, write in WRITERS.items()}


def write_map(path, entries):
    path.write_text(yaml.safe_dump(entries))
    return path


def mcap_read(bag):
    """(channels {topic: metadata}, {topic: [(log ns, decoded)]}, rosbag2 custom data) with
    the mcap library."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    (path,) = bag.glob('*.mcap')
    messages = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        channels = {c.topic: c.metadata for c in reader.get_summary().channels.values()}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
        stream.seek(0)
        (record,) = [r for r in make_reader(stream).iter_metadata() if r.name == 'rosbag2']
    custom = yaml.safe_load(record.metadata['serialized_metadata'])['custom_data']
    return channels, messages, custom


def rosbags_read(bag, only=None):
    """{topic: (type, [(log ns, message)])} (of the topic ``only``, or all) and the start
    time, with rosbags."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    topics = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        chosen = [c for c in reader.connections if only in (None, c.topic)]
        for connection, stamp, raw in reader.messages(connections=chosen):
            entry = topics.setdefault(connection.topic, (connection.msgtype, []))
            entry[1].append((stamp, reader.deserialize(raw, connection.msgtype)))
        return topics, reader.start_time


@pytest.mark.parametrize('kind', WRITERS)
def test_a_file_imports_exactly_and_any_mcap_reader_reads_it(kind, files, tmp_path, capsys):
    entries = {'channels': {'torque': {'to': '/flange/torque'}}, 'angle': {'channel': 'angle'}}
    if kind == 'csv':
        entries['start_time'] = START.isoformat()
    if kind == 'mf4':
        entries['others'] = 'skip'  # the speed channel stays out
    bag = tmp_path / 'bag'
    code, out, err = run(['import', files[kind], '--out', bag, '--map',
                          write_map(tmp_path / 'map.yaml', entries), '--json', '--no-progress'],
                         capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary['start_ns'] == START_NS and summary['angle'] == '/angle:data'
    assert set(summary['topics']) == {'/flange/torque', '/angle'}
    torque_ns, _, torque, _ = torque_signal()
    angle_ns, _, deg = angle_signal()
    expected = {'/flange/torque': (START_NS + torque_ns, torque, 'N m'),
                '/angle': (START_NS + angle_ns, deg * (math.pi / 180), 'rad')}
    topics, start = rosbags_read(bag)
    assert start == START_NS
    channels, messages, custom = mcap_read(bag)
    for topic, (ns, values, unit) in expected.items():
        kind_of, read = topics[topic]
        assert kind_of == 'std_msgs/msg/Float64'
        assert [s for s, _ in read] == ns.tolist()
        assert [m.data for _, m in read] == values.tolist()
        assert [s for s, _ in messages[topic]] == ns.tolist()
        assert [m.data for _, m in messages[topic]] == values.tolist()
        assert json.loads(channels[topic]['units']) == {'data': unit}
        assert json.loads(custom['kdf.units'])[f'{topic}:data'] == unit
    assert custom['kdf.angle'] == '/angle:data'
    assert int(custom['kdf.start_time_ns']) == START_NS
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['starting_time']['nanoseconds_since_epoch'] == START_NS
    # The whole file in time order, whichever topic (a reader in file order sees it so).
    from mcap.reader import make_reader
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        order = [m.log_time for _, _, m in make_reader(stream).iter_messages(
            log_time_order=False)]
    assert order == sorted(order) and len(order) == TORQUE_N + ANGLE_N


def test_list_prints_channels_with_units_rates_and_lengths(files, tmp_path, capsys):
    code, out, err = run(['import', '--list', files['mf4'], '--json'], capsys)
    assert code == 0, err
    listing = json.loads(out)
    assert listing['format'] == 'MDF4' and listing['start_ns'] == START_NS
    rows = {row['channel']: row for row in listing['channels']}
    assert {k: (r['unit'], r['samples'], r['group']) for k, r in rows.items()} == {
        'torque': ('N m', TORQUE_N, '0'), 'speed': ('rad/s', TORQUE_N, '0'),
        'angle': ('deg', ANGLE_N, '1')}
    assert rows['torque']['rate_hz'] == pytest.approx(1e4) and rows['angle']['rate_hz'] == \
        pytest.approx(2e3)
    assert rows['angle']['start_s'] == pytest.approx(3e-4) and rows['angle']['topic'] == \
        '/angle:data'
    code, out, _ = run(['import', '--list', files['mf4'], '--json', '--map', write_map(
        tmp_path / 'map.yaml', {'channels': {'torque': {'to': '/flange'}}, 'others': 'skip'})],
        capsys)
    assert code == 0
    assert [row['topic'] for row in json.loads(out)['channels']] == ['/flange:data', None, None]
    code, out, _ = run(['import', '--list', files['csv']], capsys)
    assert code == 0
    assert 'CSV, start none' in out and '/angle:data' in out
    assert re.search(r'\ntorque +N m +2000 +10000 +0\.000000 +0\.199900 +/torque:data\n', out)


def test_channels_of_one_time_base_share_a_joint_state(files, tmp_path, capsys):
    from kdf_analysis.bags.reader import read_joint_signal
    entries = {'channels': {'torque': {'to': '/joint_states:effort[crankshaft]'},
                            'speed': {'to': '/joint_states:velocity[crankshaft]'}},
               'others': 'skip'}
    bag = tmp_path / 'bag'
    code, _, err = run(['import', files['mf4'], '--out', bag, '--map',
                        write_map(tmp_path / 'map.yaml', entries)], capsys)
    assert code == 0, err
    assert err.splitlines()[-1].startswith('kdf import: 100% (2000/2000 samples')  # progress
    torque_ns, t, torque, speed = torque_signal()
    kind, read = rosbags_read(bag, '/joint_states')[0]['/joint_states']
    assert kind == 'sensor_msgs/msg/JointState' and len(read) == TORQUE_N
    for (stamp, msg), ns, e, v in zip(read[::97], torque_ns[::97], torque[::97],
                                      speed[::97], strict=True):
        assert stamp == START_NS + ns
        assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamp
        assert list(msg.name) == ['crankshaft'] and msg.position.size == 0
        assert msg.effort.tolist() == [e] and msg.velocity.tolist() == [v]
    # Today's JointState reader takes it as it is.
    times, _, values = read_joint_signal(bag, '/joint_states', 'crankshaft', 'effort',
                                         angle_from_speed=True)
    assert values.tolist() == torque.tolist()
    assert times == pytest.approx(START_NS * 1e-9 + t, abs=1e-6)
    channels, _, custom = mcap_read(bag)
    assert json.loads(channels['/joint_states']['units']) == {
        'effort[crankshaft]': 'N m', 'velocity[crankshaft]': 'rad/s'}
    assert 'kdf.angle' not in custom


def test_a_message_type_of_the_map_takes_channels_and_constants(files, tmp_path, capsys):
    entries = {'topics': {'/flange': 'geometry_msgs/msg/WrenchStamped'},
               'channels': {'torque': {'to': '/flange:wrench.torque.z'},
                            'speed': {'to': '/flange:wrench.force.x', 'unit': 'N'}},
               'constants': {'/flange:wrench.force.y': 0.0}, 'others': 'skip'}
    bag = tmp_path / 'bag'
    code, _, err = run(['import', files['mf4'], '--out', bag, '--map',
                        write_map(tmp_path / 'map.yaml', entries), '--no-progress'], capsys)
    assert code == 0, err
    channels, messages, custom = mcap_read(bag)
    assert json.loads(channels['/flange']['units']) == {'wrench.torque.z': 'N m',
                                                        'wrench.force.x': 'N'}
    assert json.loads(custom['kdf.channels']) == {'/flange:wrench.torque.z': 'torque',
                                                  '/flange:wrench.force.x': 'speed'}
    torque_ns, _, torque, speed = torque_signal()
    assert [s for s, _ in messages['/flange']] == (START_NS + torque_ns).tolist()
    for (stamp, msg), z, x in zip(messages['/flange'], torque, speed, strict=True):
        assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamp
        assert (msg.wrench.torque.z, msg.wrench.force.x, msg.wrench.force.y) == (z, x, 0.0)
        assert math.isnan(msg.wrench.force.z) and math.isnan(msg.wrench.torque.x)


def bad_cases(tmp_path, files):
    """(arguments, text of the one line) of bad input."""
    text = tmp_path / 'notes.bin'
    text.write_bytes(b'\x00\x01binary')
    backwards = tmp_path / 'backwards.csv'
    backwards.write_text('time [s],x [V]\n0,1\n0.2,2\n0.1,3\n')
    cut = tmp_path / 'cut.mf4'
    cut.write_bytes(files['mf4'].read_bytes()[:1500])
    twice = tmp_path / 'twice.csv'
    twice.write_text('time,x,x\n0,1,2\n')
    maps = {name: write_map(tmp_path / f'{name}.yaml', entries) for name, entries in {
        'unknown': {'chanels': {}},
        'missing': {'channels': {'nope': {'to': '/x'}}},
        'unit': {'angle': {'channel': 'torque'}},
        'pulses': {'angle': {'channel': 'angle', 'unit': 'pulses'}},
        'bases': {'channels': {'torque': {'to': '/js:effort[a]'},
                               'angle': {'to': '/js:position[a]'}}},
        'field': {'topics': {'/w': 'geometry_msgs/msg/WrenchStamped'},
                  'channels': {'torque': {'to': '/w:wrench.torque.q'}}},
        'topic': {'channels': {'torque': {'to': 'flange'}}}}.items()}
    out = tmp_path / 'out'
    return [
        (['import', text, '--out', out], 'is not an MDF4, TDMS or CSV file'),
        (['import', tmp_path / 'none.mf4', '--out', out], 'does not exist'),
        (['import', cut, '--out', out], 'cut.mf4 cannot be read as MDF4'),
        (['import', write_tdms(tmp_path / 'nt.tdms', angle_time=False), '--out', out],
         "channel 'angle' cannot be imported: group 'slow' has no time channel"),
        (['import', twice, '--out', out], "two columns named 'x'"),
        (['import', write_mf4(tmp_path / 'dup.mf4', 2), '--out', out],
         "channels '0/torque' and '2/torque' would both be /torque:data"),
        (['import', backwards, '--out', out], 'goes backwards at sample 3'),
        (['import', files['mf4'], '--out', out, '--map', maps['unknown']],
         'map.chanels: unknown key'),
        (['import', files['mf4'], '--out', out, '--map', maps['missing']],
         "map.channels.nope: 'nope' is not a channel of"),
        (['import', files['mf4'], '--out', out, '--map', maps['unit']],
         "map.angle.unit: the angle channel 'torque' is in 'N m'"),
        (['import', files['mf4'], '--out', out, '--map', maps['pulses']],
         'map.angle.pulses_per_rev: is required with unit pulses'),
        (['import', files['mf4'], '--out', out, '--map', maps['bases']],
         'map.channels.angle.to: /js would hold'),
        (['import', files['mf4'], '--out', out, '--map', maps['field']],
         "geometry_msgs/msg/Vector3 has no field 'q' (its fields: x, y, z)"),
        (['import', files['mf4'], '--out', out, '--map', maps['topic']],
         'map.channels.torque.to: \'flange\': \'flange\' is not an absolute topic name'),
        (['import', files['mf4']], '--out: is required'),
        (['import', files['mf4'], '--out', tmp_path], 'exists: give a new folder'),
    ]


def test_bad_input_is_one_line_and_leaves_nothing(files, tmp_path, capsys):
    for args, line in bad_cases(tmp_path, files):
        before = sorted(p.name for p in tmp_path.iterdir())
        code, _, err = run(args + ['--no-progress'], capsys)
        assert code == 2, (args, err)
        assert len(err.strip().splitlines()) == 1 and line in err, (args, err)
        assert sorted(p.name for p in tmp_path.iterdir()) == before, args


@pytest.mark.parametrize('stop_with', ['KeyboardInterrupt', 'Terminated'])
def test_an_interrupted_import_leaves_nothing(stop_with, files, tmp_path, capsys, monkeypatch):
    from kdf_analysis.app.main import Terminated
    from kdf_analysis.rigdata import convert, mcapbulk
    monkeypatch.setattr(convert, 'CHUNK_BYTES', 20_000)  # many chunks
    write_chunk, seen = mcapbulk.BulkWriter.write_chunk, []

    def interrupted(writer, parts):  # Ctrl-C (SIGTERM) while the third chunk is written
        seen.append(sorted(p.name for p in tmp_path.iterdir()))
        if len(seen) == 3:
            assert next(writer.path.glob('*.mcap')).stat().st_size > 40_000  # half-written
            raise KeyboardInterrupt if stop_with == 'KeyboardInterrupt' else Terminated
        write_chunk(writer, parts)
    monkeypatch.setattr(mcapbulk.BulkWriter, 'write_chunk', interrupted)
    code, _, err = run(['import', files['mf4'], '--out', tmp_path / 'bag', '--no-progress'],
                       capsys)
    assert code == {'KeyboardInterrupt': 130, 'Terminated': 143}[stop_with], err
    assert err.strip() in ('kdf: interrupted', 'kdf: stopped (SIGTERM)')
    assert seen[2][0].startswith('.bag.') and seen[2][0].endswith('.partial')
    assert list(tmp_path.iterdir()) == []

HIDDEN = {'coupling_stiffness': 11500.0, 'coupling_damping': 3.2, 'carrier_friction': 4.0}
JOINT_FIELDS = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N m'}
MEASURED = {'torque_sensor_torque': 'N m', 'rod_force': 'N', 'carrier_angle': 'rad',
            'carrier_speed': 'rad/s', 'stand_acceleration': 'rad/s^2', 'stand_speed': 'rad/s',
            'speed_setpoint': 'rad/s', 'motor_torque': 'N m', 'eccentricity': 'm', 'phase': 'rad'}


def export_mf4(bag, path):
    """The rig bag's /rig/measurements and /joint_states as two channel groups of an MDF4
    file starting at the bag's time zero, each field a channel."""
    from rosbags.highlevel import AnyReader

    from kdf_analysis.rig.recording import FIELDS, JOINTS, typestore
    columns = {'/rig/measurements': {}, '/joint_states': {}}
    with AnyReader([bag], default_typestore=typestore()) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            group = columns[connection.topic]
            stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
            group.setdefault('time', []).append(stamp * 1e-9)
            if connection.topic == '/joint_states':
                assert list(msg.name) == list(JOINTS)
                for field in JOINT_FIELDS:
                    for joint, value in zip(msg.name, getattr(msg, field), strict=True):
                        group.setdefault(f'{joint}_{field}', []).append(value)
            else:
                for field in FIELDS:
                    group.setdefault(field, []).append(getattr(msg, field))
    mdf = MDF(version='4.10')
    for group in columns.values():
        t = np.array(group.pop('time'))
        mdf.append([Signal(np.array(v), t, name=k,
                           unit=MEASURED.get(k) or JOINT_FIELDS[k.rsplit('_', 1)[-1]])
                    for k, v in group.items()])
    mdf.header.start_time = datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


@pytest.fixture(scope='module')
def rig_bags(tmp_path_factory):
    """A short noisy `kdf rig` recording, and the bag imported from its MDF4 export onto the
    same topics and joints."""
    from kdf_analysis.rig.recording import FIELDS, JOINTS
    folder = tmp_path_factory.mktemp('rig')
    write_map(folder / 'hidden.yaml', {'rig': HIDDEN})
    bag = folder / 'bag'
    assert kdf(['rig', '--params', str(folder / 'hidden.yaml'), '--hold', '1', '--ramp', '700',
                '1400', '--ramp-time', '1', '--sample-rate', '2000', '--noise', '--seed', '3',
                '--bag', str(bag), '--no-progress']) == 0
    channels = {f: {'to': f'/rig/measurements:{f}'} for f in FIELDS}
    channels.update({f'{j}_{k}': {'to': f'/joint_states:{k}[{j}]'} for j in JOINTS
                     for k in JOINT_FIELDS})
    rig_map = write_map(folder / 'rig-map.yaml', {
        'topics': {'/rig/measurements': 'kdf_msgs/msg/RigMeasurement'},
        'channels': channels, 'angle': {'channel': 'carrier_angle'}, 'others': 'skip'})
    imported = folder / 'imported'
    assert kdf(['import', str(export_mf4(bag, folder / 'rig.mf4')), '--out', str(imported),
                '--map', str(rig_map), '--no-progress']) == 0
    return folder, bag, imported


def test_the_imported_rig_recording_holds_what_its_bag_holds(rig_bags):
    from kdf_analysis.rig.recording import read_rig_bag
    _, bag, imported = rig_bags
    original, copy = read_rig_bag(bag), read_rig_bag(imported)
    assert original.keys() == copy.keys()
    for name in original:
        assert copy[name].tolist() == original[name].tolist(), name
    (first, messages), (second, again) = (rosbags_read(b, '/joint_states')[0]['/joint_states']
                                          for b in (bag, imported))
    assert first == second == 'sensor_msgs/msg/JointState' and len(messages) == len(again)
    for (stamp, a), (same, b) in zip(messages[::250], again[::250], strict=True):
        assert stamp == same and list(a.name) == list(b.name)
        for field in JOINT_FIELDS:
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_estimate_and_validate_rig_recover_the_same_from_the_imported_bag(rig_bags, capsys):
    folder, bag, imported = rig_bags
    start = write_map(folder / 'start.yaml', {'rig': {k: v for k, v in HIDDEN.items()
                                                      if k != 'coupling_stiffness'}})
    reports, figures = [], []
    for source in (bag, imported):
        code, out, err = run(['estimate', source, '--params', start, '--fit',
                              'coupling_stiffness', '--max-evaluations', '6', '--out',
                              folder / f'{source.name}-fitted.yaml', '--json', '--no-progress'],
                             capsys)
        assert code == 0, err
        reports.append(json.loads(out))
        code, out, err = run(['validate-rig', source, '--params', folder / 'hidden.yaml',
                              '--out', folder / f'{source.name}-fig', '--json', '--no-progress'],
                             capsys)
        assert code == 0, err
        figures.append(json.loads(out))
    fitted = [r['fitted']['coupling_stiffness'] for r in reports]
    assert fitted[0]['estimate'] == pytest.approx(HIDDEN['coupling_stiffness'], rel=0.01)
    assert fitted[1] == fitted[0]
    assert reports[1]['correlation'] == reports[0]['correlation']
    for key in ('trace', 'orders', 'eigenfrequency_hz', 'resonance_speed_rpm'):
        assert figures[1][key] == figures[0][key], key
    assert figures[0]['trace']['correlation'] > 0.99
