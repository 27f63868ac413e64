"""Signals named by path (issue 15): `TOPIC:FIELD` parsed and resolved against a bag's own
message definitions (a custom message written into the bag with rosbags), the bulk CDR
decoding equal to rosbags' deserialisation message by message, the bulk JointState reader
equal to the per-message one it replaces, and `kdf orders --signal` on a rig's recording as
rigs record it: the torque as WrenchStamped at 5 kHz, the encoder as JointState at 1 kHz on
another topic (the issue's Done-when), a 60-2 pulse train and a speed."""
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_hostile_bags import FUZZ, kdf, one_line

from kdf_analysis.bags import cdr
from kdf_analysis.bags.options import AngleSource
from kdf_analysis.bags.paths import parse_path, resolve, value_of
from kdf_analysis.bags.reader import read_joint_signal, read_joint_signal_per_message
from kdf_analysis.bags.signals import order_samples, read_series
from kdf_sim.common.validation import InputError

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
CUSTOM = {'rig_msgs/msg/Wheel': 'string label\nfloat32 torque\nint16[] counts\nfloat64 speed',
          'rig_msgs/msg/Force': 'std_msgs/Header header\nuint8 flag\nfloat64[3] xyz\n'
                                'rig_msgs/Wheel[] wheels\nstring[] name\nfloat64[] load\n'
                                'int64 count\nbool ok\nfloat32 f'}
for _name, _text in CUSTOM.items():
    STORE.register(get_types_from_msg(_text, _name))
FORCE_PATHS = ['xyz[2]', 'wheels[1].torque', 'wheels[0].counts[2]', 'wheels[1].speed',
               'load[front]', 'load[1]', 'count', 'ok', 'f', 'flag', 'header.stamp.nanosec']
# The synthetic truth of the rig bag: order -> (amplitude N m, phase rad against the angle).
TRUTH = {1.5: (20.0, 0.4), 3.0: (7.0, -2.0)}
SECONDS, START_ANGLE = 3.0, 0.3
W0, W1 = 1200 * math.pi / 30, 2400 * math.pi / 30


def header(ns, frame='rig'):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
        sec=ns // 10 ** 9, nanosec=ns % 10 ** 9), frame_id=frame)


def force(ns, wheels, names, loads, frame='rig'):
    """A custom Force message: ``wheels`` as (label, torque, counts, speed)."""
    return T['rig_msgs/msg/Force'](
        header=header(ns, frame), flag=7, xyz=np.array([1.0, 2.0, ns * 1e-9]),
        wheels=[T['rig_msgs/msg/Wheel'](label=label, torque=torque,
                                        counts=np.array(counts, dtype=np.int16), speed=speed)
                for label, torque, counts, speed in wheels],
        name=list(names), load=np.array(loads, dtype=float), count=-3 * ns, ok=True, f=0.25)


def write(path, messages, storage=StoragePlugin.MCAP):
    """A bag of (topic, type, log ns, message or its CDR bytes), the types' definitions in
    it."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {}
        for topic, msgtype, ns, msg in sorted(messages, key=lambda m: m[2]):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=STORE)
            data = msg if isinstance(msg, bytes) else STORE.serialize_cdr(msg, msgtype)
            writer.write(connections[topic], ns, data)
    return path


def test_paths_are_parsed_into_fields_indices_and_names():
    path = parse_path('flange:wrench.torque.z', '--signal')
    assert (path.topic, path.steps) == ('/flange', (('wrench', None), ('torque', None),
                                                    ('z', None)))
    assert parse_path('/adc:data[3]', '--signal').steps == (('data', 3),)
    assert parse_path('/js:effort[left wheel]', '--angle').steps == (('effort', 'left wheel'),)
    for text, expected in (('flange', 'is not TOPIC:FIELD'), ('/a:', 'give both'),
                           ('/a:b..c', "'' is not a field name"), ('/a:b[]', 'selects nothing'),
                           ('/a:b[-1]', 'must be 0 or more'), ('/a:1b', 'is not a field')):
        with pytest.raises(InputError) as error:
            parse_path(text, '--angle')
        assert error.value.field == '--angle' and expected in error.value.message, error.value


def test_paths_resolve_against_the_type_definitions():
    fields = STORE.fielddefs
    assert resolve(parse_path('/f:wrench.torque.z', 'o'), 'geometry_msgs/msg/WrenchStamped',
                   fields, 'o').base == 'float64'
    assert resolve(parse_path('/f:wheels[2].counts[0]', 'o'), 'rig_msgs/msg/Force', fields,
                   'o').base == 'int16'
    for text, msgtype, expected in (
            ('/f:wrench.torque.w', 'geometry_msgs/msg/WrenchStamped',
             'has no field \'w\' (its fields: x, y, z)'),
            ('/f:torque', 'geometry_msgs/msg/WrenchStamped', 'fields: header, wrench'),
            ('/f:wrench.torque', 'geometry_msgs/msg/WrenchStamped', 'give one of its fields'),
            ('/f:header.frame_id', 'geometry_msgs/msg/WrenchStamped', 'a string, not a number'),
            ('/j:position', 'sensor_msgs/msg/JointState', 'select one element with [index] or '
                                                          '[joint name]'),
            ('/i:orientation_covariance[9]', 'sensor_msgs/msg/Imu', 'beyond'),
            ('/i:orientation_covariance[x]', 'sensor_msgs/msg/Imu', 'selects by the joint name'),
            ('/d:data.x', 'std_msgs/msg/Float64', 'it has no field')):
        with pytest.raises(InputError) as error:
            resolve(parse_path(text, '--signal'), msgtype, fields, '--signal')
        assert error.value.field == '--signal' and expected in error.value.message, error.value


@st.composite
def forces(draw):
    """A Force message of any layout: wheels, counts, labels, names and loads of any length."""
    text = st.text(st.characters(codec='utf-8', exclude_characters='\x00'), max_size=6)
    number = st.floats(-1e6, 1e6, width=32)
    wheels = draw(st.lists(st.tuples(text, number, st.lists(st.integers(-3000, 3000),
                                                            max_size=4), number), max_size=3))
    names = draw(st.lists(st.sampled_from(['front', 'rear', 'left', '']), max_size=3))
    loads = draw(st.lists(number, max_size=4))
    return force(draw(st.integers(1, 2 ** 40)), wheels, names, loads, draw(text))


@FUZZ
@given(messages=st.lists(forces(), min_size=1, max_size=6), big_endian=st.booleans())
def test_bulk_cdr_decoding_equals_rosbags_deserialisation(messages, big_endian):
    resolved = [resolve(parse_path(f'/f:{p}', 'o'), 'rig_msgs/msg/Force', STORE.fielddefs,
                        'o').steps for p in FORCE_PATHS]
    datas = [bytes(STORE.serialize_cdr(m, 'rig_msgs/msg/Force', little_endian=not big_endian))
             for m in messages]
    buffer = b''.join(datas)
    lengths = np.array([len(d) for d in datas])
    starts = np.cumsum(lengths) - lengths
    for i, data in enumerate(datas):
        shape = cdr.layout(data, 'rig_msgs/msg/Force', STORE.fielddefs, resolved)
        same = cdr.matching(buffer, starts, lengths, shape)
        assert i in same
        for j in same:  # every message of its layout decodes as rosbags reads it
            truth = STORE.deserialize_cdr(datas[j], 'rig_msgs/msg/Force')
            for steps, target in zip(resolved, shape.targets, strict=True):
                expected = value_of(truth, steps)
                if target is None:
                    assert expected is None
                else:
                    value = cdr.gather(buffer, starts[[j]], target, shape.endian)[0]
                    assert value == pytest.approx(expected, rel=1e-6), (steps, j)


@pytest.fixture(scope='module')
def custom_bag(tmp_path_factory):
    """Custom Force messages of several layouts (a frame id and wheels changing) at 1 kHz."""
    messages = []
    for i in range(3000):
        wheels = [('a', 1.0, [1, 2, 3], 2.0), ('b' * (i % 3), 0.5 * i, [i % 7], -1.0 * i)]
        messages.append(('/force', 'rig_msgs/msg/Force', 10 ** 6 * (i + 1), force(
            10 ** 6 * (i + 1), wheels[:1 + (i % 50 > 0)], ['rear', 'front'], [i, -i],
            'rig' if i % 1000 else 'other_frame')))
    return write(tmp_path_factory.mktemp('custom') / 'bag', messages)


def test_a_custom_message_read_by_path_is_what_rosbags_reads(custom_bag):
    from rosbags.highlevel import AnyReader
    wanted = {f'--p{k}': parse_path(f'/force:{p}', f'--p{k}') for k, p in enumerate(FORCE_PATHS)}
    series = read_series(custom_bag, wanted)
    with AnyReader([custom_bag]) as reader:  # its types from the bag alone
        truth = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    for option, path in wanted.items():
        steps = resolve(path, 'rig_msgs/msg/Force', STORE.fielddefs, option).steps
        expected = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, value_of(m, steps))
                    for m in truth]
        expected = np.array([e for e in expected if e[1] is not None])
        got = series[option]
        assert got.clock == 'header.stamp' and got.time.size == len(expected)
        assert np.array_equal(got.time, expected[:, 0]), option
        assert np.array_equal(got.value, expected[:, 1]), option


JOINT_CASES = {
    'names_vary': lambda i: (['crankshaft', 'cam'] if i % 3 else ['cam', 'crankshaft', 'x'],
                             i * 0.01),
    'joint_missing_and_zero_stamps': lambda i: (['crankshaft'] if i % 5 else ['cam'],
                                                0.0 if i % 7 == 0 else i * 0.01),
    'wrapped_with_nan': lambda i: (['crankshaft'], (i * 0.01) % 6.0 if i % 11 else math.nan),
}


@pytest.mark.parametrize('case', sorted(JOINT_CASES))
@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3],
                         ids=['mcap', 'sqlite3'])
def test_the_bulk_joint_state_reader_equals_the_per_message_one(tmp_path, case, storage):
    messages = []
    for i in range(1500):
        names, position = JOINT_CASES[case](i)
        stamp = 0 if (case == 'joint_missing_and_zero_stamps' and i % 13 == 0) else 10 ** 6 * i
        msg = T['sensor_msgs/msg/JointState'](
            header=header(stamp), name=names, position=np.full(len(names), position),
            velocity=np.arange(len(names)) + i * 0.1, effort=np.zeros(len(names)))
        messages.append(('/joint_states', 'sensor_msgs/msg/JointState', 10 ** 6 * i + 5, msg))
    bag = write(tmp_path / 'bag', messages, storage)
    for from_speed in (False, True):
        new = read_joint_signal(bag, '/joint_states', 'crankshaft', 'velocity', None, None,
                                from_speed)
        old = read_joint_signal_per_message(bag, '/joint_states', 'crankshaft', 'velocity',
                                            None, None, from_speed)
        for a, b in zip(new, old, strict=True):
            assert np.array_equal(a, b, equal_nan=True)


def true_angle(t):
    return START_ANGLE + W0 * t + 0.5 * (W1 - W0) / SECONDS * t ** 2


def tooth_signal(angle, places=60, missing=2):
    """An inductive 60-2 wheel: sin(places angle), the teeth before angle 0 of each
    revolution missing (the signal kept below the middle there)."""
    phase = places * angle
    tooth = np.floor(phase / (2 * math.pi)).astype(int) % places
    return np.where(tooth >= places - missing, -np.abs(np.sin(phase)), np.sin(phase))


FLOAT64 = bytes(STORE.serialize_cdr(T['std_msgs/msg/Float64'](data=0.0), 'std_msgs/msg/Float64'))


def float64(value):
    """A Float64 message's CDR bytes, made fast: its value after the 4-byte header."""
    return FLOAT64[:4] + np.float64(value).astype('<f8').tobytes()


@pytest.fixture(scope='module')
def rig_bag(tmp_path_factory):
    """The torque as WrenchStamped at 5 kHz, the encoder as JointState at 1 kHz (a position
    wrapping at 2 pi), a 60-2 tooth signal at 20 kHz and the speed at 1 kHz as Float64; the
    receive times 0.3 ms after the stamps; a topic whose stamps go back (receive times
    fine), one whose receive times go back too."""
    vector = T['geometry_msgs/msg/Vector3']
    messages = []
    for t in np.arange(0.0, SECONDS, 1 / 5000):
        ns = int(round(t * 1e9)) + 1000
        z = 5.0 + sum(a * math.cos(k * true_angle(t) + p) for k, (a, p) in TRUTH.items())
        messages.append(('/flange', 'geometry_msgs/msg/WrenchStamped', ns + 300_000,
                         T['geometry_msgs/msg/WrenchStamped'](header=header(ns), wrench=T[
                             'geometry_msgs/msg/Wrench'](force=vector(x=0.0, y=0.0, z=0.0),
                                                         torque=vector(x=0.0, y=0.0, z=z)))))
    for t in np.arange(0.0, SECONDS, 1 / 1000):
        ns = int(round(t * 1e9)) + 1000
        messages.append(('/encoder', 'sensor_msgs/msg/JointState', ns + 300_000,
                         T['sensor_msgs/msg/JointState'](
                             header=header(ns), name=['crankshaft'],
                             position=np.array([true_angle(t) % (2 * math.pi)]),
                             velocity=np.zeros(1), effort=np.zeros(1))))
        messages.append(('/speed', 'std_msgs/msg/Float64', ns,
                         float64(W0 + (W1 - W0) / SECONDS * t)))
        back = ns if int(t * 1000) % 100 else ns - 5_000_000
        messages.append(('/stamps_back', 'sensor_msgs/msg/JointState', ns + 300_000,
                         T['sensor_msgs/msg/JointState'](header=header(back), name=['c'],
                                                         position=np.zeros(1),
                                                         velocity=np.zeros(1),
                                                         effort=np.zeros(1))))
    times = np.arange(0.0, SECONDS, 1 / 20000)
    for t, value in zip(times, tooth_signal(true_angle(times)), strict=True):
        messages.append(('/tacho', 'std_msgs/msg/Float64', int(round(t * 1e9)) + 1000,
                         float64(value)))
    folder = tmp_path_factory.mktemp('rig')
    bag = write(folder / 'bag', messages)
    with Writer(folder / 'both_back', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        c = writer.add_connection('/both', 'std_msgs/msg/Float64', typestore=STORE)
        for ns in (5, 6, 6, 7):  # two messages received at once (bags sort by log time)
            writer.write(c, ns, float64(1.0))
    return bag, folder


def orders(capsys, bag, tmp_path, *args):
    code, out, err = kdf(capsys, 'orders', bag, '--json', '--no-progress', '--out',
                         tmp_path / 'out', *args)
    assert code == 0, err
    return json.loads(out)


def errors(result, truth):
    """Largest relative amplitude error and phase error (rad) of each order against
    ``truth`` ({order: (amplitude, phase)})."""
    found = {}
    for cut in result['orders']:
        amplitude, phase = truth[cut['order']]
        a, p = np.array(cut['amplitude']), np.array(cut['phase_rad'])
        found[cut['order']] = (np.max(np.abs(a / amplitude - 1)),
                               np.max(np.abs(np.angle(np.exp(1j * (p - phase))))))
    return found


def test_orders_of_a_wrench_and_an_encoder_on_another_topic_are_the_truth(capsys, rig_bag,
                                                                           tmp_path):
    bag, _ = rig_bag
    result = orders(capsys, bag, tmp_path, '--signal', '/flange:wrench.torque.z', '--angle',
                    '/encoder:position[crankshaft]')
    assert result['time_source'] == result['angle_time_source'] == 'header.stamp'
    # The whole record: 77 windows of the default 12 revolutions, a revolution apart.
    assert result['windows'] > 70 and 1150 < min(result['orders'][0]['speed_rpm'])
    # The README's accuracy of the tracker on a tone (bias below 5e-4 in amplitude and
    # phase): the encoder at a fifth of the torque's rate, put on the torque's stamps.
    for order, (amplitude, phase) in errors(result, TRUTH).items():
        assert amplitude < 5e-4 and phase < 5e-4, (order, amplitude, phase)


def tracked(bag, source):
    """``kdf orders``' reading and tracking (the CLI's path, without its files) of the torque
    with the angle ``source``: the result's orders, as ``--json`` has them."""
    from kdf_analysis.orders.tracker import track_arrays
    samples = order_samples(bag, parse_path('/flange:wrench.torque.z', '--signal'), source,
                            '--signal')
    arrays = track_arrays(samples.time, samples.angle, samples.value, list(TRUTH), 4 * math.pi,
                          2 * math.pi)
    return samples.info, {'orders': [{'order': k, 'amplitude': arrays['amplitudes'][:, j],
                                      'phase_rad': arrays['phases'][:, j]}
                                     for j, k in enumerate(TRUTH)]}


def test_the_angle_from_a_pulse_train_or_a_speed(rig_bag):
    bag, _ = rig_bag
    info, pulses = tracked(bag, AngleSource('pulses', parse_path('/tacho:data', 'o'),
                                            '--angle-from-pulses', 60, 2))
    assert info['pulses']['references'] >= 80 and info['pulses']['missing'] == 0
    # Angle 0 at the first tooth after the first gap: one revolution after angle 0 here.
    shifted = {k: (a, p + 2 * math.pi * k) for k, (a, p) in TRUTH.items()}
    for order, (amplitude, phase) in errors(pulses, shifted).items():
        assert amplitude < 1e-3 and phase < 2e-3, (order, amplitude, phase)
    info, speed = tracked(bag, AngleSource('speed', parse_path('/speed:data', 'o'),
                                           '--angle-from-speed'))
    assert info['time_source'] == 'header.stamp' and info['angle_time_source'] == 'receive time'
    # From 0 at the speed's first sample (the true angle there: START_ANGLE).
    shifted = {k: (a, p + START_ANGLE * k) for k, (a, p) in TRUTH.items()}
    for order, (amplitude, phase) in errors(speed, shifted).items():
        assert amplitude < 1e-3 and phase < 2e-3, (order, amplitude, phase)


@pytest.mark.parametrize('args, field, text', [
    (['--signal', '/flange:wrench.force.w', '--angle', '/encoder:position[crankshaft]'],
     '--signal', "has no field 'w' (its fields: x, y, z)"),
    (['--signal', '/flange:wrench.torque.z', '--angle', '/tacho:data'],
     '--angle', 'goes backwards at t ='),
    (['--signal', '/flange:wrench.torque.z', '--angle-from-pulses', '/tacho:data',
      '--pulses-per-rev', '60', '--missing-teeth', '5'], '--angle-from-pulses',
     'no reference gap of 5 missing teeth'),
    (['--signal', '/flange:wrench.torque.z', '--angle-from-pulses', '/tacho:data'],
     '--pulses-per-rev', 'is needed with --angle-from-pulses'),
    (['--signal', '/flange:wrench.torque.z'], '--angle', 'give the shaft angle once'),
    (['--signal', '/flange:wrench.torque.z', '--angle', '/encoder:position[cam]'], '--angle',
     'none of the 3000 messages on /encoder has it'),
    (['--signal', '/gone:data', '--angle', '/encoder:position[crankshaft]'], '--signal',
     '/gone is not in'),
    (['--signal', '/flange:wrench.torque.z', '--joint', 'cam', '--angle', '/speed:data'],
     '--joint', 'names a JointState signal'),
    (['--angle', '/encoder:position[crankshaft]'], '--angle', 'goes with --signal'),
])
def test_bad_paths_and_angles_are_one_line_and_exit_2(capsys, rig_bag, tmp_path, args, field,
                                                      text):
    bag, _ = rig_bag
    code, out, err = kdf(capsys, 'orders', bag, '--no-progress', '--out', tmp_path / 'o', *args)
    line = one_line(err)
    assert code == 2 and f'{field}: ' in line and text in line, line
    assert out == ''


def test_times_come_from_the_receive_time_where_stamps_go_back_else_one_line(capsys, rig_bag):
    bag, folder = rig_bag
    series = read_series(bag, {'--angle': parse_path('/stamps_back:position[0]', '--angle')})
    assert series['--angle'].clock == 'receive time'
    code, _, err = kdf(capsys, 'orders', folder / 'both_back', '--signal', '/both:data',
                       '--angle', '/both:data', '--no-progress', '--out', folder / 'o')
    line = one_line(err)
    assert code == 2 and 'has no header stamps and its receive times do not increase' in line


RIG_FIELDS = {'torque_sensor': 'torque_sensor_torque', 'carrier_angle': 'carrier_angle',
              'carrier_speed': 'carrier_speed', 'speed_setpoint': 'speed_setpoint'}


@pytest.fixture(scope='module')
def rig_recording(tmp_path_factory):
    """A kdf rig bag (RigBagWriter) of made-up signals, 1 s at 5 kHz, and the same samples as
    kdf import writes them: a Float64 topic per signal, its log time the sample time."""
    from kdf_analysis.rig.recording import RigBagWriter
    from kdf_sim.common.units import RPM
    folder = tmp_path_factory.mktemp('rigpaths')
    t = np.arange(1, 5001) / 5000.0
    angle = 700 * RPM * t + 3.0 * (t - 0.5).clip(0) ** 2
    signals = {'time': t, 'carrier_angle': angle, 'carrier_speed': np.gradient(angle, t),
               'speed_setpoint': 700 * RPM + 6.0 * (t - 0.5).clip(0),
               'torque_sensor': 5.0 + 3.0 * np.cos(1.5 * angle), 'flywheel_angle': angle,
               **{k: np.zeros(t.size) for k in (
                   'rod_force', 'stand_acceleration', 'stand_speed', 'motor_torque',
                   'stand_angle', 'planet_angle', 'planet_speed', 'flywheel_speed',
                   'mesh_force')}}
    with RigBagWriter(folder / 'rig', eccentricity=0.004, phase=0.1) as writer:
        writer.write(signals, 0.01)
    imported = [(f'/rig/{name}', 'std_msgs/msg/Float64', int(round(ti * 1e9)), float64(v))
                for name in RIG_FIELDS for ti, v in zip(t, signals[name], strict=True)]
    return folder / 'rig', write(folder / 'imported', imported)


def rig_args(**given):
    from types import SimpleNamespace
    options = dict(signal=None, angle=None, angle_from_speed=False, angle_from_pulses=None,
                   pulses_per_rev=None, missing_teeth=None, speed=None, setpoint=None,
                   eccentricity=None, phase=None)
    return SimpleNamespace(**{**options, **given})


def test_a_rig_recording_by_path_is_what_the_rig_bag_holds(rig_recording):
    from kdf_analysis.bags.options import rig_request
    from kdf_analysis.rig.recording import read_rig_bag, read_rig_signals
    rig, imported = rig_recording
    truth = read_rig_bag(rig)
    own = read_rig_signals(rig, rig_request(rig_args(
        signal='/rig/measurements:torque_sensor_torque',
        angle='/joint_states:position[carrier]', speed='/rig/measurements:carrier_speed',
        setpoint='/rig/measurements:speed_setpoint', eccentricity='/rig/measurements:eccentricity',
        phase='/rig/measurements:phase')), 0.0, 0.0)
    by_import = read_rig_signals(imported, rig_request(rig_args(
        signal='/rig/torque_sensor:data', angle='/rig/carrier_angle:data',
        speed='/rig/carrier_speed:data', setpoint='/rig/speed_setpoint:data',
        eccentricity='0.004')), 0.006, 0.1)  # the phase from the rig parameters
    for data in (own, by_import):
        assert set(data) == set(RIG_FIELDS.values()) | {'time', 'eccentricity', 'phase'}
        assert np.allclose(data['time'], truth['time'], rtol=0, atol=1e-12)
        for name in set(data) - {'time'}:
            assert np.array_equal(data[name], truth[name]), name


@pytest.mark.parametrize('command', ['estimate', 'validate-rig'])
@pytest.mark.parametrize('args, field, text', [
    (['--signal', '/rig/torque_sensor:data', '--angle', '/rig/carrier_angle:data'],
     '--setpoint', 'is needed with --signal'),
    (['--speed', '/rig/carrier_speed:data'], '--speed', 'goes with --signal'),
    (['--signal', '/rig/torque_sensor:data', '--angle', '/rig/carrier_angle:data', '--setpoint',
      '/rig/speed_setpoint:data', '--eccentricity', '0.5'], '--eccentricity',
     'outside [0, 0.006] m'),
    (['--signal', '/rig/torque_sensor:data', '--angle', '/rig/carrier_angle:data', '--setpoint',
      '/rig/speed_setpoint:datum'], '--setpoint', "has no field 'datum' (its fields: data)"),
])
def test_bad_rig_paths_are_one_line_before_the_model_runs(capsys, rig_recording, tmp_path,
                                                          command, args, field, text):
    _, imported = rig_recording
    code, _, err = kdf(capsys, command, imported, '--no-progress', '--out',
                       tmp_path / ('fitted.yaml' if command == 'estimate' else 'fig'), *args)
    line = one_line(err)
    assert code == 2 and f'{field}: ' in line and text in line, line
