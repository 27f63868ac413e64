"""Hostile bags and options of `kdf orders`, `kdf recover` and `kdf accuracy` (issue 18): every
bad input is one line naming the field, exit 2; the machine failing is one line, exit 1; Ctrl-C
and SIGTERM stop at once (130, 143); no half-written output is left; JSON output is strict.
Then a property-based fuzz test of the bag readers: whatever a bag holds, a result or an
InputError."""
import errno
import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from harness import KDF

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
FILES = {'orders.csv', 'orders.json', 'map.png', 'campbell.png', 'cuts.png', 'order_map.npz',
         'order_map.json'}


def joint_state(sec, nanosec, names, position, velocity, effort):
    types = STORE.types
    return STORE.serialize_cdr(types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=''),
        name=list(names), position=np.array(position, dtype=float),
        velocity=np.array(velocity, dtype=float), effort=np.array(effort, dtype=float)),
        JOINT_STATE)


def write_messages(path, messages, storage=StoragePlugin.MCAP):
    """A bag of /joint_states from (log ns, sec, nanosec, names, position, velocity, effort)."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=STORE)
        for log_ns, *fields in messages:
            writer.write(connection, log_ns, joint_state(*fields))
    return path


def runup(path, n=2000, time_of=None, angle_of=None, value_of=None,
          storage=StoragePlugin.MCAP):
    """A run-up 1200 -> 1680 rpm sampled at 2 kHz (about 19 revolutions), its crankshaft
    velocity with a 1.5th order of 2 rad/s; ``*_of(i, x)`` change sample i."""
    messages = []
    for i in range(n):
        t = i / 2000.0
        angle = 125.66 * t + 25.0 * t * t
        value = 125.66 + 50.0 * t + 2.0 * math.cos(1.5 * angle + 0.4)
        t = time_of(i, t) if time_of else t
        angle = angle_of(i, angle) if angle_of else angle
        value = value_of(i, value) if value_of else value
        ns = int(round(t * 1e9)) + 1
        messages.append((i + 1, ns // 10 ** 9, ns % 10 ** 9, ['crankshaft'], [angle], [value],
                         [0.0]))
    return write_messages(path, messages, storage)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('hostile')
    nan, inf = math.nan, math.inf
    made = {
        'good': runup(tmp / 'good'),
        'nan_positions': runup(tmp / 'nan_positions', angle_of=lambda i, a: nan),
        'some_nan_positions': runup(tmp / 'some_nan_positions',
                                    angle_of=lambda i, a: nan if i % 7 == 0 else a),
        'infinite_positions': runup(tmp / 'infinite_positions',
                                    angle_of=lambda i, a: (inf, -inf)[i % 2] if i in (0, 50, 51)
                                    else a),
        'huge_values': runup(tmp / 'huge_values', value_of=lambda i, x: 1e305 * x),
        'largest_values': runup(tmp / 'largest_values',
                                value_of=lambda i, x: 1.7e308 * math.cos(1.5 * i)),
        'huge_positions': runup(tmp / 'huge_positions', angle_of=lambda i, a: a * 1e300),
        'one_message': runup(tmp / 'one_message', n=1),
        'two_messages': runup(tmp / 'two_messages', n=2),
        'times_back': runup(tmp / 'times_back', time_of=lambda i, t: 2.0 - t),
        'times_equal': runup(tmp / 'times_equal', time_of=lambda i, t: 1.0),
        'times_sawtooth': runup(tmp / 'times_sawtooth', time_of=lambda i, t: (i % 40) * 5e-4),
        'angle_still': runup(tmp / 'angle_still', angle_of=lambda i, a: 1.0),
        'angle_backwards': runup(tmp / 'angle_backwards', angle_of=lambda i, a: -a),
        'sqlite_nan_positions': runup(tmp / 'sqlite_nan_positions', angle_of=lambda i, a: nan,
                                      storage=StoragePlugin.SQLITE3),
        'sqlite': runup(tmp / 'sqlite', storage=StoragePlugin.SQLITE3),
    }
    made['file'] = next(made['good'].glob('*.mcap'))
    made['no_topics'] = tmp / 'no_topics'
    with Writer(made['no_topics'], version=9, storage_plugin=StoragePlugin.MCAP):
        pass
    for name, content in (('ten_bytes.mcap', b'\x89MCAP0\r\n\x00\x00'), ('empty.mcap', b''),
                          ('text.mcap', b'not a bag\n'), ('text.txt', b'not a bag\n')):
        made[name] = tmp / name
        made[name].write_bytes(content)
    for name, metadata in (('garbage_metadata', b'\x00\xff' * 50),
                           ('alias_metadata', alias_bomb()),
                           ('missing_file', (made['good'] / 'metadata.yaml').read_bytes()
                            .replace(b'good.mcap', b'gone.mcap'))):
        made[name] = tmp / name
        made[name].mkdir()
        (made[name] / 'metadata.yaml').write_bytes(metadata)
    made['garbage_folder'] = tmp / 'garbage_folder'
    made['garbage_folder'].mkdir()
    (made['garbage_folder'] / 'notes.txt').write_text('hello')
    made['two_mcaps'] = tmp / 'two_mcaps'
    made['two_mcaps'].mkdir()
    for name in ('a.mcap', 'b.mcap'):
        (made['two_mcaps'] / name).write_bytes(made['file'].read_bytes())
    made['fifo'] = tmp / 'fifo.mcap'
    os.mkfifo(made['fifo'])
    made['unknown_type'] = unknown_type_bag(tmp / 'unknown_type')
    made['foreign_joint_state'] = foreign_joint_state_bag(tmp / 'foreign_joint_state')
    made['two_types'] = two_types_bag(tmp / 'two_types')
    # A length of 2^64 - 1 ... where the index is read: rosbags asks for that much memory.
    made['huge_length'] = runup(tmp / 'huge_length', n=300)
    data_file = next(made['huge_length'].glob('*.mcap'))
    data = data_file.read_bytes()
    data_file.write_bytes(data[:len(data) // 2] + bytes(8) + data[len(data) // 2:])
    return made


def foreign_joint_state_bag(path):
    """A bag whose sensor_msgs/msg/JointState is defined as one float64."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg('float64 x', JOINT_STATE))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=store)
        for i in range(10):
            writer.write(connection, i + 1,
                         store.serialize_cdr(store.types[JOINT_STATE](x=1.0), JOINT_STATE))
    return path


def two_types_bag(path):
    """/joint_states as std_msgs/Float64 first, then as the run-up's JointState."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        floats = writer.add_connection('/joint_states', 'std_msgs/msg/Float64', typestore=STORE)
        joints = writer.add_connection('/joint_states', JOINT_STATE, typestore=STORE)
        for i in range(2000):
            writer.write(floats, 2 * i + 1, STORE.serialize_cdr(
                STORE.types['std_msgs/msg/Float64'](data=1.0), 'std_msgs/msg/Float64'))
            t = i / 2000.0
            writer.write(joints, 2 * i + 2, joint_state(
                0, int(t * 1e9) + 1, ['crankshaft'], [125.66 * t + 25.0 * t * t],
                [125.66 + 2.0 * math.cos(1.5 * (125.66 * t + 25.0 * t * t))], [0.0]))
    return path


def alias_bomb():
    lines = ['a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, 9):
        lines.append(f'{chr(97 + i)}: &{chr(97 + i)} [' + ', '.join([f'*{chr(96 + i)}'] * 9)
                     + ']')
    return ('\n'.join(lines) + '\nrosbag2_bagfile_information: *i\n').encode()


def unknown_type_bag(path):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value', 'nowhere_msgs/msg/Thing'))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/thing', 'nowhere_msgs/msg/Thing', typestore=store)
        for i in range(10):
            writer.write(connection, i + 1, store.serialize_cdr(
                store.types['nowhere_msgs/msg/Thing'](value=float(i)), 'nowhere_msgs/msg/Thing'))
    return path


def kdf(capsys, *args):
    """Runs `kdf ARGS` in this process: (exit code, stdout, stderr)."""
    from kdf_analysis.app.main import main
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert len(lines[0]) < 1100, lines[0][:200]
    return lines[0]


def leftovers(folder):
    """Temporary or partial files (written under a temporary name, never renamed)."""
    folder = Path(folder)
    return sorted(p.name for p in folder.iterdir() if p.name.startswith('.')) \
        if folder.is_dir() else []


def strict_json(text):
    def refuse(constant):
        raise ValueError(f'not JSON: {constant}')
    return json.loads(text, parse_constant=refuse)


ORDERS_BAD_BAGS = [
    ('nan_positions', '--joint: /joint_states has no velocity', '2000 of them NaN or infinite'),
    ('sqlite_nan_positions', '--joint:', 'NaN or infinite'),
    ('huge_positions', 'BAG:', 'beyond 1e12 rad'),
    ('one_message', '--joint:', '(1 samples)'),
    ('two_messages', 'BAG:', 'less than one window'),
    ('times_back', 'BAG:', 'does not advance'),
    ('times_equal', 'BAG:', 'header stamps do not advance'),
    ('times_sawtooth', 'BAG:', 'restarts'),
    ('angle_still', 'BAG:', 'does not advance'),
    ('angle_backwards', 'BAG:', 'turning forward'),
    ('no_topics', '--topic:', 'topics: none'),
    ('unknown_type', '--topic:', 'is not in'),
    ('ten_bytes.mcap', 'BAG:', 'cannot be read as a rosbag2'),
    ('empty.mcap', 'BAG:', 'cannot be read as a rosbag2'),
    ('text.mcap', 'BAG:', 'cannot be read as a rosbag2'),
    ('text.txt', 'BAG:', 'cannot be read as a rosbag2'),
    ('garbage_metadata', 'BAG:', 'cannot be read as a rosbag2'),
    ('alias_metadata', 'BAG:', 'cannot be read as a rosbag2'),
    ('missing_file', 'BAG:', 'cannot be read as a rosbag2'),
    ('garbage_folder', 'BAG:', 'cannot be read as a rosbag2'),
    ('two_mcaps', 'BAG:', 'cannot be read as a rosbag2'),
    ('fifo', 'BAG:', 'neither a folder nor a file'),
    ('foreign_joint_state', '--topic:', "the bag's definition of sensor_msgs/msg/JointState"),
    ('huge_length', 'BAG:', 'is damaged: a record claims more memory than there is'),
]


@pytest.mark.parametrize('kind, field, text', ORDERS_BAD_BAGS,
                         ids=[case[0] for case in ORDERS_BAD_BAGS])
def test_orders_of_a_hostile_bag_is_one_line_and_exit_2(capsys, bags, tmp_path, kind, field,
                                                        text):
    out = tmp_path / 'out'
    code, stdout, err = kdf(capsys, 'orders', bags[kind], '--no-progress', '--out', out,
                            '--json')
    line = one_line(err)
    assert code == 2 and field in line and text in line, line
    assert stdout == '' and not (out.exists() and any(out.iterdir()))


@pytest.mark.parametrize('kind', ['some_nan_positions', 'infinite_positions', 'huge_values',
                                  'largest_values', 'file', 'sqlite', 'two_types'])
def test_orders_of_a_bag_with_bad_samples_skips_them_and_writes_strict_json(capsys, bags,
                                                                            tmp_path, kind):
    out = tmp_path / 'out'
    code, stdout, err = kdf(capsys, 'orders', bags[kind], '--no-progress', '--out', out,
                            '--json')
    assert code == 0 and 'Traceback' not in err and 'Warning' not in err, err
    result = strict_json(stdout)
    assert result == {**strict_json((out / 'orders.json').read_text()), 'files': result['files']}
    assert {p.name for p in out.iterdir()} == FILES  # no temporary file left
    skipped = {'some_nan_positions': 286, 'infinite_positions': 3}.get(kind, 0)
    assert result['skipped_samples'] == skipped and result['windows'] > 3
    amplitudes = result['orders'][0]['amplitude']
    if kind == 'huge_values':  # scaled, not overflowing: 1e305 times the clean amplitude
        assert all(1.9e305 < a < 2.1e305 for a in amplitudes), amplitudes
    elif kind != 'largest_values':
        assert all(1.9 < a < 2.1 for a in amplitudes), amplitudes
    assert 'nan' not in (out / 'orders.csv').read_text().lower()


def long(n):
    return 'x' * n


@pytest.mark.parametrize('args, field', [
    (['--hop-angle', '1e-9'], '--hop-angle: must be in [0.1, 75.3982] rad'),  # the window's
    (['--hop-angle', '0'], '--hop-angle: must be in'),
    (['--hop-angle', '80'], '--hop-angle: must be in [0.1, 75.3982] rad, got 80'),
    (['--hop-angle', 'nan'], '--hop-angle: must be finite'),
    (['--window-angle', '1e-9'], '--window-angle: must be in [0.1, 1000] rad'),
    (['--window-angle', '1e300'], '--window-angle: must be in [0.1, 1000] rad'),
    (['--window-angle', 'inf'], '--window-angle: must be finite'),
    (['--orders', *map(str, range(1, 102))], '--orders: at most 100 orders, got 101'),
    (['--orders', '1.5', '0'], '--orders[1]: must be in (0, 1000]'),
    (['--orders', '1e400'], '--orders[0]: must be finite'),
    (['--orders', 'nan'], '--orders[0]: must be finite'),
    (['--map-max-order', '1e9'], '--map-max-order: must be in [0.5, 200]'),
    (['--map-max-order', '-1'], '--map-max-order: must be in [0.5, 200]'),
    (['--window-angle', '1000', '--hop-angle', '0.1', '--map-max-order', '200'],
     '--hop-angle: 2000 samples over'),
    (['--field', long(5000)], '--field:'),
    (['--joint', long(5000)], '--joint:'),
    (['--topic', long(5000)], '--topic:'),
    (['--topic', '/a\nb'], '--topic: /a\\nb is not in'),
    (['--angle-joint', 'nothing'], "position of 'nothing'"),
])
def test_orders_options_are_bounded_and_checked_first(capsys, bags, tmp_path, args, field):
    out = tmp_path / 'out'
    start = time.monotonic()
    code, stdout, err = kdf(capsys, 'orders', bags['good'], '--no-progress', '--out', out, *args)
    line = one_line(err)
    assert code == 2 and field in line, line
    assert time.monotonic() - start < 10 and stdout == ''
    assert not (out.exists() and any(out.iterdir()))


def test_orders_outputs_are_checked_before_the_bag_is_read(capsys, bags, tmp_path):
    a_file = tmp_path / 'a_file'
    a_file.write_text('keep me')
    for out, text in ((a_file, 'is a file, not a folder'), (a_file / 'sub', 'cannot be created'),
                      ('', 'is empty')):
        # The bag is missing: the output is what the error names, so it was checked first.
        code, _, err = kdf(capsys, 'orders', tmp_path / 'no_bag', '--no-progress', '--out', out)
        line = one_line(err)
        assert code == 2 and line.startswith('kdf: error: --out:') and text in line, line
    assert a_file.read_text() == 'keep me' and leftovers(tmp_path) == []


def test_orders_replaces_its_files_whole(capsys, bags, tmp_path):
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'orders.csv').write_text('old')
    code, stdout, err = kdf(capsys, 'orders', bags['good'], '--no-progress', '--out', out)
    assert code == 0, err
    assert (out / 'orders.csv').read_text().startswith('order,time_s,speed_rpm')
    assert {p.name for p in out.iterdir()} == FILES
    assert 'files ' in stdout


@pytest.mark.parametrize('args, field', [
    ([long(300)], 'BAG:'), ([''], 'BAG: is empty'), (['/dev/null'], 'BAG:'),
])
def test_orders_of_a_path_that_is_no_bag(capsys, tmp_path, args, field):
    code, _, err = kdf(capsys, 'orders', *args, '--no-progress', '--out', tmp_path / 'o')
    assert code == 2 and field in one_line(err)


def start(args, tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED='1', ROS_LOG_DIR=str(tmp_path / 'ros_log'))
    return subprocess.Popen(KDF + [str(a) for a in args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_for(process, text, timeout=60):
    """Reads the process's stderr until a line holds ``text``; the lines read."""
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f'{text!r} not seen: {lines}')


def stopped(process, sig):
    """Sends ``sig``; (exit code, stderr after it, seconds it took). The whole process group
    must be gone."""
    sent = time.monotonic()
    process.send_signal(sig)
    try:
        _, err = process.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        raise
    took = time.monotonic() - sent
    with pytest.raises(ProcessLookupError):
        os.killpg(process.pid, 0)
    return process.returncode, err, took


@pytest.mark.parametrize('sig, code, text', [(signal.SIGINT, 130, 'kdf: interrupted'),
                                             (signal.SIGTERM, 143, 'kdf: stopped (SIGTERM)')])
def test_orders_interrupted_while_tracking_stops_at_once_and_writes_nothing(bags, tmp_path,
                                                                            sig, code, text):
    out = tmp_path / 'out'
    # 700 windows of 835 samples and 401 orders: about a minute of work, within the bounds;
    # interrupted after a second.
    process = start(['orders', bags['good'], '--out', out, '--window-angle', '50',
                     '--hop-angle', '0.1', '--map-max-order', '200'], tmp_path)
    wait_for(process, 'kdf orders: reading: 100%')
    time.sleep(1.0)
    returncode, err, took = stopped(process, sig)
    assert returncode == code and took < 3, (returncode, took, err)
    assert err.strip().splitlines()[-1] == text and 'Traceback' not in err, err
    assert list(out.iterdir()) == []


def big_mcap(path, messages=200_000):
    """An MCAP file of JointState messages, written fast with the mcap writer."""
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter
    definition = 'std_msgs/Header header\nstring[] name\nfloat64[] position\n' \
                 'float64[] velocity\nfloat64[] effort'
    data = joint_state(0, 1, ['crankshaft'], [1.0], [2.0], [0.0])
    with open(path, 'wb') as stream:
        writer = McapWriter(stream, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(JOINT_STATE, 'ros2msg', definition.encode())
        channel = writer.register_channel('/joint_states', 'cdr', schema)
        for i in range(messages):
            writer.add_message(channel, i + 1, data, i + 1)
        writer.finish()
    return path


RECOVER_BAD = [
    ('ten_bytes.mcap', 'BAG:', 'no complete chunk to recover'),
    ('empty.mcap', 'BAG:', 'is not an MCAP file'),
    ('text.mcap', 'BAG:', 'is not an MCAP file'),
    ('text.txt', 'BAG:', 'is not an MCAP file'),
    ('sqlite', 'BAG:', 'a sqlite3 bag needs no recovery'),
    ('two_mcaps', 'BAG:', 'holds 2 MCAP files'),
    ('garbage_folder', 'BAG:', 'holds 0 MCAP files'),
    ('fifo', 'BAG:', 'neither a folder nor a file'),
    ('no_topics', 'BAG:', 'no complete chunk to recover'),
    ('unknown_type', 'BAG:', 'a type this installation does not know'),
]


@pytest.mark.parametrize('kind, field, text', RECOVER_BAD, ids=[case[0] for case in RECOVER_BAD])
def test_recover_of_a_hostile_bag_is_one_line_and_leaves_nothing(capsys, bags, tmp_path, kind,
                                                                 field, text):
    out = tmp_path / 'new'
    code, stdout, err = kdf(capsys, 'recover', bags[kind], '--out', out, '--no-progress')
    line = one_line(err)
    assert code == 2 and field in line and text in line, line
    assert not out.exists() and leftovers(tmp_path) == [] and stdout == ''


def test_recover_of_every_cut_of_a_bag_is_a_bag_or_one_line(capsys, bags, tmp_path):
    data = bags['file'].read_bytes()
    for cut in (0, 5, 10, 100, 1000, 30_000, len(data) // 2, len(data) - 10):
        damaged = tmp_path / f'cut{cut}.mcap'
        damaged.write_bytes(data[:cut])
        out = tmp_path / f'new{cut}'
        code, stdout, err = kdf(capsys, 'recover', damaged, '--out', out, '--no-progress',
                                '--json')
        if code == 0:
            assert sum(strict_json(stdout)['messages'].values()) > 0
            assert (out / 'metadata.yaml').exists()
        else:
            assert code == 2 and 'BAG:' in one_line(err) and not out.exists()
    assert leftovers(tmp_path) == []


def test_recover_refuses_an_existing_or_impossible_out_before_reading(capsys, bags, tmp_path):
    (tmp_path / 'exists').mkdir()
    (tmp_path / 'exists' / 'keep').write_text('keep me')
    (tmp_path / 'a_file').write_text('keep me')
    for out, text in ((tmp_path / 'exists', 'exists: give a new folder'),
                      (tmp_path / 'a_file', 'exists: give a new folder'),
                      (tmp_path / 'a_file' / 'sub', 'is a file, not a folder'),
                      ('', 'is empty')):
        code, _, err = kdf(capsys, 'recover', bags['good'], '--out', out, '--no-progress')
        line = one_line(err)
        assert code == 2 and '--out:' in line and text in line, line
    assert (tmp_path / 'exists' / 'keep').read_text() == 'keep me'
    assert (tmp_path / 'a_file').read_text() == 'keep me' and leftovers(tmp_path) == []


@pytest.mark.parametrize('kind, messages, then', [
    ('foreign_joint_state', 10, "--topic: /joint_states: the bag's definition"),
    ('two_types', 4000, None),
    ('huge_length', 176, 'is damaged'),  # the chunks before the damage, as they are
])
def test_recover_copies_what_it_can_read_faithfully(capsys, bags, tmp_path, kind, messages,
                                                    then):
    out = tmp_path / 'new'
    code, stdout, err = kdf(capsys, 'recover', bags[kind], '--out', out, '--json',
                            '--no-progress')
    assert code == 0 and err == '', err
    assert sum(strict_json(stdout)['messages'].values()) == messages
    # The recording's own definitions are kept: a foreign JointState stays foreign.
    code, _, err = kdf(capsys, 'orders', out, '--no-progress', '--out', tmp_path / 'o')
    assert (code, then is None or then in one_line(err)) == (2 if then else 0, True), err
    assert leftovers(tmp_path) == []


def test_recover_writes_a_complete_bag_and_strict_json(capsys, bags, tmp_path):
    from kdf_analysis.bags.reader import read_joint_signal
    out = tmp_path / 'deep' / 'new'
    code, stdout, err = kdf(capsys, 'recover', bags['good'], '--out', out, '--json',
                            '--no-progress')
    assert code == 0 and err == '', err
    assert strict_json(stdout)['messages'] == {'/joint_states': 2000}
    assert len(read_joint_signal(out, '/joint_states', 'crankshaft', 'velocity')[0]) == 2000
    assert leftovers(out.parent) == []


def test_recover_on_a_full_disk_is_one_line_exit_1_and_leaves_nothing(capsys, bags, tmp_path,
                                                                      monkeypatch):
    from rosbags.rosbag2 import Writer as BagWriter
    original = BagWriter.write

    def full(self, connection, timestamp, data):
        if timestamp > 1000:
            raise OSError(errno.ENOSPC, 'No space left on device')
        return original(self, connection, timestamp, data)
    monkeypatch.setattr(BagWriter, 'write', full)
    out = tmp_path / 'new'
    code, _, err = kdf(capsys, 'recover', bags['good'], '--out', out, '--no-progress')
    line = one_line(err)
    assert code == 1 and line == f'kdf: error: {out}: the new bag cannot be written: No space ' \
                                 'left on device', line
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize('sig, code, text', [(signal.SIGINT, 130, 'kdf: interrupted'),
                                             (signal.SIGTERM, 143, 'kdf: stopped (SIGTERM)')])
def test_recover_interrupted_leaves_no_bag(tmp_path, sig, code, text):
    source = big_mcap(tmp_path / 'big.mcap')
    out = tmp_path / 'new'
    process = start(['recover', source, '--out', out], tmp_path)
    wait_for(process, 'kdf recover: ')  # the first tenth of the work done
    returncode, err, took = stopped(process, sig)
    assert returncode == code and took < 3, (returncode, took, err)
    assert err.strip().splitlines()[-1] == text and 'Traceback' not in err, err
    assert not out.exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize('seed', ['-1', str(2 ** 64)])
def test_accuracy_seed_is_bounded(capsys, seed):
    code, stdout, err = kdf(capsys, 'accuracy', f'--seed={seed}', '--no-progress', '--json')
    assert code == 2 and one_line(err).startswith('kdf: error: --seed: must be a whole number')
    assert stdout == ''


def alternating_extremes(path):
    """Velocity +-1.7e308, the sign turning every 4 pi of angle: with a hop of one window,
    the trend between two windows is beyond the largest float."""
    return runup(path, value_of=lambda i, x: 1.7e308 * (-1) ** int((125.66 * i / 2000.0 + 25.0
                                                                    * (i / 2000.0) ** 2)
                                                                   // (4 * math.pi)))


def test_an_estimate_beyond_floating_point_is_null_in_json_and_empty_in_csv(capsys, tmp_path):
    bag = alternating_extremes(tmp_path / 'bag')
    out = tmp_path / 'out'
    short = ['--window', 'rectangular', '--window-revs', '2', '--hop-angle', str(4 * math.pi)]
    code, stdout, err = kdf(capsys, 'orders', bag, '--no-progress', '--out', out, '--json',
                            *short)
    assert code == 0 and 'Warning' not in err, err
    result = strict_json(stdout)
    assert None in result['orders'][0]['amplitude']
    assert ',,' in (out / 'orders.csv').read_text()
    code, stdout, err = kdf(capsys, 'orders', bag, '--no-progress', '--out', out, *short)
    assert code == 0 and 'order 1.5: amplitude not finite' in stdout, stdout


# The fuzz tests: bags from generated JointState content and broken files.

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

NUMBERS = st.one_of(st.floats(), st.sampled_from([math.nan, math.inf, -math.inf, 1e305,
                                                  -1.7e308, 1e12 + 1, 0.0, 5e-324]))
NAMES = st.lists(st.sampled_from(['crankshaft', 'other', '', 'crank\x00shaft', 'ü']),
                 max_size=3)
# 30 examples each: about 5 s; KDF_FUZZ_EXAMPLES=400 searches deeper (about a minute).
FUZZ = settings(max_examples=int(os.environ.get('KDF_FUZZ_EXAMPLES', '30')), deadline=None,
                database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def free_messages(draw):
    """Up to 12 messages of anything: names missing or repeated, arrays shorter or longer
    than the names, stamps anywhere in their types' ranges."""
    messages = []
    for _ in range(draw(st.integers(0, 12))):
        names = draw(NAMES)
        arrays = [draw(st.lists(NUMBERS, max_size=len(names) + 1)) for _ in range(3)]
        messages.append((draw(st.integers(0, 2 ** 62)), draw(st.integers(-2 ** 31, 2 ** 31 - 1)),
                         draw(st.integers(0, 2 ** 32 - 1)), names, *arrays))
    return messages


@st.composite
def damaged_runups(draw):
    """A run-up of 400 samples (4 revolutions: one estimate) with samples replaced and times
    reshaped."""
    shape = draw(st.sampled_from(['increasing', 'reversed', 'sawtooth', 'constant', 'jumps']))
    edits = dict(draw(st.lists(st.tuples(st.integers(0, 399), st.tuples(NUMBERS, NUMBERS)),
                               max_size=30)))
    times = {'increasing': lambda i: i / 2000.0, 'reversed': lambda i: 1.0 - i / 2000.0,
             'sawtooth': lambda i: (i % 37) / 2000.0, 'constant': lambda i: 0.25,
             'jumps': lambda i: i / 2000.0 + (i // 100) * 50.0}[shape]
    messages = []
    for i in range(400):
        angle, value = 125.66 * i / 2000.0, 125.66 + 2.0 * math.cos(1.5 * 125.66 * i / 2000.0)
        angle, value = edits.get(i, (angle, value))
        ns = int(times(i) * 1e9)
        messages.append((i + 1, ns // 10 ** 9, ns % 10 ** 9, ['crankshaft'], [angle], [value],
                         [value]))
    return messages


def every_reader(bag, out, field='velocity', from_speed=False):
    """Every reader of the bag, and the offline tracking of what they read: each a result or
    an InputError."""
    from kdf_analysis.app import orders as command
    from kdf_analysis.app.main import build_parser
    from kdf_analysis.bags.reader import bag_topics, raw_messages, read_joint_signal
    from kdf_analysis.bags.recover import recover
    from kdf_analysis.orders.tracker import track_arrays
    from kdf_sim.common.outputs import dumps
    from kdf_sim.common.validation import InputError
    args = build_parser().parse_args(['orders', str(bag), '--field', field]
                                     + ['--angle-from-speed'] * from_speed)
    window, hop = args.window_angle, args.hop_angle
    try:
        t, a, x = read_joint_signal(bag, args.topic, args.joint, field, None, None, from_speed)
        command.check_work(t, a, x, window, hop, 25, 2)
        arrays = track_arrays(t, a, x, [1.5, 3.0], window, hop)
        if arrays['time'].size:
            strict_json(dumps(command.tracks(args, len(t), arrays, [1.5, 3.0], window, hop)))
        else:
            assert command.no_windows(args, t, a, x, window)
    except InputError:
        pass
    for read in (lambda: bag_topics(bag), lambda: list(raw_messages(bag, {'/joint_states'})),
                 lambda: recover(bag, out)):
        try:
            read()
        except InputError:
            pass


# A numpy warning would be a line on stderr (underflow numpy never reports).
RAISE = {'over': 'raise', 'invalid': 'raise', 'divide': 'raise', 'under': 'ignore'}


@FUZZ
@given(messages=st.one_of(free_messages(), damaged_runups()), sqlite=st.booleans(),
       from_speed=st.booleans())
def test_fuzz_bag_readers_with_generated_joint_states(messages, sqlite, from_speed,
                                                      tmp_path_factory):
    folder = tmp_path_factory.mktemp('fuzz')
    storage = StoragePlugin.SQLITE3 if sqlite else StoragePlugin.MCAP
    bag = write_messages(folder / 'bag', messages, storage)
    with np.errstate(**RAISE):
        every_reader(bag, folder / 'recovered', 'effort' if from_speed else 'velocity',
                     from_speed)
    assert leftovers(folder) == []


@pytest.fixture(scope='module')
def sample_bags(tmp_path_factory):
    folder = tmp_path_factory.mktemp('samples')
    return {storage: runup(folder / storage.name, n=300, storage=storage)
            for storage in (StoragePlugin.MCAP, StoragePlugin.SQLITE3)}


@st.composite
def damage(draw):
    kind = draw(st.sampled_from(['truncate', 'flip', 'insert', 'replace', 'metadata']))
    return kind, draw(st.floats(0.0, 1.0)), draw(st.binary(min_size=1, max_size=64))


@FUZZ
@given(damaged=damage(), sqlite=st.booleans(), whole=st.booleans())
def test_fuzz_bag_readers_with_broken_files(damaged, sqlite, whole, sample_bags,
                                            tmp_path_factory):
    import shutil
    folder = tmp_path_factory.mktemp('broken')
    bag = shutil.copytree(sample_bags[StoragePlugin.SQLITE3 if sqlite else StoragePlugin.MCAP],
                          folder / 'bag')
    data_file = next(p for p in bag.iterdir() if p.name != 'metadata.yaml')
    kind, where, junk = damaged
    target = bag / 'metadata.yaml' if kind == 'metadata' else data_file
    data = target.read_bytes()
    at = int(where * len(data))
    target.write_bytes({'truncate': data[:at],
                        'flip': data[:at] + bytes(b ^ 0xA5 for b in data[at:at + len(junk)])
                        + data[at + len(junk):],
                        'insert': data[:at] + junk + data[at:],
                        'replace': junk,
                        'metadata': data[:at] + junk + data[at + len(junk):]}[kind])
    with np.errstate(**RAISE):
        every_reader(data_file if whole else bag, folder / 'recovered')
    assert leftovers(folder) == []
