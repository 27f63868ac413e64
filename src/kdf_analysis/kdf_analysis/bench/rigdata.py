"""``kdf bench`` rows of reading rig data out of bags (issue 15): samples per second of reading a
signal and its shaft angle and tracking two orders (``track_arrays``, the default window),
end to end on one core, for the fixed-layout messages rigs record; the per-message reader of
before (``read_joint_signal_per_message``) measured in the same run as the baseline; and the
peak memory of the reading against the memory of the samples read.

The bags are written fast for the benchmark (one serialised message per type, the values put
into copies of it with numpy, the mcap library's writer, uncompressed 1 MB chunks as rosbag2
and rosbags write them); they hold a run-up 1200 -> 2400 rpm with orders 1.5 and 3."""
import math
import tempfile
import tracemalloc
from pathlib import Path

import numpy as np

from kdf_analysis.bench.compute import best_time
from kdf_sim.common.units import CYCLE, REVOLUTION

RATE = 10_000.0  # Hz of the torque
ORDERS = (1.5, 3.0)


def run_up(t: np.ndarray, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """(shaft angle rad, torque N m) at times ``t`` of a run-up 1200 -> 2400 rpm in
    ``seconds``."""
    w0, w1 = 1200 * math.pi / 30, 2400 * math.pi / 30
    angle = w0 * t + 0.5 * (w1 - w0) / seconds * t ** 2
    return angle, 5.0 + 20.0 * np.cos(1.5 * angle + 0.4) + 7.0 * np.cos(3.0 * angle - 2.0)


def write_mcap(path: Path, topics: list[tuple[str, str, np.ndarray, dict]]) -> Path:
    """An MCAP bag file of ``topics`` (topic, type, times s, {field path: values}); a
    JointState's paths name one joint (``position[crankshaft]``). Header stamps equal the log
    times."""
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    messages = []
    with open(path, 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='kdf bench')
        for topic, msgtype, times, values in topics:
            schema = writer.register_schema(msgtype, 'ros2msg',
                                            store.generate_msgdef(msgtype, ros_version=2)[0]
                                            .encode())
            channel = writer.register_channel(topic, 'cdr', schema)
            ns = np.round(times * 1e9).astype(np.int64) + 1
            rows = _records(store, msgtype, ns, values)
            messages.append((ns, np.full(ns.size, channel), rows))
        ns = np.concatenate([m[0] for m in messages])
        channels = np.concatenate([m[1] for m in messages])
        rows = [row for m in messages for row in m[2]]
        for i in np.argsort(ns, kind='stable').tolist():
            writer.add_message(int(channels[i]), int(ns[i]), rows[i], int(ns[i]))
        writer.finish()
    return path


def _records(store, msgtype, ns, values):
    """The CDR bytes of one message per sample: a serialised message with the values of each
    field path (``values``) and the stamp put in where ``cdr.layout`` finds them."""
    from kdf_analysis.bags import cdr
    from kdf_analysis.bags.paths import parse_path, resolve, stamp_paths
    template = bytes(store.serialize_cdr(_message(store.types, msgtype), msgtype))
    stamps = stamp_paths(msgtype, store.fielddefs)
    paths = [resolve(parse_path(f'/x:{field}', 'bench'), msgtype, store.fielddefs, 'bench').steps
             for field in values]
    shape = cdr.layout(template, msgtype, store.fielddefs,
                       paths + [s.steps for s in stamps or ()])
    rows = np.tile(np.frombuffer(template, np.uint8), (ns.size, 1))
    columns = [(target[0], np.asarray(column, '<f8'))
               for target, column in zip(shape.targets[:len(values)], values.values(),
                                         strict=True)]
    if stamps:
        columns += [(shape.targets[-2][0], (ns // 10 ** 9).astype('<i4')),
                    (shape.targets[-1][0], (ns % 10 ** 9).astype('<u4'))]
    for offset, column in columns:
        rows[:, offset:offset + column.itemsize] = column.view(np.uint8).reshape(ns.size, -1)
    return [row.tobytes() for row in rows]


def _message(types, msgtype):
    """A message of ``msgtype`` (Float64, JointState of one joint, WrenchStamped), zeros."""
    if msgtype == 'std_msgs/msg/Float64':
        return types[msgtype](data=0.0)
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id='flange')
    if msgtype == 'sensor_msgs/msg/JointState':
        return types[msgtype](header=header, name=['crankshaft'], position=np.zeros(1),
                              velocity=np.zeros(1), effort=np.zeros(1))
    vector = types['geometry_msgs/msg/Vector3']
    return types[msgtype](header=header, wrench=types['geometry_msgs/msg/Wrench'](
        force=vector(x=0.0, y=0.0, z=0.0), torque=vector(x=0.0, y=0.0, z=0.0)))


def bags(folder: Path, n: int, baseline: int) -> dict[str, Path]:
    """The benchmark's bags in ``folder``: ``n`` torque samples at RATE in each (the encoder
    at a fifth of it), and a JointState bag of ``baseline`` messages for the per-message
    reader."""
    t = np.arange(n) / RATE
    angle, torque = run_up(t, n / RATE)
    encoder = np.arange(n // 5) * 5 / RATE
    joint = 'sensor_msgs/msg/JointState'
    made = {
        'joint_state': [('/joint_states', joint, t, {'position[crankshaft]': angle,
                                                     'velocity[crankshaft]': torque})],
        'float64': [('/torque', 'std_msgs/msg/Float64', t, {'data': torque}),
                    ('/angle', 'std_msgs/msg/Float64', t, {'data': angle})],
        'wrench': [('/flange', 'geometry_msgs/msg/WrenchStamped', t,
                    {'wrench.torque.z': torque}),
                   ('/encoder', joint, encoder, {'position[crankshaft]': np.mod(
                       run_up(encoder, n / RATE)[0], REVOLUTION)})],
        'baseline': [('/joint_states', joint, t[:baseline],
                      {'position[crankshaft]': angle[:baseline],
                       'velocity[crankshaft]': torque[:baseline]})],
    }
    return {name: write_mcap(folder / f'{name}.mcap', topics) for name, topics in made.items()}


def readers(files: dict[str, Path]) -> dict[str, tuple]:
    """{case: (label, read(), bag)}: each read gives (time, angle, value) as ``kdf orders``
    reads them."""
    from kdf_analysis.bags.options import AngleSource
    from kdf_analysis.bags.paths import parse_path
    from kdf_analysis.bags.reader import read_joint_signal, read_joint_signal_per_message
    from kdf_analysis.bags.signals import order_samples

    def by_path(bag, signal, angle):
        def read():
            s = order_samples(bag, parse_path(signal, '--signal'),
                              AngleSource('position', parse_path(angle, '--angle'), '--angle'),
                              '--signal')
            return s.time, s.angle, s.value
        return read
    return {
        'joint_state': ('JointState 10 kHz (kdf orders --joint crankshaft --field velocity)',
                        lambda: read_joint_signal(files['joint_state'], '/joint_states',
                                                  'crankshaft', 'velocity')),
        'float64': ('Float64 torque and Float64 angle, 10 kHz (kdf import)',
                    by_path(files['float64'], '/torque:data', '/angle:data')),
        'wrench': ('WrenchStamped 10 kHz + JointState encoder 2 kHz',
                   by_path(files['wrench'], '/flange:wrench.torque.z',
                           '/encoder:position[crankshaft]')),
        'baseline': ('per-message reader before issue 15, JointState',
                     lambda: read_joint_signal_per_message(files['baseline'], '/joint_states',
                                                           'crankshaft', 'velocity')),
    }


def _read_and_track(read):
    from kdf_analysis.orders.tracker import track_arrays
    t, a, x = read()
    track_arrays(t, a, x, ORDERS, CYCLE, REVOLUTION)
    return t.size


def memory_ratio(read) -> float:
    """The peak memory a read allocates (tracemalloc: numpy's arrays included) over the
    bytes of the samples it gives (time, angle and value)."""
    tracemalloc.start()
    try:
        t, a, x = read()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak / (t.nbytes + a.nbytes + x.nbytes)


def bench_rigdata(quick: bool) -> list[dict]:
    """Read + track 2 orders (M samples/s, best of a few wall-clock runs, after a warm-up
    run) for each kind of bag, the per-message reader as the baseline; the memory ratios."""
    n, baseline = (200_000, 20_000) if quick else (1_000_000, 60_000)
    repeats = 2 if quick else 3
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        cases = readers(bags(Path(folder), n, baseline))
        counts = {name: _read_and_track(read) for name, (_, read) in cases.items()}  # warm
        speed = {name: counts[name] / best_time(lambda r=read: _read_and_track(r),
                                                1 if name == 'baseline' else repeats) / 1e6
                 for name, (_, read) in cases.items()}
        memory = {name: memory_ratio(read) for name, (_, read) in cases.items()
                  if name != 'baseline'}
        alone = counts['float64'] / best_time(cases['float64'][1], repeats) / 1e6
    for name in ('joint_state', 'float64', 'wrench'):
        rows.append({'name': f'bag read + track 2 orders, {cases[name][0]}, {counts[name]} '
                             'samples', 'figure': speed[name], 'unit': 'M samples / s',
                     'target': '>= 1', 'baseline': speed['baseline'],
                     'baseline_name': f"{cases['baseline'][0]} ({counts['baseline']} samples)",
                     'ratio': speed[name] / speed['baseline']})
    rows.append({'name': f"bag read alone, {cases['float64'][0]}", 'figure': alone,
                 'unit': 'M samples / s', 'target': '-'})
    rows.extend({'name': f'bag read: peak memory over the samples read, {cases[name][0]}',
                 'figure': ratio, 'unit': 'x', 'target': '<= 2'}
                for name, ratio in memory.items())
    return rows
